"""The chapter 2 mass-spring-damper (2.49) on ``models/msd.xml``."""

from __future__ import annotations

from smc_mj.plants import analytic
from smc_mj.plants.model_plant import ModelPlant, _view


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
