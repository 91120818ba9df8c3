"""The theorems' bounds several families share, and the error systems' held inputs they read
from a run: the first-order UDE's (2.47)-(2.48) (:func:`ude_bound`), the composite observers'
L1 bounds (:func:`composite_bound`), and the peaks of what enters those error systems besides
the uncertainty's derivatives (:func:`bound_inputs`, :func:`ude_hold_inputs`). ``built`` is a
built scenario (:class:`smc_mj.scenario.Built`), ``rec`` its run's record."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


def ude_bound(built, rec, *, sb: float, k: float, tau: float, source: str, needs: tuple[str, ...]):
    """(2.47)-(2.48): ``sigma' = -k sigma + s b e~`` and ``e~' = -e~/tau + e'``, with
    ``sb`` [input gain] the ``s b`` the error equation sees; the realisation's offset from
    the held sigma and drift (:func:`ude_hold_inputs`), in ``e``, over the memory of ``e~``
    for its bound and of sigma for sigma's. ``None`` where the Lyapunov argument fails
    (it needs ``1/tau > |s b|/2`` and ``k > |s b|/2``). ``needs``: the assumptions its
    derivation uses."""
    from smc_mj.control.design import ude_bounds
    from smc_mj.harness.metrics import Bound, memory_of, slowest_memory

    T = built.spec.control_period
    if not (1.0 / tau > sb / 2 and k > sb / 2):
        return None
    decay = {"e_tilde": 1.0 / tau - sb / 2, "sigma": min(1.0 / tau, k) - sb / 2}
    leads = {"e_tilde": memory_of(decay["e_tilde"]), "sigma": slowest_memory(decay)}
    found = {} if rec is None else ude_hold_inputs(built, rec, leads=leads)
    held = {q: found.get(q, {}) for q in leads}
    hold = {
        q: (h.get("hold_sigma", 0.0) / tau + h.get("hold_drift", 0.0)) / h.get("beta", 1.0) for q, h in held.items()
    }
    return Bound(
        1,
        lambda m: ude_bounds(sb, k, tau, m)[0] + hold["e_tilde"],
        lambda m: ude_bounds(sb, k, tau, m)[1] + sb * hold["sigma"] / k,
        allowance=T / tau,
        inputs={q: v for q, v in held["e_tilde"].items() if q != "beta"},
        mu=built.spec.metrics.mu,
        source=source,
        decay=decay,  # the gaps of (2.47)'s and (2.48)'s Lyapunov steps
        assumptions=_unmet(built, needs) + _beyond_sampling(T / tau, "T / tau"),
    )


@dataclass(frozen=True)
class ErrorSystem:
    """A composite observer's error system as the family's bound reads it: the observer
    ``obs``, the error matrix ``M`` and input map ``E`` of (3.58)/(4.16)/(6.66), the state
    dimension ``n``, the chain's ``G``, the design's ``J``, the stacked gains ``K``, whether
    it is delta-domain, the period ``T`` [s]."""

    obs: object
    M: np.ndarray
    E: np.ndarray
    n: int
    G: np.ndarray
    J: np.ndarray
    K: np.ndarray
    delta: bool
    T: float


@dataclass(frozen=True)
class LawBound:
    """A family's part of a composite bound: ``gains`` per bounded quantity and input
    channel (:func:`smc_mj.control.design.error_system_gains`), its ``source`` and
    ``theorem`` (the thesis' own Lyapunov chain, ``mu -> (lambda1, lambda3, tracking)``),
    and ``sigma``: sigma's bound from the gain of ``"drive"`` (``None``: ``gains["sigma"]``
    itself)."""

    gains: dict
    source: str
    theorem: Callable
    sigma: Callable | None = None


def composite_bound(built, rec, *, k: float | None, law: Callable[[ErrorSystem], LawBound]):
    """The L1 bounds of a composite observer's error system ((3.58), (4.16), (6.66)) on
    ``e~``, sigma and (with a continuous reference model) the tracking error: each the sum of
    the channels' L1 gains times their peaks (``mu`` for ``d^k e/dt^k``, :func:`bound_inputs`
    for the rest). ``k``: the reaching gain sigma decays with (``None``: none in the error
    system); ``law``: the family's gains. ``None`` without an estimate (a chain of order 0)."""
    from smc_mj.control.estimators.observers import augmented_pair, stack_gains
    from smc_mj.harness.metrics import Bound, slowest_memory

    if built.design is None:
        return None
    obs = built.controller.observer
    if obs.order == 0:
        return None  # no chain, no estimate of e: the theorems bound nothing here
    T = built.spec.control_period
    M = built.design.error_matrix
    n = obs.A.shape[0]
    _, G, E = augmented_pair(obs.A, obs.B, obs.C, obs.order)
    delta = built.model is not None and built.model[3] == "delta"
    rates = _rates(M, k, built, delta, T)
    lead = slowest_memory(rates)  # what entered before the window still acts in it
    peaks = {} if rec is None else bound_inputs(built, rec, obs, delta=delta, lead=lead)
    es = ErrorSystem(obs, M, E, n, G, built.design.L, stack_gains(obs.L, obs.K_chain), delta, T)
    part = law(es)

    def gain(name, m):
        return sum(g * (m if ch == "mu" else peaks.get(ch, 0.0)) for ch, g in part.gains[name].items())

    sigma = (lambda m: gain("sigma", m)) if part.sigma is None else (lambda m: part.sigma(gain("drive", m)))
    rate = 0.0 if delta else float(np.max(np.abs(np.linalg.eigvals(M))))
    return Bound(
        obs.order,
        lambda m: gain("e_tilde", m),
        sigma,
        allowance=T * rate,
        mu=built.spec.metrics.mu,
        source=part.source + ": the L1 gains of the error system (the theorem's chain in bound_*_theorem)",
        tracking=(lambda m: gain("tracking", m)) if "tracking" in part.gains else None,
        theorem=part.theorem,
        inputs=peaks,
        decay=rates,
        assumptions=_beyond_sampling(T * rate, "T max|eig(M)|"),
    )


