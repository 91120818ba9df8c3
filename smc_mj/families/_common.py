"""What several families' builds share: the composite observer of an
:class:`~smc_mj.families._spec.ObserverSpec`, an assumption refused as the scenario's one
line, and the baselines' reference model and state observer."""

from __future__ import annotations

import numpy as np

from smc_mj.errors import ConfigError, DesignError
from smc_mj.families._spec import BaselineCommon, ObserverSpec


def refuse(where: str, violations: list) -> None:
    """Raise the first violated assumption as the scenario's one-line error."""
    if violations:
        raise ConfigError(f'{where}: {violations[0].line()} (or set assumptions = "warn" to run outside it)')


def build_observer(spec: ObserverSpec, A, B, ctx, *, time_base: str = "continuous", check: bool = True):
    """``(observer, design)``: the state/EID/DO observer of ``spec`` on the model ``(A, B)``
    (``spec.A``/``spec.B`` replace them when given) and its design (``None`` for a plain
    Luenberger observer, ``order = 0``). Assumption 4.1 (6.4 in the delta domain), the
    existence of an EID, is checked on ``(A, B, C)`` before the design it makes possible, so
    that a violation is refused as the assumption (``ctx.enforce`` and ``check``), not as the
    design step it breaks."""
    from smc_mj.control.assumptions import eid_existence
    from smc_mj.control.design import design_observer
    from smc_mj.control.estimators.dob import disturbance_observer
    from smc_mj.control.estimators.eid import lowpass_eid
    from smc_mj.control.estimators.observers import AugmentedObserver

    T, batch = ctx.period, ctx.batch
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
    if ctx.enforce and check:
        refuse(ctx.where, violated)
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


def baseline_parts(c: BaselineCommon, ctx, *, own_observer: bool = False):
    """``(ref_model, common)`` of a baseline: its reference model ``(A_m, b_m, x0)`` (or
    ``None``: a set point), and the keyword arguments every baseline law takes
    (:class:`~smc_mj.control.controllers.baseline.BaselineController`: ``period``, ``model``,
    ``batch``, ``setpoint`` and, when only one output is measured, ``observer``: every pole at
    ``-omega_o``, a Luenberger observer or the ESO with ``state_observer = "eso"``).
    ``own_observer``: the law brings its own (ADRC's ESO), so none is built here."""
    n = ctx.A.shape[0]
    ref_model = reference_model(c.model)
    observer = None
    if ctx.sensors and not own_observer:
        if len(ctx.sensors) != 1 or c.output is None or c.omega_o is None:
            raise ConfigError(
                f"{ctx.where}: controller: with measured outputs (sensors) the baseline needs one sensor, "
                "its row (output) and the observer bandwidth (omega_o)"
            )
        eso = c.state_observer == "eso"
        ospec = ObserverSpec(poles=[-c.omega_o] * (n + eso), order=int(eso), kind="do", C=[list(map(float, c.output))])
        observer, _ = build_observer(ospec, ctx.A, ctx.B, ctx, check=False)
    common = {"period": ctx.period, "model": ref_model, "batch": ctx.batch, "setpoint": c.setpoint}
    return ref_model, common if own_observer else {**common, "observer": observer}


def baseline_design(ctl, ref_model, c: BaselineCommon):
    """The :class:`~smc_mj.families.Design` of a baseline law ``ctl``: the reference model
    (continuous, driven by ``u_m``) if it follows one; its own table holds the observer's
    start."""
    from smc_mj.families._base import Design

    model = harness_model(ref_model)
    return Design(controller=ctl, reference="model_input" if model is not None else None, model=model, observer_start=c)


def reference_model(spec) -> tuple | None:
    """``(A_m, b_m, x0)`` of a reference-model table (:class:`~smc_mj.families._spec.ModelSpec`)
    for :class:`~smc_mj.control.controllers.baseline.ReferenceState`, or ``None``."""
    if spec is None:
        return None
    A_m, b_m = spec.matrices()
    return A_m, b_m, spec.x0


def harness_model(ref_model) -> tuple | None:
    """The same model as the harness judges it: ``(A_m, b_m, x0, "continuous")``, or ``None``."""
    return None if ref_model is None else (*ref_model, "continuous")
