"""Robustness margins: how far a field may move from its scenario value before a
criterion fails (``smc-mj margin``, ``[[margins]]`` in a scenario, golden guards).

A margin search is the inverse of a sweep. For one field (an :class:`Axis`: the
scenario's value ``nominal`` and a search range ``lo..hi``) it walks from the
nominal value towards each end of the range that lies beyond it (``down`` towards
``lo``, ``up`` towards ``hi``):

1. **Bracket.** ``coarse`` points spaced evenly from the nominal value to the end
   (geometrically when both are positive and a decade or more apart) are run; the
   first that fails the :class:`Criterion` and the last that passes before it
   bracket the boundary. The nominal run itself must pass (else the margin is 0,
   status ``nominal_fails``); when no point fails, the margin reaches the end of the
   range (status ``beyond_range``: a lower bound, not the margin).
2. **Refine.** Each round places ``k`` points inside every open bracket (``k`` =
   workers / open brackets, at least 1: a k-section, so two workers shrink one
   bracket threefold per round) and keeps the first failing point and the last
   passing one before it, until the bracket is at most ``tol`` of the distance from
   the nominal value to its unsafe end (a relative resolution of the margin itself,
   whatever the range), or its ends are neighbours on the field's grid (an integer,
   or the control period on the MJCF timestep's grid).

The margin is the last passing value (a run shows it is safe), with the first
failing value beside it; the boundary lies between them. A criterion that fails,
passes and fails again along the range is reported at its first failure, which is
the margin a user may rely on.

For two fields, a ``coarse`` x ``coarse`` grid over both ranges is run, classified
safe or unsafe, and every grid edge whose ends disagree is bisected to ``tol``: the
boundary points trace the edge of the safe region (:func:`search_2d`).

Every run goes through the sweep machinery (:func:`smc_mj.studies.sweep.dispatch`: batched,
process pool or Dask); runs that diverge or cannot be built count as failing and
are kept as data.

The criterion, the axes and the searches are :mod:`smc_mj.studies.margin_search`; their
names stay importable from here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from smc_mj.errors import ConfigError
from smc_mj.studies.margin_search import (  # noqa: F401
    DEFAULT_COARSE,
    DEFAULT_TOL,
    DIRECTIONS,
    Axis,
    Criterion,
    Evaluator,
    Margin,
    Region,
    parse_axis,
    parse_criterion,
    search_1d,
    search_2d,
)

# ----------------------------------------------------------------------------- output


def result(
    scenario: str,
    overrides,
    criterion: Criterion,
    *,
    tol: float,
    margins=(),
    region: Region | None = None,
    evaluate: Evaluator,
    theory=(),
) -> dict:
    """The JSON record of a search: the margins (each with its bracketing runs' rows),
    the region of a two-field search, every run, and the theory's limits beside them."""
    rows = evaluate.rows

    def run_of(point):
        if point is None:
            return None
        r = evaluate.row(point)
        return {"point": point, "safe": r["safe"], **_plain_row(r["row"])}

    out = {
        "scenario": str(scenario),
        "overrides": list(overrides),
        "criterion": criterion.text,
        "checks": list(criterion.checks),
        "tol": tol,
        "margins": [
            {**m.as_dict(), "safe_run": run_of(m.safe_point), "unsafe_run": run_of(m.unsafe_point)} for m in margins
        ],
        "theory": list(theory),
        "runs": [{"point": r["point"], "safe": r["safe"], **_plain_row(r["row"])} for r in rows.values()],
    }
    if region is not None:
        out["region"] = region.as_dict()
    return out


def _plain_row(row: dict) -> dict:
    from smc_mj.atomic import plain

    return {k: plain(v) for k, v in row.items()}


def plot(record: dict, path: Path) -> Path:
    """``margin.png``: one bar per margin from the nominal value to the last safe run
    (green) with the first unsafe run (red cross) and the range searched (grey); or, for
    a two-field search, the grid's safe and unsafe runs and the traced boundary."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    region = record.get("region")
    if region:
        fig, ax = plt.subplots(figsize=(6, 5), layout="constrained")
        X, Y = np.meshgrid(region["x"], region["y"], indexing="ij")
        S = np.array(region["safe"], dtype=bool)
        fx, fy = region["fields"]
        pts = [
            (r["point"][fx], r["point"][fy], r["safe"]) for r in record["runs"] if fx in r["point"] and fy in r["point"]
        ]
        if S.any() and not S.all() and len(pts) > 2:
            # shade each place by its nearest run (grid and bisections), in axis-range units
            from scipy.interpolate import NearestNDInterpolator

            P = np.array([(a, b) for a, b, _ in pts], dtype=float)
            span = np.ptp(P, axis=0)
            span[span == 0] = 1.0
            near = NearestNDInterpolator(P / span, np.array([c for *_, c in pts], dtype=float))
            gx = np.linspace(min(region["x"]), max(region["x"]), 200)
            gy = np.linspace(min(region["y"]), max(region["y"]), 200)
            GX, GY = np.meshgrid(gx, gy, indexing="ij")
            Z = near(np.column_stack([GX.ravel() / span[0], GY.ravel() / span[1]])).reshape(GX.shape)
            ax.contourf(GX, GY, Z, levels=[0.5, 1.5], colors=["tab:green"], alpha=0.15)
        ax.scatter(X[S], Y[S], c="tab:green", s=18, label="safe")
        ax.scatter(X[~S], Y[~S], c="tab:red", marker="x", s=18, label="unsafe")
        b = region["boundary"]
        if b:
            ax.scatter([p["x"] for p in b], [p["y"] for p in b], c="k", s=8, label="boundary")
        ax.plot(*region["nominal"], "b*", ms=12, label="scenario")
        ax.set_xlabel(region["fields"][0])
        ax.set_ylabel(region["fields"][1])
        ax.set_title(f"safe region: {record['criterion']}", fontsize=9)
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    else:
        ms = record["margins"]
        fig, axes = plt.subplots(len(ms), 1, figsize=(7, 1.0 + 0.9 * len(ms)), squeeze=False, layout="constrained")
        for ax, m in zip(axes[:, 0], ms, strict=True):
            ax.plot(
                [m["nominal"], m["limit"]], [0, 0], color="0.8", lw=8, solid_capstyle="butt", label="range searched"
            )
            ax.plot(
                [m["nominal"], m["safe"]], [0, 0], color="tab:green", lw=8, solid_capstyle="butt", label="safe (runs)"
            )
            if m["unsafe"] is not None:
                ax.plot([m["unsafe"]], [0], "x", color="tab:red", ms=10, mew=2, label="first unsafe run")
            ax.plot([m["nominal"]], [0], "b|", ms=18, mew=2, label="scenario")
            for t in record.get("theory", []):
                if t["field"] == m["field"] and t["direction"] == m["direction"]:
                    ax.axvline(t["limit"], color="tab:purple", ls="--", label="theory")
            ax.set_yticks([])
            ax.set_title(f"{m['field']} {m['direction']}: margin {m['margin']:.4g} ({m['status']})", fontsize=9)
            if (
                m["nominal"] > 0
                and m["limit"] > 0
                and max(m["nominal"], m["limit"]) / min(m["nominal"], m["limit"]) >= 10
            ):
                ax.set_xscale("log")
        handles = {}
        for ax in axes[:, 0]:  # one legend for the figure, every kind of mark once
            for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
                handles.setdefault(lab, h)
        fig.legend(list(handles.values()), list(handles), loc="outside lower center", ncol=6, fontsize=7)
        fig.suptitle(f"margins: {record['scenario']} ({record['criterion']})", fontsize=9)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


# ----------------------------------------------------------------------------- one call


def measure(
    scenario: str,
    varies,
    *,
    base=(),
    criterion=(),
    directions: dict | None = None,
    tol: float = DEFAULT_TOL,
    coarse: int = DEFAULT_COARSE,
    workers: int = 0,
    backend: str = "local",
    scheduler: str | None = None,
    pool=None,
    on_done=None,
) -> dict:
    """Search the margins of ``scenario`` (with the ``base`` overrides) for the fields
    ``varies`` (``FIELD`` or ``FIELD=LO,HI``, one or two; :func:`parse_axis`) under the
    ``criterion`` strings (:func:`parse_criterion`) and return the record
    (:func:`result`). Every input is checked before the first run: the fields, the
    ranges (both ends must be valid scenarios), the criterion, ``tol`` and ``coarse``."""
    import os

    from smc_mj.scenario import build, load_scenario, theory_limit
    from smc_mj.studies.runs import point_runner
    from smc_mj.studies.sweep import overrides_of, worker_pool

    base = list(base)
    spec, path = load_scenario(scenario, overrides=base)
    built = build(spec, where=str(path))
    varies = list(varies)
    if not 1 <= len(varies) <= 2:
        raise ConfigError(f"--vary: a margin searches one or two fields, got {len(varies)}")
    axes = [parse_axis(v, spec, timestep=getattr(built.plant, "timestep", None)) for v in varies]
    if len({a.field for a in axes}) < len(axes):
        raise ConfigError("--vary: the two fields are the same")
    crit = parse_criterion(criterion, scenario_checks=spec.metrics.checks)
    for a in axes:  # both ends of every range are scenarios that load
        for end in (a.lo, a.hi):
            try:
                load_scenario(scenario, overrides=[*base, *overrides_of({a.field: a.snap(end)})])
            except ConfigError as err:
                raise ConfigError(f"--vary {a.field}: the range's end {end:g} is not a valid scenario: {err}") from None
    if not 0 < tol < 1:
        raise ConfigError(f"--tol: must be in (0, 1), got {tol:g}")
    workers = workers or os.cpu_count() or 1
    own = pool is None and backend == "local"
    pool = worker_pool(workers) if own else pool
    try:
        run = point_runner(
            scenario, base, workers=workers, backend=backend, scheduler=scheduler, pool=pool, on_done=on_done
        )
        ev = Evaluator(run, crit)
        if len(axes) == 1:
            margins = search_1d(axes, ev, directions=directions, tol=tol, coarse=coarse, workers=workers)
            region = None
        else:
            margins, region = [], search_2d(*axes, ev, tol=tol, coarse=coarse)
    finally:
        if own:
            pool.shutdown(wait=True)
    mu = None
    if margins:  # the bound on e's derivative, as the scenario's own run measured it
        mu = ev.row(margins[0].safe_point | {a.field: a.snap(a.nominal) for a in axes})["row"].get("mu")
    theory = [t for m in margins if (t := theory_limit(built, m.field, m.direction, mu=mu)) is not None]
    return result(scenario, base, crit, tol=tol, margins=margins, region=region, evaluate=ev, theory=theory)


def summary_lines(record: dict) -> list[str]:
    """The margins of a record as printed lines (field, direction, nominal, safe, first
    unsafe, margin, relative margin, status; and the theory's limit where it speaks)."""
    lines = []
    theory = {(t["field"], t["direction"]): t for t in record.get("theory", [])}
    for m in record["margins"]:
        rel = "" if m["relative"] is None else f" ({m['relative']:.1%})"
        unsafe = "none in range" if m["unsafe"] is None else f"{m['unsafe']:.6g}"
        line = (
            f"{m['field']} {m['direction']}: nominal {m['nominal']:.6g}, safe to "
            f"{m['safe']:.6g}, first unsafe {unsafe}; margin {m['margin']:.4g}{rel} [{m['status']}]"
        )
        t = theory.get((m["field"], m["direction"]))
        if t is not None:
            line += f"; theory {t['limit']:.4g} ({t['source']})"
        lines.append(line)
    region = record.get("region")
    if region:
        lines.append(
            f"{' x '.join(region['fields'])}: {region['safe_fraction']:.0%} of the grid safe, "
            f"{len(region['boundary'])} boundary points"
        )
    return lines
