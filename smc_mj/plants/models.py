"""Per-model plants: named accessors and the nominal analytic counterpart.

Each class knows its MJCF (under ``models/``), the state views in which the
thesis writes its model (:class:`~smc_mj.plants.mujoco_plant.StateView`), and
the analytic model of :mod:`smc_mj.plants.analytic` those views come from.
"""

from __future__ import annotations

import abc

import numpy as np

from smc_mj.errors import ConfigError
from smc_mj.plants import analytic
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


class MSD(ModelPlant):
    """Chapter 2 plant (2.49) on ``models/msd.xml``; view ``"ch2"`` is ``[x, x']``."""

    MODEL = "msd"
    analytic = analytic.Ch2Example(perturbed=False)

    def _build_views(self):
        a = self.analytic
        return {
            "ch2": _view(
                self,
                "ch2",
                ("x1", "x2"),
                {0: [("x", 1.0)]},
                {1: [("x", 1.0)]},
                a.A,
                a.b,
                ("force",),
                units=("m", "m/s"),
                input_units=("N",),
            )
        }


class CartPole(ModelPlant):
    """Cart-pole on ``models/cartpole.xml``.

    Views: ``"pendulum"`` - the 2-state pole model (3.85) linearised upright
    ``[angle, rate]``; ``"cartpole"`` - ``[cart, angle, cart', angle']`` with the
    linearised 4-state model.
    """

    MODEL = "cartpole"
    analytic = analytic.InvertedPendulum()

    def linear4(self):
        """``(A, B)`` of the cart-pole linearised upright (angle positive towards -x)."""
        p = self.analytic
        mt, ml = p.m_c + p.m, p.m * p.l
        M = np.array([[mt, -ml], [-ml, 4.0 / 3.0 * p.m * p.l**2]])
        Minv = np.linalg.inv(M)
        A = np.zeros((4, 4))
        A[0, 2] = A[1, 3] = 1.0
        A[2:, 1] = Minv @ np.array([0.0, ml * p.g_acc])
        B = np.zeros(4)
        B[2:] = Minv @ np.array([1.0, 0.0])
        return A, B

    def _build_views(self):
        A2, b2 = self.analytic.linear()
        A4, B4 = self.linear4()
        return {
            "pendulum": _view(
                self,
                "pendulum",
                ("angle", "rate"),
                {0: [("hinge", 1.0)]},
                {1: [("hinge", 1.0)]},
                A2,
                b2,
                ("force",),
                units=("rad", "rad/s"),
                input_units=("N",),
            ),
            "cartpole": _view(
                self,
                "cartpole",
                ("cart", "angle", "cart_rate", "rate"),
                {0: [("slider", 1.0)], 1: [("hinge", 1.0)]},
                {2: [("slider", 1.0)], 3: [("hinge", 1.0)]},
                A4,
                B4,
                ("force",),
                units=("m", "rad", "m/s", "rad/s"),
                input_units=("N",),
            ),
        }


class FlexibleJoint(ModelPlant):
    """Quanser flexible joint on ``models/flexible_joint.xml``.

    Views: ``"physical"`` ``[theta, alpha, theta', alpha']``; ``"thesis"``, the
    state of (2.53) ``[y, y', theta, theta']`` with ``y = theta + alpha``; and
    ``"phase"``, the phase variables of (2.55) ``[y, y', y'', y''']`` with
    ``y'' = -K_stiff alpha / J_arm`` and ``y''' = -K_stiff alpha' / J_arm``.
    """

    MODEL = "flexible_joint"
    analytic = analytic.FlexibleJoint()

    def _build_views(self):
        a = self.analytic
        Ap, Bp = a.physical_ss()
        At, Bt = a.thesis_ss()
        kj = a.K_stiff / a.J_arm
        return {
            "physical": _view(
                self,
                "physical",
                ("theta", "alpha", "theta_rate", "alpha_rate"),
                {0: [("theta", 1.0)], 1: [("alpha", 1.0)]},
                {2: [("theta", 1.0)], 3: [("alpha", 1.0)]},
                Ap,
                Bp,
                ("motor",),
                units=("rad", "rad", "rad/s", "rad/s"),
                input_units=("V",),
            ),
            "thesis": _view(
                self,
                "thesis",
                ("y", "y_rate", "theta", "theta_rate"),
                {0: [("theta", 1.0), ("alpha", 1.0)], 2: [("theta", 1.0)]},
                {1: [("theta", 1.0), ("alpha", 1.0)], 3: [("theta", 1.0)]},
                At,
                Bt,
                ("motor",),
                units=("rad", "rad/s", "rad", "rad/s"),
                input_units=("V",),
            ),
            "phase": _view(
                self,
                "phase",
                ("y", "y_rate", "y_acc", "y_jerk"),
                {0: [("theta", 1.0), ("alpha", 1.0)], 2: [("alpha", -kj)]},
                {1: [("theta", 1.0), ("alpha", 1.0)], 3: [("alpha", -kj)]},
                *a.phase_ss(),
                ("motor",),
                units=("rad", "rad/s", "rad/s^2", "rad/s^3"),
                input_units=("V",),
            ),
        }


class ECP220(ModelPlant):
    """ECP 220 on ``models/ecp220.xml``; view ``"reflected"`` ``[theta_drive, theta_drive']``
    with the model (6.74) (belts rigid: the SR and load angles follow the drive)."""

    MODEL = "ecp220"
    analytic = analytic.ECP220()

    def __init__(self, *, control_period: float, source=None, actuators=("drive_motor",)):
        super().__init__(control_period=control_period, source=source, actuators=actuators)

    def _build_views(self):
        A, B, _ = self.analytic.matrices()
        gp, g = self.analytic.gr_prime, self.analytic.gr
        return {
            "reflected": _view(
                self,
                "reflected",
                ("theta", "theta_rate"),
                {0: [("drive", 1.0)]},
                {1: [("drive", 1.0)]},
                A,
                B,
                ("drive_motor",),
                lift={"drive": (0, 1, 1.0), "sr": (0, 1, 1.0 / gp), "load": (0, 1, 1.0 / g)},
                units=("rad", "rad/s"),
                input_units=("V",),
            )
        }

    def render_options(self, arrays: dict) -> dict:
        """The top camera with the drive, speed-reduction and load assemblies named."""
        return {
            "camera": "top",
            "labels": [
                ("drive (motor)", self.body_id("drive_disk"), (0.0, -0.09, 0.0)),
                ("SR (belts 6:1, 4:1)", self.body_id("sr_pulley"), (0.0, 0.11, 0.0)),
                ("load", self.body_id("load_disk"), (0.0, -0.17, 0.0)),
            ],
        }


def plant_classes() -> dict:
    """Every shipped plant class by model name (:data:`smc_mj.plants.registry.PLANTS`)."""
    from smc_mj.plants.registry import PLANTS, plant_class

    return {name: plant_class(name) for name in PLANTS}


def make_plant(name: str, *, control_period: float, **kwargs) -> ModelPlant:
    """A shipped plant by model name."""
    plants = plant_classes()
    if name not in plants:
        raise ConfigError(f"model: unknown {name!r}; valid: {', '.join(plants)}")
    return plants[name](control_period=control_period, **kwargs)
