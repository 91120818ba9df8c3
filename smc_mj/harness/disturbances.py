"""Disturbance signals and the channels they enter a MuJoCo plant through.

Signals are frozen dataclasses evaluated as ``signal(t, x)`` with time ``t`` [s]
and the plant state ``x`` ``(batch, n)`` in the scenario's state view; they
return a scalar or ``(batch,)``. They are composed from a registry of named
types by :func:`build_signal` from plain data (no ``eval``)::

    {"type": "sum", "terms": [
        {"type": "product", "terms": [{"type": "state", "index": 0, "power": 2},
                                      {"type": "sine", "amplitude": 1.0, "frequency": 1.0}]},
        {"type": "product", "terms": [{"type": "state", "index": 1},
                                      {"type": "sine", "amplitude": 1.0, "frequency": 1.0,
                                       "phase": 1.5707963267948966}]},
        {"type": "constant", "value": 1.0}]}

is ``x1^2 sin t + x2 cos t + 1`` of (3.84). Frequencies are in rad/s.

Channels (each writes only its own field, afresh before every physics step):

* :class:`Matched` - added to an actuator's ``ctrl`` (the actuator input);
* :class:`JointForce` - a generalised force on a named joint (``qfrc_applied``);
* :class:`BodyWrench` - a force (and torque) on a named body at a point given in
  the body frame (``xfrc_applied``, converted to the wrench about the COM);
* :class:`SensorCorruption` - noise, bias, quantisation and delay on named sensors
  (the true state is untouched).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from smc_mj.errors import ConfigError
from smc_mj.harness.signals import (  # noqa: F401
    _HIDDEN,
    SIGNALS,
    Chirp,
    Constant,
    Noise,
    Product,
    Pulse,
    Sawtooth,
    Signal,
    Sine,
    Square,
    State,
    Step,
    Sum,
    build_signal,
)

if TYPE_CHECKING:  # annotations only: building a signal needs no mujoco
    import mujoco


# ----------------------------------------------------------------------------- channels


@dataclass(frozen=True)
class Matched:
    """``signal`` added to actuator ``actuator``'s input (``ctrl``)."""

    actuator: str
    signal: Signal
    label: str = ""


@dataclass(frozen=True)
class JointForce:
    """``signal`` as a generalised force on joint ``joint`` (``qfrc_applied``), [N or N m]."""

    joint: str
    signal: Signal
    label: str = ""


@dataclass(frozen=True)
class BodyWrench:
    """``signal * force`` [N] at ``point`` (body frame) of ``body``, plus ``signal * torque``
    [N m], both in world axes (``xfrc_applied``)."""

    body: str
    signal: Signal
    force: tuple = (1.0, 0.0, 0.0)
    torque: tuple = (0.0, 0.0, 0.0)
    point: tuple = (0.0, 0.0, 0.0)
    label: str = ""


@dataclass(frozen=True)
class SensorCorruption:
    """Corruption of named sensors: ``delay`` control samples, then ``+ bias + noise``
    (Gaussian, std ``noise_std``), then rounding to multiples of ``quantum``."""

    sensors: tuple
    noise_std: float = 0.0
    bias: float = 0.0
    quantum: float = 0.0
    delay: int = 0

    def __post_init__(self):
        if self.noise_std < 0 or self.quantum < 0 or self.delay < 0:
            raise ConfigError("measurement: noise_std, quantum and delay must be >= 0")


def _scalar(v) -> float:
    """A signal's value at one instant as a float (a float as it is; else its first entry)."""
    return float(v) if isinstance(v, float) else float(np.asarray(v).reshape(-1)[0])


