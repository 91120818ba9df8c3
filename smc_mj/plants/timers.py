"""MuJoCo's profiler timers, off while smc_mj steps a model.

The ``mujoco`` Python bindings install a timer callback (``mjcb_time``, a
``clock_gettime(CLOCK_MONOTONIC)`` call) that MuJoCo's engine calls at the start and end
of each of its stages to fill ``MjData.timer``. Where that clock is slow (no TSC clock
source) the timers can double the cost of a physics step (the bench's breakdown
measures it). The timers feed no physics: a trajectory is the
same to the bit either way; only ``MjData.timer`` stays empty.

:func:`timers_off` clears the callback for a block and puts back what was there, counted
across threads (a sweep's Dask threads overlap their runs): the first block in clears it,
the last one out restores it. ``SMC_MJ_MUJOCO_TIMERS=1`` keeps the timers (for a user
who reads ``MjData.timer``).
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import glob
import os
import threading

import mujoco

from smc_mj.errors import ConfigError

ENV = "SMC_MJ_MUJOCO_TIMERS"
_lock = threading.Lock()


class _Cleared:
    """How many :func:`timers_off` blocks are open, and the callback the first one found."""

    depth: int = 0
    saved: int | None = None


def library_path() -> str:
    """The MuJoCo shared library the ``mujoco`` package loaded (beside it)."""
    here = os.path.dirname(mujoco.__file__)
    libs = sorted(glob.glob(os.path.join(here, "libmujoco.so*")) + glob.glob(os.path.join(here, "libmujoco*.dylib")))
    if not libs:
        raise ImportError("the MuJoCo shared library is not beside the mujoco package")
    return libs[0]


@functools.cache
def _slot() -> ctypes.c_void_p:
    """MuJoCo's ``mjcb_time`` global, as a ``ctypes`` pointer slot of the loaded library."""
    return ctypes.c_void_p.in_dll(ctypes.CDLL(library_path()), "mjcb_time")


def keep_timers() -> bool:
    """Whether ``SMC_MJ_MUJOCO_TIMERS`` asks to keep MuJoCo's timers (``1``; ``0`` or
    unset: off while smc_mj steps)."""
    value = os.environ.get(ENV, "0").strip()
    if value not in ("0", "1", ""):
        raise ConfigError(f"{ENV}={value!r}: use 0 (MuJoCo's timers off while smc_mj steps, the default) or 1")
    return value == "1"


@contextlib.contextmanager
def timers_off():
    """``with timers_off():`` MuJoCo's timer callback is cleared for the block (unless
    :func:`keep_timers`), and what was there is put back when the last overlapping block
    ends."""
    if keep_timers():
        yield
        return
    slot = _slot()
    with _lock:
        if _Cleared.depth == 0:
            _Cleared.saved = slot.value
            slot.value = None
        _Cleared.depth += 1
    try:
        yield
    finally:
        with _lock:
            _Cleared.depth -= 1
            if _Cleared.depth == 0:
                slot.value = _Cleared.saved
