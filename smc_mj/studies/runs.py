"""The runs of sweeps, margins and tuning: one scenario run (or a batch of runs of
one model) turned into results-table rows, picklable for process pools and Dask, and
:func:`point_runner`, which runs ``field -> value`` points of a scenario through
:func:`smc_mj.studies.sweep.dispatch`."""

from __future__ import annotations


def sweep_worker(scenario: str, overrides: list[str], traj_dir: str | None) -> dict:
    """One sweep run: ``{"status", "reason", metrics..., checks_passed}`` (picklable, top level)."""

    def load():
        from smc_mj.scenario import build, load_scenario

        spec, path = load_scenario(scenario, overrides=overrides)
        return spec, build(spec, where=str(path))

    return _guarded_row(load, traj_dir)


def _guarded_row(load, traj_dir: str | None) -> dict:
    """The row of the run ``load()`` gives as ``(spec, built)``: its results, or a diverged or
    failed row with the reason (a failing run is recorded, the sweep goes on)."""
    from smc_mj.errors import PlantDiverged
    from smc_mj.harness.runner import run_analytic, run_closed_loop

    try:
        spec, built = load()
        run = run_analytic if built.analytic else run_closed_loop
        rec = run(built.plant, built.controller, **built.run_kwargs)
        return _sweep_row(built, spec, rec, traj_dir)
    except PlantDiverged as err:
        return {"status": "diverged", "reason": str(err), "diverged_at": err.time}
    except Exception as err:  # noqa: BLE001 - a failing run is recorded, the sweep goes on
        return {"status": "failed", "reason": " ".join(f"{type(err).__name__}: {err}".split())}


def _sweep_row(built, spec, rec, traj_dir) -> dict:
    """The results-table row of one finished run (metrics, bound flag, checks), and its
    trajectory if asked for."""
    from pathlib import Path

    import numpy as np

    from smc_mj.scenario import checks_of, judged

    m, verdict = judged(built, rec)
    row = {"status": "ok", "reason": "", **{k: v for k, v in m.items() if k != "within_bound"}}
    row["within_bound"] = "" if m["within_bound"] is None else m["within_bound"]
    row["bound_verdict"] = "" if verdict is None else verdict.verdict
    row["checks_passed"] = all(ok for _, ok, _ in checks_of(built, m, verdict))
    if traj_dir:
        Path(traj_dir).mkdir(parents=True, exist_ok=True)
        np.savez(Path(traj_dir) / "trajectory.npz", **rec.arrays())
    return row


BATCHABLE = ("perturbations", "x0", "disturbances", "seed", "measurement", "description")


def sweep_batch_worker(scenario: str, overrides_list: list[list[str]], traj_dirs) -> list[dict]:
    """Runs of one scenario that differ only in plant parameters, initial state,
    disturbances, seed or measurement, advanced together on ``mujoco.batch``; where the
    compiled loop takes the runs (``--batch`` asked of a scenario it covers), each on it
    in turn, which is faster than ``mujoco.batch``'s numpy loop at every batch size."""
    from smc_mj.errors import ConfigError, PlantDiverged
    from smc_mj.harness import compiled_cover
    from smc_mj.scenario import build, load_scenario

    specs = [load_scenario(scenario, overrides=o)[0] for o in overrides_list]
    ref = {k: v for k, v in specs[0].model_dump().items() if k not in BATCHABLE}
    for sp in specs[1:]:
        for k, v in sp.model_dump().items():
            if k not in BATCHABLE and v != ref[k]:
                raise ConfigError(
                    f"--batch: field {k!r} differs between runs; a batch may vary only "
                    f"{', '.join(BATCHABLE[:-1])} (use the process pool otherwise)"
                )
    first = build(specs[0])
    if compiled_cover.path_for(first)[0] == "loop":  # the first run is the one just built
        rest = zip(overrides_list[1:], traj_dirs[1:], strict=True)
        return [_guarded_row(lambda: (specs[0], first), traj_dirs[0]), *(sweep_worker(scenario, o, t) for o, t in rest)]
    builts = [build(sp, batch=len(specs)) for sp in specs]
    b0 = builts[0]
    if b0.analytic:
        raise ConfigError("--batch: analytic plants are not batched; use the process pool")
    try:
        recs = batched_records(builts, specs)
    except PlantDiverged:
        # one simulation of the batch diverged: run each alone, so that only the runs that
        # truly diverge are reported so (the batch stops as a whole)
        return [sweep_worker(scenario, o, t) for o, t in zip(overrides_list, traj_dirs, strict=True)]
    return [_sweep_row(b, sp, rec, tdir) for b, sp, rec, tdir in zip(builts, specs, recs, traj_dirs, strict=True)]


