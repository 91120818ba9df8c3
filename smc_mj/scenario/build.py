"""The build of a run: a validated scenario turned into the plant, the controller and the keyword
arguments of :func:`smc_mj.harness.runner.run_closed_loop` (:class:`Built`)."""

from __future__ import annotations

import numpy as np

from smc_mj.errors import ConfigError, ModelError
from smc_mj.families import BuildContext, family_of
from smc_mj.families._common import refuse
from smc_mj.scenario.labels import _check_dimensions, _label, check_assumptions, disturbance_directions
from smc_mj.scenario.reference import reference_fn
from smc_mj.scenario.schema import ANALYTIC_FIELDS, ANALYTIC_MODELS, PLANT_OPTIONS, AnalyticSpec, Scenario, mjcf_file

# ----------------------------------------------------------------------------- building


class Built:
    """What :func:`build` makes of a scenario: ``plant``, ``controller``, ``run_kwargs``
    for :func:`smc_mj.harness.runner.run_closed_loop`, the reference ``model`` ``(A_m, b_m,
    x_m0, time_base)`` if any, ``bound_inputs`` for the theoretical bounds, the
    matched/mismatched label of every disturbance (:func:`classify_disturbances`),
    ``actuators`` (``"hardware"``: the MJCF ranges act and the controller applies its
    demand clipped to them; ``"ideal"``: the ranges are lifted) and ``limits``, the
    hardware range in command space (:class:`~smc_mj.control.controllers.saturation.InputLimits`,
    also under ideal actuators, to judge whether the demand would have fitted); ``family``:
    the controller's family (:class:`smc_mj.families.Family`), whose hooks judge the run."""

    def __init__(self, **kw):
        self.__dict__.update(kw)


def _check_design(d, family, where: str) -> None:
    """A family's build result, checked before the harness relies on it (a family from
    outside the package names itself in the error)."""
    from smc_mj.families import Design

    who = f"{type(family).__module__}:{type(family).__qualname__}"
    if not isinstance(d, Design):
        raise ConfigError(f"{where}: controller.type: {who}.build returned {type(d).__name__}, not a Design")
    if d.reference not in (None, "model_input", "surface"):
        raise ConfigError(
            f"{where}: controller.type: {who}.build's Design.reference is {d.reference!r}; "
            "valid: 'model_input', 'surface' or None"
        )
    missing = [a for a in ("reset", "update") if not callable(getattr(d.controller, a, None))]
    if missing:
        raise ConfigError(f"{where}: controller.type: {who}'s controller has no {' or '.join(missing)} method")


def build(spec: Scenario, *, where: str = "scenario", batch: int = 1) -> Built:
    """Plant, controller and run arguments of a validated scenario.

    Errors raised while building (a surface with no input gain, an impossible pole
    set, an unknown joint...) are one line prefixed with ``where``. ``batch`` sizes the
    controller for that many runs advanced together (:func:`smc_mj.harness.runner.run_batched`).
    """
    try:
        return _build(spec, where, batch)
    except (ConfigError, ModelError) as err:
        msg = str(err)
        raise type(err)(msg if msg.startswith(where) else f"{where}: {msg}") from None


