"""The thesis ledger: every reproduced table cell with its verdict.

``smc_mj/data/ledger.toml`` lists, for each cell of the thesis' result tables that a
shipped scenario reproduces, the scenario and metric that stand for it, our metric's
definition, the factor within which ours counts as agreeing, and - where ours lies
outside - the reason (``explained``: a different definition, a documented text error,
a setting the thesis leaves out, with the evidence) and the ratio range ``expect`` the
explanation holds for. A cell outside its factor without a reason is ``unexplained``;
its ``expect`` is then only a regression guard around today's ratio, not an agreement.

Verdicts (:func:`verdict`): ``within factor`` (``1/factor <= ours/thesis <= factor``),
``explained deviation``, ``unexplained``. ``[[trend]]`` entries record the orderings
the thesis states (a column rising or falling along a list of rows) and whether ours
follows them (``holds``); a flip either way is a regression the tests catch.
``[[claim]]`` entries are the figure cases of chapters 3 and 6 (:class:`Claim`): what the
text says a figure shows, as a ratio between two runs, with whether ours holds it.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources

from smc_mj.errors import ConfigError

VERDICTS = ("within factor", "explained deviation", "unexplained")


@dataclass(frozen=True)
class Cell:
    """One reproduced table cell (see the module docstring for the fields)."""

    table: str
    row: str
    column: str
    scenario: str
    metric: str
    definition: str
    factor: float
    expect: tuple[float, float]
    reason: str = ""
    explained: bool = False


@dataclass(frozen=True)
class Trend:
    """``column`` of ``table`` rises (``direction = "up"``) or falls along ``rows`` in the
    thesis; ``holds`` says whether ours does, ``reason`` why not."""

    table: str
    column: str
    rows: tuple[str, ...]
    direction: str
    holds: bool
    reason: str = ""


@dataclass(frozen=True)
class Claim:
    """A figure case: what the thesis says a figure shows, as a ratio of one metric
    between two scenarios, ``metric(scenario) / metric(versus)``, that must be ``"<"`` or
    ``">"`` ``value``, or ``"within"`` ``[lo, hi]``; ``holds`` says whether ours does,
    ``reason`` why not."""

    figure: str
    text: str
    metric: str
    scenario: str
    versus: str
    relation: str
    value: float | tuple[float, float]
    holds: bool
    reason: str = ""


RELATIONS = ("<", ">", "within")


def load(text: str | None = None) -> tuple[list[Cell], list[Trend]]:
    """The shipped ledger's cells and trends (or those of TOML ``text``); its figure
    cases are :func:`claims`."""
    return _load(text)[:2]


def claims(text: str | None = None) -> list[Claim]:
    """The ledger's figure cases (``[[claim]]``)."""
    return _load(text)[2]


def claim_ratio(claim: Claim, metrics_of) -> float | None:
    """``metric(scenario) / metric(versus)`` from ``metrics_of(scenario) -> dict``."""
    a, b = metrics_of(claim.scenario), metrics_of(claim.versus)
    va, vb = (None if m is None else m.get(claim.metric) for m in (a, b))
    ok = isinstance(va, (int, float)) and isinstance(vb, (int, float)) and vb != 0
    return float(va) / float(vb) if ok else None


def claim_holds(claim: Claim, ratio: float | None) -> bool:
    if ratio is None:
        return False
    if claim.relation == "<":
        return ratio < claim.value
    if claim.relation == ">":
        return ratio > claim.value
    lo, hi = claim.value
    return lo <= ratio <= hi


def _load(text: str | None):
    from smc_mj.inputs import interpreting, parse_toml

    where = "the thesis ledger" if text is None else "ledger"
    if text is None:
        text = resources.files("smc_mj").joinpath("data", "ledger.toml").read_text()
    data = parse_toml(text, where=where, what="ledger", fix="fix the TOML")
    with interpreting(where, what="ledger", fix="fix its cells, trends and claims"):
        return _tables(data)


