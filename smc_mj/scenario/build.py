"""The build of a run: a validated scenario turned into the plant, the controller and the keyword
arguments of :func:`smc_mj.harness.runner.run_closed_loop` (:class:`Built`)."""

from __future__ import annotations

import numpy as np

from smc_mj.errors import ConfigError, DesignError, ModelError
from smc_mj.scenario.controller_schema import (
    BASELINES,
    ADRCSpec,
    BoundaryLayerSpec,
    DeltaSpec,
    LQRSpec,
    ModelFollowingSpec,
    ObserverSpec,
    SMCEIDSpec,
)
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
    also under ideal actuators, to judge whether the demand would have fitted)."""

    def __init__(self, **kw):
        self.__dict__.update(kw)


def _baseline(c, A, B, T, batch, sensors, where):
    """A baseline controller (:data:`BASELINES`) and its reference model for the
    harness (``(A_m, b_m, x0, "continuous")`` or ``None``)."""
    from smc_mj.control import baseline_design
    from smc_mj.control.controllers.adrc import ADRCController
    from smc_mj.control.controllers.lqr import LQRIntegralController
    from smc_mj.control.controllers.super_twisting import SuperTwistingController

    n = A.shape[0]
    ref_model = None
    if c.model is not None:
        A_m, b_m = c.model.matrices()
        ref_model = (A_m, b_m, c.model.x0)
    observer = None
    if sensors and not isinstance(c, ADRCSpec):
        if len(sensors) != 1 or c.output is None or c.omega_o is None:
            raise ConfigError(
                f"{where}: controller: with measured outputs (sensors) the baseline needs one sensor, "
                "its row (output) and the observer bandwidth (omega_o)"
            )
        # every pole at -omega_o: a Luenberger observer (order 0) or the ESO (a first-order DO)
        eso = c.state_observer == "eso"
        ospec = ObserverSpec(poles=[-c.omega_o] * (n + eso), order=int(eso), kind="do", C=[list(map(float, c.output))])
        observer, _ = _observer(ospec, A, B, T, "continuous", batch)
    if isinstance(c, ADRCSpec):
        if len(sensors) != 1:
            raise ConfigError(
                f"{where}: sensors: ADRC's extended-state observer measures one output; "
                f"give its sensor (sensors = [NAME]), got {len(sensors)}"
            )
        ctl = ADRCController(
            A,
            B,
            c.output,
            omega_c=c.omega_c,
            omega_o=c.omega_o,
            period=T,
            model=ref_model,
            batch=batch,
            setpoint=c.setpoint,
        )
    elif isinstance(c, LQRSpec):
        if c.q is not None:
            Q = np.asarray(c.q, dtype=float)
            if Q.size != n + 1:
                raise ConfigError(f"{where}: controller.q: {Q.size} weights for the {n} states and the integral")
        else:
            Q = baseline_design.lqr_bandwidth_weights(A, B, c.output, c.bandwidth, R=c.r)
        ctl = LQRIntegralController(
            A, B, c.output, Q=Q, R=c.r, period=T, model=ref_model, observer=observer, batch=batch, setpoint=c.setpoint
        )
    else:
        k1, k2 = (c.k1, c.k2) if c.lipschitz is None else baseline_design.super_twisting_gains(c.lipschitz)
        ctl = SuperTwistingController(
            c.s, A, B, k1=k1, k2=k2, period=T, model=ref_model, observer=observer, batch=batch, setpoint=c.setpoint
        )
    model = None if ref_model is None else (*ref_model[:2], c.model.x0, "continuous")
    return ctl, model


def refuse(where: str, violations: list) -> None:
    """Raise the first violated assumption as the scenario's one-line error."""
    if violations:
        raise ConfigError(f'{where}: {violations[0].line()} (or set assumptions = "warn" to run outside it)')


