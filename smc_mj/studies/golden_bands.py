"""A golden record's bands read and compared: which bands a record has, a metric against its
band, the table of a comparison, and the records on disk."""

from __future__ import annotations

import math
from pathlib import Path

from smc_mj.studies.golden_fields import GOLDEN_DIR, STEP


def is_spread_label(label: str) -> bool:
    """True for the runs of :func:`plan` that measure the noise floor (seeds, rounding
    probes), false for the base run and the field perturbations."""
    return label.startswith(("seed", "rounding"))


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def unbitten(record: dict, insensitive: dict | None = None) -> list[str]:
    """Perturbations that take no metric out of its band, less the fields declared
    insensitive (``insensitive``, default the record's): empty for bands that bite."""
    skip = record["insensitive"] if insensitive is None else insensitive
    return [lab for lab, names in record["bites"].items() if not names and field_of(lab) not in skip]


def field_of(label: str) -> str:
    """The field of a perturbation label ``"controller.k+10%"``."""
    return label[: -len(f"+{STEP:.0%}")]


def band_range(band: dict) -> tuple[float, float]:
    """``(lowest, highest)`` value inside one metric's band of a record
    (``value -+ (atol + rtol |value|)``)."""
    half = band["atol"] + band["rtol"] * abs(band["value"])
    return band["value"] - half, band["value"] + half


def compare(metrics: dict, golden: dict) -> list[tuple[str, float, float, bool]]:
    """``(metric, value, golden, inside)`` for every banded metric."""
    rows = []
    for name, g in golden["metrics"].items():
        v = metrics.get(name)
        v = float("nan") if v is None else v
        lo, hi = band_range(g)
        rows.append((name, float(v), g["value"], bool(_finite(v) and lo <= v <= hi)))
    return rows


def band_table(rows: list[tuple[str, float, float, bool]], record: dict, *, indent: str = "  ") -> list[str]:
    """The out-of-band rows of :func:`compare` as a table (metric, value, band, golden),
    one line each after a header; empty when every metric is inside its band."""
    out = [r for r in rows if not r[3]]
    if not out:
        return []
    lines = [f"{indent}{'metric':<22} {'value':>14} {'band':>12} {'golden':>14}"]
    for name, v, g, _ in out:
        lo, hi = band_range(record["metrics"][name])
        band = "+-" + format((hi - lo) / 2, ".3g")
        lines.append(f"{indent}{name:<22} {v:>14.6g} {band:>12} {g:>14.6g}")
    return lines


def record_path(name: str, directory: Path = GOLDEN_DIR) -> Path:
    """Where the golden record of a scenario lives: ``<directory>/<name>.json``, the name
    being a shipped scenario's or a scenario file's stem."""
    stem = Path(name).stem if str(name).endswith(".toml") else str(name)
    return Path(directory) / f"{stem}.json"


def record_fix(name: str) -> str:
    """What to do about a golden record that cannot be read."""
    return f"restore it from git, or make it again with smc-mj golden --update {name}"


def load(name: str, directory: Path = GOLDEN_DIR) -> dict:
    """A scenario's golden record; a missing or unreadable one is a one-line error saying
    how to make it."""
    from smc_mj.inputs import read_json

    path = record_path(name, directory)
    if not path.exists():
        from smc_mj.errors import ConfigError

        raise ConfigError(
            f"{path}: no golden record for {name}; make it with smc-mj golden --update {name}"
            + ("" if Path(directory) == GOLDEN_DIR else f" --golden-dir {directory}")
        )
    rec = read_json(path, what="golden record", fix=record_fix(name))
    if not isinstance(rec.get("metrics"), dict):
        from smc_mj.errors import ConfigError

        raise ConfigError(
            f"{path}: the golden record has no metrics table, not as smc-mj writes it; {record_fix(name)}"
        )
    return rec


def save(name: str, record: dict, directory: Path = GOLDEN_DIR) -> Path:
    from smc_mj.atomic import write_json

    Path(directory).mkdir(parents=True, exist_ok=True)
    return write_json(record_path(name, directory), record, sort_keys=True)
