"""What every shipped plant shares: :class:`ModelPlant`, a :class:`~smc_mj.plants.mujoco_plant.
MujocoPlant` of a shipped MJCF with its named state views, and :func:`_view`, a view from its
joints' position and velocity terms. A shipped plant is its MJCF under ``models/`` plus one
module of this package holding its ``ModelPlant`` subclass (its ``MODEL`` names both); the
registry (:mod:`smc_mj.plants.registry`) finds it there."""

from __future__ import annotations

import abc

import numpy as np

from smc_mj.errors import ConfigError
from smc_mj.plants.mujoco_plant import MujocoPlant, StateView


def _view(plant: MujocoPlant, name, names, pos_terms, vel_terms, A, B, inputs, lift=None, *, units, input_units):
    """Build a view from ``{state index: [(joint, coef), ...]}`` position/velocity terms;
    ``units`` per state and ``input_units`` per input (SI).

    ``lift`` overrides the default lift ``pinv``; it is ``{joint: [(state, coef)]}``
    per coordinate (used where joints are tied by constraints).
    """
    m = plant.model
    n = len(names)
    Sq, Sv = np.zeros((n, m.nq)), np.zeros((n, m.nv))
    for S, terms in ((Sq, pos_terms), (Sv, vel_terms)):
        for i, row in terms.items():
            for joint, coef in row:
                S[i, plant.dof_of(joint) if S is Sv else m.jnt_qposadr[plant.joint_id(joint)]] += coef
    if lift is None:
        Lq, Lv = np.linalg.pinv(Sq), np.linalg.pinv(Sv)
    else:
        Lq, Lv = np.zeros((m.nq, n)), np.zeros((m.nv, n))
        for joint, (ip, iv, coef) in lift.items():
            Lq[m.jnt_qposadr[plant.joint_id(joint)], ip] = coef
            Lv[plant.dof_of(joint), iv] = coef
    return StateView(
        name=name,
        names=tuple(names),
        Sq=Sq,
        Sv=Sv,
        Lq=Lq,
        Lv=Lv,
        A=np.asarray(A, dtype=float),
        B=np.asarray(B, dtype=float).reshape(n, -1),
        inputs=tuple(inputs),
        units=tuple(units),
        input_units=tuple(input_units),
    )


class ModelPlant(MujocoPlant, abc.ABC):
    """A :class:`MujocoPlant` of a shipped model with its state views."""

    MODEL = ""

    def __init__(self, *, control_period: float, source=None, actuators=None):
        super().__init__(source or self.MODEL, control_period=control_period, actuators=actuators)
        self.views = self._build_views()

    @abc.abstractmethod
    def _build_views(self) -> dict[str, StateView]:
        """The model's state views by name."""

    def view(self, name: str | None = None) -> StateView:
        """A named state view (the first one by default)."""
        if name is None:
            return next(iter(self.views.values()))
        if name not in self.views:
            raise ConfigError(f"view: unknown {name!r} for {self.MODEL}; valid: {', '.join(self.views)}")
        return self.views[name]

    def reset_view(self, x0, view: str | None = None) -> None:
        """Reset to the state ``x0`` given in a view's coordinates."""
        qpos, qvel = self.view(view).lift(x0)
        self.reset(qpos, qvel)