def ude_tau_limit(built, field: str, direction: str, *, sb: float, eps_k=None, mu=None) -> dict | None:
    """The first-order UDE's ``tau`` up: the Lyapunov argument of (2.47)-(2.48) needs ``tau <
    2/|s b|``; in the boundary layer (``eps_k = (eps, k)``), given ``mu`` (the bound on
    ``|e'|`` measured in the scenario's run), the loop stays in the layer while the (2.48)
    bound ``|s b| mu / (k (1/tau - |s b|/2))`` is below ``eps``, i.e. ``tau < 1 / (|s b| mu
    / (k eps) + |s b|/2)``; the smaller of the two."""
    from smc_mj.control.design import ude_tau_limit as limit_of

    if field != "controller.ude.tau" or direction != "up":
        return None
    sb = abs(sb)
    limit, source = limit_of(sb), "(2.47)-(2.48): 1/tau > |s b|/2"
    if eps_k is not None and mu is not None and np.isfinite(mu) and mu > 0:
        eps, k = eps_k
        layer = 1.0 / (sb * mu / (k * eps) + sb / 2)
        if layer < limit:
            limit = layer
            source = (
                f"(2.48): the sigma bound inside the layer eps = {eps:g} (mu = {mu:.4g} measured in the scenario's run)"
            )
    return {"field": field, "direction": direction, "limit": float(limit), "source": source}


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


def _rates(M, k, built, delta: bool, T: float) -> dict[str, float]:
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


def _unmet(built, needed: tuple[str, ...]) -> tuple[str, ...]:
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


def bound_inputs(built, rec, obs, *, delta: bool = False, lead: float = 0.0) -> dict[str, float]:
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


def ude_hold_inputs(built, rec, *, leads: dict[str, float]) -> dict[str, dict[str, float]]:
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


def _judged_steps(built, rec, lead: float) -> tuple[np.ndarray, np.ndarray]:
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
