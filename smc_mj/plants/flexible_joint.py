"""The Quanser flexible joint of chapter 2 on ``models/flexible_joint.xml``."""

from __future__ import annotations

from smc_mj.plants import analytic
from smc_mj.plants.model_plant import ModelPlant, _view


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