def _build(spec: Scenario, where: str, batch: int = 1) -> Built:
    from smc_mj.harness.disturbances import BodyWrench, JointForce, Matched, SensorCorruption
    from smc_mj.plants import analytic
    from smc_mj.plants.models import make_plant
    from smc_mj.plants.perturb import Perturbation, apply_perturbations
    from smc_mj.plants.variants import ecp220_variant

    source = None
    analytic_run = spec.model in ANALYTIC_MODELS
    if analytic_run:
        for field in ("variant", "perturbations", "disturbances"):
            if getattr(spec, field):
                raise ConfigError(
                    f"{where}: {field}: the analytic {spec.model} has its uncertainty "
                    "and disturbance in its equations; use the analytic table"
                )
        opts = spec.analytic or AnalyticSpec()
        wrong = sorted(opts.model_fields_set - set(ANALYTIC_FIELDS[spec.model]))
        if wrong:
            raise ConfigError(
                f"{where}: analytic.{wrong[0]}: not an option of {spec.model}; valid: "
                f"{', '.join(ANALYTIC_FIELDS[spec.model])}"
            )
        kw = {k: getattr(opts, k) for k in ANALYTIC_FIELDS[spec.model]}
        make = analytic.ch3_example_plant if spec.model == "ch3_example" else analytic.pendulum_plant
        plant = make(control_period=spec.control_period, **kw)
    else:
        if spec.analytic is not None:
            raise ConfigError(f"{where}: analytic: only for the analytic models ({', '.join(ANALYTIC_MODELS)})")
        if spec.variant is not None:
            if spec.model != "ecp220":
                raise ConfigError(f"{where}: variant: only the ecp220 has variants")
            source = ecp220_variant(**spec.variant.model_dump())
        plant_kw = {}
        for model_name, field in PLANT_OPTIONS.items():
            opts = getattr(spec, field)
            if opts is not None and spec.model != model_name:
                raise ConfigError(f"{where}: {field}: only for model {model_name!r}")
            if spec.model == model_name:
                plant_kw["options"] = opts.options() if opts is not None else None
        if spec.mjcf is not None:
            from smc_mj.plants.generic import MJCFPlant

            plant = MJCFPlant(
                mjcf_file(spec.model),
                control_period=spec.control_period,
                joints=spec.mjcf.joints,
                actuators=spec.mjcf.actuators,
                outputs=spec.mjcf.outputs,
                operating_point=spec.mjcf.operating_point,
            )
        else:
            plant = make_plant(spec.model, control_period=spec.control_period, source=source, **plant_kw)
        apply_perturbations(plant.model, [Perturbation(**p.model_dump()) for p in spec.perturbations], where=where)
    if analytic_run and spec.actuators == "hardware":
        raise ConfigError(
            f"{where}: actuators: the analytic {spec.model} has no hardware; use 'ideal' (or leave it out)"
        )
    actuators = spec.actuators or ("ideal" if analytic_run else "hardware")
    hardware = None if analytic_run else plant.command_limits()
    if actuators == "ideal" and not analytic_run:
        plant.lift_limits()
    view = plant.view(spec.view)
    if len(spec.x0) != len(view.names):
        raise ConfigError(
            f"{where}: x0: {len(spec.x0)} values for the {len(view.names)} states "
            f"{', '.join(view.names)} of view {view.name!r}"
        )
    c = spec.controller
    _check_dimensions(spec, view, where)
    family = family_of(c.type)
    sensors = list(spec.sensors)
    ctx = BuildContext(
        view=view,
        A=view.A,
        B=view.B[:, 0],
        period=spec.control_period,
        batch=batch,
        sensors=tuple(sensors),
        where=where,
        enforce=spec.assumptions == "enforce",
    )
    d = family.build(c, ctx)
    _check_design(d, family, where)
    if d.spec is not None:  # the table as the design completed it
        spec = spec.model_copy(update={"controller": d.spec})
    ctl, model, truth = d.controller, d.model, d.truth
    reset_kw = dict(d.reset)
    ctl.limits = hardware if actuators == "hardware" else None
    obs_used = getattr(ctl, "observer", None)
    if obs_used is not None and truth is None and family.time_base == "continuous":
        from smc_mj.harness.runner import LinearTruth

        truth = LinearTruth(obs_used.A, obs_used.B)  # e of the observer's own model (3.43)/(4.3)

    if obs_used is not None:
        if not sensors:
            raise ConfigError(
                f"{where}: sensors: an observer-based controller needs the measured "
                "sensors (the rows of observer.C in order)"
            )
        ospec = d.observer_start  # where x_hat0, d_hat0 are
        reset_kw["x_hat0"] = (
            np.zeros(len(view.names))
            if ospec is None or ospec.x_hat0 is None
            else np.asarray(ospec.x_hat0, dtype=float)
        )
        if ospec is not None and ospec.d_hat0 is not None:
            if len(ospec.d_hat0) != obs_used.order * obs_used.m:
                raise ConfigError(
                    f"{where}: controller.observer.d_hat0: {len(ospec.d_hat0)} values "
                    f"for a chain of order {obs_used.order} with {obs_used.m} input(s)"
                )
            reset_kw["d_hat0"] = np.asarray(ospec.d_hat0, dtype=float)
    chan = []
    for i, dsp in enumerate(spec.disturbances):
        sig = dsp.signal.build()
        label = dsp.label or f"{dsp.channel}_{dsp.target}_{i}"
        if dsp.channel == "matched":
            chan.append(Matched(dsp.target, sig, label=label))
        elif dsp.channel == "joint":
            chan.append(JointForce(dsp.target, sig, label=label))
        else:
            chan.append(BodyWrench(dsp.target, sig, force=dsp.force, torque=dsp.torque, point=dsp.point, label=label))
    run_kwargs = dict(
        duration=spec.duration,
        x0=np.array(spec.x0, dtype=float),
        sensors=sensors or None,
        reference=reference_fn(spec, d.reference, plant),
        corruptions=[
            SensorCorruption(tuple(m.sensors), m.noise_std, m.bias, m.quantum, m.delay) for m in spec.measurement
        ],
        seed=spec.seed,
        controller_reset=reset_kw,
        truth=truth,
    )
    if not analytic_run:
        run_kwargs.update(view=view.name, disturbances=chan)
    directions = {} if analytic_run else disturbance_directions(plant, view, chan, x0=spec.x0)
    labels = {k: _label(view, v) for k, v in directions.items()}
    violations = check_assumptions(
        spec,
        family,
        view,
        ctl,
        chan,
        directions,
        labels,
        model=model,
        control_model=d.control_model or (view.A, view.B),
        nominal=d.nominal,
    )
    if spec.assumptions == "enforce":
        refuse(where, violations)
    return Built(
        plant=plant,
        view=view,
        controller=ctl,
        run_kwargs=run_kwargs,
        model=model,
        design=d.design,
        spec=spec,
        analytic=analytic_run,
        actuators=actuators,
        limits=hardware,
        labels=labels,
        violations=violations,
        nominal=d.nominal,
        family=family,
    )
