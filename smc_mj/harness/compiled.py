"""The compiled path of the closed loop's physics between samples.

A run whose disturbances or plant write forces before every physics step (joint torques,
body wrenches, the vehicle's tyre and speed-loop forces) spends most of its time in that
Python substep loop. Here the channels' values for a control period are evaluated at once
(every signal is a numpy function of time; the state a signal reads is the sample's, held
as in the reference path) and a numba kernel (:func:`smc_mj.harness._loop.substeps`, cached
on disk by :mod:`smc_mj.harness.kernel_entry`) writes them, runs the plant's force law where
its ``step_kernel()`` has a compiled twin (the vehicle's steering rate limit, tyre lag,
tyre curves and speed loop, in :mod:`smc_mj.plants.vehicle`) and calls ``mj_step`` in C,
with the input
held over the period exactly as the reference path
(:meth:`smc_mj.plants.mujoco_plant.MujocoPlant.step` with the plant's
:meth:`~smc_mj.plants.mujoco_plant.MujocoPlant.force_callback`), which stays as the
reference (tests agree to 1e-9; the shipped vehicle and channel runs agree to the bit).

``SMC_MJ_COMPILED``: ``0`` never, ``1`` always where it applies, unset or ``auto``: where
it applies and pays. Measured here per physics step: a body wrench costs the reference
path ~45 us of Python (the pose, the cross product) and the vehicle's law ~12 us, which
the kernel removes (mm_cartpole_eid, 10 steps a period: ~500 us -> ~100 us; the vehicle
at 10 steps a period: 39-45 -> 26-33 us a step); joint torques cost it ~5 us, less than
the kernel's fixed cost per call (evaluating the period's values, packing the law's
state, the dispatch: ~15-25 us), so auto takes the compiled substeps for runs with a body
wrench or a compiled plant law, at least :data:`AUTO_MIN_PERIOD_STEPS` physics steps a
period (the first is written by the sample's ground truth) and at least
:data:`AUTO_MIN_SUBSTEPS` physics steps in all: the first call in a process loads numba
and the cached kernel, ~0.3 s. Before the kernel is in the on-disk cache (the first run
after an install compiles it, ~0.9 s; ``smc-mj bench`` measures both) auto asks for
:data:`AUTO_MIN_SUBSTEPS_COLD` instead, so that a short first run is not made slower. The
ABS rig's wheel law has no substeps twin: between samples it stays in Python, and the
whole compiled loop (:mod:`smc_mj.harness.compiled_loop`) runs it.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading

import numpy as np

ENV = "SMC_MJ_COMPILED"
AUTO_MIN_SUBSTEPS = 20_000  # ~40 us saved each with a wrench: 0.8 s, over loading's ~0.3 s
AUTO_MIN_SUBSTEPS_COLD = 60_000  # 2.4 s saved, over the first compilation's ~0.9 s
AUTO_MIN_PERIOD_STEPS = 3  # physics steps per control period


def mode() -> str:
    """``"0"``, ``"1"`` or ``"auto"`` from :data:`ENV` (anything else is refused)."""
    from smc_mj.errors import ConfigError

    value = os.environ.get(ENV, "auto").strip().lower() or "auto"
    if value not in ("0", "1", "auto"):
        raise ConfigError(f"{ENV}={value!r}: valid values are 0, 1 and auto")
    return value


def available() -> bool:
    """Whether numba and MuJoCo's library load here."""
    try:
        from smc_mj.kernels import enable

        enable()
    except ImportError:
        return False
    return True


_LOADED: set[str] = set()  # the kernels whose first call in this process has returned


@contextlib.contextmanager
def first_call(kernel: str):
    """Hold Ctrl-C over a compiled ``kernel``'s first call in this process, then raise it.

    That call loads the kernel from numba's cache (or compiles it), and llvmlite runs
    Python callbacks through ctypes meanwhile, which swallows an exception raised in one:
    a ``KeyboardInterrupt`` landing there was printed as "Exception ignored" and the run
    went on (measured: once in twelve interrupts 0.2 s into a compiled run). Here SIGINT
    only marks itself during the call and ``KeyboardInterrupt`` is raised once it returns.
    Later calls, other threads and a SIGINT handler of the caller's own are left alone."""
    if (
        kernel in _LOADED
        or threading.current_thread() is not threading.main_thread()
        or signal.getsignal(signal.SIGINT) is not signal.default_int_handler
    ):
        yield
        return
    got: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: got.append(signum))
    try:
        yield
        _LOADED.add(kernel)
    finally:
        signal.signal(signal.SIGINT, previous)
    if got:
        raise KeyboardInterrupt


