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
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from smc_mj.errors import ConfigError

DEFAULT_TOL = 0.01
DEFAULT_COARSE = 8
DIRECTIONS = ("down", "up")


# ----------------------------------------------------------------------------- criterion


@dataclass(frozen=True)
class Criterion:
    """What a run must satisfy to count as safe: it ran (no divergence, it could be
    built) and every check in ``checks`` (``"metric < value"`` or a truth-valued metric,
    as in ``[metrics] checks``) holds. No checks: divergence alone fails."""

    checks: tuple[str, ...] = ()

    @property
    def text(self) -> str:
        return " and ".join(self.checks) if self.checks else "not diverged"

    def passes(self, row: dict) -> bool:
        """Whether a sweep row (:func:`smc_mj.studies.runs.sweep_worker`) is safe."""
        from smc_mj.harness.metrics import evaluate_checks

        if row.get("status") != "ok":
            return False
        return all(ok for _, ok, _ in evaluate_checks(row, self.checks))


def parse_criterion(texts, *, scenario_checks=()) -> Criterion:
    """``--criterion`` strings: ``"metric < value"`` (``<``, ``<=``, ``>``, ``>=``), a
    truth-valued metric (``within_limits``), ``checks`` (the scenario's own
    ``[metrics] checks``) or ``diverged`` (only divergence fails). None given: the
    scenario's checks. A bad one is a :class:`~smc_mj.errors.ConfigError` naming it and
    the valid forms."""
    from smc_mj.harness.metrics import check_error

    texts = list(texts) or ["checks"]
    out: list[str] = []
    for t in texts:
        t = t.strip()
        if t == "diverged":
            continue
        if t == "checks":
            out += [c for c in scenario_checks if c not in out]
            continue
        err = check_error(t)
        if err:
            raise ConfigError(f"--criterion: {err}; or 'checks' (the scenario's), 'diverged'")
        if t not in out:
            out.append(t)
    return Criterion(tuple(out))


# ----------------------------------------------------------------------------- axes


@dataclass(frozen=True)
class Axis:
    """One searched field: its scenario value ``nominal``, the range ``lo..hi``
    searched, and the grid its values live on (``quantum`` > 0: ``nominal + n quantum``;
    ``integer``: whole numbers)."""

    field: str
    nominal: float
    lo: float
    hi: float
    quantum: float = 0.0
    integer: bool = False

    def directions(self) -> tuple[str, ...]:
        return tuple(d for d, end in zip(DIRECTIONS, (self.lo, self.hi), strict=True) if end != self.nominal)

    def end(self, direction: str) -> float:
        return self.lo if direction == "down" else self.hi

    def geometric(self, a: float, b: float) -> bool:
        """Points between ``a`` and ``b`` are spaced geometrically (both positive, a
        decade or more apart)."""
        return a > 0 and b > 0 and max(a, b) / min(a, b) >= 10

    def snap(self, v: float):
        if self.integer:
            return int(round(v))
        if self.quantum > 0:
            return self.nominal + round((v - self.nominal) / self.quantum) * self.quantum
        return float(v)

    def between(self, a: float, b: float, k: int) -> list:
        """Up to ``k`` admissible values strictly between ``a`` and ``b``, in order from
        ``a`` to ``b`` (fewer, or none, where the grid has no more)."""
        s = np.arange(1, k + 1) / (k + 1)
        raw = (a * (b / a) ** s) if self.geometric(a, b) else a + (b - a) * s
        out = []
        for v in raw:
            v = self.snap(float(v))
            if min(a, b) < v < max(a, b) and v not in out:
                out.append(v)
        return out

    def path(self, direction: str, n: int) -> list:
        """``n`` values from the nominal value (excluded) to the end of the range
        (included) in ``direction``."""
        end = self.snap(self.end(direction))
        return [*self.between(self.nominal, end, n - 1), end]


def parse_axis(text: str, spec, *, timestep: float | None = None) -> Axis:
    """``FIELD`` or ``FIELD=LO,HI`` of a scenario ``spec``: the field's value is the
    nominal one; without a range the search goes from a tenth to ten times it. Integer
    fields (a measurement's ``delay``) are searched on whole numbers, ``control_period``
    on multiples of the MJCF ``timestep``."""
    from smc_mj.scenario.vary import field_value

    name, _, rng = text.partition("=")
    name = name.strip()
    if not name:
        raise ConfigError(f"--vary {text!r}: write FIELD or FIELD=LO,HI, e.g. perturbations.0.scale=1.0,3.0")
    try:
        v = field_value(spec.model_dump(), name)
    except (KeyError, IndexError, ValueError, TypeError):
        raise ConfigError(
            f"--vary {name}: the scenario has no value there (a list entry or "
            "table that does not exist); give it one with --set"
        ) from None
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ConfigError(f"--vary {name}: a margin needs a number, the scenario has {v!r}")
    if rng.strip():
        parts = [p.strip() for p in rng.split(",")]
        try:
            lo, hi = (float(p) for p in parts)
        except ValueError:
            raise ConfigError(f"--vary {name}={rng}: write the range as LO,HI (two numbers)") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= v <= hi and lo < hi):
            raise ConfigError(
                f"--vary {name}={rng}: the range must hold the scenario's value {v:g} (LO <= {v:g} <= HI, LO < HI)"
            )
    else:
        if v == 0:
            raise ConfigError(f"--vary {name}: the scenario's value is 0; give the range as {name}=LO,HI")
        lo, hi = sorted((v / 10, v * 10))
    quantum = 0.0
    if name == "control_period":
        if timestep is None:
            raise ConfigError("--vary control_period: the plant has no MJCF timestep to put the period on")
        quantum = float(timestep)
    return Axis(name, float(v), lo, hi, quantum=quantum, integer=isinstance(v, int))


