"""Which runs the compiled loop (:mod:`smc_mj.harness.compiled_loop`) covers and which path a
run takes: :func:`parts` the controller's and the plant's compiled parts, or why a run is
outside it (the controller's ``compiled_law()`` and the plant's ``loop_kernel()`` say what
they cover), :func:`use_for` under ``SMC_MJ_COMPILED`` and the run's length (the auto
thresholds :data:`AUTO_MIN_SAMPLES` and :data:`AUTO_MIN_SAMPLES_COLD`), and :func:`path_for`
a built scenario."""

from __future__ import annotations

import numpy as np

# where the compiled loop pays for loading numba and its cached kernel (a fraction of a
# second), and, before the kernel is on disk, for compiling it (seconds); what a sample
# saves on either path is in `smc-mj bench`'s output
AUTO_MIN_SAMPLES = 10_000  # cached kernel: the saving outweighs the load
AUTO_MIN_SAMPLES_COLD = 120_000  # no kernel on disk yet: it outweighs the compilation


def parts(backend, v, controller, *, corruptions, truth, times=None, samples=None):
    """``(law, plant)``: the controller's :class:`~smc_mj.kernels.CompiledLaw` and the plant's
    :class:`~smc_mj.kernels.PlantKernel` for this run (with the physics steps' ``times`` and
    the ``samples`` [s]; none: empty, enough to know whether the run is covered), or why the
    compiled loop does not cover it (a string)."""
    from smc_mj.control.controllers.saturation import InputLimits
    from smc_mj.harness.backends import _MujocoBackend
    from smc_mj.harness.truth import LinearTruth
    from smc_mj.kernels import CompiledLaw

    if type(backend) is not _MujocoBackend or corruptions:
        return "not a MuJoCo run without sensor corruptions"
    if truth is not None and type(truth) is not LinearTruth:
        return "the ground truth is a nonlinear model's"
    p, c = backend.plant, controller
    if len(p.act_ids) != 1 or v.B.shape[1] != 1:
        return "more than one input"
    d = backend.dist
    sigs = [sig for _, sig, _ in d.matched] + [sig for _, sig, *_ in d.joint] + [sig for _, sig, *_ in d.wrench]
    if any(getattr(sig, "reads_state", True) or not getattr(sig, "vectorised", False) for sig in sigs):
        return "a disturbance signal reads the state"
    make = getattr(c, "compiled_law", None)
    if make is None:
        return f"{type(c).__name__} has no compiled law"
    if (backend.sensors is None) != (getattr(c, "observer", None) is None):
        return "sensors without an observer"
    lim = getattr(c, "limits", None)
    if lim is not None and type(lim) is not InputLimits:
        return "not a constant or plant-moved input range"
    law = make()
    if not isinstance(law, CompiledLaw):
        return law.reason
    e = np.zeros(0)
    pk = p.loop_kernel(
        v, backend.sensors, times=e if times is None else times, samples=e if samples is None else samples, limits=lim
    )
    if not pk:
        return pk.reason
    if lim is not None and lim.offset is not None and pk.limits is None:
        return "a moving input range"
    return law, pk


def why_not(backend, v, controller, *, corruptions, truth) -> str | None:
    """Why the compiled loop does not cover this run (``None``: it does)."""
    got = parts(backend, v, controller, corruptions=corruptions, truth=truth)
    return got if isinstance(got, str) else None


def use_for(backend, v, controller, *, corruptions, truth, n_samples: int) -> bool:
    """Whether a run of ``n_samples`` samples takes the compiled loop."""
    from smc_mj.harness import compiled, kernel_entry

    m = compiled.mode()
    if m == "0":
        return False
    got = parts(backend, v, controller, corruptions=corruptions, truth=truth)
    if isinstance(got, str):
        return False
    if m == "auto" and n_samples < (AUTO_MIN_SAMPLES if kernel_entry.loop_cached(*got) else AUTO_MIN_SAMPLES_COLD):
        return False
    return compiled.available()


def path_for(built) -> tuple[str, str | None]:
    """Which path a run of ``built`` (a :class:`~smc_mj.scenario.Built`) takes under the
    current ``SMC_MJ_COMPILED``: ``"loop"`` (this module), ``"substeps"`` (the reference
    loop with the compiled physics steps of :mod:`smc_mj.harness.compiled`), ``"reference"`` or
    ``"reference (analytic)"``; and why the compiled loop does not cover it (``None``
    where it does, whatever the run's length)."""
    from smc_mj.harness import compiled
    from smc_mj.harness.backends import _MujocoBackend
    from smc_mj.harness.disturbances import DisturbanceSet

    kw = built.run_kwargs
    if not hasattr(built.plant, "data"):
        return "reference (analytic)", "an analytic plant"
    v = built.plant.view(kw.get("view"))
    d = DisturbanceSet(built.plant, list(kw.get("disturbances", ())), rng=np.random.default_rng(0))
    n = int(round(kw["duration"] / built.plant.control_period))
    be = _MujocoBackend(built.plant, v, kw.get("sensors"), d)
    cover = {"corruptions": kw.get("corruptions", ()), "truth": kw.get("truth")}
    if use_for(be, v, built.controller, **cover, n_samples=n):
        return "loop", None
    why = why_not(be, v, built.controller, **cover)
    return ("substeps" if compiled.use_for(built.plant, d, n) else "reference"), why