def applies(plant, dist) -> bool:
    """The compiled substeps reproduce this run's reference path: forces to write every
    substep, from the disturbance channels and from a plant force law with a compiled
    twin (the plant's ``step_kernel``; the ABS rig's is the compiled loop's alone)."""
    if dist is None or not hasattr(plant, "step_kernel"):
        return False
    if plant.internal_forces is not None:
        return bool(plant.step_kernel(np.zeros(0)))
    return dist.per_step is not None


def use_for(plant, dist, n_samples: int) -> bool:
    """Whether a run of ``n_samples`` control samples takes the compiled substeps."""
    m = mode()
    if m == "0" or not applies(plant, dist):
        return False
    if m == "auto":
        from smc_mj.harness import kernel_entry

        law = plant.internal_forces is not None
        warm = kernel_entry.substeps_cached(plant.step_kernel(np.zeros(0)))
        least = AUTO_MIN_SUBSTEPS if warm else AUTO_MIN_SUBSTEPS_COLD
        pays = law or dist.wrench  # ~35-45 us of Python a physics step; joint torques ~5
        # the first step's forces are the sample's own (written by the ground truth): with
        # fewer than 3 steps a period the kernel's fixed ~15-25 us exceeds what it saves
        if not pays or plant.substeps < AUTO_MIN_PERIOD_STEPS or n_samples * plant.substeps < least:
            return False
    return available()


class CompiledSubsteps:
    """One run's compiled stepping: ``step(t0)`` advances one control period from the
    sample at ``t0`` whose forces the ground truth already wrote (``written``), then the
    plant's divergence check."""

    def __init__(self, plant, dist):
        from smc_mj.harness import kernel_entry
        from smc_mj.harness._loop import LoopRun
        from smc_mj.plants.mujoco_c import mj_arrays

        self.plant, self.dist = plant, dist
        d = plant.data
        self._layout = dist.kernel_layout()  # j_dof, w_bid, w_force, w_torque, w_point
        self._mj = mj_arrays(d)
        self._none = (np.zeros((plant.substeps, 0)), np.zeros((plant.substeps, 0)))
        e, ei = np.zeros(0), np.zeros(0, dtype=np.int64)
        self._run_rec = LoopRun(
            plant.model._address,
            d._address,
            plant.substeps,
            dist.stale_poses,
            e,
            np.zeros((0, 2)),
            np.zeros((0, 2)),
            0,
            ei,
            np.zeros(0, dtype=np.int32),
            ei,
            ei,
            False,
            False,
        )
        self._law = plant.internal_forces is not None
        self._fixed = None if self._law else plant.step_kernel(np.zeros(0))
        self._entry = kernel_entry.substeps_for
        self._run = None  # the entry, found at the first step (a run the compiled loop takes never steps here)

    def _values(self, t0: float, n: int):
        if self.dist.per_step is None:  # no channels (a plant law alone)
            return self._none
        return self.dist.substep_values(t0, self.plant.timestep, n)

    def step(self, t0: float) -> None:
        if self._run is None:  # the kernel loads: Ctrl-C held over it (first_call)
            self._run = self._entry(self._fixed or self.plant.step_kernel(np.zeros(0)))
            with first_call(f"compiled substeps {id(self._run)}"):
                self._step(t0)
        else:
            self._step(t0)

    def _step(self, t0: float) -> None:
        from smc_mj.harness._loop import Channels

        p = self.plant
        j_vals, w_vals = self._values(t0, p.substeps)
        j_dof, w_bid, w_force, w_torque, w_point = self._layout
        e, ei = np.zeros((0, 0)), np.zeros(0, dtype=np.int64)
        chan = Channels(j_dof, j_vals, w_bid, w_force, w_torque, w_point, w_vals, ei, e)
        if self._law:  # the law's state and the speed profile of this period, put back after it
            times = np.cumsum(np.concatenate(([t0], np.full(p.substeps - 1, p.timestep))))
            pk = p.step_kernel(times)
        else:
            pk = self._fixed
        self._run(self._run_rec, t0, p.timestep, True, self._mj, chan, pk.record)
        if pk.restore is not None:
            pk.restore()
        p.check(period_start=t0)
