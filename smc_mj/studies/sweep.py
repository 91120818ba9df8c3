"""Robustness sweeps: grid or seeded Monte-Carlo over any scenario field.

``--vary FIELD=SPEC`` in the grammar of :mod:`smc_mj.scenario.vary` (grid values,
``linspace``/``logspace``, ``uniform``/``loguniform``/``normal`` drawn ``--samples`` times
from one generator seeded with ``--seed``; its names are importable from here too).
Every run is identified by the hash of its overrides, so an interrupted sweep resumes
and skips finished runs. A run that diverges or fails is recorded (status and reason)
and the sweep goes on.

Backends: ``local`` (a process pool over the cores, one BLAS thread per
worker) and ``dask`` (an existing Dask distributed cluster at ``--scheduler``;
no home-made scheduler). The worker function is supplied by the caller.
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed, wait
from pathlib import Path

from smc_mj.errors import ConfigError

# the vary grammar moved to scenario/vary.py (a scenario file's margins use it); its names stay importable here
from smc_mj.scenario.vary import (  # noqa: F401
    FUNCTIONS,
    RANDOM,
    Vary,
    expand,
    field_value,
    overrides_of,
    parse_vary,
    toml_value,
)


def run_id(point: dict) -> str:
    return hashlib.sha256(json.dumps(point, sort_keys=True).encode()).hexdigest()[:16]


def _worker_init(parent: int) -> None:
    """Worker processes: they die with their parent, one BLAS thread each (the pool is the
    parallelism), and Ctrl-C left to the parent, which stops them (no traceback from every
    worker).

    Dying with the parent: the kernel sends SIGKILL when the forking thread ends
    (``PR_SET_PDEATHSIG``; the pool forks from the thread that first submits, the command's
    main thread), and a parent already gone before that call ends the worker at once; the
    output directory's lock, inherited through ``fork``, is closed here, so it is the
    parent's alone and ends with it (:func:`smc_mj.atomic.close_inherited_locks`). A forked
    worker inherits BLAS pools the parent already loaded, for which the environment
    variables come too late: ``threadpoolctl`` limits them."""
    import signal

    from threadpoolctl import threadpool_limits

    from smc_mj.atomic import close_inherited_locks

    _die_with(parent)
    close_inherited_locks()
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    threadpool_limits(limits=1)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


#: ``prctl(2)`` option: the signal this process gets when its parent thread ends
PR_SET_PDEATHSIG = 1


def _die_with(parent: int) -> None:
    """SIGKILL this process when ``parent`` ends (Linux ``prctl``; elsewhere a daemon
    thread that polls ``getppid`` every 0.2 s), and end now if it already has."""
    import ctypes
    import signal
    import sys
    import threading

    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    else:

        def watch() -> None:
            while os.getppid() == parent:
                time.sleep(0.2)
            os._exit(1)

        threading.Thread(target=watch, name="smc-mj parent watch", daemon=True).start()
    if os.getppid() != parent:  # the parent died between the fork and prctl
        os._exit(1)


def definition_of(scenario: str, points: list[dict], *, base_overrides=(), extra: dict | None = None) -> dict:
    """What identifies a sweep: a directory holds one sweep, resumed only with the same
    definition (scenario, overrides, the points' run ids and any ``extra`` settings)."""
    return {
        "scenario": str(scenario),
        "base_overrides": list(base_overrides),
        "run_ids": [run_id(p) for p in points],
        **(extra or {}),
    }


class SweepDir:
    """A sweep's directory: ``sweep.json`` (the definition), ``rows/<run_id>.json``
    (one finished run each, written atomically: a kill at any moment loses at most the
    runs in flight), and ``results.csv`` rebuilt from the rows in the sweep's point
    order (atomically, so it is never half-written)."""

    def __init__(self, out: Path):
        self.out = Path(out)
        self.rows_dir = self.out / "rows"
        self.table = self.out / "results.csv"

    def open(self, definition: dict, *, force: bool = False) -> set[str]:
        """Check or write the definition; return the run ids already finished."""
        import shutil

        from smc_mj.atomic import remove_stale_temporaries, write_json
        from smc_mj.errors import OutputError

        meta = self.out / "sweep.json"
        if meta.exists():
            try:
                old = json.loads(meta.read_text()).get("definition")
            except (json.JSONDecodeError, OSError, UnicodeDecodeError, RecursionError, ValueError, AttributeError):
                old = None  # not a definition: a different sweep (refused without --force)
            if old != definition and not force:
                raise OutputError(
                    f"--out {self.out}: holds another sweep (a different scenario, "
                    "--set, --vary, --samples or --seed); give a new --out, or --force "
                    "to discard it"
                )
        elif self.out.exists() and any(self.out.iterdir()) and not force:
            raise OutputError(
                f"--out {self.out}: exists and is not a sweep directory; give a new "
                "--out, or --force to replace its contents"
            )
        if force:
            for p in (self.rows_dir, self.out / "runs"):
                shutil.rmtree(p, ignore_errors=True)
            for p in (self.table, self.out / "results.parquet"):
                p.unlink(missing_ok=True)
        self.rows_dir.mkdir(parents=True, exist_ok=True)
        remove_stale_temporaries(self.out)
        write_json(
            meta, {"scenario": definition["scenario"], "points": len(definition["run_ids"]), "definition": definition}
        )
        return set(self.finished())

    def finished(self) -> dict[str, dict]:
        """``run_id -> row`` of every finished run."""
        out = {}
        for f in sorted(self.rows_dir.glob("*.json")):
            try:
                row = json.loads(f.read_text())
            except (json.JSONDecodeError, OSError, UnicodeDecodeError, RecursionError, ValueError):
                continue  # cannot happen with atomic writes; a foreign file is ignored (its run redone)
            if isinstance(row, dict) and isinstance(row.get("run_id"), str):
                out[row["run_id"]] = row
        return out

    def add(self, row: dict) -> None:
        from smc_mj.atomic import write_json

        write_json(self.rows_dir / f"{row['run_id']}.json", row, indent=None)

    def write_table(self, order: list[str]) -> Path:
        """``results.csv``: one header, the rows in the sweep's point order."""
        import io

        from smc_mj.atomic import plain, write_bytes

        rows = self.finished()
        pos = {rid: i for i, rid in enumerate(order)}
        data = sorted(rows.values(), key=lambda d: pos.get(d["run_id"], len(pos)))
        fields: list[str] = []
        for d in data:
            fields += [k for k in d if k not in fields]
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=fields)
        w.writeheader()
        for d in data:
            w.writerow({k: _cell(plain(d.get(k, ""))) for k in fields})
        write_bytes(self.table, buf.getvalue().encode())
        return self.table


