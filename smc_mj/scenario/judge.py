"""What a run of a scenario is judged by: the reference model's states, the tracking error, the
units, the theorem's bound and its inputs, the theory's limits, and the run's metrics."""

from __future__ import annotations

import numpy as np

from smc_mj.errors import ConfigError
from smc_mj.scenario.build import Built
from smc_mj.scenario.controller_schema import BoundaryLayerSpec, DeltaSpec, ModelFollowingSpec, SMCEIDSpec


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
    c = built.spec.controller
    if isinstance(c, SMCEIDSpec):
        S = np.asarray(c.S if c.S is not None else c.observer.C[0], dtype=float)
        return rec.x @ S - rec.ref[:, 0]
    return None


def run_units(built: Built, bound=None) -> dict[str, str]:
    """Each metric's unit for this scenario's run (:func:`smc_mj.harness.metrics.metric_units`):
    sigma's from the controller's surface, the tracking error's from what
    :func:`tracking_error` measures."""
    from smc_mj.harness.metrics import metric_units, surface_weights

    row, c = built.spec.metrics.tracking_output, built.spec.controller
    if row is None and isinstance(c, SMCEIDSpec) and built.model is None:
        row = c.S if c.S is not None else c.observer.C[0]
    return metric_units(
        built.view,
        sigma_weights=surface_weights(getattr(built.controller, "surface", None)),
        tracking_weights=row,
        bound_order=bound.order if bound is not None else None,
    )


def ude_gain(built: Built, rec=None) -> float:
    """The input gain ``s b`` the first-order UDE's error equation sees ((2.47)-(2.48)):
    the surface times the input column in the boundary layer; ``b^T g(x)`` for the
    state-feedback model following, at its largest over ``rec``'s states (at ``x0``
    before a run) when the nominal model is nonlinear."""
    c = built.spec.controller
    if isinstance(c, BoundaryLayerSpec):
        return float(np.asarray(c.s) @ built.view.B[:, 0])
    b = np.asarray(c.b, dtype=float)
    if built.nominal is None:
        return abs(float(b @ built.view.B[:, 0]))
    X = np.atleast_2d(np.asarray(built.spec.x0 if rec is None else rec.x, dtype=float))
    return float(np.max(np.abs(np.asarray(built.nominal[1](X)) @ b)))


def theory_limit(built: Built, field: str, direction: str, *, mu: float | None = None, rec=None) -> dict | None:
    """Where the thesis' theory bounds a margin, its limit for ``field`` moved in
    ``direction``: ``{"field", "direction", "limit", "source"}``, or ``None`` where it
    speaks not.

    * The first-order UDE's ``tau`` up: the Lyapunov argument of (2.47)-(2.48) needs
      ``tau < 2/|s b|``; in the boundary layer, given ``mu`` (the bound on ``|e'|``,
      measured in the scenario's run), the loop stays in the layer while the (2.48)
      bound ``|s b| mu / (k (1/tau - |s b|/2))`` is below ``eps``, i.e. ``tau < 1 /
      (|s b| mu / (k eps) + |s b|/2)``; the smaller of the two.
    * The delta-domain design's ``control_period`` up: every designed eigenvalue in the
      circle of centre ``-1/T``, radius ``1/T`` (section 6.6) and ``k < 2/T`` (6.29).

    These are sufficient conditions of proofs, so a physics margin beyond them is
    expected; one inside them is a finding."""
    from smc_mj.control.design import delta_period_limit, ude_tau_limit

    c = built.spec.controller
    if direction != "up":
        return None
    ude = getattr(c, "ude", None)
    if (
        field == "controller.ude.tau"
        and ude is not None
        and ude.order == 1
        and getattr(c, "observer", None) is None
        and isinstance(c, (BoundaryLayerSpec, ModelFollowingSpec))
    ):
        sb = abs(ude_gain(built, rec))
        limit, source = ude_tau_limit(sb), "(2.47)-(2.48): 1/tau > |s b|/2"
        if isinstance(c, BoundaryLayerSpec) and mu is not None and np.isfinite(mu) and mu > 0:
            layer = 1.0 / (sb * mu / (c.k * c.eps) + sb / 2)
            if layer < limit:
                limit = layer
                source = (
                    f"(2.48): the sigma bound inside the layer eps = {c.eps:g} "
                    f"(mu = {mu:.4g} measured in the scenario's run)"
                )
        return {"field": field, "direction": direction, "limit": float(limit), "source": source}
    if field == "control_period" and isinstance(c, DeltaSpec):
        poles = list(c.observer.poles) if c.observer is not None else []
        return {
            "field": field,
            "direction": direction,
            "limit": delta_period_limit(poles, k=c.k),
            "source": "section 6.6: observer eigenvalues in the circle (-1/T, 1/T); (6.29): k < 2/T",
        }
    return None


