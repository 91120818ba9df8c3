"""The ECP 220 industrial emulator of chapter 6 on ``models/ecp220.xml``."""

from __future__ import annotations

from smc_mj.plants import analytic
from smc_mj.plants.model_plant import ModelPlant, _view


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