def _cell(v):
    return "nan" if v is None else v


def run_sweep(
    worker,
    scenario: str,
    points: list[dict],
    *,
    out: Path,
    workers: int = 0,
    backend: str = "local",
    scheduler: str | None = None,
    trajectories: bool = False,
    base_overrides=(),
    batch: int = 0,
    batch_worker=None,
    progress=None,
    force: bool = False,
    definition_extra: dict | None = None,
) -> Path:
    """Run ``worker(scenario, overrides, traj_dir) -> row dict`` for every point not yet
    finished in ``out``; store each row as it finishes (:class:`SweepDir`). ``base_overrides``
    apply to every run before the point's own. With ``batch > 0`` the runs are grouped in
    chunks of up to ``batch`` (smaller when that would leave a worker idle: 32 runs with
    ``batch`` 32 on 2 workers are 2 chunks of 16) and each chunk goes to
    ``batch_worker(scenario, [overrides...], [traj_dir...]) -> [row...]`` (one process per
    chunk, the physics of a chunk on a thread pool). A directory holding another sweep is
    refused unless ``force``. Ctrl-C stops the workers at once and raises
    :class:`~smc_mj.errors.Interrupted` saying what was kept.
    Returns the CSV path."""
    from smc_mj.atomic import DirLock
    from smc_mj.errors import Interrupted, OutputError

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputError(f"--out {out}: is a file, not a directory; choose another path")
    lock = DirLock(out).acquire()
    try:
        return _run_locked(
            worker,
            scenario,
            points,
            out,
            workers,
            backend,
            scheduler,
            trajectories,
            base_overrides,
            batch,
            batch_worker,
            progress,
            force,
            definition_extra,
        )
    except KeyboardInterrupt:
        sd = SweepDir(out)
        kept = len(sd.finished()) if sd.rows_dir.exists() else 0
        if sd.rows_dir.exists():
            sd.write_table([run_id(p) for p in points])
        raise Interrupted(
            f"interrupted: {kept} of {len(points)} runs kept in {sd.table}; run the same command again to resume"
        ) from None
    finally:
        lock.release()


