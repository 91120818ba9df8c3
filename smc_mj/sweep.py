"""Robustness sweeps: grid or seeded Monte-Carlo over any scenario field.

``--vary FIELD=SPEC`` with SPEC one of

* ``1.0,1.5,2.0`` - grid values (TOML literals, so strings and lists work too);
* ``linspace(a,b,n)`` / ``logspace(a,b,n)`` - a grid of n values (logspace: 10^a..10^b);
* ``uniform(a,b)`` / ``loguniform(a,b)`` / ``normal(mu,sd)`` - drawn ``--samples`` times
  from one ``numpy.random.Generator`` seeded with ``--seed``.

Grid fields form a Cartesian product; random fields add ``--samples`` draws to
each grid point. Every run is identified by the hash of its overrides, so an
interrupted sweep resumes and skips finished runs. A run that diverges or
fails is recorded (status and reason) and the sweep goes on.

Backends: ``local`` (a process pool over the cores, one BLAS thread per
worker) and ``dask`` (an existing Dask distributed cluster at ``--scheduler``;
no home-made scheduler). The worker function is supplied by the caller.
"""

from __future__ import annotations

import csv
import hashlib
import itertools
import json
import os
import re
import time
import tomllib
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from smc_mj.errors import ConfigError

_FN = re.compile(r"^(linspace|logspace|uniform|loguniform|normal)\((.*)\)$")
RANDOM = ("uniform", "loguniform", "normal")


@dataclass(frozen=True)
class Vary:
    """One varied field: ``kind`` is ``grid`` (``values``) or a distribution (``params``)."""

    field: str
    kind: str
    values: tuple = ()
    params: tuple = ()


def _literal(text: str):
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        raise ConfigError(f"--vary: {text!r} is not a TOML value") from None


def parse_vary(text: str) -> Vary:
    """Parse ``FIELD=SPEC`` (see module docstring)."""
    if "=" not in text:
        raise ConfigError(f"--vary {text!r}: write FIELD=SPEC, e.g. controller.k=4.0,5.0,6.0")
    field, spec = (s.strip() for s in text.split("=", 1))
    m = _FN.match(spec)
    if m:
        kind, args = m.group(1), [float(_literal(a)) for a in m.group(2).split(",")]
        need = 3 if kind in ("linspace", "logspace") else 2
        if len(args) != need:
            raise ConfigError(f"--vary {field}: {kind} takes {need} arguments, got {len(args)}")
        if kind in ("linspace", "logspace"):
            n = int(args[2])
            if n < 1:
                raise ConfigError(f"--vary {field}: {kind} needs n >= 1")
            vals = np.linspace(args[0], args[1], n) if kind == "linspace" else np.logspace(args[0], args[1], n)
            return Vary(field, "grid", tuple(float(v) for v in vals))
        return Vary(field, kind, params=tuple(args))
    values = tuple(_literal(v) for v in _split(spec))
    return Vary(field, "grid", values)


def _split(spec: str) -> list[str]:
    """Split on commas outside brackets and quotes."""
    out, depth, cur, quote = [], 0, "", None
    for ch in spec:
        if quote:
            quote = None if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append(cur)
            cur = ""
            continue
        cur += ch
    out.append(cur)
    return [s.strip() for s in out if s.strip()]


def expand(varies: list[Vary], *, samples: int = 1, seed: int = 0) -> list[dict]:
    """The sweep's points: ``field -> value`` dicts."""
    grid = [v for v in varies if v.kind == "grid"]
    rand = [v for v in varies if v.kind in RANDOM]
    rng = np.random.default_rng(seed)
    points = []
    for combo in itertools.product(*(v.values for v in grid)) if grid else [()]:
        base = {v.field: val for v, val in zip(grid, combo)}
        if not rand:
            points.append(base)
            continue
        for _ in range(samples):
            p = dict(base)
            for v in rand:
                a, b = v.params
                if v.kind == "uniform":
                    p[v.field] = float(rng.uniform(a, b))
                elif v.kind == "loguniform":
                    p[v.field] = float(np.exp(rng.uniform(np.log(a), np.log(b))))
                else:
                    p[v.field] = float(rng.normal(a, b))
            points.append(p)
    return points


