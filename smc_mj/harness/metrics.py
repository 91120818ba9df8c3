"""Metrics of one run, from its record (numpy only).

Over the metric window (default: the second half of the run):

* ``rms_sigma``, ``ub_sigma`` - RMS and ultimate bound (max of |.|) of sigma;
* ``rms_tracking``, ``ub_tracking`` - of the tracking / model-following error
  (the first state against the reference model, or the surface reference);
* ``rms_e_tilde``, ``ub_e_tilde`` - of ``e - e_hat`` (true lumped uncertainty from
  MuJoCo against the estimate);
* ``rms_x_tilde``, ``ub_x_tilde`` - of ``||x - x_hat||`` (observer runs);
* ``rms_u``, ``peak_u`` over the window, ``initial_u`` = ``|u(0)|``,
  ``peak_u_all`` over the whole run;
* ``chattering`` - total variation of u per second over the window;
* ``reaching_time`` - first time |sigma| enters and stays below ``band``
  (default 5 % of the peak |sigma|, at least 1e-9);
* ``ub_sigma_smooth``, ``ub_e_tilde_smooth`` - the ultimate bounds over the window
  less ``settle`` seconds after each jump of the reference (a square wave's switch): a
  jump of ``e`` passes into ``e - e_hat`` whatever the filter's order, so only these
  show what the order changes (Fig. 3.5); equal to ``ub_*`` when the reference has no
  jump;
* ``sliding_condition_share``, ``quasi_sliding_band`` - delta-domain runs (ch. 6): the
  share of window samples (less ``settle`` after each reference jump) at which the
  discrete sliding condition (6.18)/(6.29) ``-2 s_k^2 / T < s_k delta s_k < 0`` held,
  and the width of the quasi-sliding band it leaves: the largest ``|s_k|`` at which it
  failed (outside that band it held at every sample); ``K T / 2`` (``sliding_gain_margin``,
  below 1: (6.29)'s ``K < 2/T``);
* ``rms_x1_error``, ``ub_x1_error`` - of the first state less its set point (the slip
  error of the ABS tables, the side slip of the steering tables);
* ``rms_y_tilde`` - of the output estimation error ``y - C x_hat`` (all outputs);
  ``rms_y_tilde_last`` - of its last output alone (the measured state of the vehicle's
  ``[a_y, yaw rate]``, whose error Fig. 5.4b shows);
* plant results (``stopping_time``, ``stopping_distance``, ``peak_lateral_offset``),
  NaN for plants that have none;
* ``bound_e_tilde``, ``bound_sigma`` - the theoretical ultimate bounds on ``e - e_hat``
  and on sigma (:class:`Bound`: (2.47)-(2.48), (3.67)-(3.74), (4.49)-(4.61)) with ``mu``,
  the bound on the j-th derivative of e that the theorem assumes: the scenario's
  declared ``metrics.mu`` or, by default, the largest ``|d^j e / dt^j|`` measured in
  the window away from the jumps of the reference and of ``e`` itself (``mu_measured``;
  a jump has no bounded derivative; ``e_jumps`` counts them in the window: the theorems
  assume ``e`` continuous, so a run with jumps (a sawtooth disturbance) may leave its
  bound without contradicting it); ``margin_e_tilde = ub_e_tilde / bound_e_tilde`` and
  ``margin_sigma = ub_sigma / bound_sigma`` (below 1: inside), the peaks taken over the
  judged samples (:func:`judged_mask`: at least ``settle`` after every jump of the
  reference and of ``e``); ``within_bound`` - every margin at most ``1 + allowance``,
  the excess a sampled realisation of a continuous-time bound shows (O(T/tau), see
  :class:`Bound`); ``bound_tracking``, ``margin_tracking`` - the observer-controller's
  model-following error bound from (3.78); ``bound_*_theorem`` - the theorem's own
  Lyapunov chain where the bounds above are the composite observers' L1 gains
  (:func:`smc_mj.control.design.error_system_gains`); ``mismatch_residual``, ``hold_y``,
  ``hold_u`` - the peaks of the error system's other inputs that those include
  (:func:`smc_mj.scenario.bound_inputs`). NaN/None when no bound applies.

What each metric is, its unit and its label are :mod:`smc_mj.harness.metric_info`; those
names stay importable from here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from smc_mj.errors import ConfigError
from smc_mj.harness.measures import (  # noqa: F401
    JUMP_FACTOR,
    JUMP_WINDOW,
    away_from_jumps,
    discrete_sliding,
    judged_mask,
    limit_metrics,
    peak_margin,
    reaching_time,
    rms,
    ultimate_bound,
    window_mask,
)
from smc_mj.harness.metric_info import (  # noqa: F401
    BOOLEAN_METRICS,
    BOUND_CHAIN_METRICS,
    BOUND_METRICS,
    BOUND_NUMBERS,
    CHECK_RE,
    EID_METRICS,
    METRIC_NAMES,
    METRICS,
    PLANT_METRICS,
    MetricInfo,
    applicable,
    label,
    metric_units,
    surface_weights,
    weighted_unit,
    with_unit,
)


@dataclass(frozen=True)
class Bound:
    """A theorem's ultimate bounds for one run.

    Attributes:
      order: j, the derivative of e that the theorem bounds by ``mu`` (Assumption 2.3).
      e_tilde: ``mu -> bound on |e - e_hat|`` (or on the composite error norm, which
        bounds it: (3.67)-(3.69), (4.49)).
      sigma: ``mu -> bound on |sigma|`` ((2.48), (3.74), (4.61)) or ``None``.
      tracking: ``mu -> bound on ||x - x_m||`` ((3.78), which bounds the first state's
        model-following error) or ``None``.
      allowance: relative excess allowed over a bound proved for the continuous-time
        loop, because the loop is sampled: ``T / tau`` for the UDE (ẽ' = -ẽ/tau + e'
        realised under ZOH lags by a fraction of a sample; measured on a sine: 1.7 % at
        T/tau = 0.1, 0.27 % at 0.02; a ramp of e, lagged by about tau + 2 T, leaves it:
        docs/concepts.md), ``T max|eig(M)|`` for the composite observers.
      mu: the scenario's declared bound on ``|d^j e/dt^j|`` (``None``: measured).
      source: the thesis' equations.
      theorem: ``mu -> (e_tilde, sigma, tracking)`` the theorem's own chain gives where
        it is looser than the bounds above (the composite observers' Lyapunov step with
        ``Q = I`` of (3.67)/(4.49)/(6.71) and ``|row| ||w||`` of (3.74)/(4.61)), for the
        record (``bound_*_theorem``); ``None``: the bounds above are the theorem's.
      inputs: the peaks of the error system's other inputs that the bounds above include
        (:func:`smc_mj.scenario.bound_inputs`: ``"residual"``, ``"hold_y"``, ``"hold_u"``;
        empty: the theorem's setting, none counted).
      decay: [1/s] per bounded error (``"e_tilde"``, ``"sigma"``, ``"tracking"``) the
        slowest decay rate of the part of the error system it depends on (``1/tau -
        |sb|/2`` for (2.47)'s e~, with ``k - |sb|/2`` for (2.48)'s sigma; a composite
        error matrix's ``-max Re eig``, with ``-k`` for sigma^ and ``A_m``'s for the
        tracking error), for the transient before an ultimate bound applies
        (:mod:`smc_mj.harness.verdicts`); a missing entry: not known.
      assumptions: the theorem's assumptions the scenario does not meet, one line each
        (the bound is then *not applicable*).
    """

    order: int
    e_tilde: Callable[[float], float]
    sigma: Callable[[float], float] | None = None
    allowance: float = 0.0
    tracking: Callable[[float], float] | None = None
    mu: float | None = None
    source: str = ""
    theorem: Callable[[float], tuple[float, float | None, float | None]] | None = None
    inputs: dict = field(default_factory=dict)
    decay: dict = field(default_factory=dict)
    assumptions: tuple[str, ...] = ()

    def memory(self) -> float:
        """[s] the stretch before the window whose inputs still act inside it on the slowest
        of the bounded errors (:func:`memory_of` of the smallest :attr:`decay` rate): a
        sigma decaying at 4.5/s still carries, 1 s into the window, the e~ that ``mu``
        bounded before it. ``0`` when no rate is known."""
        return slowest_memory(self.decay)


#: time constants of an error system's slowest mode before the window over which a
#: bound's inputs are measured: what entered then still acts inside the window (e^-5)
MEMORY = 5.0


def memory_of(rate: float) -> float:
    """[s] the stretch before the window that still acts inside it, at decay ``rate`` [1/s]."""
    return MEMORY / rate if np.isfinite(rate) and rate > 0 else 0.0


def slowest_memory(decay: dict) -> float:
    """[s] :func:`memory_of` the slowest of the decay rates ``decay`` (name -> [1/s]); ``0``
    when none is known."""
    rates = [r for r in decay.values() if np.isfinite(r) and r > 0]
    return memory_of(min(rates)) if rates else 0.0


def compute(
    record,
    *,
    window=None,
    tracking=None,
    bound=None,
    x1_reference: float = 0.0,
    y_tilde=None,
    plant_metrics: dict | None = None,
    limits=None,
    settle: float = 0.05,
    discrete_gain: float | None = None,
) -> dict:
    """Metrics of a :class:`~smc_mj.harness.runner.Record`.

    Args:
      window: ``(t0, t1)`` [s].
      tracking: tracking error per sample ``(N,)`` (or ``None``).
      bound: the run's theoretical bounds (:class:`Bound`) or ``None``.
      x1_reference: set point of the first state.
      y_tilde: output estimation error per sample ``(N, p)`` (or ``None``).
      plant_metrics: the plant's own results (:data:`PLANT_METRICS`).
      limits: the actuators' hardware range per sample ``(lo, hi)``, each ``(N, m)``,
        or ``None`` (no range: the limit metrics are omitted).
      settle: [s] left out after each jump of the reference for the ``*_smooth`` bounds.
      discrete_gain: the reaching gain ``K`` of a delta-domain law (ch. 6): the discrete
        sliding condition's metrics are computed (``None``: they do not apply).
    """
    t = record.t
    m = window_mask(t, window)
    if not m.any():
        raise ConfigError(
            f"metrics.window: [{window[0]:g}, {window[1]:g}] s holds no sample of "
            f"the run ({t[0]:g}..{t[-1]:g} s); choose a window inside the run"
        )
    u = record.u[:, 0]
    e_tilde = record.e[:, 0] - record.e_hat
    x_tilde = np.linalg.norm(record.x - record.x_hat, axis=1)
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    span = max(float(t[m][-1] - t[m][0]), dt) if m.any() else dt
    out = {
        "rms_sigma": rms(record.sigma[m]),
        "ub_sigma": ultimate_bound(record.sigma[m]),
        "rms_tracking": rms(tracking[m]) if tracking is not None else float("nan"),
        "ub_tracking": ultimate_bound(tracking[m]) if tracking is not None else float("nan"),
        "rms_e_tilde": rms(e_tilde[m]),
        "ub_e_tilde": ultimate_bound(e_tilde[m]),
        "rms_x_tilde": rms(x_tilde[m]),
        "ub_x_tilde": ultimate_bound(x_tilde[m]),
        "rms_u": rms(u[m]),
        "peak_u": ultimate_bound(u[m]),
        "peak_u_all": ultimate_bound(u),
        "initial_u": float(abs(u[0])),
        "chattering": float(np.sum(np.abs(np.diff(u[m])))) / span,
        "reaching_time": reaching_time(t, record.sigma),
        "bound_e_tilde": float("nan"),
        "mu": float("nan"),
        "within_bound": None,
        "rms_x1_error": rms(record.x[m, 0] - x1_reference),
        "ub_x1_error": ultimate_bound(record.x[m, 0] - x1_reference),
        "rms_y_tilde": rms(np.linalg.norm(y_tilde[m], axis=1)) if y_tilde is not None else float("nan"),
        "rms_y_tilde_last": rms(y_tilde[m, -1]) if y_tilde is not None else float("nan"),
    }
    smooth = m & away_from_jumps(t, record.ref, settle)
    out["sliding_condition_share"] = out["quasi_sliding_band"] = float("nan")
    out["sliding_gain_margin"] = float("nan")
    if discrete_gain is not None:  # a reference jump moves s by itself: left out
        share, band = discrete_sliding(record.sigma, dt, smooth)
        out.update(
            sliding_condition_share=share, quasi_sliding_band=band, sliding_gain_margin=float(discrete_gain) * dt / 2.0
        )
    out["ub_sigma_smooth"] = ultimate_bound(record.sigma[smooth]) if smooth.any() else float("nan")
    out["ub_e_tilde_smooth"] = ultimate_bound(e_tilde[smooth]) if smooth.any() else float("nan")
    out.update({k: float("nan") for k in PLANT_METRICS})
    out.update(plant_metrics or {})
    out.update(
        mu_measured=float("nan"),
        mu_long=float("nan"),
        bound_sigma=float("nan"),
        margin_e_tilde=float("nan"),
        margin_sigma=float("nan"),
        bound_tracking=float("nan"),
        margin_tracking=float("nan"),
        e_jumps=float("nan"),
        bound_e_tilde_theorem=float("nan"),
        bound_sigma_theorem=float("nan"),
        bound_tracking_theorem=float("nan"),
        mismatch_residual=float("nan"),
        hold_y=float("nan"),
        hold_u=float("nan"),
        hold_sigma=float("nan"),
        hold_drift=float("nan"),
    )
    if bound is not None:
        j = bound.order
        e = record.e[:, 0]
        # mu is the bound of e's j-th derivative where it has one: differences that span a
        # jump of the reference (settle after it) or of e itself (a sawtooth's return) are
        # left out, since a jump has no bounded derivative and no filter order lowers it
        e_smooth = away_from_jumps(t, e.reshape(-1, 1), (JUMP_WINDOW - 0.5) * dt)  # e's own
        out["e_jumps"] = int(np.count_nonzero(np.diff((m & ~e_smooth).astype(int)) == 1))
        # ... over the window and the memory before it (:func:`memory_of`) of the error
        # it bounds: e~'s for e~'s bound, the slowest (sigma's, the tracking error's,
        # whose transients outlast e~'s) for theirs
        w0, w1 = (float(t[0]), float(t[-1])) if window is None else (float(window[0]), float(window[1]))
        smooth_e = away_from_jumps(t, record.ref, settle) & e_smooth

        def measured_over(lead: float) -> float:
            ok = window_mask(t, (w0 - lead, w1)) & smooth_e
            span = np.lib.stride_tricks.sliding_window_view(ok, j + 1).all(axis=1) if e.size > j else ok[:0]
            deriv = np.diff(e, n=j)[span] / dt**j if span.any() else np.array([np.nan])
            return float(np.nanmax(np.abs(deriv)))

        measured = measured_over(memory_of(bound.decay.get("e_tilde", np.inf)))
        measured_long = max(measured_over(bound.memory()), measured)
        mu = measured if bound.mu is None else float(bound.mu)
        mu_long = measured_long if bound.mu is None else float(bound.mu)
        b = float(bound.e_tilde(mu))
        judged = judged_mask(t, record.ref, e, window, settle)
        peaks = {
            "e_tilde": ultimate_bound(e_tilde[judged]),
            "sigma": ultimate_bound(record.sigma[judged]),
            "tracking": ultimate_bound(tracking[judged]) if tracking is not None else float("nan"),
        }
        out.update(
            mu=mu,
            mu_measured=measured,
            mu_long=mu_long,
            bound_e_tilde=b,
            mismatch_residual=bound.inputs.get("residual", float("nan")),
            hold_y=bound.inputs.get("hold_y", float("nan")),
            hold_u=bound.inputs.get("hold_u", float("nan")),
            hold_sigma=bound.inputs.get("hold_sigma", float("nan")),
            hold_drift=bound.inputs.get("hold_drift", float("nan")),
            margin_e_tilde=peak_margin(peaks["e_tilde"], b),
        )
        inside = out["margin_e_tilde"] <= 1.0 + bound.allowance
        if bound.sigma is not None:
            bs = float(bound.sigma(mu_long))
            out.update(bound_sigma=bs, margin_sigma=peak_margin(peaks["sigma"], bs))
            inside = inside and out["margin_sigma"] <= 1.0 + bound.allowance
        if bound.tracking is not None and np.isfinite(peaks["tracking"]):
            bt = float(bound.tracking(mu_long))
            out.update(bound_tracking=bt, margin_tracking=peak_margin(peaks["tracking"], bt))
            inside = inside and out["margin_tracking"] <= 1.0 + bound.allowance
        out["within_bound"] = bool(inside)
        own = (
            (bound.theorem(mu)[0], *bound.theorem(mu_long)[1:])
            if bound.theorem is not None
            else (b, out["bound_sigma"], out["bound_tracking"])
        )
        for key, v in zip(("e_tilde", "sigma", "tracking"), own, strict=True):
            if v is not None and np.isfinite(out[f"bound_{key}"]):
                out[f"bound_{key}_theorem"] = float(v)
    if limits is not None:
        out.update(limit_metrics(record.u_demand, *limits))
    return out


def check_error(check: str) -> str | None:
    """Why ``check`` is not a valid check (``"metric < value"`` with ``<``, ``<=``, ``>``,
    ``>=``, or a truth-valued metric alone), naming the valid forms; ``None`` when it is."""
    if check.strip() in BOOLEAN_METRICS:
        return None
    m = CHECK_RE.match(check)
    if not m:
        return f"check {check!r}: write 'metric < value' (<, <=, >, >=) or one of {', '.join(BOOLEAN_METRICS)}"
    if m.group(1) not in METRIC_NAMES:
        return f"check {check!r}: unknown metric {m.group(1)!r}; valid: {', '.join(METRIC_NAMES)}"
    return None


def evaluate_checks(metrics: dict, checks) -> list[tuple[str, bool, float]]:
    """``(check, passed, value)`` for checks like ``"rms_sigma < 5e-4"`` or a truth-valued
    metric alone (``"within_limits"``: passes when true; absent, it fails)."""
    ops = {"<": np.less, "<=": np.less_equal, ">": np.greater, ">=": np.greater_equal}
    out = []
    for c in checks:
        if c.strip() in BOOLEAN_METRICS:
            v = metrics.get(c.strip())
            out.append((c, v is True, float("nan") if v is None else float(v)))
            continue
        name, op, val = CHECK_RE.match(c).groups()
        v = metrics[name]
        out.append((c, bool(np.isfinite(v) and ops[op](v, float(val))), v))
    return out