def batched_records(builts, specs) -> list:
    """The :class:`~smc_mj.harness.runner.Record` of each built run (one scenario's runs, built
    with ``batch=len(builts)``), advanced together on ``mujoco.batch`` in this process."""
    from smc_mj.harness.runner import run_batched

    kw = builts[0].run_kwargs
    return run_batched(
        [b.plant for b in builts],
        builts[0].controller,
        duration=kw["duration"],
        x0s=[b.run_kwargs["x0"] for b in builts],
        view=kw["view"],
        sensors=kw["sensors"],
        reference=kw["reference"],
        disturbances=[b.run_kwargs["disturbances"] for b in builts],
        corruptions=kw["corruptions"],
        seeds=[sp.seed for sp in specs],
        controller_reset=kw["controller_reset"],
        truth=kw["truth"],
        nthread=1,  # the process pool is the parallelism: no oversubscription
    )


def default_batch(spec, fields, n_points: int, *, workers: int = 0, backend: str = "local") -> int:
    """The ``--batch`` a sweep of ``n_points`` runs varying ``fields`` of ``spec`` uses by
    default: runs of one MuJoCo model that differ only in the :data:`BATCHABLE` fields are
    batched (local: a chunk per worker; dask: all of them, shared out over the cluster's
    threads), unless a run of ``spec`` takes the compiled loop; runs the compiled loop
    takes, analytic models, plants with their own Python force law and structural changes
    run one per process (0): the compiled loop, one run per process, is faster than
    ``mujoco.batch``, whose loop is numpy's (`smc-mj bench`'s batch and sweep rows)."""
    import os

    from smc_mj.harness import compiled_cover
    from smc_mj.plants.models import plant_classes
    from smc_mj.scenario import build

    plant_cls = plant_classes().get(spec.model)
    batchable = {f.split(".")[0] for f in fields} <= set(BATCHABLE) and plant_cls is not None and plant_cls.BATCHABLE
    if not batchable or compiled_cover.path_for(build(spec))[0] == "loop":
        return 0
    workers = workers or os.cpu_count() or 1
    return -(-n_points // workers) if backend == "local" else n_points


def point_runner(
    scenario: str,
    base=(),
    *,
    workers: int = 0,
    backend: str = "local",
    scheduler: str | None = None,
    pool=None,
    on_done=None,
):
    """``run(points) -> rows``: each point (``field -> value``) of ``scenario`` with the
    ``base`` overrides first, as one sweep row (:func:`sweep_worker`), on ``backend``
    (batched where :func:`default_batch` allows). ``on_done(n)`` is called with the
    number of runs finished as each one ends."""
    from smc_mj.scenario import load_scenario
    from smc_mj.studies import sweep

    spec, _ = load_scenario(scenario, overrides=list(base))
    batches: dict[tuple, int] = {}  # a search asks again and again for the same fields

    def run(points: list[dict]) -> list[dict]:
        rows: dict[str, dict] = {}
        jobs = [(scenario, [*base, *sweep.overrides_of(p)], None, p) for p in points]
        key = (tuple(sorted({k for p in points for k in p})), len(points))
        if key not in batches:
            batches[key] = default_batch(spec, list(key[0]), key[1], workers=workers, backend=backend)
        batch = batches[key]

        def record(point, row):
            rows[sweep.run_id(point)] = row
            if on_done is not None:
                on_done(1)

        sweep.dispatch(
            jobs,
            sweep_worker,
            sweep_batch_worker,
            scenario,
            record,
            batch=batch,
            workers=workers,
            backend=backend,
            scheduler=scheduler,
            pool=pool,
        )
        return [rows[sweep.run_id(p)] for p in points]

    return run
