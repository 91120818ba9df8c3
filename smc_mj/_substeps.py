"""The compiled substep loop (numba, cached on disk): the force channels written before
every physics step and ``mj_step`` called through MuJoCo's C entry point, with no Python
in between. Imported only by :mod:`smc_mj.compiled` (it imports numba and loads the
MuJoCo library into LLVM's symbol table, so the kernel links ``mj_step`` by name and its
machine code can be cached)."""

from __future__ import annotations

import glob
import os

import llvmlite.binding as llvm
import mujoco
import numba
from numba.core import types

_LIB = sorted(
    glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*"))
    + glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco*.dylib"))
)
if not _LIB:
    raise ImportError("the MuJoCo shared library is not beside the mujoco package")
llvm.load_library_permanently(_LIB[0])
# mj_step(const mjModel*, mjData*) and mj_kinematics(...): pointers passed as integers
mj_step = types.ExternalFunction("mj_step", types.void(types.uintp, types.uintp))
mj_kinematics = types.ExternalFunction("mj_kinematics", types.void(types.uintp, types.uintp))


@numba.njit(cache=True)
def run_substeps(
    m_ptr,
    d_ptr,
    n,
    written,
    kinematics,
    qfrc,
    xfrc,
    xpos,
    xmat,
    xipos,
    j_dof,
    j_vals,
    w_bid,
    w_force,
    w_torque,
    w_point,
    w_vals,
):
    """``n`` physics steps with the channels' values ``j_vals (n, J)`` (joints ``j_dof``)
    and ``w_vals (n, K)`` (wrenches on bodies ``w_bid``: ``force``/``torque`` directions
    ``(K, 3)``, application ``point`` in the body frame ``(K, 3)``) written afresh before
    each (before the first only when not ``written``), exactly as
    :meth:`smc_mj.disturbances.DisturbanceSet.apply_forces` does; ``kinematics``: redo the
    poses first (integrators other than RK4)."""
    for j in range(n):
        if j > 0 or not written:
            if j_dof.size:
                qfrc[:] = 0.0
                for c in range(j_dof.size):
                    qfrc[j_dof[c]] += j_vals[j, c]
            if w_bid.size:
                if kinematics:
                    mj_kinematics(m_ptr, d_ptr)
                xfrc[:, :] = 0.0
                for c in range(w_bid.size):
                    b = w_bid[c]
                    v = w_vals[j, c]
                    # r = xpos + R point - xipos (R row-major in xmat), no allocation
                    px, py, pz = w_point[c, 0], w_point[c, 1], w_point[c, 2]
                    rx = xpos[b, 0] + (xmat[b, 0] * px + xmat[b, 1] * py + xmat[b, 2] * pz) - xipos[b, 0]
                    ry = xpos[b, 1] + (xmat[b, 3] * px + xmat[b, 4] * py + xmat[b, 5] * pz) - xipos[b, 1]
                    rz = xpos[b, 2] + (xmat[b, 6] * px + xmat[b, 7] * py + xmat[b, 8] * pz) - xipos[b, 2]
                    fx, fy, fz = v * w_force[c, 0], v * w_force[c, 1], v * w_force[c, 2]
                    xfrc[b, 0] += fx
                    xfrc[b, 1] += fy
                    xfrc[b, 2] += fz
                    xfrc[b, 3] += v * w_torque[c, 0] + (ry * fz - rz * fy)
                    xfrc[b, 4] += v * w_torque[c, 1] + (rz * fx - rx * fz)
                    xfrc[b, 5] += v * w_torque[c, 2] + (rx * fy - ry * fx)
        mj_step(m_ptr, d_ptr)