def estimator_truth(built: Built, rec):
    """The record as the run's estimator's own ground truth sees it.

    The UDE and the ch. 3 observers estimate the lumped uncertainty ``e = B^+(x' - A x -
    B u)`` the record holds. Chapter 4's EID and chapter 5's DO estimate the *equivalent
    input disturbance* ``d_e`` instead ((4.3)/(5.1)): the input-channel signal that gives
    the nominal plant ``(A, B, C)`` (the observer's model) the real plant's output ``C x``
    under the same ``u``, and its state ``x_e`` (:func:`smc_mj.control.equivalent_input.
    equivalent_input`, regularised least squares over the run). For those runs this is the
    record with ``e -> d_e``, ``x -> x_e``, ``x' -> A x_e + B (u + d_e)`` (the error
    system (4.16) in the theorem's setting: nothing mismatched is left over), cut to the
    samples where ``d_e`` is defined; ``rec.e_eid``/``rec.x_eid`` keep the full arrays. For
    any other run, ``rec`` itself. Computed from the record once, whichever loop ran it."""
    obs = getattr(built.controller, "observer", None)
    if not isinstance(built.spec.controller, SMCEIDSpec) or obs is None or obs.order == 0:
        return rec
    if rec.e_eid is None:
        from smc_mj.control.equivalent_input import equivalent_input

        eid = equivalent_input(
            obs.A, obs.B, obs.C, period=built.spec.control_period, u=rec.u, y=rec.x @ obs.C.T, x0=rec.x[0]
        )
        rec.e_eid, rec.x_eid = eid.d_e, eid.x_e
    ok = np.isfinite(rec.e_eid).all(axis=1)
    if not ok.any():
        raise ConfigError(
            f"duration: {rec.t[-1] - rec.t[0]:.3g} s is too short for the equivalent input disturbance, which "
            "is undefined over its ends; run longer"
        )
    from dataclasses import replace

    same = ("t", "y", "u", "sigma", "e_hat", "ref", "qpos", "u_demand")
    cut = {k: v[ok] for k, v in rec.arrays().items() if k in same}
    x, d = rec.x_eid[ok], rec.e_eid[ok]
    return replace(
        rec,
        **cut,
        x=x,
        x_dot=x @ obs.A.T + (cut["u"] + d) @ obs.B.T,
        e=d,
        x_hat=rec.x_hat[ok],
        disturbances={k: v[ok] for k, v in rec.disturbances.items()},
        e_eid=d,
        x_eid=x,
    )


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
    """The run's theoretical bounds (:class:`smc_mj.harness.metrics.Bound`) from the design
    helpers, or ``None`` when the thesis proves none for the design: (2.47)-(2.48) for the
    first-order UDE in the layer and (carried over, ``s b -> b^T g(x)`` at its largest over
    the run's states) for the state-feedback model following with the first-order UDE;
    for the composite observers, the L1 gains (:func:`smc_mj.control.design.error_system_gains`)
    of the error systems the theorems bound ((3.58) with (3.70) and (3.78) for the
    model-following observer-controller, (4.16) with (4.61)/(5.58) for SMC + EID/DO,
    (6.66) with (6.55) in the delta domain), with the theorems' own Lyapunov chains kept
    in ``Bound.theorem``. ``rec``: the run (:class:`smc_mj.harness.runner.Record`), whose peaks of
    the error systems' other inputs (:func:`bound_inputs`: the mismatched residual, the
    held measurement and input) enter the composite bounds (``Bound.inputs``), and whose
    states the state-feedback bound reads; ``None``: before a run (``mu``'s part alone)."""
    from smc_mj.control.design import (
        eid_layer_bound,
        eid_sigma_bound,
        error_system_gains,
        lyapunov_bound,
        model_following_bound,
        observer_sigma_bound,
        ude_bounds,
    )
    from smc_mj.control.estimators.observers import augmented_pair, stack_gains
    from smc_mj.harness.metrics import Bound, memory_of, slowest_memory

    c = built.spec.controller
    T = built.spec.control_period
    mu = built.spec.metrics.mu
    rec = None if rec is None else estimator_truth(built, rec)
    feedback = isinstance(c, ModelFollowingSpec) and c.observer is None
    if (feedback or isinstance(c, BoundaryLayerSpec) and c.inner == "ude") and c.ude and c.ude.order == 1:
        # (2.47)-(2.48): sigma' = -k sigma + s b e~ and e~' = -e~/tau + e'. For the
        # state-feedback law (3.9)-(3.29) s b -> b^T g(x), taken at its largest over the
        # run's states (the thesis states no ch. 3 bound for this law)
        sb = abs(ude_gain(built, rec))
        if not (1.0 / c.ude.tau > sb / 2 and c.k > sb / 2):
            return None  # the Lyapunov argument of (2.47)-(2.48) needs both
        tau = c.ude.tau
        decay = {"e_tilde": 1.0 / tau - sb / 2, "sigma": min(1.0 / tau, c.k) - sb / 2}
        # the realisation's offset from the held sigma and drift (ude_hold_inputs), in e,
        # over the memory of e~ for its bound and of sigma for sigma's
        leads = {"e_tilde": memory_of(decay["e_tilde"]), "sigma": slowest_memory(decay)}
        found = {} if rec is None else ude_hold_inputs(built, rec, leads=leads)
        held = {q: found.get(q, {}) for q in leads}
        hold = {
            q: (h.get("hold_sigma", 0.0) / tau + h.get("hold_drift", 0.0)) / h.get("beta", 1.0) for q, h in held.items()
        }
        return Bound(
            1,
            lambda m: ude_bounds(sb, c.k, tau, m)[0] + hold["e_tilde"],
            lambda m: ude_bounds(sb, c.k, tau, m)[1] + sb * hold["sigma"] / c.k,
            allowance=T / c.ude.tau,
            inputs={k: v for k, v in held["e_tilde"].items() if k != "beta"},
            mu=mu,
            source="(2.47)-(2.48)" + (" with s b -> b^T g(x)" if feedback else ""),
            decay=decay,  # the gaps of (2.47)'s and (2.48)'s Lyapunov steps
            assumptions=_unmet(built, ("2.1", "3.1")) + _beyond_sampling(T / c.ude.tau, "T / tau"),
        )
    if built.design is not None:
        obs = built.controller.observer
        M = built.design.error_matrix
        n = obs.A.shape[0]
        _, G, E = augmented_pair(obs.A, obs.B, obs.C, obs.order)
        if obs.order == 0:
            return None  # no chain, no estimate of e: the theorems bound nothing here
        delta = built.model is not None and built.model[3] == "delta"
        rates = _rates(M, c.k if isinstance(c, (ModelFollowingSpec, DeltaSpec)) else None, built, delta, T)
        lead = slowest_memory(rates)  # what entered before the window still acts in it
        peaks = {} if rec is None else bound_inputs(built, rec, obs, delta=delta, lead=lead)

        def gain(name, m):
            return sum(g * (m if ch == "mu" else peaks.get(ch, 0.0)) for ch, g in gains[name].items())

        lam1 = lambda m: lyapunov_bound(M, E, m)  # noqa: E731
        J = built.design.L
        K = stack_gains(obs.L, obs.K_chain)
        tracking = theorem = None
        if isinstance(c, (ModelFollowingSpec, DeltaSpec)):
            # (3.70)/(6.55): sigma^' = -k sigma^ + B^T J C x~ (the law's surface is B^T x^:
            # (3.52)); (3.78) for the continuous law
            b = Bo = obs.B[:, 0]
            model = None
            if not delta:
                A_m = built.model[0]
                L_match = np.linalg.pinv(obs.B) @ (obs.A - A_m)  # Assumption 3.3: A - A_m = B L
                beta = float(b @ Bo)
                model = (A_m, Bo, L_match, c.k / beta)
            gains = error_system_gains(
                M, E, n, drive=b @ J @ G, k=c.k, model=model, period=T if delta else None, K=K, drive_y=b @ J
            )
            sigma = lambda m: gain("sigma", m)  # noqa: E731
            if model is not None:
                tracking = lambda m: gain("tracking", m)  # noqa: E731
                src = "(3.58), (3.70), (3.78)"

                def theorem(m):
                    l3 = observer_sigma_bound(b, J, obs.C, c.k, lam1(m))
                    return (
                        lam1(m),
                        l3,
                        model_following_bound(A_m, Bo, L_match, k=c.k, beta=beta, lambda1=lam1(m), lambda3=l3),
                    )
            else:
                src = "(6.66), (6.55)"

                def theorem(m):
                    return lam1(m), observer_sigma_bound(b, J, obs.C, c.k, lam1(m)), None
        elif isinstance(c, SMCEIDSpec):
            S = np.asarray(c.S if c.S is not None else c.observer.C[0], dtype=float)
            gains = error_system_gains(M, E, n, drive=S @ J @ G, K=K, drive_y=S @ J)
            sigma = lambda m: eid_layer_bound(gain("drive", m), c.k_l, c.k_s, c.eps)  # noqa: E731
            src = "(4.16), (4.61)/(5.58)"

            def theorem(m):
                return lam1(m), eid_sigma_bound(S, J, obs.C, c.k_l, c.k_s, c.eps, lam1(m)), None
        else:
            return None
        rate = 0.0 if delta else float(np.max(np.abs(np.linalg.eigvals(M))))
        return Bound(
            obs.order,
            lambda m: gain("e_tilde", m),
            sigma,
            allowance=T * rate,
            mu=mu,
            source=src + ": the L1 gains of the error system (the theorem's chain in bound_*_theorem)",
            tracking=tracking,
            theorem=theorem,
            inputs=peaks,
            decay=rates,
            assumptions=_beyond_sampling(T * rate, "T max|eig(M)|"),
        )
    return None