def toml_value(v) -> str:
    """A TOML literal for a plain value (number, bool, string, list, table)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise ConfigError(f"--vary: cannot write {v!r} as TOML")


def overrides_of(point: dict) -> list[str]:
    """``--set`` strings for a point (values written as TOML)."""
    return [f"{k}={toml_value(v)}" for k, v in point.items()]


def run_id(point: dict) -> str:
    return hashlib.sha256(json.dumps(point, sort_keys=True).encode()).hexdigest()[:16]


def _single_thread():
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"


def run_sweep(worker, scenario: str, points: list[dict], *, out: Path, workers: int = 0,
              backend: str = "local", scheduler: str | None = None, trajectories: bool = False,
              base_overrides=(), batch: int = 0, batch_worker=None, progress=None) -> Path:
    """Run ``worker(scenario, overrides, traj_dir) -> row dict`` for every point not yet in
    ``out/results.csv``; append each row as it finishes. ``base_overrides`` apply to every
    run before the point's own. With ``batch > 0`` the runs are grouped in chunks of up to
    ``batch`` and each chunk goes to ``batch_worker(scenario, [overrides...], [traj_dir...])
    -> [row...]`` (one process per chunk, the physics of a chunk on a thread pool).
    Returns the CSV path."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    table = out / "results.csv"
    done = {r["run_id"] for r in _rows(table)} if table.exists() else set()
    last_fields = None
    todo = [p for p in points if run_id(p) not in done]
    (out / "sweep.json").write_text(json.dumps({"scenario": scenario, "fields": sorted(
        {k for p in points for k in p}), "points": len(points)}, indent=2))
    jobs = [(scenario, [*base_overrides, *overrides_of(p)],
             str(out / "runs" / run_id(p)) if trajectories else None, p) for p in todo]
    n_total, n_done = len(points), len(done)
    start = time.perf_counter()

    def record(point, row):
        nonlocal n_done, last_fields
        row = {"run_id": run_id(point), **{f"in:{k}": json.dumps(v) for k, v in point.items()}, **row}
        with table.open("a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(row))
            if list(row) != last_fields:  # a header before rows of other columns
                w.writeheader()
                last_fields = list(row)
            w.writerow(row)
        n_done += 1
        if progress is not None:
            progress(n_done, n_total, time.perf_counter() - start, n_done - len(done))

    if batch and backend == "local":
        chunks = [jobs[i:i + batch] for i in range(0, len(jobs), batch)]
        workers = workers or os.cpu_count() or 1
        with ProcessPoolExecutor(max_workers=min(workers, max(len(chunks), 1)),
                                 initializer=_single_thread) as pool:
            futs = {pool.submit(batch_worker, scenario, [o for _, o, _, _ in ch],
                                [t for _, _, t, _ in ch]): ch for ch in chunks}
            for fut in as_completed(futs):
                for (_, _, _, p), row in zip(futs[fut], fut.result()):
                    record(p, row)
    elif backend == "local":
        workers = workers or os.cpu_count() or 1
        with ProcessPoolExecutor(max_workers=workers, initializer=_single_thread) as pool:
            futs = {pool.submit(worker, s, o, t): p for s, o, t, p in jobs}
            for fut in as_completed(futs):
                record(futs[fut], fut.result())
    elif backend == "dask":
        if not scheduler:
            raise ConfigError("--scheduler: the dask backend needs a scheduler address (tcp://host:port)")
        from distributed import Client, as_completed as dask_completed

        with Client(scheduler) as client:
            futs = {client.submit(worker, s, o, t, pure=False): p for s, o, t, p in jobs}
            for fut in dask_completed(list(futs)):
                record(futs[fut], fut.result())
    else:
        raise ConfigError(f"--backend: unknown {backend!r}; valid: local, dask")
    _canonical_order(table, [run_id(p) for p in points])
    return table


def _canonical_order(table: Path, order: list[str]) -> None:
    """Rewrite the table in the sweep's point order with one header (rows may
    have finished in any order, and diverged rows have fewer columns)."""
    if not table.exists():
        return
    data = _rows(table)
    fields = []
    for d in data:
        fields += [k for k in d if k not in fields]
    pos = {rid: i for i, rid in enumerate(order)}
    data.sort(key=lambda d: pos.get(d["run_id"], len(pos)))
    with table.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        for d in data:
            w.writerow({k: d.get(k, "") for k in fields})


def _rows(path: Path) -> list[dict]:
    """Rows of a table that may hold several header lines (rows appended as they finish)."""
    header, data = None, []
    with Path(path).open() as f:
        for r in csv.reader(f):
            if r and r[0] == "run_id":
                header = r
            elif r and header:
                data.append(dict(zip(header, r)))
    return data


def read_table(path: Path) -> list[dict]:
    """The rows of ``results.csv``."""
    return _rows(path)
