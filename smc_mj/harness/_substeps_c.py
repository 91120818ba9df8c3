"""MuJoCo's C entry points for the numba kernels (the library loaded into LLVM's symbol table,
so the kernels link ``mj_step`` and friends by name and their machine code can be cached),
and the arrays of a tuple as uncounted views (:func:`bare`)."""

from __future__ import annotations

import llvmlite.binding as llvm
from numba.core import types
from numba.extending import intrinsic

from smc_mj.plants.timers import library_path

llvm.load_library_permanently(library_path())
# mj_step(const mjModel*, mjData*) and mj_kinematics(...): pointers passed as integers
mj_step = types.ExternalFunction("mj_step", types.void(types.uintp, types.uintp))
mj_kinematics = types.ExternalFunction("mj_kinematics", types.void(types.uintp, types.uintp))
mj_forward = types.ExternalFunction("mj_forward", types.void(types.uintp, types.uintp))
# mj_forwardSkip(m, d, skipstage, skipsensor): with mjSTAGE_VEL (2) only the actuation,
# acceleration and constraint stages (and the acceleration sensors) run again
mj_forwardSkip = types.ExternalFunction("mj_forwardSkip", types.void(types.uintp, types.uintp, types.intc, types.intc))
STAGE_NONE, STAGE_VEL = 0, 2  # mujoco.mjtStage.mjSTAGE_NONE (mj_forward's), mjSTAGE_VEL
# mj_step's own parts (mujoco/src/engine/engine_forward.c): the checks and the RK4 integrator
mj_checkPos = types.ExternalFunction("mj_checkPos", types.void(types.uintp, types.uintp))
mj_checkVel = types.ExternalFunction("mj_checkVel", types.void(types.uintp, types.uintp))
mj_checkAcc = types.ExternalFunction("mj_checkAcc", types.void(types.uintp, types.uintp))
mj_RungeKutta = types.ExternalFunction("mj_RungeKutta", types.void(types.uintp, types.uintp, types.intc))
mj_Euler = types.ExternalFunction("mj_Euler", types.void(types.uintp, types.uintp))
mj_implicit = types.ExternalFunction("mj_implicit", types.void(types.uintp, types.uintp))
# mj_applyFT(m, d, force[3], torque[3], point[3], body, qfrc_target): the arrays as addresses
mj_applyFT = types.ExternalFunction(
    "mj_applyFT", types.void(types.uintp, types.uintp, types.uintp, types.uintp, types.uintp, types.intc, types.uintp)
)


def _uncounted(context, builder, ty, value):
    """An array value of type ``ty`` with ``value``'s memory, shape and strides and no
    meminfo (what ``NRT_incref``/``NRT_decref`` skip)."""
    ary = context.make_array(ty)(context, builder, value=value)
    out = context.make_array(ty)(context, builder)
    context.populate_array(
        out, data=ary.data, shape=ary.shape, strides=ary.strides, itemsize=ary.itemsize, meminfo=None
    )
    return out._getvalue()


@intrinsic
def bare(typingctx, tup):
    """The arrays of the tuple ``tup`` without their reference counts (the same memory,
    shapes and strides, no meminfo): the kernels hold the caller's arrays for the whole
    call, and a counted array taken out of a tuple in a helper costs an atomic add and
    subtract at every physics step (measured: 11-13 % of the vehicle's loop, as much as
    its force law)."""
    if not isinstance(tup, types.BaseTuple) or not all(isinstance(t, types.Array) for t in tup):
        return None

    def codegen(context, builder, sig, args):
        items = [
            _uncounted(context, builder, ty, builder.extract_value(args[0], i)) for i, ty in enumerate(sig.args[0])
        ]
        return context.make_tuple(builder, sig.return_type, items)

    return tup(tup), codegen