# ----------------------------------------------------------------------------- search


@dataclass
class Evaluator:
    """Runs points (``field -> value``) through ``run(points) -> rows`` once each and
    keeps every row, in the order first asked, as the search's record."""

    run: object
    criterion: Criterion
    rows: dict = field(default_factory=dict)

    @staticmethod
    def key(point: dict) -> str:
        return json.dumps(point, sort_keys=True)

    def __call__(self, points: list[dict]) -> list[bool]:
        todo, seen = [], set()
        for p in points:
            k = self.key(p)
            if k not in self.rows and k not in seen:
                todo.append(p)
                seen.add(k)
        if todo:
            for p, row in zip(todo, self.run(todo), strict=True):
                self.rows[self.key(p)] = {"point": p, "safe": self.criterion.passes(row), "row": row}
        return [self.rows[self.key(p)]["safe"] for p in points]

    def row(self, point: dict) -> dict:
        return self.rows[self.key(point)]


@dataclass(frozen=True)
class Margin:
    """One field's margin in one direction: the last safe value ``safe`` (the margin
    is ``safe - nominal``), the first unsafe value ``unsafe`` (``None`` when the whole
    range is safe), and ``status`` ``found`` / ``beyond_range`` / ``nominal_fails``."""

    field: str
    direction: str
    nominal: float
    limit: float
    safe: float
    unsafe: float | None
    status: str
    safe_point: dict = field(default_factory=dict, compare=False, repr=False)
    unsafe_point: dict | None = field(default=None, compare=False, repr=False)

    @property
    def margin(self) -> float:
        return abs(self.safe - self.nominal)

    @property
    def width(self) -> float:
        """The bracket's width (0 when the range's end is safe)."""
        return 0.0 if self.unsafe is None else abs(self.unsafe - self.safe)

    def as_dict(self) -> dict:
        rel = self.margin / abs(self.nominal) if self.nominal else None
        return {
            "field": self.field,
            "direction": self.direction,
            "nominal": self.nominal,
            "limit": self.limit,
            "safe": self.safe,
            "unsafe": self.unsafe,
            "margin": self.margin,
            "relative": rel,
            "bracket": self.width,
            "status": self.status,
        }


