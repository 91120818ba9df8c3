"""Per-sample records and sweep tables in formats any tool loads: Parquet (pyarrow) and
CSV, beside ``trajectory.npz`` and ``results.csv``.

A run's record becomes one column per scalar series: ``t``, ``sigma``, ``e_hat``, and
for the matrix-valued ones one column per component, named by the view's states where
they have names (``x.angle``, ``x_dot.angle``, ``x_hat.angle``) and by index otherwise
(``u.0``, ``y.0``, ``qpos.3``); disturbances keep their ``dist_<label>`` names.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

FORMATS = ("parquet", "csv")
STATE_SERIES = ("x", "x_dot", "x_hat")


def record_columns(arrays: dict, state_names=()) -> dict[str, np.ndarray]:
    """Flat ``column -> (N,)`` mapping of a run's arrays (see the module docstring)."""
    cols: dict[str, np.ndarray] = {}
    for key, a in arrays.items():
        a = np.asarray(a)
        if a.ndim == 1:
            cols[key] = a
            continue
        names = state_names if key in STATE_SERIES and len(state_names) == a.shape[1] else None
        for j in range(a.shape[1]):
            cols[f"{key}.{names[j] if names else j}"] = a[:, j]
    return cols


def _arrow(columns: dict):
    import pyarrow as pa

    return pa.table({k: pa.array(np.asarray(v)) for k, v in columns.items()})


def _write(table, path: Path, fmt: str) -> Path:
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    from smc_mj.atomic import write_bytes
    from smc_mj.errors import ConfigError

    sink = pa.BufferOutputStream()
    if fmt == "parquet":
        pq.write_table(table, sink)
    elif fmt == "csv":
        pacsv.write_csv(table, sink)
    else:
        raise ConfigError(f"--format: unknown {fmt!r}; valid: {', '.join(FORMATS)}")
    return write_bytes(path, sink.getvalue().to_pybytes())


def write_record(arrays: dict, directory: Path, fmt: str, *, state_names=()) -> Path:
    """``trajectory.<fmt>`` in ``directory`` (atomically); returns its path."""
    return _write(_arrow(record_columns(arrays, state_names)), Path(directory) / f"trajectory.{fmt}", fmt)


def write_sweep_table(csv_path: Path, fmt: str) -> Path | None:
    """``results.parquet`` beside ``results.csv`` (column types inferred); ``None`` for
    ``csv`` (the CSV is always written)."""
    import pyarrow.csv as pacsv

    if fmt == "csv":
        return None
    csv_path = Path(csv_path)
    return _write(pacsv.read_csv(csv_path), csv_path.with_suffix(f".{fmt}"), fmt)
