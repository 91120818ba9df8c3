"""``smc-mj golden``, ``compare``, ``margin``, ``tune``, ``init``, ``sweep`` and ``report``: the
commands over many runs and what they write."""

from __future__ import annotations

import sys

from smc_mj.cli.common import _close_bar, _progress
from smc_mj.errors import ConfigError


def golden_targets(items, proj=None) -> list[str]:
    """``smc-mj golden``'s scenarios: scenario files, the scenario files of directories
    (:func:`smc_mj.scenario.project.scenario_files`), and names: the project's scenario of
    that name (``proj``, a :class:`~smc_mj.scenario.project.Project`) or a shipped one."""
    from pathlib import Path

    from smc_mj.scenario.project import scenario_files

    own = {f.stem: f for f in proj.scenario_files()} if proj is not None else {}
    out: list[str] = []
    for it in items:
        p = Path(it)
        if p.is_dir() or p.suffix == ".toml":
            out += [str(f) for f in scenario_files([p])]
        else:
            out.append(str(own[it]) if it in own else it)
    return out


def cmd_golden(args) -> int:
    """Compare scenarios' metrics with their golden bands; ``--update`` measures the bands
    from each metric's sensitivity to every tunable field +-10 % (:mod:`smc_mj.studies.golden`)."""
    from pathlib import Path

    from smc_mj.scenario import list_scenarios, load_scenario, project
    from smc_mj.studies import golden

    proj = project.find()  # a user's [tool.smc-mj]: their scenarios and golden directory
    if args.fast:
        names = args.scenarios or list(golden.FAST_CASES)
        directory = golden.FAST_DIR
    else:
        if args.scenarios:
            names = golden_targets(args.scenarios, proj)
        elif proj is not None:
            names = [str(f) for f in proj.scenario_files()]
        else:
            names = [n for n, _ in list_scenarios()]
        directory = proj.golden_dir if proj is not None else golden.GOLDEN_DIR
    if args.golden_dir:
        directory = Path(args.golden_dir)
    base_of = lambda n: [*(golden.FAST_CASES.get(n, []) if args.fast else []), *(args.set or [])]  # noqa: E731
    label = lambda n: Path(n).stem if n.endswith(".toml") else n  # noqa: E731
    if args.update:
        existing = {n: golden.load(n, directory) for n in names if golden.record_path(n, directory).exists()}
        seeds = proj.seeds if proj is not None and not args.fast else None
        plans = {n: golden.plan(n, base_of(n), seeds=seeds) for n in names}
        jobs = [j for n in names for j in plans[n][0]]
        print(f"measuring bands: {len(jobs)} runs over {args.workers or 'all'} cores", file=sys.stderr)
        results = iter(golden.run_many(jobs, workers=args.workers))
        bad = 0
        for n in names:
            res = {lab: next(results) for lab in plans[n][1]}
            spec, _ = load_scenario(n)
            rec = golden.record_of(n, res, base_of(n))
            if spec.margins and not args.fast and not args.no_margins:
                rec["margins"] = golden.margins_of(n, spec, base_of(n), workers=args.workers)
            elif not args.fast and n in existing and "margins" in existing[n]:
                rec["margins"] = existing[n]["margins"]  # --no-margins keeps what was measured
            path = golden.save(n, rec, directory)
            loose = golden.unbitten(rec)
            bad += bool(loose)
            print(
                f"{label(n):<34} {len(rec['metrics'])} banded, {len(rec['bites'])} perturbations"
                + (
                    f"; NO METRIC LEAVES ITS BAND for {', '.join(loose)} (declare them in "
                    "metrics.insensitive with the reason)"
                    if loose
                    else ""
                )
                + f" -> {path}"
            )
            for key, m in rec.get("margins", {}).items():
                bad += m["status"] == "nominal_fails"
                print(
                    f"    margin {key}: {m['margin']:.4g} (safe to {m['safe']:.6g}) "
                    f"- {golden.margin_band(m):.3g} [{m['status']}]"
                    + {
                        "found": "",
                        "beyond_range": " - safe to the range's end: the guard is that it stays so",
                        "nominal_fails": " - THE SCENARIO ITSELF FAILS THE CRITERION",
                    }[m["status"]]
                )
        return 1 if bad else 0
    from smc_mj.inputs import interpreting

    records = {n: golden.load(n, directory) for n in names}  # a missing or bad record: before any run
    results = list(golden.run_many([(n, base_of(n)) for n in names], workers=args.workers))
    failed = 0
    for n, m in zip(names, results, strict=True):
        record = records[n]
        if m.get("status") in ("failed", "diverged"):  # no metrics to compare: say why
            failed += 1
            print(f"{label(n):<34} RUN {m['status'].upper()}: {m.get('reason', '')}")
            continue
        with interpreting(golden.record_path(n, directory), what="golden record", fix=golden.record_fix(n)):
            rows = golden.compare(m, record)
            lines = golden.band_table(rows, record, indent="    ")
        out = [r for r in rows if not r[3]]
        failed += bool(out)
        print(f"{label(n):<34} {'ok' if not out else 'OUT OF BAND'} ({len(rows)} banded)")
        for line in lines:
            print(line)
        recorded = record.get("margins", {})
        if recorded and not args.fast and not args.no_margins:
            spec, _ = load_scenario(n, overrides=base_of(n))
            rows = golden.compare_margins(golden.margins_of(n, spec, base_of(n), workers=args.workers), recorded)
            shrank = [r for r in rows if not r[4]]
            failed += bool(shrank) and not out
            print(f"    margins {'kept' if not shrank else 'SHRANK'} ({len(rows)} guarded)")
            for key, v, g, band, _ in shrank:
                print(f"    margin {key}: {v:.6g} vs golden {g:.6g} - {band:.3g}")
    print(f"{len(names) - failed} passed, {failed} failed")
    return 1 if failed else 0


