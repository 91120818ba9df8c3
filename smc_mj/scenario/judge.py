"""What a run of a scenario is judged by: the reference model's states, the tracking error, the
units, the theorem's bound and its inputs, the theory's limits, and the run's metrics."""

from __future__ import annotations

import numpy as np

from smc_mj.errors import ConfigError
from smc_mj.families._judging import bound_inputs, ude_hold_inputs  # noqa: F401  (importable from here)
from smc_mj.scenario.build import Built


def model_states(built: Built, t, ref) -> np.ndarray | None:
    """States of the reference model driven by the recorded ``u_m`` (``ref (N, 1)``).

    Continuous models are advanced exactly under ZOH; delta-domain models by their
    own recursion. ``None`` when the scenario has no reference model.
    """
    if built.model is None:
        return None
    from smc_mj.control.sampled import SampledLTI

    A_m, b_m, x0, time_base = built.model
    blk = SampledLTI(A_m, np.asarray(b_m).reshape(-1, 1), period=built.spec.control_period, time_base=time_base)
    blk.reset(None if x0 is None else np.asarray(x0, dtype=float))
    ref = np.asarray(ref, dtype=float).reshape(len(t), -1)
    if ref.shape[1] == 0:  # no reference signal: the model's free response (u_m = 0)
        ref = np.zeros((len(t), 1))
    return blk.responses(ref)


def tracking_error(built: Built, rec) -> np.ndarray | None:
    """The tracking error the scenario is judged by: first state minus the reference
    model's (model following), the true ``S x - r`` (SMC + EID), or ``None``; a
    scenario's ``metrics.tracking_output`` row ``c`` makes it the regulated output
    ``c x`` instead."""
    row = built.spec.metrics.tracking_output
    if row is not None:
        if len(row) != rec.x.shape[1]:
            raise ConfigError(f"metrics.tracking_output: {len(row)} values for {rec.x.shape[1]} states")
        return rec.x @ np.asarray(row, dtype=float)
    xm = model_states(built, rec.t, rec.ref)
    if xm is not None:
        return rec.x[:, 0] - xm[:, 0]
    S = built.family.tracking_row(built.spec.controller)
    if S is not None:
        return rec.x @ np.asarray(S, dtype=float) - rec.ref[:, 0]
    return None


def run_units(built: Built, bound=None) -> dict[str, str]:
    """Each metric's unit for this scenario's run (:func:`smc_mj.harness.metrics.metric_units`):
    sigma's from the controller's surface, the tracking error's from what
    :func:`tracking_error` measures."""
    from smc_mj.harness.metrics import metric_units, surface_weights

    row = built.spec.metrics.tracking_output
    if row is None and built.model is None:
        row = built.family.tracking_row(built.spec.controller)
    return metric_units(
        built.view,
        sigma_weights=surface_weights(getattr(built.controller, "surface", None)),
        tracking_weights=row,
        bound_order=bound.order if bound is not None else None,
    )


def theory_limit(built: Built, field: str, direction: str, *, mu: float | None = None, rec=None) -> dict | None:
    """Where the thesis' theory bounds a margin, its limit for ``field`` moved in
    ``direction``: ``{"field", "direction", "limit", "source"}``, or ``None`` where it
    speaks not (the family's :meth:`~smc_mj.families.Family.theory_limit`: the first-order
    UDE's ``tau`` up by (2.47)-(2.48), in the boundary layer given ``mu``, the bound on
    ``|e'|`` measured in the scenario's run; the delta-domain design's ``control_period`` up
    by section 6.6 and (6.29)).

    These are sufficient conditions of proofs, so a physics margin beyond them is
    expected; one inside them is a finding."""
    return built.family.theory_limit(built, field, direction, mu=mu, rec=rec)


def estimator_truth(built: Built, rec):
    """The record as the run's estimator's own ground truth sees it: the UDE and the ch. 3
    observers estimate the lumped uncertainty ``e = B^+(x' - A x - B u)`` the record holds
    (``rec`` itself); chapter 4's EID and chapter 5's DO the equivalent input disturbance
    (:meth:`smc_mj.families.shipped.smc_eid.SMCWithEID.estimator_truth`)."""
    return built.family.estimator_truth(built, rec)


def eid_residual(built: Built, rec) -> float:
    """:func:`smc_mj.control.equivalent_input.replay_residual` of an EID/DO run over its
    metric window (NaN for other runs): the nominal plant driven by ``u + d_e`` against the
    real plant's output, relative to that output's RMS."""
    if rec.e_eid is None:
        return float("nan")
    from smc_mj.control.equivalent_input import replay_residual
    from smc_mj.harness.metrics import window_mask

    obs = built.controller.observer
    return replay_residual(
        obs.A,
        obs.B,
        obs.C,
        period=built.spec.control_period,
        u=rec.u,
        y=rec.x @ obs.C.T,
        d_e=rec.e_eid,
        x_e=rec.x_eid,
        mask=window_mask(rec.t, built.spec.metrics.window),
    )


def bound_for(built: Built, rec=None):
    """:func:`theorem_bound`, or ``None`` where the error system that theorem bounds is
    not stable at this design (a delta design sampled beyond its stability circle, an
    observer whose poles were moved into the right half-plane by a sweep): there the
    theorem gives no bound, and the run is still scored on everything else."""
    from smc_mj.errors import NotStable

    try:
        return theorem_bound(built, rec)
    except NotStable:
        return None