def _beyond_sampling(allowance: float, what: str) -> tuple[str, ...]:
    """Why a continuous-time bound does not speak for a loop sampled this coarsely: its
    sampled realisation is within ``1 + allowance`` of it only while the first-order
    excess ``allowance`` (:attr:`~smc_mj.harness.metrics.Bound.allowance`) is small; at
    1 or more that excess is the bound itself, and the continuous-time result says
    nothing about the sampled loop. Empty below 1."""
    if not allowance >= 1.0:
        return ()
    return (
        f"the control period is beyond what the continuous-time result allows: {what} = {allowance:.3g} >= 1, "
        "the sampled loop is not close to the continuous one (shorten control_period)",
    )


def _rates(M, k, built: Built, delta: bool, T: float) -> dict[str, float]:
    """[1/s] per bounded error the slowest decay rate of what it depends on: e~ the
    observer's error matrix ``M`` (in the delta domain its eigenvalues are rates too:
    ``x_(k+1) = (I + T M) x_k``), sigma^ also ``-k`` (``ln|1 - k T| / T`` in the delta
    domain), the tracking error also the reference model's ``A_m``."""
    e = float(-np.max(np.linalg.eigvals(M).real))
    out = {"e_tilde": e}
    if k is not None:
        kk = float(k) if not delta else (-np.log(abs(1.0 - k * T)) / T if abs(1.0 - k * T) > 0 else np.inf)
        out["sigma"] = min(e, kk)
        if built.model is not None and not delta:
            out["tracking"] = min(out["sigma"], float(-np.max(np.linalg.eigvals(np.asarray(built.model[0])).real)))
    return out