def _tables(data: dict):
    unknown = sorted(set(data) - {"cell", "trend", "claim"})
    if unknown:
        raise ConfigError(f"ledger: unknown table {unknown[0]!r}; valid: cell, trend, claim")
    out = []
    for i, c in enumerate(data.get("claim", [])):
        if c.get("relation") not in RELATIONS:
            raise ConfigError(f"ledger: claim.{i}.relation: one of {', '.join(RELATIONS)}")
        try:
            value = tuple(c["value"]) if c["relation"] == "within" else float(c["value"])
            out.append(Claim(**{**c, "value": value}))
        except (TypeError, KeyError, ValueError) as err:
            raise ConfigError(f"ledger: claim.{i}: {err}") from None
    cells, trends = [], []
    for i, c in enumerate(data.get("cell", [])):
        try:
            cells.append(Cell(**{**c, "expect": tuple(c["expect"])}))
        except (TypeError, KeyError) as err:
            raise ConfigError(f"ledger: cell.{i}: {err}") from None
    for i, t in enumerate(data.get("trend", [])):
        if t.get("direction") not in ("up", "down"):
            raise ConfigError(f"ledger: trend.{i}.direction: 'up' or 'down'")
        try:
            trends.append(Trend(**{**t, "rows": tuple(t["rows"])}))
        except TypeError as err:
            raise ConfigError(f"ledger: trend.{i}: {err}") from None
    return cells, trends, out


def verdict(cell: Cell, ratio: float | None) -> str:
    """The cell's verdict for ``ratio = ours / thesis``."""
    if ratio is not None and 1.0 / cell.factor <= ratio <= cell.factor:
        return "within factor"
    return "explained deviation" if cell.explained else "unexplained"


def as_expected(cell: Cell, ratio: float | None) -> bool:
    """Whether the ratio lies where the ledger says it does (the factor, or ``expect``)."""
    if ratio is None:
        return False
    return (1.0 / cell.factor <= ratio <= cell.factor) or cell.expect[0] <= ratio <= cell.expect[1]


def trend_holds(trend: Trend, value_of) -> bool:
    """Whether ours follows the thesis' ordering; ``value_of(row) -> float`` gives our
    number for a row of the trend's column."""
    v = [value_of(r) for r in trend.rows]
    if any(x is None for x in v):
        return False
    steps = [b - a for a, b in zip(v, v[1:], strict=False)]
    return all(s > 0 for s in steps) if trend.direction == "up" else all(s < 0 for s in steps)


def thesis_value(tables: dict, table: str, row: str, column: str | None):
    """The thesis' figure for ``table`` / ``row`` (first column's value) / ``column``."""
    t = tables.get(table)
    if t is None:
        return None
    cols = t["columns"]
    j = cols.index(column) if column in cols else 1
    for r in t["rows"]:
        labels = [r[0]] + ([r[1]] if isinstance(r[1], str) else [])  # "case, uncertainty" tables
        for lab in labels:
            if str(lab) == str(row) or (isinstance(lab, (int, float)) and row is not None and _same_number(lab, row)):
                return r[j] * _unit(cols[j]) if isinstance(r[j], (int, float)) else r[j]
    return None


def _unit(column: str) -> float:
    """The thesis prints some columns scaled (``..._e-3`` is in units of 1e-3)."""
    return 1e-3 if column.endswith("_e-3") else 1.0


def _same_number(a, b) -> bool:
    try:
        return abs(float(a) - float(b)) <= 1e-12 * max(abs(float(a)), 1.0)
    except ValueError:
        return False


@dataclass(frozen=True)
class Row:
    """A cell evaluated: ``ours``, ``thesis``, ``ratio`` (``None`` where a number is
    missing), ``verdict`` and whether the ratio lies where the ledger expects it."""

    cell: Cell
    ours: float | None
    thesis: float | None
    ratio: float | None
    verdict: str
    expected: bool


def evaluate(cells, metrics_of, tables) -> list[Row]:
    """Each cell against ``metrics_of(scenario) -> metrics dict | None`` (a run's
    ``metrics.json`` metrics or a golden record's values) and the thesis' ``tables``."""
    rows = []
    for c in cells:
        m = metrics_of(c.scenario)
        ours = None if m is None else m.get(c.metric)
        theirs = thesis_value(tables, c.table, c.row, c.column)
        ok = isinstance(ours, (int, float)) and isinstance(theirs, (int, float)) and theirs != 0
        ratio = float(ours) / float(theirs) if ok else None
        rows.append(Row(c, ours, theirs, ratio, verdict(c, ratio), as_expected(c, ratio)))
    return rows


def trend_value_of(cells, metrics_of, trend: Trend):
    """``row -> our number`` for a trend's column (through the ledger's cells)."""
    by_row = {c.row: c for c in cells if c.table == trend.table and c.column == trend.column}

    def value(row):
        c = by_row.get(row)
        m = None if c is None else metrics_of(c.scenario)
        v = None if m is None else m.get(c.metric)
        return v if isinstance(v, (int, float)) else None

    return value