def _run_locked(
    worker,
    scenario,
    points,
    out,
    workers,
    backend,
    scheduler,
    trajectories,
    base_overrides,
    batch,
    batch_worker,
    progress,
    force,
    definition_extra,
) -> Path:
    sd = SweepDir(out)
    order = [run_id(p) for p in points]
    done = sd.open(definition_of(scenario, points, base_overrides=base_overrides, extra=definition_extra), force=force)
    todo = [p for p in points if run_id(p) not in done]
    jobs = [
        (scenario, [*base_overrides, *overrides_of(p)], str(out / "runs" / run_id(p)) if trajectories else None, p)
        for p in todo
    ]
    n_total, n_done = len(points), len(done)
    start = last_table = time.perf_counter()

    def record(point, row):
        nonlocal n_done, last_table
        sd.add(
            {"run_id": run_id(point), **{f"in:{k}": json.dumps(v, allow_nan=False) for k, v in point.items()}, **row}
        )
        n_done += 1
        if time.perf_counter() - last_table > 2.0:  # results.csv stays current while running
            sd.write_table(order)
            last_table = time.perf_counter()
        if progress is not None:
            progress(n_done, n_total, time.perf_counter() - start, n_done - len(done))

    dispatch(
        jobs, worker, batch_worker, scenario, record, batch=batch, workers=workers, backend=backend, scheduler=scheduler
    )
    return sd.write_table(order)


def dispatch(
    jobs,
    worker,
    batch_worker,
    scenario: str,
    record,
    *,
    batch: int = 0,
    workers: int = 0,
    backend: str = "local",
    scheduler: str | None = None,
    pool: ProcessPoolExecutor | None = None,
) -> None:
    """Run ``jobs`` (``(scenario, overrides, traj_dir, point)``) on ``backend`` and call
    ``record(point, row)`` as each finishes: one run per task, or with ``batch > 0``
    chunks for ``batch_worker`` (:func:`_calls`). ``local`` is a process pool over
    ``workers`` (default: every core), ``dask`` a distributed cluster at ``scheduler``.
    Sweeps, margins and tuning trials all run through here; a search that dispatches
    round after round passes its own ``pool`` (:func:`worker_pool`), so the workers'
    imports are paid once, not per round."""
    if not jobs:
        return
    if backend == "local":
        workers = workers or os.cpu_count() or 1
        calls = _calls(jobs, worker, batch_worker, scenario, batch, workers)
        if calls:
            _local_pool(calls, min(workers, len(calls)), record, batched=bool(batch), pool=pool)
    elif backend == "dask":
        if not scheduler:
            raise ConfigError("--scheduler: the dask backend needs a scheduler address (tcp://host:port)")
        from distributed import Client
        from distributed import as_completed as dask_completed

        with Client(scheduler) as client:
            # the cluster's threads are the workers a batch is shared out to
            calls = _calls(jobs, worker, batch_worker, scenario, batch, max(1, sum(client.nthreads().values())))
            futs = {client.submit(_one_blas_thread, *call, pure=False): pts for call, pts in calls}
            try:
                for fut in dask_completed(list(futs)):
                    rows = fut.result() if batch else [fut.result()]
                    for p, row in zip(futs[fut], rows, strict=True):
                        record(p, row)
            except KeyboardInterrupt:
                client.cancel(list(futs))
                raise
    else:
        raise ConfigError(f"--backend: unknown {backend!r}; valid: local, dask")