def theorem_bound(built: Built, rec=None):
    """The run's theoretical bounds (:class:`smc_mj.harness.metrics.Bound`), or ``None`` when
    the thesis proves none for the design: the family's
    (:meth:`~smc_mj.families.Family.theorem_bound`): (2.47)-(2.48) for the first-order UDE
    in the layer and (carried over, ``s b -> b^T g(x)`` at its largest over the run's states)
    for the state-feedback model following with the first-order UDE; for the composite
    observers, the L1 gains (:func:`smc_mj.control.design.error_system_gains`) of the error
    systems the theorems bound ((3.58) with (3.70) and (3.78) for the model-following
    observer-controller, (4.16) with (4.61)/(5.58) for SMC + EID/DO, (6.66) with (6.55) in
    the delta domain), with the theorems' own Lyapunov chains kept in ``Bound.theorem``.
    ``rec``: the run (:class:`smc_mj.harness.runner.Record`), whose peaks of the error
    systems' other inputs (:func:`smc_mj.families._judging.bound_inputs`: the mismatched
    residual, the held measurement and input) enter the composite bounds (``Bound.inputs``),
    and whose states the state-feedback bound reads; ``None``: before a run (``mu``'s part
    alone)."""
    return built.family.theorem_bound(built, rec)


def checks_of(built: Built, metrics: dict, verdict) -> list[tuple[str, bool, float]]:
    """The scenario's ``[metrics] checks`` on ``metrics``, then, under ``bounds =
    "enforce"``, the theorem bound as a check that a violation fails (its value: the
    largest margin)."""
    from smc_mj.harness.metrics import evaluate_checks

    out = list(evaluate_checks(metrics, built.spec.metrics.checks))
    if verdict is not None and verdict.verdict != "not applicable" and built.spec.metrics.bounds == "enforce":
        margins = [float(metrics[k]) for k in ("margin_e_tilde", "margin_sigma", "margin_tracking")]
        worst = max((v for v in margins if np.isfinite(v)), default=float("nan"))
        out.append((f"theorem bound {verdict.source.split(':')[0]}", verdict.verdict == "holds", worst))
    return out


def run_metrics(built: Built, rec, *, bound=...) -> dict:
    """The metrics of a finished run of ``built`` (:func:`smc_mj.harness.metrics.compute` with the
    scenario's window, tracking error, bound, set point, output estimation error and
    the plant's own results). ``bound``: the run's :func:`bound_for`, when the caller already
    has it (``None`` is "no bound"; omitted, it is computed here)."""
    return judged(built, rec, bound=bound)[0]


def judged(built: Built, rec, *, bound=...):
    """``(metrics, verdict)`` of a finished run: :func:`run_metrics` and the theorem bound's
    :class:`~smc_mj.harness.verdicts.BoundVerdict` (or ``None``), from one pass over the
    record (a *not applicable* bound leaves ``within_bound`` ``None``)."""
    from smc_mj.harness import metrics as metrics_mod
    from smc_mj.harness.verdicts import judge

    obs = getattr(built.controller, "observer", None)
    y_tilde = None
    if obs is not None and rec.y.shape[1] == obs.C.shape[0] and np.isfinite(rec.x_hat).all():
        y_tilde = rec.y - rec.x_hat @ obs.C.T
    plant_m = {} if built.analytic else built.plant.run_metrics(rec)
    lim = getattr(built, "limits", None)
    limits = None
    if lim is not None and lim.bounded:
        lo, hi = zip(*(lim.bounds(t) for t in rec.t), strict=True) if lim.offset is not None else (lim.lo, lim.hi)
        limits = (np.asarray(lo), np.asarray(hi))
    bound = bound_for(built, rec) if bound is ... else bound
    tracking = tracking_error(built, rec)
    truth = estimator_truth(built, rec)
    options = dict(
        window=built.spec.metrics.window,
        x1_reference=built.spec.metrics.x1_reference,
        settle=built.spec.metrics.settle,
        discrete_gain=built.family.discrete_gain(built.spec.controller),
    )
    m = metrics_mod.compute(
        rec,
        limits=limits,
        tracking=tracking,
        bound=bound if truth is rec else None,
        y_tilde=y_tilde,
        plant_metrics={k: v for k, v in plant_m.items() if k in metrics_mod.PLANT_METRICS},
        **options,
    )
    m.update({k: float("nan") for k in metrics_mod.EID_METRICS})
    if truth is not rec:  # the estimator's own truth: its error and the bound on it
        ok = np.isfinite(rec.e_eid).all(axis=1)
        tracking = None if tracking is None else tracking[ok]
        me = metrics_mod.compute(truth, tracking=tracking, bound=bound, **options)
        m.update({k: me[k] for k in metrics_mod.BOUND_METRICS})
        m.update({f"{k}_eid": me[k] for k in ("rms_e_tilde", "ub_e_tilde", "rms_x_tilde", "ub_x_tilde")})
        m["eid_residual"] = eid_residual(built, rec)
    verdict = judge(m, bound, truth, window=built.spec.metrics.window, tracking=tracking)
    if verdict is not None and verdict.verdict == "not applicable":
        m["within_bound"] = None  # neither inside nor outside: the theorem does not speak
    return m, verdict
