"""The margin search's pieces: the criterion a run must meet, the axis a field moves along (its
admissible values), and the bracketing and k-section searches in one and two fields."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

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