def cmd_compare(args) -> int:
    """The thesis' designs beside the baselines, one table per plant (:mod:`smc_mj.studies.compare`)."""
    from pathlib import Path

    from smc_mj.outputs import progress
    from smc_mj.studies import compare

    result = compare.compare(
        args.scenarios or None, workers=args.workers, margins=args.margins, on_done=progress.callback("compare runs")
    )
    paths = compare.write(result, Path(args.out))
    print(compare.markdown(result))
    print(f"wrote {', '.join(str(p) for p in paths[:2])} and {len(paths) - 2} plot(s)")
    bad = [r["scenario"] for g in result["groups"] for r in g["rows"] if r["status"] != "ok"]
    if bad:
        print(f"diverged: {', '.join(bad)}")
    return 1 if bad else 0


def cmd_margin(args) -> int:
    """How far fields may move before a criterion fails (:mod:`smc_mj.studies.margin`)."""
    from pathlib import Path

    from smc_mj.atomic import write_json
    from smc_mj.outputs import progress
    from smc_mj.studies import margin

    bar = {}  # opened at the first run: a bad input is one line, no bar before it

    def done(n: int) -> None:
        if "b" not in bar:
            bar["b"] = progress.bar("margin runs", None)
        bar["b"].update(n)

    try:
        rec = margin.measure(
            args.scenario,
            args.vary,
            base=args.set or [],
            criterion=args.criterion or [],
            tol=args.tol,
            coarse=args.coarse,
            workers=args.workers,
            backend=args.backend,
            scheduler=args.scheduler,
            on_done=done,
        )
    finally:
        if "b" in bar:
            progress.close(bar["b"])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "margin.json", rec)
    plot = margin.plot(rec, out / "margin.png")
    print(f"criterion: {rec['criterion']}; {len(rec['runs'])} runs")
    for line in margin.summary_lines(rec):
        print(line)
    print(f"wrote {out / 'margin.json'} and {plot}")
    return 1 if any(m["status"] == "nominal_fails" for m in rec["margins"]) else 0