class DisturbanceSet:
    """The disturbances of one run, bound to a plant (names resolved once).

    Args:
      plant: a :class:`~smc_mj.plants.mujoco_plant.MujocoPlant`.
      channels: :class:`Matched`, :class:`JointForce` and :class:`BodyWrench` entries.
      rng: the run's generator (binds noise signals).
    """

    def __init__(self, plant, channels, *, rng: np.random.Generator):
        self.plant = plant
        self.matched, self.joint, self.wrench = [], [], []
        self.labels = []
        for i, ch in enumerate(channels):
            sig = ch.signal.bind(rng)
            label = ch.label or f"{type(ch).__name__.lower()}_{i}"
            self.labels.append(label)
            if isinstance(ch, Matched):
                self.matched.append((plant.actuator_id(ch.actuator), sig, label))
            elif isinstance(ch, JointForce):
                self.joint.append((plant.dof_of(ch.joint), sig, label))
            elif isinstance(ch, BodyWrench):
                self.wrench.append(
                    (
                        plant.body_id(ch.body),
                        sig,
                        np.asarray(ch.force, float),
                        np.asarray(ch.torque, float),
                        np.asarray(ch.point, float),
                        label,
                    )
                )
            else:
                raise ConfigError(f"disturbance {i}: unknown channel {type(ch).__name__}")
        self.values = {label: 0.0 for label in self.labels}
        self._x = None
        self._has_forces = bool(self.joint or self.wrench)
        import mujoco

        self._mjdata = mujoco.MjData
        self._kinematics = mujoco.mj_kinematics
        # MuJoCo's RK4 step leaves the poses of the new state in MjData (tested); the
        # other integrators leave the step's start: those need the kinematics redone
        self.stale_poses = bool(self.wrench) and plant.model.opt.integrator != mujoco.mjtIntegrator.mjINT_RK4

    def set_state(self, x) -> None:
        """The view state that state-dependent signals read at this control sample."""
        self._x = x

    def write_control(self, data: mujoco.MjData, t: float, u) -> None:
        """``ctrl``: ``u`` on the driven actuators plus the matched disturbances."""
        data.ctrl[:] = 0.0
        data.ctrl[self.plant.act_ids] = self.plant.ctrl_of(u, time=t)
        for aid, sig, label in self.matched:
            v = _scalar(sig(t, self._x))
            self.values[label] = v
            data.ctrl[aid] += v

    def apply_forces(self, data: mujoco.MjData, *, clear: bool = True) -> None:
        """Write ``qfrc_applied``/``xfrc_applied`` for the current physics step (afresh, or
        added to the plant's own forces with ``clear=False``).

        A body wrench follows the body at its current pose: after ``mj_step`` with an
        integrator other than RK4 the poses in ``data`` are the step's start, so an
        ``MjData`` gets ``mj_kinematics`` first (:attr:`stale_poses`; a batch's rows are
        brought up to date by the batched runner's ``forward``)."""
        t = data.time
        if self.joint:
            if clear:
                data.qfrc_applied[:] = 0.0
            for dof, sig, label in self.joint:
                v = _scalar(sig(t, self._x))
                self.values[label] = v
                data.qfrc_applied[dof] += v
        if self.wrench:
            if self.stale_poses and isinstance(data, self._mjdata):
                self._kinematics(self.plant.model, data)
            if clear:
                data.xfrc_applied[:] = 0.0
            for bid, sig, f, tq, point, label in self.wrench:
                v = _scalar(sig(t, self._x))
                self.values[label] = v
                force = v * f
                p_world = data.xpos[bid] + data.xmat[bid].reshape(3, 3) @ point
                rx, ry, rz = p_world - data.xipos[bid]
                fx, fy, fz = force
                data.xfrc_applied[bid, :3] += force
                # r x force written out: np.cross costs ~30 us a call (numpy 2), this ~1 us
                data.xfrc_applied[bid, 3:] += v * tq + np.array(
                    [ry * fz - rz * fy, rz * fx - rx * fz, rx * fy - ry * fx]
                )

    def substep_values(self, t0: float, h: float, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The joint and wrench channels' values ``(n, J)``, ``(n, K)`` at the physics steps
        ``t0 + j h`` of one control period (the state they read held at the sample's), for
        the compiled substeps (:mod:`smc_mj.harness.compiled`); what :meth:`apply_forces` evaluates
        one step at a time."""
        return self.values_at(t0 + h * np.arange(n))

    def values_at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The joint and wrench channels' values ``(n, J)``, ``(n, K)`` at the times ``t
        (n,)`` [s], the state they read held at this sample's."""
        n = t.size

        def columns(sigs):
            if not sigs:
                return np.zeros((n, 0))
            cols = [np.asarray(sig(t, self._x), dtype=float) for sig in sigs]
            if len(cols) == 1 and cols[0].shape == (n,):  # one time-varying channel: no copies
                return cols[0].reshape(n, 1)
            return np.ascontiguousarray(np.stack([np.broadcast_to(c.reshape(-1), (n,)) for c in cols], axis=1))

        return columns([sig for _, sig, _ in self.joint]), columns([sig for _, sig, *_ in self.wrench])

    def kernel_layout(self) -> tuple[np.ndarray, ...]:
        """The force channels for the compiled kernels: ``j_dof (J,)``, ``w_bid (K,)``,
        ``w_force``, ``w_torque``, ``w_point (K, 3)`` (values from :meth:`substep_values`)."""
        w = self.wrench
        return (
            np.array([dof for dof, _, _ in self.joint], dtype=np.int64),
            np.array([bid for bid, *_ in w], dtype=np.int64),
            np.array([f for _, _, f, *_ in w], dtype=float).reshape(-1, 3),
            np.array([tq for *_, tq, _, _ in w], dtype=float).reshape(-1, 3),
            np.array([pt for *_, pt, _ in w], dtype=float).reshape(-1, 3),
        )

    @property
    def per_step(self):
        """The per-physics-step callback, or ``None`` when no force channel exists."""
        return self.apply_forces if self._has_forces else None


class Corruptor:
    """Applies :class:`SensorCorruption` entries to a measurement vector.

    Args:
      index_of: ``sensor name -> indices into the measurement vector``.
      corruptions: list of :class:`SensorCorruption`.
      rng: the run's generator.
    """

    def __init__(self, index_of, corruptions, *, rng: np.random.Generator):
        self.rng = rng
        self.items = [(np.concatenate([index_of(s) for s in c.sensors]), c) for c in corruptions]
        self._buffers = [[] for _ in self.items]

    def reset(self) -> None:
        self._buffers = [[] for _ in self.items]

    def __call__(self, y) -> np.ndarray:
        y = np.array(y, dtype=float, copy=True)
        for (idx, c), buf in zip(self.items, self._buffers, strict=True):
            v = y[..., idx]
            if c.delay:  # until the buffer fills, the first sample is repeated
                buf.append(v.copy())
                v = buf[0]
                if len(buf) > c.delay:
                    buf.pop(0)
            v = v + c.bias
            if c.noise_std:
                v = v + self.rng.normal(0.0, c.noise_std, size=v.shape)
            if c.quantum:
                v = np.round(v / c.quantum) * c.quantum
            y[..., idx] = v
        return y
