"""The report's pieces: the files a run's section shows, the cell, table and section types the
template renders, and the formatting of numbers and verdicts."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from smc_mj.harness.metric_info import BOUND_CHAIN_METRICS

PLOTS = ("states.png", "control.png", "sigma.png", "estimation.png", "state_error.png")
# The run table's metrics in this order, each shown only where the run has it (a metric
# that does not apply to a run is not in its metrics.json).
SHOWN = (
    "rms_sigma",
    "ub_sigma",
    "rms_tracking",
    "ub_tracking",
    "rms_e_tilde_eid",
    "ub_e_tilde_eid",
    "rms_x_tilde_eid",
    "eid_residual",
    "rms_e_tilde",
    "ub_e_tilde",
    "rms_x_tilde",
    "rms_u",
    "peak_u",
    "initial_u",
    "chattering",
    "reaching_time",
    "sliding_condition_share",
    "quasi_sliding_band",
    "sliding_gain_margin",
    "bound_e_tilde",
    "margin_e_tilde",
    "bound_sigma",
    "margin_sigma",
    "bound_tracking",
    "margin_tracking",
    "e_jumps",
    "within_bound",
    *BOUND_CHAIN_METRICS,
    "rms_x1_error",
    "rms_y_tilde",
    "stopping_time",
    "stopping_distance",
    "peak_lateral_offset",
    "peak_u_demand",
    "limit_fraction",
    "within_limits",
)
DASH = "\u2013"


@dataclass
class Cell:
    """One table cell: its text, a CSS class (``pass``/``fail``) and a tooltip."""

    text: str
    cls: str = ""
    title: str = ""


@dataclass
class Table:
    columns: list[str]
    rows: list[list[Cell]] = field(default_factory=list)
    caption: str = ""

    def add(self, *cells) -> None:
        """A row of cells (plain values become :class:`Cell` of their text)."""
        self.rows.append([c if isinstance(c, Cell) else Cell(_text(c)) for c in cells])


@dataclass
class Section:
    """One ``<h2>`` section of the page: paragraphs, tables, check lines, plots, videos."""

    id: str
    title: str
    status: str = ""
    paras: list[Cell] = field(default_factory=list)
    tables: list[Table] = field(default_factory=list)
    checks: list[Cell] = field(default_factory=list)
    images: list[dict] = field(default_factory=list)
    videos: list[dict] = field(default_factory=list)


def _fmt(v) -> str:
    if isinstance(v, bool) or v is None:
        return str(v)
    try:
        return f"{float(v):.4g}"
    except (TypeError, ValueError):
        return str(v)


def _text(v) -> str:
    return v if isinstance(v, str) else _fmt(v)


def _finite(v) -> bool:
    try:
        return bool(np.isfinite(float(v)))
    except (TypeError, ValueError):
        return False


def _verdict(ok: bool, yes: str, no: str) -> Cell:
    return Cell(yes if ok else no, "pass" if ok else "fail")


def _data_uri(path: Path) -> str:
    """A PNG inlined as a ``data:`` URI."""
    import base64

    return "data:image/png;base64," + base64.b64encode(Path(path).read_bytes()).decode("ascii")
