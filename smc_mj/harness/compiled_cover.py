"""Which runs the compiled loop (:mod:`smc_mj.harness.compiled_loop`) covers and which path a
run takes: :func:`why_not` a run is outside it (the list of what it covers is in that module's
docstring), :func:`use_for` under ``SMC_MJ_COMPILED`` and the run's length (the auto
thresholds :data:`AUTO_MIN_SAMPLES` and :data:`AUTO_MIN_SAMPLES_COLD`), and :func:`path_for`
a built scenario."""

from __future__ import annotations

import sys

import numpy as np

# where the compiled loop pays for loading numba and its cached kernel (a fraction of a
# second), and, before the kernel is on disk, for compiling it (seconds); what a sample
# saves on either path is in `smc-mj bench`'s output
AUTO_MIN_SAMPLES = 10_000  # cached kernel: the saving outweighs the load
AUTO_MIN_SAMPLES_COLD = 120_000  # no kernel on disk yet: it outweighs the compilation
KERNEL = "run_sample_loop"


_BASELINES = (
    ("smc_mj.control.controllers.adrc", "ADRCController"),
    ("smc_mj.control.controllers.lqr", "LQRIntegralController"),
    ("smc_mj.control.controllers.super_twisting", "SuperTwistingController"),
)


def _loaded_baselines() -> tuple[type, ...]:
    """The baseline classes the compiled loop covers, of those already imported: a
    controller of one of them has its module loaded, and a run of another controller does
    not pay for importing them (their design imports python-control and, through it,
    matplotlib: 0.8 s of a first run here)."""
    return tuple(getattr(sys.modules[mod], name) for mod, name in _BASELINES if mod in sys.modules)


def why_not(backend, v, controller, *, corruptions, truth) -> str | None:
    """Why the compiled loop does not cover this run (``None``: it does)."""
    from smc_mj.control.controllers.saturation import InputLimits
    from smc_mj.control.controllers.smc import SlidingModeController
    from smc_mj.control.controllers.switching import BoundaryLayer
    from smc_mj.control.estimators.observers import AugmentedObserver
    from smc_mj.control.surfaces import LinearSurface, ModelFollowingSurface, ModifiedSurface, OutputTrackingSurface
    from smc_mj.harness.backends import _MujocoBackend
    from smc_mj.harness.truth import LinearTruth
    from smc_mj.plants.mujoco_plant import MujocoPlant, StateView
    from smc_mj.plants.vehicle import LateralView

    if type(backend) is not _MujocoBackend or corruptions:
        return "not a MuJoCo run without sensor corruptions"
    if truth is not None and type(truth) is not LinearTruth:
        return "the ground truth is a nonlinear model's"
    p = backend.plant
    vehicle = is_compiled_vehicle(p)
    rig_why = rig_refusal(p, v)  # None: not the rig; "": the rig, covered
    if rig_why:
        return rig_why
    rig = rig_why == ""
    if vehicle and type(v) is not LateralView:
        return "the vehicle's state view is not its lateral one"
    own = p.internal_forces is not None or type(p).ctrl_of is not MujocoPlant.ctrl_of
    if (own and not (vehicle or rig)) or len(p.act_ids) != 1:
        return "the plant has its own force law or input map"
    if not rig and (
        type(p).finished is not MujocoPlant.finished
        or (type(p).measurement is not MujocoPlant.measurement and not vehicle)
    ):
        return "the plant ends runs early or derives its measurements"
    if not (vehicle or rig) and (type(v).state is not StateView.state or type(v).rate is not StateView.rate):
        return "the state view is nonlinear"
    if p.model.nq != p.model.nv or v.B.shape[1] != 1:
        return "ball or free joints, or more than one input"
    d = backend.dist
    sigs = [sig for _, sig, _ in d.matched] + [sig for _, sig, *_ in d.joint] + [sig for _, sig, *_ in d.wrench]
    if any(getattr(sig, "reads_state", True) or not getattr(sig, "vectorised", False) for sig in sigs):
        return "a disturbance signal reads the state"
    c = controller
    baseline = type(c) in _loaded_baselines()
    if not (type(c) is SlidingModeController or baseline) or c.batch != 1:
        return "not a sliding-mode controller or a baseline of one run"
    if c.observer is not None and (type(c.observer) is not AugmentedObserver or c.observer.m != 1):
        return "not the augmented observer"
    if (backend.sensors is None) != (c.observer is None):
        return "sensors without an observer"
    lim = c.limits
    if lim is not None and (type(lim) is not InputLimits or (lim.offset is not None and not vehicle)):
        return "a moving input range"
    if baseline:
        return None
    modified = type(c.surface) is ModifiedSurface
    surface = c.surface.base if modified else c.surface
    if modified and np.ndim(c.surface.alpha):
        return "a modified surface's alpha per run"
    if type(surface) not in (LinearSurface, OutputTrackingSurface, ModelFollowingSurface):
        return "not the linear, output-tracking or model-following surface"
    if type(surface) is ModelFollowingSurface and (surface.bA is None or surface.beta is None):
        return "a model-following surface on a nonlinear nominal f, g"
    b = c.boundary
    if b is not None and (type(b) is not BoundaryLayer or np.ndim(b.rho) or np.ndim(b.eps)):
        return "a boundary layer per run"
    return None


def is_compiled_vehicle(plant) -> bool:
    """The plant is the single-track vehicle with its law compiled (the loop runs it)."""
    from smc_mj.plants.vehicle import VehiclePlant

    return type(plant) is VehiclePlant and plant.internal_forces is not None


def rig_refusal(plant, v) -> str | None:
    """``None`` for any plant but the ABS rig; for the rig, why the loop cannot run it, or
    ``""`` where it can (its slip view, a friction curve the kernel has, the wheel
    contact's normal-force sensor in the MJCF)."""
    import mujoco

    from smc_mj.plants.abs_rig import ABSRigPlant, SlipView
    from smc_mj.plants.friction import kernel_layout

    if type(plant) is not ABSRigPlant:
        return None
    if type(v) is not SlipView:
        return "the ABS rig's state view is not its slip view"
    if kernel_layout(plant.friction) is None:
        return "the ABS rig's friction curve is not one of the shipped models"
    if mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_SENSOR, "wheel_normal_force") < 0:
        return "the ABS rig's MJCF has no wheel_normal_force contact sensor"
    return ""


def use_for(backend, v, controller, *, corruptions, truth, n_samples: int) -> bool:
    """Whether a run of ``n_samples`` samples takes the compiled loop."""
    from smc_mj.harness import compiled

    m = compiled.mode()
    if m == "0" or why_not(backend, v, controller, corruptions=corruptions, truth=truth) is not None:
        return False
    if m == "auto" and n_samples < (AUTO_MIN_SAMPLES if compiled.cached(KERNEL) else AUTO_MIN_SAMPLES_COLD):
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