def cmd_tune(args) -> int:
    """Robust gain tuning with optuna (:mod:`smc_mj.studies.tune`)."""
    from pathlib import Path

    from smc_mj.outputs import progress
    from smc_mj.studies import tune

    p = tune.plan(
        args.scenario,
        args.param,
        objective=args.objective,
        robust=args.robust or [],
        samples=args.samples,
        percentile=args.percentile,
        seed=args.seed,
        sampler=args.sampler,
        base=args.set or [],
    )
    bar = progress.bar("tune trials", args.trials)

    def on_trial(k, n, value, best):
        bar.n = k
        bar.set_postfix_str(f"best {best:.4g}", refresh=False)
        bar.refresh()

    try:
        rec = tune.run_study(
            p,
            trials=args.trials,
            out=Path(args.out),
            workers=args.workers,
            backend=args.backend,
            scheduler=args.scheduler,
            force=args.force,
            on_trial=on_trial,
        )
    finally:
        progress.close(bar)
    best, start = rec["best"], rec["start"]
    print(
        f"{rec['trials']} trials; best {p.metric} {best['objective']:.6g} at trial {best['trial']}"
        + ("" if start is None else f" (the start, the scenario's gains: {start['objective']:.6g})")
    )
    for k, v in best["values"].items():
        print(f"    {k} = {v!r}")
    print(f"wrote {rec['best_scenario']}, {Path(args.out) / 'trials.csv'} and {Path(args.out) / 'convergence.png'}")
    return 0


def cmd_init(args) -> int:
    """A starter project for a user's own regression suite (:mod:`smc_mj.cli.starter`)."""
    from pathlib import Path

    from smc_mj.cli.starter import write_starter

    files = write_starter(Path(args.dir), force=args.force, workers=args.workers)
    for f in files:
        print(f"wrote {f}")
    print(f"next: cd {args.dir} && pytest")
    return 0


def cmd_sweep(args) -> int:
    """Grid or Monte-Carlo sweep of one scenario."""
    from pathlib import Path

    from smc_mj.scenario import load_scenario
    from smc_mj.studies import sweep
    from smc_mj.studies.runs import default_batch, sweep_batch_worker, sweep_worker

    base = list(args.set or [])
    spec0, _ = load_scenario(args.scenario, overrides=base)  # a bad scenario fails here, once
    if args.samples < 1:
        raise ConfigError(f"--samples: must be >= 1, got {args.samples}")
    varies = [sweep.parse_vary(v) for v in args.vary]
    points = sweep.expand(varies, samples=args.samples, seed=args.seed)
    for p in points:  # every point is valid before the first run starts
        try:
            load_scenario(args.scenario, overrides=[*base, *sweep.overrides_of(p)])
        except ConfigError as err:
            raise ConfigError(f"--vary {', '.join(f'{k}={v!r}' for k, v in p.items())}: {err}") from None
    out = Path(args.out)

    progress = _progress("sweep")

    batch = args.batch
    if batch is None:
        batch = default_batch(spec0, [v.field for v in varies], len(points), workers=args.workers, backend=args.backend)
    table = sweep.run_sweep(
        sweep_worker,
        args.scenario,
        points,
        out=out,
        workers=args.workers,
        base_overrides=base,
        batch=batch,
        batch_worker=sweep_batch_worker,
        backend=args.backend,
        scheduler=args.scheduler,
        trajectories=args.trajectories,
        progress=progress,
        force=args.force,
    )
    _close_bar()
    from smc_mj.atomic import write_json
    from smc_mj.scenario import bound_for, build, run_units

    built0 = build(spec0, where=args.scenario)
    write_json(out / "units.json", run_units(built0, bound_for(built0)))  # the report's axes
    if args.format:
        from smc_mj.outputs.tables import write_sweep_table

        write_sweep_table(table, args.format)
    rows = sweep.read_table(table)
    status = {s: sum(r["status"] == s for r in rows) for s in ("ok", "diverged", "failed")}
    checks_failed = sum(r["status"] == "ok" and r.get("checks_passed") != "True" for r in rows)
    print(
        f"{len(rows)} runs: " + ", ".join(f"{v} {k}" for k, v in status.items()) + f"; checks fail in {checks_failed}"
    )
    print(f"wrote {table}")
    bad = status["diverged"] + status["failed"] + checks_failed
    if bad and not args.allow_failures:
        print(
            f"smc-mj: {bad} of {len(rows)} runs diverged, failed or failed a check "
            "(--allow-failures when they are data)",
            file=sys.stderr,
        )
        return 1
    return 0


SAMPLER_CHOICES = ("tpe", "cmaes")  # smc_mj.studies.tune_plan.SAMPLERS, without importing it for --help


def cmd_report(args) -> int:
    """One static HTML page for run directories."""
    from pathlib import Path

    from smc_mj.outputs.report import write_report

    existed = Path(args.out).exists()
    path = write_report([Path(d) for d in args.dirs], Path(args.out))
    print(f"{'replaced' if existed else 'wrote'} {path.resolve()}")
    return 0
