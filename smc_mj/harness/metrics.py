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
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from smc_mj.errors import ConfigError

CHECK_RE = re.compile(r"^\s*([a-z_0-9]+)\s*(<=|>=|<|>)\s*([-+0-9.eE]+)\s*$")
METRIC_NAMES = (
    "rms_sigma",
    "ub_sigma",
    "rms_tracking",
    "ub_tracking",
    "rms_e_tilde",
    "ub_e_tilde",
    "rms_x_tilde",
    "ub_x_tilde",
    "rms_u",
    "peak_u",
    "peak_u_all",
    "initial_u",
    "chattering",
    "reaching_time",
    "bound_e_tilde",
    "mu",
    "mu_measured",
    "bound_sigma",
    "margin_e_tilde",
    "margin_sigma",
    "bound_tracking",
    "margin_tracking",
    "e_jumps",
    "bound_e_tilde_theorem",
    "bound_sigma_theorem",
    "bound_tracking_theorem",
    "mismatch_residual",
    "hold_y",
    "hold_u",
    "rms_x1_error",
    "ub_x1_error",
    "rms_y_tilde",
    "rms_y_tilde_last",
    "ub_sigma_smooth",
    "ub_e_tilde_smooth",
    "sliding_condition_share",
    "quasi_sliding_band",
    "sliding_gain_margin",
    "stopping_time",
    "stopping_distance",
    "peak_lateral_offset",
    "steer_rate_limited",
    "peak_u_demand",
    "limit_fraction",
    "limit_excess",
)
# Checks that are a metric's truth value alone ("within_limits"), not "metric < value".
BOOLEAN_METRICS = ("within_bound", "within_limits")
PLANT_METRICS = ("stopping_time", "stopping_distance", "peak_lateral_offset", "steer_rate_limited")


@dataclass(frozen=True)
class MetricInfo:
    """A metric's unit and one-line description.

    ``unit`` is SI or a placeholder resolved per run by :func:`metric_units`: ``{x1}``
    (the first state's unit), ``{sigma}`` (the surface's), ``{u}`` (the input's; the
    lumped uncertainty ``e`` of ``u_n = -e_hat`` is in the input's unit too), ``{x}``
    (the state error norm's: the states' common unit, or ``mixed``), ``{y}`` (the
    outputs'), ``{y_last}`` (the last state's: in the observer runs the last output
    measures the last state), ``{mu}`` (``{u}`` per second to the bound's order).
    """

    unit: str
    description: str


