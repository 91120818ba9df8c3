"""Any MJCF as a plant: the state view declared in the scenario, the nominal model from
MuJoCo.

``MJCFPlant(source, joints=..., actuators=..., outputs=..., operating_point=...)``: the
state is the named joints' positions followed by their velocities (hinge and slide
joints, one dof each), the input the named actuators' ``ctrl``. The nominal ``(A, B)``
the controllers are designed on is the linearisation of MuJoCo's own dynamics at the
operating point (central differences of ``mj_forward``'s ``qacc``,
:func:`smc_mj.plants.linearize.linearize`), cached on disk by a hash of the compiled
model, the view and the point, so a run pays for it once. ``outputs`` declares linear
measurements the MJCF has no sensor for, as combinations of the view's states
(``{"flat": {"slider": 1.0, "hinge_1": 0.69}}``: ``y = sum c_i x_i``; a rate is
``"slider_rate"``); they are read like sensors. Units follow the joints' types
(slide ``m``, hinge ``rad``); an actuator's input unit is its joint's force unit when
its gear is 1, else ``ctrl`` (MuJoCo's command unit).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import mujoco
import numpy as np

from smc_mj.errors import ModelError
from smc_mj.plants.model_plant import ModelPlant, _view

_UNITS = {mujoco.mjtJoint.mjJNT_SLIDE: ("m", "m/s", "N"), mujoco.mjtJoint.mjJNT_HINGE: ("rad", "rad/s", "N m")}


def cache_dir() -> Path:
    """Where linearisations are kept: smc_mj's cache (:func:`smc_mj.control.design_store.cache_dir`)."""
    from smc_mj.control.design_store import cache_dir as root

    return root()


class MJCFPlant(ModelPlant):
    """A plant read from any MJCF with its view declared by the caller (module docstring)."""

    BATCHABLE = True
    analytic = None

    def __init__(
        self,
        source,
        *,
        control_period: float,
        joints,
        actuators,
        outputs: dict | None = None,
        operating_point=None,
    ):
        self._joints, self._outputs = tuple(joints), dict(outputs or {})
        self._x_op = operating_point
        self.MODEL = str(source)
        super().__init__(control_period=control_period, source=source, actuators=tuple(actuators))

    def _build_views(self):
        m = self.model
        joints = self._joints
        if not joints:
            raise ModelError(f"{self.where}: mjcf.joints: name at least one joint")
        units, rates = [], []
        for j in joints:
            kind = int(m.jnt_type[self.joint_id(j)])
            if kind not in _UNITS:
                raise ModelError(
                    f"{self.where}: mjcf.joints: {j!r} is a free or ball joint; the state takes hinge and slide joints"
                )
            units.append(_UNITS[kind][0])
            rates.append(_UNITS[kind][1])
        input_units = []
        for a in self.actuators:
            i = self.actuator_id(a)
            jid = int(m.actuator_trnid[i, 0])
            gear = float(m.actuator_gear[i, 0])
            kind = int(m.jnt_type[jid]) if m.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_JOINT else None
            input_units.append(_UNITS[kind][2] if kind in _UNITS and gear == 1.0 else "ctrl")
        n = len(joints)
        names = (*joints, *(f"{j}_rate" for j in joints))
        pos = {i: [(j, 1.0)] for i, j in enumerate(joints)}
        vel = {n + i: [(j, 1.0)] for i, j in enumerate(joints)}
        # the view first with a placeholder model, then its (A, B) from MuJoCo
        view = _view(
            self,
            "state",
            names,
            pos,
            vel,
            np.zeros((2 * n, 2 * n)),
            np.zeros((2 * n, len(self.actuators))),
            self.actuators,
            units=(*units, *rates),
            input_units=input_units,
        )
        x_op = np.zeros(2 * n) if self._x_op is None else np.asarray(self._x_op, dtype=float)
        if x_op.shape != (2 * n,):
            raise ModelError(
                f"{self.where}: mjcf.operating_point: {x_op.size} values for the {2 * n} states {', '.join(names)}"
            )
        A, B = self._linear_model(view, x_op)
        view = _view(
            self, "state", names, pos, vel, A, B, self.actuators, units=(*units, *rates), input_units=input_units
        )
        return {"state": view}

    def _linear_model(self, view, x_op):
        from smc_mj.plants.linearize import linearize

        key = hashlib.sha256()
        key.update(mujoco.__version__.encode())
        for arr in (
            self.model.body_mass,
            self.model.body_inertia,
            self.model.dof_damping,
            self.model.jnt_stiffness,
            self.model.actuator_gear,
            self.model.opt.gravity,
            self.model.body_pos,
            self.model.body_quat,
            self.model.geom_size,
            self.model.body_ipos,
        ):
            key.update(np.ascontiguousarray(arr).tobytes())
        key.update(repr((self._joints, self.actuators, tuple(x_op))).encode())
        path = cache_dir() / "linear" / f"{key.hexdigest()[:24]}.npz"
        if path.exists():
            with np.load(path, allow_pickle=False) as z:
                return z["A"], z["B"]
        A, B = linearize(self, view, x_op)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
            np.savez(tmp, A=A, B=B)
            os.replace(tmp, path)
        except OSError:
            pass  # a read-only cache is only slower
        return A, B

    def measurement(self, names):
        """The MJCF's sensors, and the declared ``outputs``: linear combinations of the
        view's states (``{"flat": {"slider": 1.0, "hinge_1": 0.69}}``; a rate is
        ``"slider_rate"``)."""
        names = list(names)
        if not any(n in self._outputs for n in names):
            return super().measurement(names)
        view = self.views["state"]
        parts = []
        for n in names:
            if n in self._outputs:
                row = np.zeros(len(view.names))
                for state, c in self._outputs[n].items():
                    if state not in view.names:
                        raise ModelError(
                            f"{self.where}: mjcf.outputs.{n}: {state!r} is not a state; valid: {', '.join(view.names)}"
                        )
                    row[view.names.index(state)] = float(c)
                parts.append((n, row, None))
            else:
                parts.append((n, None, self.sensor_slice(n)))

        def read(data):
            x = view.state(data)
            return np.concatenate(
                [np.array([row @ x]) if row is not None else data.sensordata[sl] for _, row, sl in parts]
            )

        return read, [(n, 1 if row is not None else sl.stop - sl.start) for n, row, sl in parts]
