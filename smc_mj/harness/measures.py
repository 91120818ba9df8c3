"""The measures the metrics are made of, on recorded arrays: RMS and ultimate bound (finite
samples only), a peak over its bound, the judging window and the reaching time, the
input-limit metrics, the mask away from a signal's jumps, and the discrete
quasi-sliding band."""

from __future__ import annotations

import numpy as np

from smc_mj.control.memo import memo


def peak_margin(peak: float, bound: float) -> float:
    """``peak / bound``; a zero bound (mu = 0) is left by any nonzero peak."""
    if bound > 0:
        return peak / bound
    return 0.0 if peak == 0 else float("inf")


def rms(v) -> float:
    """The RMS of ``v``'s finite samples (a 1-D array; ``nan`` when none is)."""
    v = np.asarray(v, dtype=float)
    v = v[np.isfinite(v)] if v.ndim == 1 else v
    return float(np.sqrt(np.mean(v**2))) if v.size else float("nan")


def ultimate_bound(v) -> float:
    """The largest ``|v|`` over its finite samples (``nan`` when none is)."""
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
        "peak_u_demand": ultimate_bound(ud),
        "limit_fraction": frac,
        "limit_excess": float(max(0.0, np.max(over))),
        "within_limits": frac == 0.0,
    }


#: a sample step counts as a jump above this many times the median of the steps around it
JUMP_FACTOR = 10.0
JUMP_WINDOW = 5  # steps on each side


@memo(maxsize=16)  # a run's metrics and its bound's inputs ask for the same masks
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