METRICS: dict[str, MetricInfo] = {
    "rms_sigma": MetricInfo("{sigma}", "RMS of the sliding variable sigma over the window"),
    "ub_sigma": MetricInfo("{sigma}", "ultimate bound (max |sigma|) over the window"),
    "rms_tracking": MetricInfo("{x1}", "RMS of the tracking / model-following error"),
    "ub_tracking": MetricInfo("{x1}", "max |tracking error| over the window"),
    "rms_e_tilde": MetricInfo("{u}", "RMS of e - e_hat (true lumped uncertainty less its estimate)"),
    "ub_e_tilde": MetricInfo("{u}", "max |e - e_hat| over the window"),
    "rms_x_tilde": MetricInfo("{x}", "RMS of ||x - x_hat|| (state observer error)"),
    "ub_x_tilde": MetricInfo("{x}", "max ||x - x_hat|| over the window"),
    "rms_u": MetricInfo("{u}", "RMS of the applied input over the window"),
    "peak_u": MetricInfo("{u}", "max |u| over the window"),
    "peak_u_all": MetricInfo("{u}", "max |u| over the whole run"),
    "initial_u": MetricInfo("{u}", "|u(0)|, the input at the first sample"),
    "chattering": MetricInfo("{u}/s", "total variation of u per second over the window"),
    "reaching_time": MetricInfo("s", "first time after which |sigma| stays in the 5 % band"),
    "bound_e_tilde": MetricInfo("{u}", "the theorem's ultimate bound on |e - e_hat|"),
    "mu": MetricInfo("{mu}", "bound on the j-th derivative of e that the theorem assumes"),
    "mu_measured": MetricInfo("{mu}", "largest |d^j e/dt^j| measured in the window"),
    "bound_sigma": MetricInfo("{sigma}", "the theorem's ultimate bound on |sigma|"),
    "margin_e_tilde": MetricInfo("1", "ub_e_tilde / bound_e_tilde (below 1: inside)"),
    "margin_sigma": MetricInfo("1", "ub_sigma / bound_sigma (below 1: inside)"),
    "bound_tracking": MetricInfo(
        "{x1}", "the theorem's ultimate bound on the model-following error ((3.78); bounds |x1 - x_m1|)"
    ),
    "margin_tracking": MetricInfo("1", "ub_tracking / bound_tracking (below 1: inside)"),
    "bound_e_tilde_theorem": MetricInfo(
        "{u}",
        "the theorem's own chain's bound on |e - e_hat| "
        "(Lyapunov, Q = I; equal to bound_e_tilde where that is "
        "the theorem's)",
    ),
    "mismatch_residual": MetricInfo(
        "{x}/s",
        "largest ||x' - A x - B (u + e)|| in the window: "
        "what the matching conditions leave out, inside the "
        "composite observers' bounds",
    ),
    "hold_y": MetricInfo(
        "{y}",
        "peak of C x(t) - y_k in the judged window (the sensor's "
        "error plus half the ramp over a period): the held measurement, "
        "inside the composite observers' bounds",
    ),
    "hold_u": MetricInfo(
        "{u}", "half the largest |u_(k+1) - u_k| in the judged window: the held input, inside the model-following bound"
    ),
    "bound_sigma_theorem": MetricInfo("{sigma}", "the theorem's own chain's bound on |sigma|"),
    "bound_tracking_theorem": MetricInfo("{x1}", "the theorem's own chain's bound on the model-following error"),
    "e_jumps": MetricInfo(
        "1", "jumps of e in the window (the bounds assume e continuous: Assumptions 2.3, 3.2, 4.2, 5.1)"
    ),
    "within_bound": MetricInfo("", "both margins within 1 + the sampling allowance"),
    "rms_x1_error": MetricInfo("{x1}", "RMS of the first state less its set point"),
    "ub_x1_error": MetricInfo("{x1}", "max |first state - set point| over the window"),
    "rms_y_tilde": MetricInfo("{y}", "RMS of ||y - C x_hat|| (output estimation error)"),
    "rms_y_tilde_last": MetricInfo("{y_last}", "RMS of the last output's estimation error"),
    "sliding_condition_share": MetricInfo("1", "share of samples at which the discrete sliding condition (6.18) held"),
    "quasi_sliding_band": MetricInfo(
        "{sigma}", "largest |s_k| at which (6.18) failed: the quasi-sliding band's half-width"
    ),
    "sliding_gain_margin": MetricInfo("1", "K T / 2 (below 1: the discrete sliding condition (6.29)'s K < 2/T)"),
    "ub_sigma_smooth": MetricInfo(
        "{sigma}", "max |sigma| over the window less the settling after each jump of the reference"
    ),
    "ub_e_tilde_smooth": MetricInfo(
        "{u}", "max |e - e_hat| over the window less the settling after each jump of the reference"
    ),
    "stopping_time": MetricInfo("s", "time to stop (ABS rig: road wheel below the stop speed)"),
    "stopping_distance": MetricInfo("m", "distance covered until the stop"),
    "peak_lateral_offset": MetricInfo("m", "largest lateral offset of the vehicle"),
    "steer_rate_limited": MetricInfo("1", "share of samples at the steering rate limit"),
    "peak_u_demand": MetricInfo("{u}", "max |demanded input| (before the actuator range)"),
    "limit_fraction": MetricInfo("1", "share of samples whose demand lay outside the range"),
    "limit_excess": MetricInfo("{u}", "largest amount by which the demand passed the range"),
    "within_limits": MetricInfo("", "the demand never left the actuator range"),
}


