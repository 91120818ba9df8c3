"""MuJoCo's C entry points for the compiled laws and the compiled loop, by symbol name
(:func:`smc_mj.kernels.c_function`: the library is loaded into LLVM's symbol table, so the
compiled code links them by name and can be cached on disk). Pointers and arrays travel as
addresses (``uintp``). Nothing here imports numba."""

from __future__ import annotations

from collections import namedtuple

from smc_mj.kernels import c_function, load_library
from smc_mj.plants.timers import library_path

load_library(library_path)

mj_step = c_function("mj_step", "void", "uintp", "uintp")
mj_kinematics = c_function("mj_kinematics", "void", "uintp", "uintp")
mj_forward = c_function("mj_forward", "void", "uintp", "uintp")
# mj_forwardSkip(m, d, skipstage, skipsensor): from mjSTAGE_VEL (2) only the actuation,
# acceleration and constraint stages (and the acceleration sensors) run again
mj_forwardSkip = c_function("mj_forwardSkip", "void", "uintp", "uintp", "intc", "intc")
STAGE_NONE, STAGE_VEL = 0, 2  # mujoco.mjtStage.mjSTAGE_NONE (mj_forward's), mjSTAGE_VEL
# mj_step's own parts (mujoco/src/engine/engine_forward.c): the checks and the integrators
mj_checkPos = c_function("mj_checkPos", "void", "uintp", "uintp")
mj_checkVel = c_function("mj_checkVel", "void", "uintp", "uintp")
mj_checkAcc = c_function("mj_checkAcc", "void", "uintp", "uintp")
mj_RungeKutta = c_function("mj_RungeKutta", "void", "uintp", "uintp", "intc")
mj_Euler = c_function("mj_Euler", "void", "uintp", "uintp")
mj_implicit = c_function("mj_implicit", "void", "uintp", "uintp")
# mj_applyFT(m, d, force[3], torque[3], point[3], body, qfrc_target): the arrays as addresses
mj_applyFT = c_function("mj_applyFT", "void", "uintp", "uintp", "uintp", "uintp", "uintp", "intc", "uintp")

#: The MjData arrays the compiled laws and the loop read and write (the data's own memory):
#: ``qfrc``/``xfrc`` the applied forces, ``warn`` the warning counts
MjArrays = namedtuple("MjArrays", "qpos qvel qacc ctrl sensordata qfrc xfrc xpos xmat xipos act act_dot warn")


def mj_arrays(d) -> MjArrays:
    """:data:`MjArrays` of the ``MjData`` ``d``."""
    return MjArrays(
        d.qpos,
        d.qvel,
        d.qacc,
        d.ctrl,
        d.sensordata,
        d.qfrc_applied,
        d.xfrc_applied,
        d.xpos,
        d.xmat,
        d.xipos,
        d.act,
        d.act_dot,
        d.warning.number,
    )