def _unmet(built: Built, needed: tuple[str, ...]) -> tuple[str, ...]:
    """The assumptions among ``needed`` (those the bound's derivation uses) that the
    scenario does not meet (it runs with ``assumptions = "warn"``). (2.47)-(2.48) need the
    uncertainty matched (2.1/3.1: ``sigma' = -k sigma + s b e~`` has no other input); the
    composite bounds count the mismatched residual as an input of their own and hold for
    any stable error system, so the EID's existence (4.1/6.4) is not among theirs."""
    return tuple(
        f"Assumption {v.assumption} does not hold: {v.what}"
        for v in getattr(built, "violations", [])
        if v.assumption in needed
    )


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


def bound_inputs(built: Built, rec, obs, *, delta: bool = False, lead: float = 0.0) -> dict[str, float]:
    """The peaks over the judged samples (:func:`smc_mj.harness.metrics.judged_mask`; the window
    extended ``lead`` [s] back, the error system's memory: what entered just before the window
    still acts inside it) of the inputs
    a composite observer's error system has besides ``d^j e/dt^j``
    (:func:`smc_mj.control.design.error_system_gains`' channels), zero where the theorems' setting
    holds exactly:

    * ``"residual"``: ``||x' - A x - B (u + e)||``, what the matching conditions leave out
      (the model ``(A, B)`` with the recorded lumped uncertainty ``e`` explains the rest);
    * ``"hold_y"``: ``C x(t) - y_k``, the measurement the sampled observer holds over a
      period: ``||C x_k - y_k||`` (sensor noise, a sensor that is not ``C x``) plus half of
      ``||C (x_(k+1) - x_k)||``, the ramp's mean (a ramp of slope ``y'`` over ``[0, T)``
      acts through a filter much slower than ``T`` as its mean ``y' T / 2``; the
      neglected sawtooth is O(T |eig|), the sampling allowance);
    * ``"hold_u"``: half of ``|u_(k+1) - u_k|``, the input held against the law run
      continuously (the same ramp argument).

    ``delta``: a delta-domain observer ``(A, B)`` ((6.55)): ``r = (x_(k+1) - x_k)/T - A x_k
    - B (u_k + e_k)`` and ``"hold_y"`` the sensor's error alone (nothing is held between
    samples).
    """
    ok, nxt = _judged_steps(built, rec, lead)
    A, B, C = obs.A, obs.B, obs.C
    if delta:
        T = built.spec.control_period
        r = np.diff(rec.x, axis=0) / T - rec.x[:-1] @ A.T - (rec.u[:-1] + rec.e[:-1]) @ B.T
    else:
        r = rec.x_dot - rec.x @ A.T - (rec.u + rec.e) @ B.T
    sensor = np.linalg.norm(rec.x @ C.T - rec.y, axis=1)
    ramp_y = np.linalg.norm(np.diff(rec.x, axis=0) @ C.T, axis=1) / 2.0
    ramp_u = np.abs(np.diff(rec.u[:, 0])) / 2.0

    if delta:
        return {"residual": _peak(np.linalg.norm(r, axis=1), nxt), "hold_y": _peak(sensor, ok), "hold_u": 0.0}
    return {
        "residual": _peak(np.linalg.norm(r, axis=1), ok),
        "hold_y": _peak(sensor, ok) + _peak(ramp_y, nxt),
        "hold_u": _peak(ramp_u, nxt),
    }