def weighted_unit(weights, units) -> str:
    """The unit of ``w @ x`` for states in ``units``: the unit of the state with the last
    nonzero weight, with that weight when it is not 1 (``"rad/s (weight 1.46)"``: the
    sum's other terms are in that unit too when the combination is a sliding variable)."""
    w = np.asarray(weights, dtype=float).reshape(-1)
    if w.size != len(units) or not np.any(w):
        return "1"
    k = int(np.flatnonzero(w)[-1])
    return units[k] if w[k] == 1.0 else f"{units[k]} (weight {w[k]:.3g})"


def surface_weights(surface):
    """``S`` of ``sigma = S x`` (a modified surface: its base's), ``b`` of the
    model-following ``sigma = b^T x + z`` (3.9), or ``None``."""
    while surface is not None and not hasattr(surface, "s") and hasattr(surface, "base"):
        surface = surface.base
    return getattr(surface, "s", getattr(surface, "b", None))


def metric_units(view, *, sigma_weights=None, tracking_weights=None, bound_order: int | None = None) -> dict[str, str]:
    """Each metric's unit for a run on ``view`` (its ``units``/``input_units``).

    ``sigma_weights``: the surface's weights (:func:`surface_weights`); sigma's unit is
    :func:`weighted_unit` of them. ``tracking_weights``: the weights of the tracking error
    when it is a combination of the states (the SMC + EID ``S x - r``, a declared output
    row), ``None`` when it is the first state's error. ``bound_order``: j of the run's
    bound (the unit of ``mu``).
    """
    units = tuple(getattr(view, "units", ()) or ()) or ("1",) * len(view.names)
    u = (tuple(getattr(view, "input_units", ()) or ()) or ("1",))[0]
    sigma = "1" if sigma_weights is None else weighted_unit(sigma_weights, units)
    x1 = units[0] if tracking_weights is None else weighted_unit(tracking_weights, units)
    common = units[0] if len(set(units)) == 1 else "mixed"
    mu = {None: f"{u}/s^j", 0: u, 1: f"{u}/s"}.get(bound_order, f"{u}/s^{bound_order}")
    subs = {
        "{x1}": units[0],
        "{sigma}": sigma,
        "{u}": u,
        "{x}": common,
        "{y}": units[0],
        "{y_last}": units[-1],
        "{mu}": mu,
    }
    out = {}
    for name, info in METRICS.items():
        unit = info.unit
        for k, v in subs.items():
            unit = unit.replace(k, v)
        out[name] = unit
    out["rms_tracking"] = out["ub_tracking"] = x1
    return out


def applicable(metrics: dict) -> dict:
    """The metrics that apply to a run: those with a finite number or a truth value (the
    others, NaN or None, are omitted from metrics.json, the console and the report)."""
    out = {}
    for k, v in metrics.items():
        if isinstance(v, bool) or (v is not None and np.isfinite(float(v))):
            out[k] = v
    return out


def label(name: str, unit: str) -> str:
    """A quantity's name with its unit in brackets, for axes and table heads
    (``"angle [rad]"``; ``[-]`` for a ratio)."""
    return f"{name} [{'-' if unit in ('', '1') else unit}]"


