"""The cart-pole on ``models/cartpole.xml``: the chapter 3 pendulum and the 4-state cart-pole."""

from __future__ import annotations

import numpy as np

from smc_mj.plants import analytic
from smc_mj.plants.model_plant import ModelPlant, _view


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
