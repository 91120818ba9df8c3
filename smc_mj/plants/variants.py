"""Model variants built by editing the MJCF tree with ``dm_control.mjcf``.

Structural options that are off in the shipped files are switched on here,
without a second copy of the XML:

ECP 220 (:func:`ecp220_variant`)
  * ``belt="compliant"``: the load belt's equality constraint is replaced by a
    fixed-tendon spring ``0.25 theta_sr - theta_load`` of stiffness
    ``belt_stiffness`` [N m/rad at the load] and damping ``belt_damping``;
  * ``backlash=b``: the drive belt's constraint becomes a free play of half-width
    ``b`` [rad of the SR pulley] (a tendon ``theta_drive/6 - theta_sr`` with a
    limit), so the SR assembly and load run free inside the dead band;
  * ``weights=0..4``, ``weight_radius``: the brass weights kept on the load disk
    and their radius [m] (inertia changes physically);
  * ``brake_friction``: Coulomb friction [N m] on the load hinge (``frictionloss``).
"""

from __future__ import annotations

import mujoco
import numpy as np
from dm_control import mjcf

from smc_mj.errors import ConfigError
from smc_mj.plants.mujoco_plant import model_path


def compile_mjcf(root) -> mujoco.MjModel:
    """Compile an edited ``mjcf`` tree."""
    return mujoco.MjModel.from_xml_string(root.to_xml_string(), root.get_assets())


def ecp220_variant(
    *,
    belt: str = "rigid",
    belt_stiffness: float = 5.0,
    belt_damping: float = 0.01,
    backlash: float | None = None,
    weights: int = 4,
    weight_radius: float = 0.1,
    brake_friction: float = 0.0,
) -> mujoco.MjModel:
    """The ECP 220 with the options above; the defaults reproduce ``models/ecp220.xml``."""
    if belt not in ("rigid", "compliant"):
        raise ConfigError(f"belt: unknown {belt!r}; valid: rigid, compliant")
    if not (isinstance(weights, int) and 0 <= weights <= 4):
        raise ConfigError(f"weights: an integer 0..4, got {weights!r}")
    if belt_stiffness <= 0 or belt_damping < 0 or brake_friction < 0 or weight_radius < 0:
        raise ConfigError("belt_stiffness > 0; belt_damping, brake_friction, weight_radius >= 0")
    root = mjcf.from_path(str(model_path("ecp220")))
    if belt == "compliant":
        root.find("equality", "load_belt").remove()
        ten = root.tendon.add("fixed", name="load_belt_spring", stiffness=belt_stiffness, damping=belt_damping)
        ten.add("joint", joint="sr", coef=0.25)
        ten.add("joint", joint="load", coef=-1.0)
    if backlash is not None:
        if backlash <= 0:
            raise ConfigError(f"backlash: a half-width > 0 rad, got {backlash!r}")
        root.find("equality", "drive_belt").remove()
        ten = root.tendon.add(
            "fixed", name="sr_backlash", limited=True, range=[-backlash, backlash], solreflimit=[0.001, 1.0]
        )
        ten.add("joint", joint="drive", coef=1.0 / 6.0)
        ten.add("joint", joint="sr", coef=-1.0)
    for i in range(4, weights, -1):
        root.find("body", f"weight_{i}").remove()
    for i in range(1, weights + 1):
        ang = (i - 1) * np.pi / 2
        body = root.find("body", f"weight_{i}")
        body.pos = [weight_radius * np.cos(ang), weight_radius * np.sin(ang), 0.02]
    root.find("joint", "load").frictionloss = brake_friction
    return compile_mjcf(root)