def search_1d(
    axes: list[Axis],
    evaluate: Evaluator,
    *,
    directions: dict | None = None,
    tol: float = DEFAULT_TOL,
    coarse: int = DEFAULT_COARSE,
    workers: int = 1,
    progress=None,
) -> list[Margin]:
    """The margins of every axis in every direction it has (or those named in
    ``directions``: ``field -> (direction, ...)``), searched together (module docstring).
    ``tol``: the bracket's final width as a fraction of its unsafe end's distance from
    the nominal value."""
    if not 0 < tol < 1:
        raise ConfigError(f"--tol: must be in (0, 1), got {tol:g}")
    if coarse < 1:
        raise ConfigError(f"--coarse: must be >= 1, got {coarse}")
    brackets = []
    for ax in axes:
        for d in (directions or {}).get(ax.field, ax.directions()):
            if d not in ax.directions():
                raise ConfigError(
                    f"margin {ax.field}: direction {d!r} leaves no range beyond "
                    f"the value {ax.nominal:g} (range {ax.lo:g}..{ax.hi:g})"
                )
            brackets.append({"axis": ax, "dir": d, "path": ax.path(d, coarse)})
    nominal = {ax.field: ax.snap(ax.nominal) for ax in axes}
    first = [nominal] + [{**nominal, b["axis"].field: v} for b in brackets for v in b["path"]]
    evaluate(first)
    ok_nominal = evaluate([nominal])[0]
    for b in brackets:
        ax = b["axis"]
        b["safe"], b["unsafe"] = ax.snap(ax.nominal), None
        if not ok_nominal:
            b["unsafe"] = b["safe"]
            continue
        for v, ok in zip(b["path"], evaluate([{**nominal, ax.field: v} for v in b["path"]]), strict=True):
            if not ok:
                b["unsafe"] = v
                break
            b["safe"] = v
    rounds = 0
    while True:
        open_ = [
            b
            for b in brackets
            if b["unsafe"] is not None
            and ok_nominal
            and abs(b["unsafe"] - b["safe"]) > tol * abs(b["unsafe"] - b["axis"].nominal)
            and b["axis"].between(b["safe"], b["unsafe"], 1)
        ]
        if not open_:
            break
        k = max(1, workers // len(open_))
        plans = [(b, b["axis"].between(b["safe"], b["unsafe"], k)) for b in open_]
        evaluate([{**nominal, b["axis"].field: v} for b, vals in plans for v in vals])
        for b, vals in plans:
            for v, ok in zip(vals, evaluate([{**nominal, b["axis"].field: v} for v in vals]), strict=True):
                if not ok:
                    b["unsafe"] = v
                    break
                b["safe"] = v
        rounds += 1
        if progress is not None:
            progress(rounds, len(open_))
    out = []
    for b in brackets:
        ax = b["axis"]
        status = "nominal_fails" if not ok_nominal else "beyond_range" if b["unsafe"] is None else "found"
        out.append(
            Margin(
                ax.field,
                b["dir"],
                ax.nominal,
                b["path"][-1],
                b["safe"],
                b["unsafe"],
                status,
                {**nominal, ax.field: b["safe"]},
                None if b["unsafe"] is None else {**nominal, ax.field: b["unsafe"]},
            )
        )
    return out


@dataclass(frozen=True)
class Region:
    """A two-field search: the grid (``x`` by ``y`` values, ``safe[i][j]`` for
    ``x[i], y[j]``) and the boundary points between safe and unsafe neighbours (each the
    midpoint of a bisected edge, with its safe and unsafe ends)."""

    fields: tuple[str, str]
    nominal: tuple[float, float]
    x: list
    y: list
    safe: list
    boundary: list

    def as_dict(self) -> dict:
        return {
            "fields": list(self.fields),
            "nominal": list(self.nominal),
            "x": self.x,
            "y": self.y,
            "safe": self.safe,
            "boundary": self.boundary,
            "safe_fraction": float(np.mean(self.safe)),
        }


def search_2d(
    ax: Axis, ay: Axis, evaluate: Evaluator, *, tol: float = DEFAULT_TOL, coarse: int = DEFAULT_COARSE, progress=None
) -> Region:
    """The safe region of two fields: a ``coarse`` x ``coarse`` grid over both ranges,
    then every grid edge whose ends disagree bisected until it is at most ``tol`` of its
    axis' range (all edges in one round each, so the rounds fill the workers)."""
    if coarse < 2:
        raise ConfigError(f"--coarse: a two-field margin needs >= 2 grid points per axis, got {coarse}")

    def grid(a: Axis) -> list:
        vals = [a.snap(a.lo), *a.between(a.snap(a.lo), a.snap(a.hi), coarse - 2), a.snap(a.hi)]
        return sorted(set(vals))

    xs, ys = grid(ax), grid(ay)
    pts = [{ax.field: x, ay.field: y} for x in xs for y in ys]
    flags = evaluate(pts)
    safe = [[flags[i * len(ys) + j] for j in range(len(ys))] for i in range(len(xs))]
    edges = []  # [axis, fixed point, safe value, unsafe value]
    for i, x in enumerate(xs):
        for j, y in enumerate(ys):
            if i + 1 < len(xs) and safe[i][j] != safe[i + 1][j]:
                s, u = (x, xs[i + 1]) if safe[i][j] else (xs[i + 1], x)
                edges.append([ax, {ay.field: y}, s, u])
            if j + 1 < len(ys) and safe[i][j] != safe[i][j + 1]:
                s, u = (y, ys[j + 1]) if safe[i][j] else (ys[j + 1], y)
                edges.append([ay, {ax.field: x}, s, u])
    rounds = 0
    while True:
        live = [e for e in edges if abs(e[3] - e[2]) > tol * (e[0].hi - e[0].lo) and e[0].between(e[2], e[3], 1)]
        if not live:
            break
        mids = [(e, e[0].between(e[2], e[3], 1)[0]) for e in live]
        for (e, v), ok in zip(mids, evaluate([{**e[1], e[0].field: v} for e, v in mids]), strict=True):
            e[2 if ok else 3] = v
        rounds += 1
        if progress is not None:
            progress(rounds, len(live))
    boundary = []
    for a, fixed, s, u in edges:
        ((other, ov),) = fixed.items()
        mid = 0.5 * (s + u)
        p = {a.field: mid, other: ov}
        boundary.append({"x": p[ax.field], "y": p[ay.field], "along": a.field, "safe": s, "unsafe": u})
    return Region((ax.field, ay.field), (ax.nominal, ay.nominal), xs, ys, safe, boundary)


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