def ude_hold_inputs(built: Built, rec, *, leads: dict[str, float]) -> dict[str, dict[str, float]]:
    """The held signals of the sampled first-order UDE, for each name in ``leads`` over the
    judged samples and that lead [s] before the window (:func:`bound_inputs`' rule).

    The UDE's filter ``eta' = -eta/tau - w/tau^2 - v/tau``, ``q_hat = eta + w/tau``
    (:mod:`smc_mj.control.estimators.ude`; ``w = sigma``, ``v = phi + beta u``) is
    advanced exactly with ``w`` and ``v`` held over each period, while in the loop they
    ramp: the realised ``eta`` is off the continuous one by the ramps' means through the
    filter, ``|Delta sigma| / (2 tau) + |Delta phi| / 2`` at most (a first-order filter of
    unit DC gain passes no more than the peak), so ``e_hat = q_hat / beta`` by that over
    ``|beta|``. ``beta u`` is held in the plant too and has no ramp. Returns
    ``"hold_sigma"`` (half the largest ``|sigma_(k+1) - sigma_k|``), ``"hold_drift"`` (half
    the largest change of the surface's drift ``phi`` over a period) and ``"beta"``, the
    smallest ``|beta|`` over the run's states (the input gain ``e_hat`` is divided by)."""
    ref = rec.ref if rec.ref.shape[1] else np.zeros((len(rec.t), 1))  # no reference: u_m = 0
    _, phi, beta = built.controller.surface.evaluate(rec.t, rec.x, ref)
    beta = float(np.min(np.abs(np.asarray(beta, dtype=float))))
    steps = {
        "hold_sigma": np.abs(np.diff(np.asarray(rec.sigma, dtype=float).reshape(-1))),
        "hold_drift": np.abs(np.diff(np.broadcast_to(np.asarray(phi, dtype=float).reshape(-1), rec.t.shape))),
    }
    out = {}
    for name, lead in leads.items():
        _, nxt = _judged_steps(built, rec, lead)
        out[name] = {k: _peak(d, nxt) / 2.0 for k, d in steps.items()} | {"beta": beta}
    return out


def _judged_steps(built: Built, rec, lead: float) -> tuple[np.ndarray, np.ndarray]:
    """``(judged, stepped)`` sample masks: the judged samples (:func:`smc_mj.harness.metrics.
    judged_mask`) of the window extended ``lead`` [s] back, and those whose successor is
    judged too (a step ``k -> k+1`` inside)."""
    from smc_mj.harness.metrics import judged_mask

    w = built.spec.metrics.window
    w = (float(rec.t[0]), float(rec.t[-1])) if w is None else (float(w[0]) - lead, float(w[1]))
    ok = judged_mask(rec.t, rec.ref, rec.e, w, built.spec.metrics.settle)
    return ok, np.append(ok[1:], False) & ok


def _peak(v, mask) -> float:
    """The largest of ``v`` at ``mask``'s samples (``0`` for none or a non-finite one)."""
    v = v[mask[: len(v)]]
    return float(np.max(v)) if v.size and np.isfinite(v).all() else 0.0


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
        discrete_gain=(built.spec.controller.k if isinstance(built.spec.controller, DeltaSpec) else None),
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
