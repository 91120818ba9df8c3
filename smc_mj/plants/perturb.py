"""Parameter perturbations of a compiled MuJoCo model.

A :class:`Perturbation` scales (``scale``) or sets (``value``) one named
physical parameter of the compiled ``MjModel``; :func:`apply_perturbations`
applies a list of them and then calls ``mj_setConst`` so every derived constant
(subtree masses, ``dof_invweight0``, spring reference lengths...) follows.

Targets:

=====================  ==============================================  =========
target                 field                                           name of
=====================  ==============================================  =========
``body_mass``          ``body_mass`` and ``body_inertia`` together      body
                       (a rigid body scaled in density, shape kept)
``body_inertia``       ``body_inertia`` only                            body
``joint_stiffness``    ``jnt_stiffness``                                joint
``joint_damping``      ``dof_damping``                                  joint
``joint_frictionloss`` ``dof_frictionloss`` (Coulomb friction)          joint
``actuator_gear``      ``actuator_gear[0]``                             actuator
``actuator_gain``      ``actuator_gainprm[0]``                          actuator
``gravity_angle``      tilts gravity by ``value`` rad about the         axis
                       named world axis ``x``/``y``/``z`` (road gradient)
=====================  ==============================================  =========
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from smc_mj.errors import ConfigError
from smc_mj.plants.mujoco_plant import resolve

TARGETS = (
    "body_mass",
    "body_inertia",
    "joint_stiffness",
    "joint_damping",
    "joint_frictionloss",
    "actuator_gear",
    "actuator_gain",
    "gravity_angle",
)


@dataclass(frozen=True)
class Perturbation:
    """One parameter change: exactly one of ``scale`` (factor) or ``value`` (new value)."""

    target: str
    name: str
    scale: float | None = None
    value: float | None = None

    def __post_init__(self):
        if self.target not in TARGETS:
            raise ConfigError(f"target: unknown {self.target!r}; valid: {', '.join(TARGETS)}")
        if (self.scale is None) == (self.value is None):
            raise ConfigError(f"{self.target} {self.name!r}: give exactly one of scale or value")
        if self.scale is not None and not (np.isfinite(self.scale) and self.scale >= 0):
            raise ConfigError(f"{self.target} {self.name!r}: scale must be finite and >= 0, got {self.scale!r}")
        if self.target == "gravity_angle" and self.value is None:
            raise ConfigError("gravity_angle: give the tilt as value [rad]")


def _change(arr, idx, p: Perturbation):
    if p.scale is not None:
        arr[idx] = arr[idx] * p.scale
    else:
        arr[idx] = p.value


def apply_perturbations(model: mujoco.MjModel, perturbations, *, where: str = "model") -> None:
    """Apply perturbations in place to ``model`` and recompute its constants."""
    for p in perturbations:
        t = p.target
        if t == "body_mass":
            i = resolve(model, "body", p.name, where=where)
            old = float(model.body_mass[i])
            _change(model.body_mass, i, p)
            ratio = model.body_mass[i] / old if old > 0 else 0.0
            model.body_inertia[i] = model.body_inertia[i] * ratio
        elif t == "body_inertia":
            i = resolve(model, "body", p.name, where=where)
            _change(model.body_inertia, i, p)
        elif t == "joint_stiffness":
            _change(model.jnt_stiffness, resolve(model, "joint", p.name, where=where), p)
        elif t in ("joint_damping", "joint_frictionloss"):
            dof = int(model.jnt_dofadr[resolve(model, "joint", p.name, where=where)])
            _change(model.dof_damping if t == "joint_damping" else model.dof_frictionloss, dof, p)
        elif t == "actuator_gear":
            a = resolve(model, "actuator", p.name, where=where)
            _change(model.actuator_gear, (a, 0), p)
        elif t == "actuator_gain":
            a = resolve(model, "actuator", p.name, where=where)
            _change(model.actuator_gainprm, (a, 0), p)
        elif t == "gravity_angle":
            axes = {"x": 0, "y": 1, "z": 2}
            if p.name not in axes:
                raise ConfigError(f"gravity_angle: unknown axis {p.name!r}; valid: x, y, z")
            rot = np.zeros(9)
            quat = np.zeros(4)
            axis = np.eye(3)[axes[p.name]]
            mujoco.mju_axisAngle2Quat(quat, axis, float(p.value))
            mujoco.mju_quat2Mat(rot, quat)
            model.opt.gravity[:] = rot.reshape(3, 3) @ model.opt.gravity
    data = mujoco.MjData(model)
    mujoco.mj_setConst(model, data)
