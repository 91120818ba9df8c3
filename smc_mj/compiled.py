"""The compiled path of the closed loop's physics between samples (issue 10, first part).

A run whose disturbances write forces before every physics step (joint torques, body
wrenches) spends most of its time in that Python substep loop. Here the channels' values
for a control period are evaluated at once (every signal is a numpy function of time;
the state a signal reads is the sample's, held as in the reference path) and
:func:`smc_mj._substeps.run_substeps` (numba, cached on disk) writes them and calls
``mj_step`` in C, with the input held over the period exactly as the reference path
(:meth:`smc_mj.plants.mujoco_plant.MujocoPlant.step` with
:meth:`smc_mj.disturbances.DisturbanceSet.apply_forces`), which stays as the reference
(tests agree to 1e-9).

``SMC_MJ_COMPILED``: ``0`` never, ``1`` always where it applies, unset or ``auto``: where
it applies and pays. Measured here per control period: a body wrench costs the reference
path ~45 us of Python per physics step (the pose, the cross product), which the kernel
removes (mm_cartpole_eid, 10 steps a period: ~500 us -> ~100 us); joint torques cost it
~5 us, less than the kernel's fixed ~40 us per call (evaluating the period's values,
the dispatch), so auto takes the compiled substeps for runs with a body wrench and at
least :data:`AUTO_MIN_SUBSTEPS` physics steps: the first call in a process loads numba
and the cached kernel, ~0.3 s. Before the kernel is in the on-disk cache (the first run
after an install compiles it, ~0.9 s; ``smc-mj bench`` measures both) auto asks for
:data:`AUTO_MIN_SUBSTEPS_COLD` instead, so that a short first run is not made slower. It
applies to plants without a force law of their own (the ABS rig's and the vehicle's tyres
stay in Python).
"""

from __future__ import annotations

import os

import numpy as np

ENV = "SMC_MJ_COMPILED"
AUTO_MIN_SUBSTEPS = 20_000  # ~40 us saved each with a wrench: 0.8 s, over loading's ~0.3 s
AUTO_MIN_SUBSTEPS_COLD = 60_000  # 2.4 s saved, over the first compilation's ~0.9 s


def mode() -> str:
    """``"0"``, ``"1"`` or ``"auto"`` from :data:`ENV` (anything else is refused)."""
    from smc_mj.errors import ConfigError

    value = os.environ.get(ENV, "auto").strip().lower() or "auto"
    if value not in ("0", "1", "auto"):
        raise ConfigError(f"{ENV}={value!r}: valid values are 0, 1 and auto")
    return value


def available() -> bool:
    """Whether numba and the kernel load here."""
    try:
        import smc_mj._substeps  # noqa: F401
    except ImportError:
        return False
    return True


def cached() -> bool:
    """Whether the kernel's compiled code is in numba's on-disk cache (beside the module,
    or under ``NUMBA_CACHE_DIR``), without importing numba."""
    import glob

    here = os.path.join(os.path.dirname(os.path.abspath(__file__)), "__pycache__")
    places = [here]
    if os.environ.get("NUMBA_CACHE_DIR"):
        places.append(os.environ["NUMBA_CACHE_DIR"])
    return any(glob.glob(os.path.join(d, "**", "_substeps.run_substeps-*.nbi"), recursive=True) for d in places)


def applies(plant, dist) -> bool:
    """The compiled substeps reproduce this run's reference path: forces to write every
    substep, all from the disturbance channels (no plant force law)."""
    return dist is not None and dist.per_step is not None and plant.internal_forces is None


def use_for(plant, dist, n_samples: int) -> bool:
    """Whether a run of ``n_samples`` control samples takes the compiled substeps."""
    m = mode()
    if m == "0" or not applies(plant, dist):
        return False
    if m == "auto":
        least = AUTO_MIN_SUBSTEPS if cached() else AUTO_MIN_SUBSTEPS_COLD
        if not dist.wrench or n_samples * plant.substeps < least:
            return False
    return available()


class CompiledSubsteps:
    """One run's compiled stepping: ``step(t0)`` advances one control period from the
    sample at ``t0`` whose forces the ground truth already wrote (``written``), then the
    plant's divergence check."""

    def __init__(self, plant, dist):
        from smc_mj._substeps import run_substeps

        self._run = run_substeps
        self.plant, self.dist = plant, dist
        d = plant.data
        self._ptrs = (plant.model._address, d._address)
        self._arrays = (d.qfrc_applied, d.xfrc_applied, d.xpos, d.xmat, d.xipos)
        self._j_dof = np.array([dof for dof, _, _ in dist.joint], dtype=np.int64)
        w = dist.wrench
        self._w_bid = np.array([bid for bid, *_ in w], dtype=np.int64)
        self._w_force = np.array([f for _, _, f, *_ in w], dtype=float).reshape(-1, 3)
        self._w_torque = np.array([tq for *_, tq, _, _ in w], dtype=float).reshape(-1, 3)
        self._w_point = np.array([pt for *_, pt, _ in w], dtype=float).reshape(-1, 3)

    def step(self, t0: float) -> None:
        p, n = self.plant, self.plant.substeps
        j_vals, w_vals = self.dist.substep_values(t0, p.timestep, n)
        p._t_start = t0
        self._run(
            *self._ptrs,
            n,
            True,
            self.dist.stale_poses,
            *self._arrays,
            self._j_dof,
            j_vals,
            self._w_bid,
            self._w_force,
            self._w_torque,
            self._w_point,
            w_vals,
        )
        p.check()