def with_unit(value, unit: str) -> str:
    """``value`` with its unit for display (``"0.0123 rad"``; no unit for ``1`` or "")."""
    text = f"{value:.4g}" if not isinstance(value, bool) else str(value)
    return text if unit in ("", "1") else f"{text} {unit}"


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
        realised under ZOH lags by a fraction of a sample; measured: 1.7 % at
        T/tau = 0.1, 0.27 % at 0.02), ``T max|eig(M)|`` for the composite observers.
      mu: the scenario's declared bound on ``|d^j e/dt^j|`` (``None``: measured).
      source: the thesis' equations.
      theorem: ``mu -> (e_tilde, sigma, tracking)`` the theorem's own chain gives where
        it is looser than the bounds above (the composite observers' Lyapunov step with
        ``Q = I`` of (3.67)/(4.49)/(6.71) and ``|row| ||w||`` of (3.74)/(4.61)), for the
        record (``bound_*_theorem``); ``None``: the bounds above are the theorem's.
      inputs: the peaks of the error system's other inputs that the bounds above include
        (:func:`smc_mj.scenario.bound_inputs`: ``"residual"``, ``"hold_y"``, ``"hold_u"``;
        empty: the theorem's setting, none counted).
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


def _margin(peak: float, bound: float) -> float:
    """``peak / bound``; a zero bound (mu = 0) is left by any nonzero peak."""
    if bound > 0:
        return peak / bound
    return 0.0 if peak == 0 else float("inf")


def _rms(v) -> float:
    v = np.asarray(v, dtype=float)
    v = v[np.isfinite(v)] if v.ndim == 1 else v
    return float(np.sqrt(np.mean(v**2))) if v.size else float("nan")


def _ub(v) -> float:
    v = np.abs(np.asarray(v, dtype=float))
    return float(np.nanmax(v)) if v.size and np.isfinite(v).any() else float("nan")


def window_mask(t, window=None):
    """Samples in ``[t0, t1]`` (default: the second half of the run)."""
    t = np.asarray(t)
    t0, t1 = window if window is not None else (t[-1] / 2, t[-1])
    return (t >= t0) & (t <= t1 + 1e-12)


def reaching_time(t, sigma, band: float | None = None) -> float:
    """First time after which |sigma| stays below ``band``."""
    s = np.abs(np.asarray(sigma, dtype=float))
    if not np.isfinite(s).any():
        return float("nan")
    band = max(0.05 * np.nanmax(s), 1e-9) if band is None else band
    outside = np.nonzero(~(s <= band))[0]
    if outside.size == 0:
        return float(t[0])
    k = outside[-1] + 1
    return float(t[k]) if k < len(t) else float("nan")


def limit_metrics(u_demand, lo, hi) -> dict:
    """Whether the demanded input stayed inside the actuator's range, over the whole run.

    Args:
      u_demand: the controller's demand before its limits ``(N, m)``.
      lo, hi: the range at each sample ``(N, m)`` (``+-inf`` where a side is free).

    Returns ``peak_u_demand`` (max ``|u_d|``), ``limit_fraction`` (share of samples at
    which some input's demand lay outside the range, i.e. the applied input sat at the
    limit under hardware actuators), ``limit_excess`` (the largest amount by which a
    demand passed its range, in command units, 0 inside) and ``within_limits``
    (``limit_fraction == 0``). A demand within 1e-9 of the limit (relative) counts as
    inside.
    """
    ud = np.asarray(u_demand, dtype=float).reshape(len(u_demand), -1)
    lo = np.broadcast_to(np.asarray(lo, dtype=float), ud.shape)
    hi = np.broadcast_to(np.asarray(hi, dtype=float), ud.shape)
    with np.errstate(invalid="ignore"):
        over = np.maximum(np.where(np.isfinite(hi), ud - hi, -np.inf), np.where(np.isfinite(lo), lo - ud, -np.inf))
    scale = np.maximum(
        1.0, np.maximum(np.where(np.isfinite(lo), np.abs(lo), 0.0), np.where(np.isfinite(hi), np.abs(hi), 0.0))
    )
    outside = (over > 1e-9 * scale).any(axis=1)
    frac = float(outside.mean())
    return {
        "peak_u_demand": _ub(ud),
        "limit_fraction": frac,
        "limit_excess": float(max(0.0, np.max(over))),
        "within_limits": frac == 0.0,
    }


#: a sample step counts as a jump above this many times the median of the steps around it
JUMP_FACTOR = 10.0
JUMP_WINDOW = 5  # steps on each side


def away_from_jumps(t, ref, settle: float) -> np.ndarray:
    """Mask of the samples not within ``settle`` [s] after a jump of ``ref (N, q)``'s
    first column: a step larger than :data:`JUMP_FACTOR` times the median of the
    :data:`JUMP_WINDOW` steps on either side (a square wave's switch, a sawtooth's return,
    even when spread over two samples; a fast but smooth stretch moves its neighbours as
    much and is none)."""
    ref = np.asarray(ref, dtype=float).reshape(len(t), -1)
    if ref.shape[1] == 0 or len(t) < 2:
        return np.ones(len(t), bool)
    step = np.abs(np.diff(ref[:, 0]))
    w = JUMP_WINDOW
    padded = np.pad(step, w, mode="edge")
    around = np.lib.stride_tricks.sliding_window_view(padded, 2 * w + 1)
    tiny = 1e-12 * max(float(np.max(np.abs(ref[:, 0]))), 1.0)
    # a jump's step exceeds the neighbours' median, so their least: the medians (a sort
    # each) only where that holds, most steps of a smooth signal ruled out by a minimum
    n = len(step)
    least = padded[:n].copy()
    for o in range(1, 2 * w + 1):
        if o != w:
            np.minimum(least, padded[o : o + n], out=least)
    maybe = np.flatnonzero(step > JUMP_FACTOR * least + tiny)
    local = np.median(np.delete(around[maybe], w, axis=1), axis=1)  # the neighbours, not the step
    t = np.asarray(t, dtype=float)
    starts = t[maybe[step[maybe] > JUMP_FACTOR * local + tiny] + 1]
    # each jump drops [t_j, t_j + settle): mark the span's ends and sum (no loop over jumps)
    edges = np.zeros(len(t) + 1, int)
    np.add.at(edges, np.searchsorted(t, starts, side="left"), 1)
    np.add.at(edges, np.searchsorted(t, starts + settle, side="left"), -1)
    return np.cumsum(edges[:-1]) == 0


def judged_mask(t, ref, e, window, settle: float) -> np.ndarray:
    """The samples a run's bounds are judged on: in the window and at least ``settle``
    [s] after every jump of the reference and of the lumped uncertainty ``e`` itself
    (:func:`away_from_jumps`): the theorems assume ``e`` continuous with a bounded
    derivative, which a jump is not (what a jump leaves decays with the error system)."""
    e = np.asarray(e, dtype=float).reshape(len(t), -1)
    return window_mask(t, window) & away_from_jumps(t, ref, settle) & away_from_jumps(t, e, settle)


def discrete_sliding(sigma, period: float, mask) -> tuple[float, float]:
    """``(share, band)`` of the discrete sliding condition (6.18) over the samples of
    ``mask`` (each needs its successor): the share of them where ``-2 s_k^2 / T <
    s_k delta s_k < 0`` held (``delta s_k = (s_(k+1) - s_k) / T``), and the largest
    ``|s_k|`` where it failed (0 when it never did)."""
    from smc_mj.control.delta import sliding_condition

    s = np.asarray(sigma, dtype=float).reshape(-1)
    k = np.flatnonzero(np.asarray(mask, bool)[:-1])
    if k.size == 0:
        return float("nan"), float("nan")
    held = sliding_condition(s, period)[k]
    band = float(np.max(np.abs(s[k][~held]))) if (~held).any() else 0.0
    return float(held.mean()), band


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
        "rms_sigma": _rms(record.sigma[m]),
        "ub_sigma": _ub(record.sigma[m]),
        "rms_tracking": _rms(tracking[m]) if tracking is not None else float("nan"),
        "ub_tracking": _ub(tracking[m]) if tracking is not None else float("nan"),
        "rms_e_tilde": _rms(e_tilde[m]),
        "ub_e_tilde": _ub(e_tilde[m]),
        "rms_x_tilde": _rms(x_tilde[m]),
        "ub_x_tilde": _ub(x_tilde[m]),
        "rms_u": _rms(u[m]),
        "peak_u": _ub(u[m]),
        "peak_u_all": _ub(u),
        "initial_u": float(abs(u[0])),
        "chattering": float(np.sum(np.abs(np.diff(u[m])))) / span,
        "reaching_time": reaching_time(t, record.sigma),
        "bound_e_tilde": float("nan"),
        "mu": float("nan"),
        "within_bound": None,
        "rms_x1_error": _rms(record.x[m, 0] - x1_reference),
        "ub_x1_error": _ub(record.x[m, 0] - x1_reference),
        "rms_y_tilde": _rms(np.linalg.norm(y_tilde[m], axis=1)) if y_tilde is not None else float("nan"),
        "rms_y_tilde_last": _rms(y_tilde[m, -1]) if y_tilde is not None else float("nan"),
    }
    smooth = m & away_from_jumps(t, record.ref, settle)
    out["sliding_condition_share"] = out["quasi_sliding_band"] = float("nan")
    out["sliding_gain_margin"] = float("nan")
    if discrete_gain is not None:  # a reference jump moves s by itself: left out
        share, band = discrete_sliding(record.sigma, dt, smooth)
        out.update(
            sliding_condition_share=share, quasi_sliding_band=band, sliding_gain_margin=float(discrete_gain) * dt / 2.0
        )
    out["ub_sigma_smooth"] = _ub(record.sigma[smooth]) if smooth.any() else float("nan")
    out["ub_e_tilde_smooth"] = _ub(e_tilde[smooth]) if smooth.any() else float("nan")
    out.update({k: float("nan") for k in PLANT_METRICS})
    out.update(plant_metrics or {})
    out.update(
        mu_measured=float("nan"),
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
    )
    if bound is not None:
        j = bound.order
        e = record.e[:, 0]
        # mu is the bound of e's j-th derivative where it has one: differences that span a
        # jump of the reference (settle after it) or of e itself (a sawtooth's return) are
        # left out, since a jump has no bounded derivative and no filter order lowers it
        e_smooth = away_from_jumps(t, e.reshape(-1, 1), (JUMP_WINDOW - 0.5) * dt)  # e's own
        out["e_jumps"] = int(np.count_nonzero(np.diff((m & ~e_smooth).astype(int)) == 1))
        ok = smooth & e_smooth
        span = np.lib.stride_tricks.sliding_window_view(ok, j + 1).all(axis=1) if e.size > j else np.zeros(0, bool)
        deriv = np.diff(e, n=j)[span] / dt**j if span.any() else np.array([np.nan])
        measured = float(np.nanmax(np.abs(deriv)))
        mu = measured if bound.mu is None else float(bound.mu)
        b = float(bound.e_tilde(mu))
        judged = judged_mask(t, record.ref, e, window, settle)
        peaks = {
            "e_tilde": _ub(e_tilde[judged]),
            "sigma": _ub(record.sigma[judged]),
            "tracking": _ub(tracking[judged]) if tracking is not None else float("nan"),
        }
        out.update(
            mu=mu,
            mu_measured=measured,
            bound_e_tilde=b,
            mismatch_residual=bound.inputs.get("residual", float("nan")),
            hold_y=bound.inputs.get("hold_y", float("nan")),
            hold_u=bound.inputs.get("hold_u", float("nan")),
            margin_e_tilde=_margin(peaks["e_tilde"], b),
        )
        inside = out["margin_e_tilde"] <= 1.0 + bound.allowance
        if bound.sigma is not None:
            bs = float(bound.sigma(mu))
            out.update(bound_sigma=bs, margin_sigma=_margin(peaks["sigma"], bs))
            inside = inside and out["margin_sigma"] <= 1.0 + bound.allowance
        if bound.tracking is not None and np.isfinite(peaks["tracking"]):
            bt = float(bound.tracking(mu))
            out.update(bound_tracking=bt, margin_tracking=_margin(peaks["tracking"], bt))
            inside = inside and out["margin_tracking"] <= 1.0 + bound.allowance
        out["within_bound"] = bool(inside)
        own = bound.theorem(mu) if bound.theorem is not None else (b, out["bound_sigma"], out["bound_tracking"])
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
