"""A sweep's robustness plots: each metric against each varied field, binned bands over the runs
(matplotlib, Agg)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from smc_mj.harness.metrics import label


def sweep_plots(
    sweep_dir: Path, *, metrics=("rms_sigma", "rms_tracking", "ub_e_tilde", "rms_u"), units: dict | None = None
) -> list[Path]:
    """Robustness plots of a sweep: each metric (with its unit from ``units``) against each
    varied field, with the worst case and the 10-90 % percentile band per value (binned
    for random fields), runs whose checks pass in green, failing in red, diverged marked
    on the axis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from smc_mj.studies.sweep import read_table

    rows = read_table(sweep_dir / "results.csv")
    fields = [k for k in rows[0] if k.startswith("in:")] if rows else []
    paths = []
    for col in fields:
        xs_all = np.array([_num(r[col]) for r in rows])
        ok = np.array([r["status"] == "ok" for r in rows])
        passed = np.array([r.get("checks_passed") == "True" for r in rows])
        shown = [
            m
            for m in metrics
            if any(_num(r.get(m, "nan")) == _num(r.get(m, "nan")) for r in rows if r["status"] == "ok")
        ]
        if not shown or not np.isfinite(xs_all).any():
            continue
        fig, axes = plt.subplots(
            len(shown), 1, figsize=(7, 2.3 * len(shown)), sharex=True, squeeze=False, layout="constrained"
        )
        pos = xs_all[np.isfinite(xs_all)]
        log = bool(pos.size and (pos > 0).all() and pos.max() / pos.min() >= 30)  # log-spread samples
        for ax, m in zip(axes[:, 0], shown, strict=True):
            ys = np.array([_num(r.get(m, "nan")) for r in rows])
            if (ok & passed).any():
                ax.scatter(xs_all[ok & passed], ys[ok & passed], s=12, c="tab:green", label="checks pass")
            if (ok & ~passed).any():
                ax.scatter(xs_all[ok & ~passed], ys[ok & ~passed], s=12, c="tab:red", label="checks fail")
            if (~ok).any():
                ax.scatter(
                    xs_all[~ok],
                    np.full((~ok).sum(), np.nanmin(ys[ok]) if ok.any() else 0),
                    marker="x",
                    c="k",
                    label="diverged/failed",
                )
            centers, lo, hi, worst = _bands(xs_all[ok], ys[ok], log=log)
            if len(centers) > 1:
                ax.fill_between(centers, lo, hi, alpha=0.2, color="tab:blue", label="10-90 %")
                ax.plot(centers, worst, "--", color="tab:blue", lw=1, label="worst case")
            ax.set_ylabel(label(m, (units or {}).get(m, "")))
            ax.grid(alpha=0.3)
        axes[0, 0].legend(fontsize=7, loc="best")
        if log:
            axes[-1, 0].set_xscale("log")
        axes[-1, 0].set_xlabel(col[3:] + (" (log scale)" if log else ""))
        path = sweep_dir / f"sweep_{col[3:].replace('.', '_')}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)
    return paths


def _num(text) -> float:
    try:
        return float(json.loads(text)) if isinstance(text, str) else float(text)
    except (ValueError, TypeError):
        return float("nan")


def _bands(x, y, nbins: int = 12, *, log: bool = False):
    """Per value (or per bin of a random field: equal widths, in log space for ``log``)
    the 10-90 % band and the worst case; the first and last bins reach the smallest and
    largest sample, so the band covers the sampled range."""

    good = np.isfinite(x) & np.isfinite(y)
    x, y = x[good], y[good]
    if x.size == 0:
        return [], [], [], []
    uniq = np.unique(x)
    edges = (
        uniq
        if uniq.size <= nbins
        else (np.geomspace(x.min(), x.max(), nbins + 1) if log else np.linspace(x.min(), x.max(), nbins + 1))
    )
    centers, lo, hi, worst = [], [], [], []
    if uniq.size <= nbins:
        for u in uniq:
            sel = y[x == u]
            centers.append(u)
            lo.append(np.percentile(sel, 10))
            hi.append(np.percentile(sel, 90))
            worst.append(sel.max())
    else:
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            sel = y[(x >= a) & (x <= b)]
            if sel.size:
                centers.append(np.sqrt(a * b) if log else 0.5 * (a + b))
                lo.append(np.percentile(sel, 10))
                hi.append(np.percentile(sel, 90))
                worst.append(sel.max())
        if centers:  # the end bins drawn out to the end samples
            centers[0], centers[-1] = x.min(), x.max()
    return centers, lo, hi, worst
