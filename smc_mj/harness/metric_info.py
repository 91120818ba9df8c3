"""What each metric is: its name, meaning and unit (:class:`MetricInfo`), the units of a
scenario's run from its view and surface, and the labels and formatting that carry them."""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

CHECK_RE = re.compile(r"^\s*([a-z_0-9]+)\s*(<=|>=|<|>)\s*([-+0-9.eE]+)\s*$")
#: a theorem bound's own chain and the error system's other inputs it counts
#: (:class:`smc_mj.harness.metrics.Bound`: ``theorem``, ``inputs``)
BOUND_CHAIN_METRICS = (
    "bound_e_tilde_theorem",
    "bound_sigma_theorem",
    "bound_tracking_theorem",
    "mismatch_residual",
    "hold_y",
    "hold_u",
    "hold_sigma",
    "hold_drift",
)
#: the metrics of a run's theorem bound (:class:`smc_mj.harness.metrics.Bound`): for an EID/DO
#: run measured against the estimator's own truth (:func:`smc_mj.scenario.judge.estimator_truth`)
BOUND_NUMBERS = (
    "bound_e_tilde",
    "mu",
    "mu_measured",
    "mu_long",
    "bound_sigma",
    "margin_e_tilde",
    "margin_sigma",
    "bound_tracking",
    "margin_tracking",
    "e_jumps",
    *BOUND_CHAIN_METRICS,
)
BOUND_METRICS = (*BOUND_NUMBERS, "within_bound")
#: the metrics against the equivalent input disturbance ``d_e`` and the nominal plant's
#: state ``x_e`` under it (EID/DO runs; NaN for the others)
EID_METRICS = ("rms_e_tilde_eid", "ub_e_tilde_eid", "rms_x_tilde_eid", "ub_x_tilde_eid", "eid_residual")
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
    *BOUND_NUMBERS,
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
    *EID_METRICS,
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
    "rms_e_tilde": MetricInfo(
        "{u}", "RMS of e - e_hat, e = B+(x' - A x - B u) from MuJoCo (for an EID/DO run: the matched projection)"
    ),
    "ub_e_tilde": MetricInfo("{u}", "max |e - e_hat| over the window (for an EID/DO run: the matched projection)"),
    "rms_e_tilde_eid": MetricInfo(
        "{u}", "RMS of d_e - d_e_hat: the equivalent input disturbance from physics less the EID/DO's estimate"
    ),
    "ub_e_tilde_eid": MetricInfo("{u}", "max |d_e - d_e_hat| over the window (EID/DO runs)"),
    "rms_x_tilde_eid": MetricInfo(
        "{x}", "RMS of ||x_e - x_hat||: the nominal plant's state under u + d_e less the observer's (EID/DO runs)"
    ),
    "ub_x_tilde_eid": MetricInfo("{x}", "max ||x_e - x_hat|| over the window (EID/DO runs)"),
    "eid_residual": MetricInfo(
        "1",
        "the nominal plant driven by u + d_e replayed against the real plant's output: "
        "largest RMS error / RMS output over the window (0: d_e is exact)",
    ),
    "rms_x_tilde": MetricInfo("{x}", "RMS of ||x - x_hat|| (state observer error)"),
    "ub_x_tilde": MetricInfo("{x}", "max ||x - x_hat|| over the window"),
    "rms_u": MetricInfo("{u}", "RMS of the applied input over the window"),
    "peak_u": MetricInfo("{u}", "max |u| over the window"),
    "peak_u_all": MetricInfo("{u}", "max |u| over the whole run"),
    "initial_u": MetricInfo("{u}", "|u(0)|, the input at the first sample"),
    "chattering": MetricInfo("{u}/s", "total variation of u per second over the window"),
    "reaching_time": MetricInfo("s", "first time after which |sigma| stays in the 5 % band"),
    "bound_e_tilde": MetricInfo("{u}", "the theorem's ultimate bound on |e - e_hat| (EID/DO runs: on |d_e - d_e_hat|)"),
    "mu": MetricInfo("{mu}", "bound on the j-th derivative of e that the theorem assumes"),
    "mu_measured": MetricInfo("{mu}", "largest |d^j e/dt^j| measured in the window and e~'s memory before it"),
    "mu_long": MetricInfo(
        "{mu}",
        "the mu of the sigma and tracking bounds: measured over the window and the slowest bounded "
        "error's memory before it (its transient outlasts e~'s), or the declared mu",
    ),
    "bound_sigma": MetricInfo("{sigma}", "the theorem's ultimate bound on |sigma|"),
    "margin_e_tilde": MetricInfo("1", "ub_e_tilde / bound_e_tilde (EID/DO runs: ub_e_tilde_eid; below 1: inside)"),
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
    "hold_sigma": MetricInfo(
        "{sigma}",
        "half the largest |sigma_(k+1) - sigma_k| in the judged window: the sliding variable the sampled "
        "UDE holds over a period, inside (2.47)-(2.48)",
    ),
    "hold_drift": MetricInfo(
        "{sigma}/s",
        "half the largest change over a period of the surface's drift phi (sigma' = phi + beta u + q): "
        "what the sampled UDE holds besides sigma, inside (2.47)-(2.48)",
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