def _observer(spec: ObserverSpec, A, B, T, time_base, batch=1, *, enforce: bool = False, where: str = "scenario"):
    """The state/EID/DO observer of ``spec`` on the model ``(A, B)`` and its design.
    Assumption 4.1 (6.4 in the delta domain), the existence of an EID, is checked on
    ``(A, B, C)`` before the design it makes possible, so that a violation is refused
    as the assumption (``enforce``), not as the design step it breaks."""
    from smc_mj.control.assumptions import eid_existence
    from smc_mj.control.design import design_observer
    from smc_mj.control.estimators.dob import disturbance_observer
    from smc_mj.control.estimators.eid import lowpass_eid
    from smc_mj.control.estimators.observers import AugmentedObserver

    A = np.array(spec.A, dtype=float) if spec.A is not None else A
    B = np.array(spec.B, dtype=float) if spec.B is not None else B
    C = np.array(spec.C, dtype=float)
    if spec.order == 0:
        from smc_mj.control.design import observer_gain

        L = observer_gain(A, C, spec.poles)
        return AugmentedObserver(
            A, B, C, L, np.empty((0, 1, C.shape[0])), period=T, time_base=time_base, batch=batch
        ), None
    violated = eid_existence(A, B, C, assumption="6.4" if time_base == "delta" else "4.1")
    if enforce:
        refuse(where, violated)
    try:
        d = design_observer(A, B, C, spec.poles, order=spec.order, kind=spec.kind, period=T, time_base=time_base)
    except DesignError as err:
        if not violated:
            raise
        raise DesignError(f"{err} ({violated[0].line()}: the design it makes possible cannot run)") from None
    if spec.kind == "do":
        return disturbance_observer(A, B, C, d.L, d.J, period=T, time_base=time_base, batch=batch), d
    tau = spec.tau or d.tau
    return lowpass_eid(
        A,
        B,
        C,
        d.L,
        tau=tau,
        order=spec.order,
        period=T,
        time_base=time_base,
        chain=None if (spec.tau or d.tau) else d.chain,
        batch=batch,
    ), d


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
    from smc_mj.control.controllers import laws
    from smc_mj.control.delta import delta_model
    from smc_mj.control.estimators.ude import UDEParams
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
    A, B = view.A, view.B[:, 0]
    T = spec.control_period
    c = spec.controller
    _check_dimensions(spec, view, where)
    ude = lambda u: None if u is None else UDEParams(u.tau, u.order)  # noqa: E731
    model = None
    truth = None
    sensors = list(spec.sensors)
    design = None
    nominal = None  # the nonlinear nominal (f, g) of (3.5), when the law uses one
    control_model = (A, view.B)
    reset_kw = {}
    pre = {"enforce": spec.assumptions == "enforce", "where": where}  # assumptions before design
    if isinstance(c, BoundaryLayerSpec):
        ctl = laws.boundary_layer_smc(
            c.s, A, B, k=c.k, rho=c.rho, eps=c.eps, period=T, inner=c.inner, ude=ude(c.ude), alpha=c.alpha, batch=batch
        )
        reset_kw["literal_ude_start"] = c.literal_start
        ref_kind = None
    elif isinstance(c, ModelFollowingSpec):
        A_m, b_m = c.model.matrices()
        model = (A_m, b_m, c.model.x0, "continuous")
        if c.observer is not None and c.ude is not None:
            raise ConfigError(
                f"{where}: controller: give ude (state feedback) or observer (estimated states), not both"
            )
        if c.observer is not None:
            obs, design = _observer(c.observer, A, B, T, "continuous", batch, **pre)
            ctl = laws.observer_model_following(obs, A_m, b_m, k=c.k, period=T, batch=batch)
            control_model = (obs.A, obs.B)  # the law is designed on the observer's model
        else:
            if c.ude is None:
                raise ConfigError(f"{where}: controller.ude: model following needs a UDE or an observer")
            if c.nominal == "linear":
                nom_kw = {"A": A, "B": B}
            else:
                nom = analytic.InvertedPendulum() if c.nominal == "pendulum" else analytic.Ch3Example()
                f, g = nom.f, nom.g
                nominal = (f, g)
                nom_kw = {"f": f, "g": g}
                bvec = np.asarray(c.b, dtype=float)

                def truth(x, xd, u, f=f, g=g, bvec=bvec):
                    """e of (3.5): b^T (x' - f - g u) / (b^T g)."""
                    gb = float(g(x) @ bvec)
                    return np.array([float((xd - f(x) - g(x) * u[0]) @ bvec) / gb])

            ctl = laws.model_following_ude(c.b, A_m, b_m, **nom_kw, k=c.k, ude=ude(c.ude), period=T, batch=batch)
        ref_kind = "model_input"
    elif isinstance(c, SMCEIDSpec):
        obs, design = _observer(c.observer, A, B, T, "continuous", batch, **pre)
        if c.sliding_poles is not None:  # the surface designed on the observer's (A, B)
            from smc_mj.control.design import sliding_surface

            S = [float(v) for v in sliding_surface(obs.A, obs.B, c.sliding_poles)]
            c = c.model_copy(update={"S": S})
            spec = spec.model_copy(update={"controller": c})
        ctl = laws.smc_with_eid(obs, c.S, k_l=c.k_l, k_s=c.k_s, eps=c.eps, alpha=c.alpha, period=T, batch=batch)
        ref_kind = "surface"
    elif isinstance(c, BASELINES):
        ctl, model = _baseline(c, A, B, T, batch, sensors, where)
        ref_kind = "model_input" if model is not None else None
    else:
        A_m, b_m = c.model.matrices()
        Ad, Bd = delta_model(A, B, T)
        Amd, bmd = delta_model(A_m, b_m, T)
        model = (Amd, bmd[:, 0], c.model.x0, "delta")
        control_model = (Ad, Bd)
        obs = None
        if c.observer is not None:
            obs, design = _observer(c.observer, Ad, Bd[:, 0], T, "delta", batch, **pre)
        ctl = laws.delta_model_following(
            Ad, Bd[:, 0], Amd, bmd[:, 0], k=c.k, period=T, ude=ude(c.ude), observer=obs, batch=batch
        )
        ref_kind = "model_input"
    ctl.limits = hardware if actuators == "hardware" else None
    obs_used = getattr(ctl, "observer", None)
    if obs_used is not None and truth is None and not isinstance(c, DeltaSpec):
        from smc_mj.harness.runner import LinearTruth

        truth = LinearTruth(obs_used.A, obs_used.B)  # e of the observer's own model (3.43)/(4.3)

    if obs_used is not None:
        if not sensors:
            raise ConfigError(
                f"{where}: sensors: an observer-based controller needs the measured "
                "sensors (the rows of observer.C in order)"
            )
        ospec = c if isinstance(c, BASELINES) else getattr(c, "observer", None)  # where x_hat0, d_hat0 are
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
        reference=reference_fn(spec, ref_kind, plant),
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
        spec, view, ctl, chan, directions, labels, model=model, control_model=control_model, nominal=nominal
    )
    if spec.assumptions == "enforce":
        refuse(where, violations)
    return Built(
        plant=plant,
        view=view,
        controller=ctl,
        run_kwargs=run_kwargs,
        model=model,
        design=design,
        spec=spec,
        analytic=analytic_run,
        actuators=actuators,
        limits=hardware,
        labels=labels,
        violations=violations,
        nominal=nominal,
    )