def _calls(jobs, worker, batch_worker, scenario, batch: int, workers: int) -> list:
    """``((fn, *args), points)`` per task: one run each, or with ``batch > 0`` chunks of up
    to ``batch`` runs for ``batch_worker``, never fewer chunks than ``workers`` can take
    (32 runs with ``batch`` 32 on 2 workers are 2 chunks of 16)."""
    if not batch:
        return [((worker, sc, o, t), [p]) for sc, o, t, p in jobs]
    size = max(1, min(batch, -(-len(jobs) // workers)))
    chunks = [jobs[i : i + size] for i in range(0, len(jobs), size)]
    return [
        ((batch_worker, scenario, [o for _, o, _, _ in ch], [t for _, _, t, _ in ch]), [p for *_, p in ch])
        for ch in chunks
    ]


def _one_blas_thread(fn, *args):
    """``fn(*args)`` with one BLAS/OpenMP thread (a Dask worker's threads are the
    parallelism; its numpy was imported long before, so the environment variables of
    :func:`_worker_init` would come too late: ``threadpoolctl`` limits the loaded pools)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        return fn(*args)


def worker_pool(workers: int = 0) -> ProcessPoolExecutor:
    """A process pool of ``workers`` (default: every core), one BLAS thread each, whose
    workers end with this process however it ends (:func:`_worker_init`). Every command
    that runs processes makes its pool here."""
    return ProcessPoolExecutor(
        max_workers=workers or os.cpu_count() or 1, initializer=_worker_init, initargs=(os.getpid(),)
    )


def kill_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel what has not started and kill the workers (Ctrl-C: their runs in flight are lost)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())  # no public kill in the API
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        proc.kill()


def _local_pool(calls, workers: int, record, *, batched: bool, pool: ProcessPoolExecutor | None = None) -> None:
    """Run ``calls`` (``((fn, *args), points)``) on a process pool (``pool``, kept open
    for its owner, or one of ``workers`` made for these calls); on Ctrl-C cancel what
    has not started and kill the workers (their runs in flight are lost, nothing else).
    Another error (a call that raises) kills a pool made here, but only cancels the rest
    of these calls on an owner's pool, which stays usable for its next calls."""
    own = pool is None
    pool = worker_pool(workers) if own else pool
    futs: dict = {}
    try:
        futs = {pool.submit(*call): pts for call, pts in calls}
        for fut in as_completed(futs):
            rows = fut.result() if batched else [fut.result()]
            for p, row in zip(futs[fut], rows, strict=True):
                record(p, row)
    except BaseException as exc:
        if own or isinstance(exc, KeyboardInterrupt):
            kill_pool(pool)
        else:  # an error of these calls (e.g. a bad field): the owner's pool stays usable
            for fut in futs:
                fut.cancel()
            wait(futs)
        raise
    if own:
        pool.shutdown(wait=True)


#: what to do about a sweep directory's file that cannot be read
SWEEP_FIX = "run the same smc-mj sweep again to rebuild it (--force to start over)"


def read_table(path: Path) -> list[dict]:
    """The rows of ``results.csv`` (each with a ``status``)."""
    from smc_mj.inputs import read_csv

    rows = read_csv(path, what="sweep table", fix=SWEEP_FIX)
    if rows and "status" not in rows[0]:
        raise ConfigError(f"{path}: the sweep table has no status column, not as smc-mj writes it; {SWEEP_FIX}")
    return rows
