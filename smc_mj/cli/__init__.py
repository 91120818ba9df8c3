"""The ``smc-mj`` command line.
The commands: may import every other part of smc_mj; nothing in the package imports them.

Exit codes: 0 ok; 1 a check failed or a plant diverged (a sweep: any run failed a
check, diverged or failed, unless ``--allow-failures``); 2 bad input or environment
(one line, no traceback); 130 interrupted.
"""

from __future__ import annotations

import argparse
import sys

from smc_mj.errors import ConfigError, SmcMjError


def _fmt(v) -> str:
    return "-" if v is None else f"{v:.4g}"


def cmd_validate(args) -> int:
    """Reproduce Tables 2.1-2.3 on the analytic plant (2.49), thesis numbers beside ours."""
    from smc_mj.studies import reproduce

    periods = []
    if args.periods:  # checked before anything runs
        try:
            periods = [float(p) for p in args.periods.split(",")]
        except ValueError:
            raise ConfigError(f"--periods: {args.periods!r}: give periods in s, e.g. 1e-3,1e-4") from None
        if not all(0 < p <= 0.01 for p in periods):
            raise ConfigError(f"--periods: each period must lie in (0, 0.01] s, got {args.periods!r}")
    res = reproduce.ch2_tables(progress=_progress("validate"))
    heads = {
        "table_2_1": "Table 2.1  sat, RMS sigma vs eps",
        "table_2_2": "Table 2.2  first-order UDE, RMS sigma vs tau [s]",
        "table_2_3": "Table 2.3  eps = 0.02, tau = 1 ms, sinusoidal",
    }
    for key, title in heads.items():
        print(title)
        print(f"  {'':>8} {'ours sin':>10} {'ours saw':>10} {'thesis sin':>11} {'thesis saw':>11}")
        for label, a, b, c, d in res[key]:
            print(f"  {label!s:>8} {_fmt(a):>10} {_fmt(b):>10} {_fmt(c):>11} {_fmt(d):>11}")
    ok = res["orderings_hold"]
    print("orderings of Tables 2.1-2.3:", "reproduced" if ok else "NOT reproduced")
    if periods:
        th = {r[0]: r[1] for r in reproduce.thesis_tables()["table_2_3"]["rows"]}
        print(f"Table 2.3 by control period (the scenarios use T = {reproduce.PERIOD:g} s)")
        print(f"  {'T [s]':>8} {'sat':>10} {'ude1':>10} {'ude2':>10}")
        for T, a, b, c in reproduce.by_period(periods, progress=_progress("periods")):
            print(f"  {T:>8g} {_fmt(a):>10} {_fmt(b):>10} {_fmt(c):>10}")
        print(f"  {'thesis':>8} {_fmt(th['sat']):>10} {_fmt(th['ude1']):>10} {_fmt(th['ude2']):>10}")
    return 0 if ok else 1


def _setting(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def cmd_fit(args) -> int:
    """Search the settings the thesis leaves unstated for the one set that reproduces a
    table's cells together (:mod:`smc_mj.studies.fit`); print the best set, each cell's ratio and
    the residual, and which cells no setting brings within the factor."""
    import functools
    import os

    from smc_mj.studies import fit

    run = {
        "table_2": fit.fit_ch2,
        "table_4_3": fit.fit_abs,
        "table_4": functools.partial(fit.fit_abs, tables=("table_4_3", "table_4_4")),
        "table_5": fit.fit_ch5,
    }.get(args.table)
    if run is None:
        raise ConfigError(f"fit: unknown table {args.table!r}; valid: {', '.join(fit.TABLES)}")
    kw = {k: v for k, v in (("trials", args.trials), ("batch", args.batch)) if v is not None}
    res = run(seed=args.seed, workers=args.workers or os.cpu_count() or 1, progress=_progress("fit"), **kw)
    _close_bar()
    d = res.as_dict()
    what = {
        "table_2": "Tables 2.1-2.3 together",
        "table_4_3": "Table 4.3 (ABS rig, MuJoCo)",
        "table_4": "Tables 4.3-4.4 together (ABS rig, MuJoCo)",
        "table_5": "Tables 5.2-5.3 together (vehicle, MuJoCo)",
    }
    print(
        f"{what[res.table]}: {res.trials} trials (optuna TPE, seed {res.seed}); "
        f"objective = RMS log10(ours/thesis) over the fitted cells + 1 per ordering of the "
        "thesis ours misses"
    )
    print(f"  {'setting':<15} {'shipped':>10} {'best':>10}")
    for k, v in d["best"].items():
        print(f"  {k:<15} {_setting(d['shipped'][k]):>10} {_setting(v):>10}")
    print(
        f"  {'table':<10} {'row':>16} {'column':>23} {'thesis':>10} {'shipped':>10} {'ratio':>7} "
        f"{'best':>10} {'ratio':>7}"
    )
    for c in d["cells"]:
        flag = ("" if 1 / fit.FACTOR <= c["ratio"] <= fit.FACTOR else "  outside") if c["fitted"] else "  (not fitted)"
        print(
            f"  {c['table']:<10} {c['row']:>16} {c['column']:>23} {c['thesis']:>10.4g} "
            f"{c['shipped']:>10.4g} {c['shipped_ratio']:>7.3g} {c['best']:>10.4g} "
            f"{c['ratio']:>7.3g}{flag}"
        )
    print(f"  objective: shipped {res.shipped_residual:.3f}, best {res.residual:.3f}")
    out = res.outside()
    if out:
        print(
            f"no consistent set within {fit.FACTOR:g}x: {len(out)} of {sum(c['fitted'] for c in d['cells'])} "
            "fitted cells stay outside at the best set: "
            + ", ".join(f"{res.cells[i][0]} {res.cells[i][1]} {res.cells[i][2]}" for i in out)
        )
    else:
        print(f"consistent: every fitted cell within {fit.FACTOR:g}x at the best set")
    if res.table == "table_2":
        th, best = fit.ch2_growth([c[3] for c in res.cells]), fit.ch2_growth(res.values)
        d["growth"] = {"thesis": th, "best": best, "shipped": fit.ch2_growth(res.shipped_values)}
        for key, what in (("table_2_1", "eps 0.02 -> 0.2 -> 2"), ("table_2_2", "tau 1 -> 10 -> 100 ms")):
            print(
                f"  {key} sinusoidal growth per decade of {what}: thesis "
                f"{th[key][0]:.3g}x, {th[key][1]:.3g}x; best {best[key][0]:.3g}x, "
                f"{best[key][1]:.3g}x (inside the layer at most 10x)"
            )
    if args.out:
        from pathlib import Path

        from smc_mj.atomic import write_json

        write_json(Path(args.out), d)
        print(f"wrote {args.out}")
    return 0


def cmd_check_models(args) -> int:
    """MJCF models against the thesis' analytic models, as a pass/fail table."""
    from smc_mj.plants.crosscheck import run_checks

    rows = run_checks()
    print(f"{'model':<16} {'check':<40} {'error':>10} {'tolerance':>10}  result")
    for r in rows:
        print(f"{r.model:<16} {r.check:<40} {r.error:>10.3g} {r.tolerance:>10.3g}  {'pass' if r.ok else 'FAIL'}")
    failed = sum(not r.ok for r in rows)
    print(f"{len(rows) - failed} passed, {failed} failed")
    return 1 if failed else 0


def _close_bar() -> None:
    """End a progress line left open (a run that ended early or failed)."""
    from smc_mj.outputs import progress

    progress.close_all()


def _progress(label: str):
    from smc_mj.outputs import progress

    return progress.callback(label)


def cmd_list(args) -> int:
    """The shipped scenarios and models."""
    from smc_mj.plants.registry import summaries
    from smc_mj.scenario import list_scenarios

    scen = list_scenarios()
    models = list(summaries().items())  # read from the sources: no mujoco import
    width = max(len(n) for n, _ in [*scen, *models]) + 2
    plain = lambda text: text.replace("``", "").replace(":class:", "").replace("`", "")  # noqa: E731
    print("scenarios:")
    for name, desc in scen:
        print(f"  {name:<{width}} {plain(desc)}")
    print("models:")
    for name, desc in models:
        print(f"  {name:<{width}} {plain(desc)}")
    return 0


def cmd_run(args) -> int:
    """Run one scenario and write its outputs (atomically: the run directory appears
    complete or not at all, and holds this run's files only)."""
    from pathlib import Path

    from smc_mj.atomic import RunDir
    from smc_mj.scenario import build, load_scenario

    overrides = list(args.set or [])
    if args.seed is not None:
        overrides.append(f"seed={args.seed}")
    spec, path = load_scenario(args.scenario, overrides=overrides)
    built = build(spec, where=str(path))
    out = Path(args.out or Path("renders") / path.stem)
    rd = RunDir(out)
    with rd as tmp:
        code, lines = _run_into(tmp, args, spec, path, built, overrides)
        rd.commit()
    for line in lines:
        print(line)
    print(f"wrote {out}")
    return code


def _run_into(out, args, spec, path, built, overrides) -> tuple[int, list[str]]:
    """Run ``built`` and write every output into the directory ``out``; return the exit
    code and the summary lines to print once the directory is in place."""
    import hashlib
    from importlib import metadata

    import numpy as np

    from smc_mj.atomic import strict_json, write_json
    from smc_mj.errors import ConfigError, ModelError, PlantDiverged
    from smc_mj.harness import metrics as metrics_mod
    from smc_mj.harness.runner import run_analytic, run_closed_loop
    from smc_mj.outputs.plots import plot_run
    from smc_mj.scenario import model_states, run_metrics, run_units

    manifest = {
        "scenario": str(path),
        "scenario_sha256": hashlib.sha256(
            strict_json(spec.model_dump(mode="json"), indent=None, sort_keys=True).encode()
        ).hexdigest(),
        "seed": spec.seed,
        "overrides": overrides,
        "versions": {p: metadata.version(p) for p in ("smc_mj", "mujoco", "numpy", "control", "scipy", "dm-control")},
        "gl_backend": None,
        "ffmpeg": None,
        "disturbance_labels": built.labels,
        "plant": "analytic" if built.analytic else "mujoco",
    }
    result = {
        "scenario": path.stem,
        "description": spec.description,
        "status": "ok",
        "disturbances": built.labels,
        "thesis": {
            "table": spec.metrics.thesis_table,
            "row": spec.metrics.thesis_row,
            "column": spec.metrics.thesis_column,
            "metric": spec.metrics.thesis_metric,
            "columns": spec.metrics.thesis_columns,
        },
        "actuators": actuator_summary(built),
        "assumptions": {"mode": spec.assumptions, "violations": [v.as_dict() for v in built.violations]},
    }
    diverged = None
    try:
        run = run_analytic if built.analytic else run_closed_loop
        rec = run(built.plant, built.controller, progress=_progress(path.stem), **built.run_kwargs)
    except PlantDiverged as err:
        diverged, rec = err, err.record
    except (ConfigError, ModelError) as err:  # the design met a condition it cannot handle
        _close_bar()
        raise type(err)(f"{path}: {err}") from None
    _close_bar()
    lines = []
    from smc_mj.scenario import bound_for

    bnd = bound_for(built, rec)  # once: metrics and report
    units = run_units(built, bnd)
    arrays = rec.arrays() if rec is not None else None
    xm = model_states(built, rec.t, rec.ref) if rec is not None else None
    if xm is not None:
        arrays["x_model"] = xm
    if arrays is not None:
        np.savez(out / "trajectory.npz", **arrays)
        if args.format:
            from smc_mj.outputs.tables import write_record

            write_record(arrays, out, args.format, state_names=tuple(built.view.names))
        mt = spec.metrics
        plot_run(
            arrays,
            out,
            state_names=built.view.names,
            state_units=built.view.units,
            input_unit=units["rms_u"],
            sigma_unit=units["rms_sigma"],
            model_states=xm,
            title=spec.description,
            set_point=mt.x1_reference if "x1_reference" in mt.model_fields_set else None,
        )
    if diverged is not None:
        print(f"smc-mj: {diverged}", file=sys.stderr)
        result.update(
            status="diverged",
            metrics={},
            checks=[],
            diverged={"time": diverged.time, "joint": diverged.joint, "message": str(diverged)},
        )
        manifest["status"] = "diverged"
        write_json(out / "metrics.json", result)
        write_json(out / "manifest.json", manifest)
        return 1, lines
    with np.errstate(all="ignore"):
        m = run_metrics(built, rec, bound=bnd)
    checks = metrics_mod.evaluate_checks(m, spec.metrics.checks)
    result["metrics"] = metrics_mod.applicable(m)  # NaN: the metric does not apply to the run
    result["units"] = {k: units[k] for k in result["metrics"] if k in units}
    result["checks"] = [{"check": c, "passed": ok, "value": v} for c, ok, v in checks]
    if bnd is not None:
        result["bound"] = {
            "source": bnd.source,
            "order": bnd.order,
            "allowance": bnd.allowance,
            "mu": "declared" if bnd.mu is not None else "measured",
            "margin_e_tilde": m["margin_e_tilde"],
            "margin_sigma": m["margin_sigma"],
            "margin_tracking": m["margin_tracking"],
            "inputs": dict(bnd.inputs),
            "within_bound": m["within_bound"],
        }
    if not all(ok for _, ok, _ in checks):
        result["status"] = "check failed"
    if args.render and built.analytic:
        print(f"smc-mj: render skipped: {spec.model} is an analytic model with nothing to show", file=sys.stderr)
    elif args.render:
        from smc_mj.outputs import gl
        from smc_mj.outputs.render import RenderUnavailable, force_arrows, render_run

        manifest["gl_backend"] = gl.BACKEND
        if gl.NOTE and not gl.BLOCKED:
            print(f"smc-mj: note: {gl.NOTE}", file=sys.stderr)
            manifest["gl_note"] = gl.NOTE
        forces = force_arrows(built.plant, built.run_kwargs["disturbances"])
        try:
            result["video"] = render_run(
                built.plant,
                arrays,
                out / "video.mp4",
                forces=forces,
                label=f"render {path.stem}",
                units={"sigma": units["rms_sigma"], "u": units["rms_u"]},
                preset=args.render_quality,
                **built.plant.render_options(arrays),
            )
            from smc_mj.outputs.render import ffmpeg_path

            manifest["ffmpeg"] = ffmpeg_path()
        except RenderUnavailable as err:
            print(f"smc-mj: render skipped: {err}", file=sys.stderr)
            manifest["render"] = f"skipped: {err}"
            manifest["gl_backend"] = None
    write_json(out / "metrics.json", result)
    manifest["status"] = result["status"]
    write_json(out / "manifest.json", manifest)
    for k in ("rms_sigma", "ub_sigma", "rms_tracking", "rms_e_tilde", "ub_e_tilde", "rms_u", "initial_u", "chattering"):
        if k in result["metrics"]:
            lines.append(f"  {k:<14} {metrics_mod.with_unit(m[k], units[k])}")
    if bnd is not None:
        sig = f", |sigma| {m['margin_sigma']:.3g}" if np.isfinite(m["margin_sigma"]) else ""
        if np.isfinite(m["margin_tracking"]):
            sig += f", tracking {m['margin_tracking']:.3g}"
        lines.append(
            f"  bound {bnd.source}: |e~| at {m['margin_e_tilde']:.3g}{sig} of the bound "
            f"(mu {m['mu']:.3g}, {'declared' if bnd.mu is not None else 'measured'}): "
            f"{'inside' if m['within_bound'] else 'OUTSIDE'}"
            + (
                f" (e jumps {m['e_jumps']} times in the window: the theorem assumes e continuous)"
                if m.get("e_jumps")
                else ""
            )
        )
    if m.get("within_limits") is not None:
        act = result["actuators"]
        lines.append(
            f"  actuators {act['mode']}: demand peak "
            f"{metrics_mod.with_unit(m['peak_u_demand'], units['rms_u'])} in range "
            f"{act['range']}: {'within' if m['within_limits'] else 'OUTSIDE'} "
            f"({100 * m['limit_fraction']:.3g} % of samples past the limit)"
        )
    for c, ok, v in checks:
        lines.append(f"  check {c:<28} {'pass' if ok else 'FAIL'} ({v:.4g})")
    for v in built.violations:  # assumptions = "warn": built outside them on purpose
        lines.append(f"  outside {v.line()}")
    return (0 if all(ok for _, ok, _ in checks) else 1), lines


def actuator_summary(built) -> dict:
    """``mode`` (hardware / ideal), the driven ``actuators`` and their hardware ``range``
    in command space (``[lo, hi]`` per input, ``None`` for a free side or no hardware)."""
    import numpy as np

    lim = built.limits
    rng = (
        None
        if lim is None
        else [
            [None if not np.isfinite(a) else float(a), None if not np.isfinite(b) else float(b)]
            for a, b in zip(lim.lo, lim.hi, strict=True)
        ]
    )
    return {
        "mode": built.actuators,
        "names": list(lim.names) if lim is not None else [],
        "range": rng,
        "moves_with_driver": bool(lim is not None and lim.offset is not None),
    }


def golden_targets(items) -> list[str]:
    """``smc-mj golden``'s scenarios: shipped names as given, scenario files, and the
    scenario files of directories (:func:`smc_mj.scenario.project.scenario_files`)."""
    from pathlib import Path

    from smc_mj.scenario.project import scenario_files

    out: list[str] = []
    for it in items:
        p = Path(it)
        out += [str(f) for f in scenario_files([p])] if (p.is_dir() or p.suffix == ".toml") else [it]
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
            names = golden_targets(args.scenarios)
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
    results = list(golden.run_many([(n, base_of(n)) for n in names], workers=args.workers))
    failed = 0
    for n, m in zip(names, results, strict=True):
        record = golden.load(n, directory)
        rows = golden.compare(m, record)
        out = [r for r in rows if not r[3]]
        failed += bool(out)
        print(f"{label(n):<34} {'ok' if not out else 'OUT OF BAND'} ({len(rows)} banded)")
        for line in golden.band_table(rows, record, indent="    "):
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

    from smc_mj.errors import ConfigError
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


SAMPLER_CHOICES = ("tpe", "cmaes")  # smc_mj.studies.tune.SAMPLERS, without importing it for --help
BENCH_CASES = (
    ("msd", "ch2_ude2_sin"),
    ("cartpole", "ch3_pendulum_ude2_dist"),
    ("flexible_joint", "ch2_flexible_joint_tau1ms"),
    ("ecp220", "ch6_ecp220_T10ms_order2"),
    ("cartpole (EID)", "mm_cartpole_eid"),
    ("abs_rig", "ch4_abs_case1_nominal"),
    ("vehicle", "ch5_steering_slc_case1_mu0p5"),
)
BREAKDOWN_CASE = "mm_cartpole_eid"  # the body force written before every physics step


def _bench_breakdown(nstep: int) -> dict:
    """Where :data:`BREAKDOWN_CASE`'s loop (control every 10 physics steps) spends its time,
    measured (:func:`smc_mj.cli.bench.section_breakdown`), in us per control sample, on the
    reference path and on the compiled path (:mod:`smc_mj.harness.compiled_loop` where it covers
    the run, else :mod:`smc_mj.harness.compiled`'s substeps)."""
    from smc_mj.harness import compiled

    out = {}
    for mode, label in (("0", "reference"), ("1", "compiled")):
        if mode == "1" and not compiled.available():
            print("smc-mj: compiled substeps unavailable here (numba did not load)", file=sys.stderr)
            continue
        with _compiled_mode(mode):
            out[label] = _bench_sections(nstep, label)
    if "compiled" in out:
        ref, fast = out["reference"]["us_per_sample"], out["compiled"]["us_per_sample"]
        out["speedup"] = ref / fast
        out["first_call_s"] = {"cached": _kernel_first_call(cold=False), "compiling": _kernel_first_call(cold=True)}
        out["loop_first_call_s"] = {
            "cached": _kernel_first_call(cold=False, kernel="loop"),
            "compiling": _kernel_first_call(cold=True, kernel="loop"),
        }
        print(
            f"compiled: {ref:.0f} -> {fast:.0f} us per sample ({ref / fast:.2f}x); "
            f"the substeps kernel's first call in a process {out['first_call_s']['cached']:.2f} s with the "
            f"on-disk cache, {out['first_call_s']['compiling']:.2f} s compiling (a first run "
            f"after an install); the compiled loop's first run {out['loop_first_call_s']['cached']:.2f} s "
            f"cached, {out['loop_first_call_s']['compiling']:.2f} s compiling"
        )
    return out


_FIRST_CALLS = {
    # the compiled substeps' first period (the breakdown case's channels)
    "substeps": (
        "import numpy as np\n"
        "from smc_mj.scenario import build, load_scenario\n"
        "from smc_mj.harness.disturbances import DisturbanceSet\n"
        f"b = build(load_scenario({BREAKDOWN_CASE!r})[0])\n"
        "d = DisturbanceSet(b.plant, list(b.run_kwargs['disturbances']), rng=np.random.default_rng(0))\n"
        "d.set_state(np.zeros((1, 4)))\n"
        "t = time.perf_counter()\n"
        "from smc_mj.harness.compiled import CompiledSubsteps\n"
        "CompiledSubsteps(b.plant, d).step(0.0)\n"
    ),
    # the compiled loop's first run (ten samples of the ch. 2 example)
    "loop": (
        "import os\n"
        "os.environ['SMC_MJ_COMPILED'] = '1'\n"
        "from smc_mj.harness.runner import run_closed_loop\n"
        "from smc_mj.scenario import build, load_scenario\n"
        "b = build(load_scenario('ch2_ude2_sin', overrides=['duration=1e-3', 'metrics.window=[0.0,1e-3]'])[0])\n"
        "t = time.perf_counter()\n"
        "run_closed_loop(b.plant, b.controller, **b.run_kwargs)\n"
    ),
}


def _kernel_first_call(*, cold: bool, kernel: str = "substeps") -> float:
    """Seconds a compiled ``kernel``'s first call (:data:`_FIRST_CALLS`) takes in a fresh
    process (numba's import, the kernel's load or, ``cold``, its compilation into an empty
    cache)."""
    import os
    import subprocess
    import tempfile

    code = "import time\n" + _FIRST_CALLS[kernel] + "print(time.perf_counter() - t)\n"
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, **({"NUMBA_CACHE_DIR": tmp} if cold else {})}
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def _bench_sections(nstep: int, label: str) -> dict:
    import mujoco

    from smc_mj.cli import bench
    from smc_mj.control.controllers.smc import SlidingModeController
    from smc_mj.harness import compiled
    from smc_mj.harness.compiled import CompiledSubsteps
    from smc_mj.harness.disturbances import DisturbanceSet
    from smc_mj.harness.runner import _MujocoBackend, run_closed_loop
    from smc_mj.plants.mujoco_plant import MujocoPlant
    from smc_mj.scenario import build, load_scenario

    spec, _ = load_scenario(BREAKDOWN_CASE)
    dt = build(spec).plant.timestep
    spec, _ = load_scenario(BREAKDOWN_CASE, overrides=[f"control_period={10 * dt!r}"])
    built = build(spec)
    samples = max(nstep // 10, 1)
    sections = [
        (mujoco, "mj_step", "physics (C, mj_step)"),
        (mujoco, "mj_forward", "truth and sensors (C, mj_forward)"),
        (SlidingModeController, "update", "controller"),
        (DisturbanceSet, "write_control", "channels"),
        (DisturbanceSet, "apply_forces", "channels"),
        (MujocoPlant, "step", "substep loop (Python)"),
        (MujocoPlant, "check", "divergence check"),
        (_MujocoBackend, "apply", "ground truth (Python)"),
        (_MujocoBackend, "measure", "measurement (Python)"),
        (CompiledSubsteps, "step", "compiled substeps (kernel and C)"),
    ]
    if compiled.available():
        import smc_mj.harness._substeps as kernels

        sections.append((kernels, "run_sample_loop", "compiled loop (kernel: all of a sample, and C)"))
    run_closed_loop(built.plant, built.controller, **{**built.run_kwargs, "duration": 10 * dt})
    spent = bench.section_breakdown(
        lambda: run_closed_loop(built.plant, built.controller, **{**built.run_kwargs, "duration": samples * 10 * dt}),
        sections,
    )
    total = spent["total"]
    rows = [
        {"section": k, "us_per_sample": 1e6 * v / samples, "share": v / total}
        for k, v in sorted(spent.items(), key=lambda kv: -kv[1])
        if k != "total"
    ]
    print(
        f"where the time goes, {BREAKDOWN_CASE} (control every 10 physics steps, {label} "
        f"path, {1e6 * total / samples:.0f} us per sample, measured):"
    )
    print(bench.table(rows, ["section", "us_per_sample", "share"]))
    return {
        "scenario": BREAKDOWN_CASE,
        "control_every": 10,
        "samples": samples,
        "path": label,
        "us_per_sample": 1e6 * total / samples,
        "sections": rows,
    }


class _compiled_mode:
    """``with _compiled_mode("1"):`` sets SMC_MJ_COMPILED for the block."""

    def __init__(self, value: str):
        self.value = value

    def __enter__(self):
        import os

        from smc_mj.harness import compiled

        self.saved = os.environ.get(compiled.ENV)
        os.environ[compiled.ENV] = self.value

    def __exit__(self, *exc):
        import os

        from smc_mj.harness import compiled

        if self.saved is None:
            os.environ.pop(compiled.ENV, None)
        else:
            os.environ[compiled.ENV] = self.saved


def cmd_bench(args) -> int:
    """Closed-loop throughput against bare C stepping, and render throughput, in one run."""
    from pathlib import Path

    import numpy as np

    from smc_mj.cli import bench
    from smc_mj.harness import compiled_loop
    from smc_mj.harness.runner import run_closed_loop
    from smc_mj.scenario import build, load_scenario
    from smc_mj.studies.runs import sweep_batch_worker, sweep_worker

    rows = []
    for label, scen in BENCH_CASES:
        spec, path = load_scenario(scen)
        dt = build(spec).plant.timestep
        for every, key in ((10, "every_10"), (1, "every_1")):
            spec, _ = load_scenario(scen, overrides=[f"control_period={every * dt!r}"])
            nstep = int(args.steps)
            duration = nstep * dt
            built = build(spec)
            kwargs = {**built.run_kwargs, "duration": duration}

            def loop(b, kwargs=kwargs):
                run_closed_loop(b.plant, b.controller, **{**kwargs, "x0": b.run_kwargs["x0"]})

            def fresh(spec=spec):
                return build(spec)  # a fresh plant and controller for every repetition, not timed

            # best of 5 each: on a noisy machine a row's figure is its quietest repetition
            t_loop = bench.best_of(loop, 5, prepare=fresh)  # as a run gets it (SMC_MJ_COMPILED=auto)
            with _compiled_mode("1"):  # the compiled paths wherever they apply, whatever the run's length
                t_fast = bench.best_of(loop, 5, prepare=fresh)
                path, why = compiled_loop.path_for(built)
            t_bare = bench.bare_stepping_time(built.plant.model, nstep, repeat=5)
            # MuJoCo stepping the run's own steps: its states and inputs, taken from the
            # reference path (the ABS rig's run ends when the wheel stops: its steps)
            with _compiled_mode("0"):
                states, inputs = bench.run_periods(lambda: loop(fresh()))
            steps = len(states) * every
            t_replay = bench.replay_stepping_time(built.plant.model, states, inputs, every, repeat=5)
            sensors = bool(built.run_kwargs.get("sensors"))
            cap = bench.forward_cap(built.plant.model, every, sensors=sensors)
            ratio, ratio_c = t_bare / t_loop * steps / nstep, t_bare / t_fast * steps / nstep
            of_run = t_replay / min(t_loop, t_fast)
            rows.append(
                {
                    "model": label,
                    "scenario": scen,
                    "control_every": every,
                    "steps": steps,
                    "loop_us_per_step": 1e6 * t_loop / steps,
                    "compiled_us_per_step": 1e6 * t_fast / steps,
                    "bare_us_per_step": 1e6 * t_bare / nstep,
                    "run_steps_us_per_step": 1e6 * t_replay / steps,
                    "ratio": ratio,
                    "ratio_compiled": ratio_c,
                    "of_run_steps": of_run,
                    "compiled_path": path,
                    "not_in_compiled_loop": why,
                    "sensors": sensors,
                    "mujoco_cap": cap,  # what MuJoCo's own work per sample allows, measured
                    "target": bench.TARGETS[key],
                    "shortfall": max(bench.TARGETS[key] / of_run, 1.0),
                }
            )
    print(
        "bare: MuJoCo stepping the model at rest (qpos0, zero input); run_steps: MuJoCo stepping "
        "the run's own steps (each period from the run's state with its inputs held, mujoco.rollout); "
        "ratio: bare against the loop as a run of this length gets it (SMC_MJ_COMPILED=auto); "
        "ratio_compiled: with SMC_MJ_COMPILED=1 (the compiled path named, where it applies); "
        "of_run_steps: run_steps against the faster of the two, which the target judges; "
        "shortfall: the target over of_run_steps"
    )
    print(
        bench.table(
            rows,
            [
                "model",
                "control_every",
                "loop_us_per_step",
                "compiled_us_per_step",
                "bare_us_per_step",
                "run_steps_us_per_step",
                "ratio",
                "ratio_compiled",
                "of_run_steps",
                "compiled_path",
                "target",
                "shortfall",
            ],
        )
    )
    result = {"closed_loop": rows, "breakdown": _bench_breakdown(int(args.steps))}
    try:
        from smc_mj.plants.models import make_plant, plant_classes

        result["render"] = []
        for model in plant_classes():  # every shipped model, both presets; target: 60 fps
            for preset in ("draft", "report"):
                r = bench.render_throughput(make_plant(model, control_period=1e-2).model, frames=30, preset=preset)
                result["render"].append({"model": model, **r})
                miss = (
                    f"  MISSES 60 frames/s by {60 / r['total_frames_per_s']:.2f}x"
                    if preset == "draft" and r["total_frames_per_s"] < 60
                    else ""
                )
                print(
                    f"render 640x480 {model:<15} {preset:<6}: {r['frames_per_s']:6.1f} frames/s, "
                    f"encode {1e3 * r['encode_s_per_frame']:.2f} ms/frame, with encoding "
                    f"{r['total_frames_per_s']:6.1f} frames/s{miss}"
                )
    except Exception as err:  # noqa: BLE001 - reported, the numbers above stand
        print(f"smc-mj: render benchmark skipped: {' '.join(str(err).split())}", file=sys.stderr)
    # the same sampled loop on the analytic plant with other tools, at matched accuracy
    ref = bench.sampled_loop("rk4", 1e-6)
    spec, _ = load_scenario(
        "ch2_ude1_sin_tau1ms",
        overrides=[
            f"control_period={bench.CH2_LOOP['period']!r}",
            f"duration={bench.CH2_LOOP['duration']!r}",
            f"metrics.window=[0.0,{bench.CH2_LOOP['duration']!r}]",
            f"controller.ude.tau={bench.CH2_LOOP['tau']!r}",
        ],
    )
    holder = {}

    def ours(b):
        holder["rec"] = run_closed_loop(b.plant, b.controller, **b.run_kwargs)

    def fresh_ch2():
        return build(spec)  # the MJCF load and the design are not timed (the other tools have neither)

    tools = []
    for label, mode in (("smc_mj (MuJoCo RK4, auto)", "auto"), ("smc_mj (MuJoCo RK4, compiled loop)", "1")):
        with _compiled_mode(mode):
            wall = bench.best_of(ours, 2, prepare=fresh_ch2)
        err = float(np.max(np.abs(holder["rec"].x - ref)))
        tools.append({"tool": label, "tolerance": None, "final_error": err, "wall_s": wall})
    t_ours = min(r["wall_s"] for r in tools)
    for tool in ("solve_ivp", "python-control"):
        tools.append(bench.matched_accuracy(tool, ref))
    for r in tools:
        r["ratio_to_smc_mj"] = r["wall_s"] / t_ours
    print(
        "sampled ch. 2 loop, 2 s at T = 1 ms, all within 1e-3 of an RK4 reference at every sample "
        "(ratio_to_smc_mj: wall time over the faster of ours):"
    )
    print(bench.table(tools, ["tool", "tolerance", "final_error", "wall_s", "ratio_to_smc_mj"]))
    result["other_tools"] = tools
    for r in tools[2:]:
        if r["ratio_to_smc_mj"] < 1.0:
            print(f"target missed: {r['tool']} runs the sampled loop faster ({r['ratio_to_smc_mj']:.2f} of our time)")
    # per-run cost against batch size (mujoco.batch), and process-pool scaling
    import os
    import tempfile
    import time as _time

    from smc_mj.studies import sweep as sweep_mod

    base = [f"duration={args.sweep_duration!r}", "metrics.window=[0.0,1e9]"]
    per_run = []
    for size in (1, 4, 16, 64):  # the cost per run should fall up to 64 (issue 10)
        overrides = [[*base, f"perturbations.0.scale={1.0 + 0.01 * i!r}"] for i in range(size)]
        t = bench.best_of(lambda o=overrides: sweep_batch_worker("ch3_pendulum_ude1_dist", o, [None] * len(o)), 1)
        per_run.append({"batch": size, "s_per_run": t / size})
    for r in per_run:
        r["relative_to_batch_1"] = r["s_per_run"] / per_run[0]["s_per_run"]
    print("per-run cost against batch size (mujoco.batch):")
    print(bench.table(per_run, ["batch", "s_per_run", "relative_to_batch_1"]))
    scaling = {}
    # 16 runs: each worker pays its start-up (imports, the kernels loaded) once, as a real sweep
    # does; over 8 that one-off cost weighed more (1.72x on 2 workers against 1.99x over 16)
    points = [{"perturbations.0.scale": 1.0 + 0.05 * i} for i in range(16)]

    def timed_sweep(workers: int) -> float:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = _time.perf_counter()
            sweep_mod.run_sweep(
                sweep_worker, "ch3_pendulum_ude1_dist", points, out=Path(tmp), workers=workers, base_overrides=base
            )
            return _time.perf_counter() - t0

    jobs = [("ch3_pendulum_ude1_dist", [*base, *sweep_mod.overrides_of(p)], None, p) for p in points]

    def started_sweep(workers: int) -> float:
        """The same runs on a pool whose workers have started (imports, the kernels loaded:
        paid once per worker, which weighs a 16-run sweep but not a long one)."""
        pool = sweep_mod.worker_pool(workers)
        try:
            sweep_mod.dispatch(jobs, sweep_worker, None, "ch3_pendulum_ude1_dist", lambda p, r: None, pool=pool)
            t0 = _time.perf_counter()
            sweep_mod.dispatch(jobs, sweep_worker, None, "ch3_pendulum_ude1_dist", lambda p, r: None, pool=pool)
            return _time.perf_counter() - t0
        finally:
            pool.shutdown(wait=True)

    started = {}
    for w in (1, os.cpu_count() or 1):
        scaling[w] = timed_sweep(w)
        started[w] = started_sweep(w)
    ws = sorted(scaling)
    ratio_w = scaling[ws[0]] / scaling[ws[-1]]
    ratio_started = started[ws[0]] / started[ws[-1]]
    scale_target = 0.9 * ws[-1]
    print(
        f"sweep of {len(points)} runs: {scaling[ws[0]]:.2f} s on 1 worker, {scaling[ws[-1]]:.2f} s on "
        f"{ws[-1]}: scaling {ratio_w:.2f}x with the workers' start-up; once started {started[ws[0]]:.2f} s, "
        f"{started[ws[-1]]:.2f} s: {ratio_started:.2f}x (target {scale_target:.2g}x on {ws[-1]} cores once started)"
    )
    result["batch"] = per_run
    result["sweep_scaling"] = {
        "seconds": scaling,
        "ratio": ratio_w,
        "started_seconds": started,
        "started_ratio": ratio_started,
        "target": scale_target,
    }
    # runs/s against cores x bare stepping (issue 10: >= 0.8): the same 16 runs on every
    # core, as auto gives them and with the compiled loop (each run one per process)
    spec_s, _ = load_scenario("ch3_pendulum_ude1_dist", overrides=base)
    built_s = build(spec_s)
    with _compiled_mode("0"):  # MuJoCo stepping a run's own steps, as the rows above
        states, inputs = bench.run_periods(
            lambda: run_closed_loop(built_s.plant, built_s.controller, **built_s.run_kwargs)
        )
    every_s = built_s.plant.substeps
    t_bare_run = bench.replay_stepping_time(built_s.plant.model, states, inputs, every_s)
    cores = ws[-1]
    throughput = {"auto": scaling[cores]}
    with _compiled_mode("1"):
        throughput["compiled"] = timed_sweep(cores)
        throughput["compiled, started"] = started_sweep(cores)
    of_bare = {k: len(points) * t_bare_run / (cores * t) for k, t in throughput.items()}
    print(
        f"sweep of {len(points)} runs on {cores} workers against {cores} x MuJoCo stepping a run's steps "
        f"({t_bare_run:.3g} s a run): "
        + ", ".join(f"{k} {throughput[k]:.2f} s, {of_bare[k]:.2f}" for k in throughput)
        + " (target 0.8 once started)"
    )
    result["sweep_throughput"] = {"seconds": throughput, "bare_s_per_run": t_bare_run, "of_bare": of_bare}
    from smc_mj.harness.compiled_loop import AUTO_MIN_SAMPLES

    for r in rows:
        best = r["of_run_steps"]
        where = f"{r['model']} control every {r['control_every']} step(s)"
        if best < r["target"]:
            why = f"; not in the compiled loop: {r['not_in_compiled_loop']}" if r["not_in_compiled_loop"] else ""
            cap = ""
            c = r["mujoco_cap"]
            if r["compiled_path"] == "loop" and r["sensors"]:
                cap = (
                    f"; what caps it: MuJoCo's own work allows {c['cap']:.2g} (per sample, "
                    f"{r['control_every']} step(s) of {c['step_us']:.3g} us whose first starts from the "
                    f"sensors' forward pass, and the stages ctrl and the forces reach once u is known, again: "
                    f"{c['skip_us']:.3g} us), the rest is the loop's own work"
                )
            print(
                f"target missed: {where}: {best:.3g} of MuJoCo stepping the run's steps "
                f"({r['compiled_path']} path; {r['ratio_compiled']:.3g} of bare at rest) < {r['target']} "
                f"(x{r['shortfall']:.2f} short){why}{cap}"
            )
        elif r["ratio"] < r["ratio_compiled"] * 0.9:
            print(
                f"note: {where}: {r['ratio']:.3g} of bare as a run of {args.steps // r['control_every']} samples "
                f"gets it (auto takes the compiled loop from {AUTO_MIN_SAMPLES} samples, where loading it pays "
                f"off); {r['ratio_compiled']:.3g} with SMC_MJ_COMPILED=1"
            )
    if max(of_bare.values()) < 0.8:
        print(
            f"target missed: sweep runs/s {max(of_bare.values()):.2f} of {cores} x MuJoCo stepping a run's steps < 0.8 "
            f"(x{0.8 / max(of_bare.values()):.2f} short)"
        )
    if ratio_started < scale_target:
        print(
            f"target missed: sweep scaling once started {ratio_started:.2f}x < {scale_target:.2g}x on {ws[-1]} "
            f"cores (x{scale_target / ratio_started:.2f} short)"
        )
    from smc_mj.atomic import prepare_parent, write_json

    out = Path(args.out)
    prepare_parent(out, what="bench --out")
    write_json(out, result)
    print(f"wrote {out}")
    return 0


def cmd_report(args) -> int:
    """One static HTML page for run directories."""
    from pathlib import Path

    from smc_mj.outputs.report import write_report

    existed = Path(args.out).exists()
    path = write_report([Path(d) for d in args.dirs], Path(args.out))
    print(f"{'replaced' if existed else 'wrote'} {path.resolve()}")
    return 0


def _backend_args(p: argparse.ArgumentParser) -> None:
    """Where the runs of a sweep, a margin search or a tuning go (:func:`smc_mj.studies.sweep.dispatch`)."""
    p.add_argument("--workers", type=int, default=0, help="processes (default: all cores)")
    p.add_argument("--backend", choices=("local", "dask"), default="local")
    p.add_argument("--scheduler", help="dask scheduler address, e.g. tcp://127.0.0.1:8786")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="smc-mj",
        description=__doc__.splitlines()[0],
        epilog=EXIT_CODES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    from importlib import metadata

    parser.add_argument("--version", action="version", version=f"smc-mj {metadata.version('smc_mj')}")
    parser.add_argument(
        "-q", "--quiet", action="store_true", help="no progress bars (for CI logs); results and errors still print"
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    p = sub.add_parser(
        "validate",
        help="reproduce the thesis' chapter 2 tables and check orderings",
        epilog="example:\n  " + "smc-mj validate --periods 1e-3,1e-4,1e-5",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--periods",
        metavar="T1,T2,...",
        help="also Table 2.3's laws at these control periods [s] (the UDE2 result scales with T)",
    )
    p.set_defaults(func=cmd_validate)
    p = sub.add_parser(
        "fit",
        help="recover the thesis' unstated settings from its tables",
        epilog="example:\n  smc-mj fit table_2 --trials 256 --out renders/fit.json",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "table",
        help="table_2 (Tables 2.1-2.3 together, analytic plant), "
        "table_4_3 or table_4 (Tables 4.3-4.4: the ABS rig in MuJoCo), "
        "table_5 (Tables 5.2-5.3: the vehicle in MuJoCo)",
    )
    p.add_argument(
        "--trials", type=int, default=None, help="candidates to simulate (default 256 for table_2, 48 for the others)"
    )
    p.add_argument("--batch", type=int, default=None, help="candidates per round, simulated together (default 64, 8)")
    p.add_argument("--seed", type=int, default=0, help="the search's seed (default 0)")
    p.add_argument("--workers", type=int, default=None, help="processes (default: every core)")
    p.add_argument("--out", help="also write the result as JSON")
    p.set_defaults(func=cmd_fit)
    p = sub.add_parser(
        "check-models",
        help="cross-check every MJCF model against its analytic model",
        epilog="example:\n  " + "smc-mj check-models",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.set_defaults(func=cmd_check_models)
    p = sub.add_parser(
        "list",
        help="the scenarios and models",
        epilog="example:\n  " + "smc-mj list",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.set_defaults(func=cmd_list)
    p = sub.add_parser(
        "run",
        help="run one scenario",
        epilog="example:\n  " + "smc-mj run ch3_pendulum_ude2_dist --render\n"
        "  smc-mj run ch2_ude2_sin --set controller.ude.tau=0.01 --seed 3 --out renders/tau10ms\n"
        "  smc-mj run ./mine.toml --format parquet",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("scenario", help="a scenario name under scenarios/ or a TOML path")
    p.add_argument(
        "--format",
        choices=("parquet", "csv"),
        default=None,
        help="also write the per-sample record as trajectory.parquet or .csv",
    )
    p.add_argument(
        "--set", action="append", metavar="FIELD=VALUE", help="override a dotted scenario field (value in TOML syntax)"
    )
    p.add_argument("--out", help="output directory (default renders/<scenario>/)")
    p.add_argument("--render", action="store_true", help="also write an off-screen mp4")
    p.add_argument(
        "--render-quality",
        choices=("draft", "report"),
        default="draft",
        help="draft (default: no shadows, reflection or anti-aliasing; 86-136 "
        "frames/s with encoding here) or report (all three; 14-40 frames/s)",
    )
    p.add_argument("--seed", type=int, help="override the scenario's seed")
    p.set_defaults(func=cmd_run)
    p = sub.add_parser(
        "golden",
        help="check (or --update) the golden metrics of the scenarios",
        epilog="example:\n  "
        + "smc-mj golden ch2_ude2_sin\n  smc-mj golden --fast\n  smc-mj golden --update ch4_abs_case1_nominal",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "scenarios",
        nargs="*",
        help="scenario names, files or directories (default: [tool.smc-mj] scenarios of the nearest "
        "pyproject.toml, else every shipped scenario)",
    )
    p.add_argument(
        "--golden-dir",
        metavar="DIR",
        help="where the golden records are (default: [tool.smc-mj] golden_dir, else tests/golden/)",
    )
    p.add_argument(
        "--update",
        action="store_true",
        help="measure the bands again (every tunable field +-10 %%) and rewrite the golden records "
        "(tests/golden/, or --golden-dir; review the diff)",
    )
    p.add_argument(
        "--set", action="append", metavar="FIELD=VALUE", help="override a field in every scenario (to probe the bands)"
    )
    p.add_argument(
        "--fast", action="store_true", help="the shortened cases of the default test run (tests/golden/fast/)"
    )
    p.add_argument(
        "--no-margins",
        action="store_true",
        help="skip the declared margins ([[margins]]: a search each); --update keeps the recorded ones",
    )
    p.add_argument("--workers", type=int, default=0, help="processes (default: all cores)")
    p.set_defaults(func=cmd_golden)
    p = sub.add_parser(
        "sweep",
        help="grid or Monte-Carlo robustness sweep of one scenario",
        epilog="example:\n  " + "smc-mj sweep ch2_ude1_sin_tau1ms --vary controller.k=2,5,8 --out renders/sweep\n"
        '  smc-mj sweep ch3_pendulum_ude1_dist --vary "perturbations.0.scale=uniform(1.0,2.0)" --samples 32 --out '
        "renders/mass",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("scenario")
    p.add_argument(
        "--vary",
        action="append",
        required=True,
        metavar="FIELD=SPEC",
        help="values a,b,c | linspace(a,b,n) | logspace(a,b,n) | uniform(a,b) | loguniform(a,b) | normal(mu,sd)",
    )
    p.add_argument("--samples", type=int, default=1, help="draws per grid point for random fields")
    p.add_argument("--seed", type=int, default=0, help="seed of the Monte-Carlo draws")
    _backend_args(p)
    p.add_argument("--trajectories", action="store_true", help="also keep every run's trajectory")
    p.add_argument(
        "--format",
        choices=("parquet", "csv"),
        default=None,
        help="also write the table as results.parquet (results.csv is always written)",
    )
    p.add_argument("--set", action="append", metavar="FIELD=VALUE", help="override a field in every run of the sweep")
    p.add_argument(
        "--batch",
        type=int,
        default=None,
        metavar="N",
        help="runs advanced together on mujoco.batch per process (at most N; the "
        "runs are split so that every worker, or every Dask thread, gets a "
        "chunk; default: when the varied fields are only perturbations, x0, "
        "disturbances, seed or measurement, the runs split evenly over the "
        "workers; otherwise, and with 0, one run per process)",
    )
    p.add_argument(
        "--out",
        required=True,
        help="the sweep directory (an interrupted sweep resumes when the same command is run again)",
    )
    p.add_argument("--force", action="store_true", help="discard what --out holds when it is another sweep")
    p.add_argument(
        "--allow-failures",
        action="store_true",
        help="exit 0 although runs diverged or failed their checks (they are data)",
    )
    p.set_defaults(func=cmd_sweep)
    p = sub.add_parser(
        "margin",
        help="how far fields may move before a criterion fails",
        epilog="example:\n"
        "  smc-mj margin ch3_pendulum_ude2_dist --vary perturbations.0.scale=1.0,4.0 --out renders/margin\n"
        "  smc-mj margin mm_cartpole_eid --vary disturbances.0.signal.amplitude=0,1 --criterion 'rms_tracking < "
        "0.01' --out renders/mm\n"
        "  smc-mj margin ch6_ecp220_T10ms_order1 --vary control_period=0.01,0.1 --vary controller.k=0.5,8 --out "
        "renders/region",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("scenario")
    p.add_argument(
        "--vary",
        action="append",
        required=True,
        metavar="FIELD[=LO,HI]",
        help="a field and the range searched (default: a tenth to ten times its "
        "value); the search goes from the scenario's value to each end beyond "
        "it; twice: the two-field safe region",
    )
    p.add_argument(
        "--criterion",
        action="append",
        metavar="CHECK",
        help="what a safe run satisfies: 'metric < value' (<, <=, >, >=), a "
        "truth-valued metric (within_limits), 'checks' (the scenario's own, the "
        "default) or 'diverged' (only divergence fails); repeat to require all",
    )
    p.add_argument(
        "--tol",
        type=float,
        default=0.01,
        help="the final bracket's width as a fraction of the margin (two fields: of each axis' range)",
    )
    p.add_argument(
        "--coarse", type=int, default=8, help="bracketing points per direction (two fields: grid points per axis)"
    )
    p.add_argument("--set", action="append", metavar="FIELD=VALUE", help="override a field in every run")
    _backend_args(p)
    p.add_argument("--out", required=True, help="the directory for margin.json and margin.png")
    p.set_defaults(func=cmd_margin)
    p = sub.add_parser(
        "tune",
        help="robust gain tuning: the worst case of a metric over a sample, minimised",
        epilog="example:\n"
        "  smc-mj tune ch2_ude1_sin_tau1ms --param controller.k=1,50 --param controller.ude.tau=2e-4,1e-2 "
        "--objective rms_sigma --robust 'perturbations.0.value=uniform(1,5)' --samples 8 --trials 40 --out "
        "renders/tune",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("scenario")
    p.add_argument(
        "--param",
        action="append",
        required=True,
        metavar="FIELD=LO,HI",
        help="a tuned field and its range (log scale when LO > 0 and HI/LO >= 10; a "
        "list field such as controller.observer.poles is tuned by a factor)",
    )
    p.add_argument("--objective", required=True, metavar="METRIC", help="the metric minimised")
    p.add_argument(
        "--robust",
        action="append",
        metavar="FIELD=SPEC",
        help="the robust sample, as sweep --vary (uniform(a,b), normal(mu,sd), a,b,c...)",
    )
    p.add_argument("--samples", type=int, default=1, help="draws of the random --robust fields")
    p.add_argument(
        "--percentile",
        type=float,
        default=None,
        help="minimise this percentile of the sample instead of its worst case",
    )
    p.add_argument("--trials", type=int, default=40, help="complete trials (a resumed study continues to this many)")
    p.add_argument("--sampler", choices=SAMPLER_CHOICES, default="tpe", help="optuna's sampler")
    p.add_argument("--seed", type=int, default=0, help="seeds the robust sample and the sampler")
    p.add_argument(
        "--set",
        action="append",
        metavar="FIELD=VALUE",
        help="override a field in every run (the start may be deliberately poor)",
    )
    _backend_args(p)
    p.add_argument(
        "--out",
        required=True,
        help="the study directory (study.db resumes an interrupted tuning when the same command is run again)",
    )
    p.add_argument("--force", action="store_true", help="discard what --out holds when it is another tuning")
    p.set_defaults(func=cmd_tune)
    p = sub.add_parser(
        "init",
        help="a starter project: a scenario on your MJCF, its golden bands, pytest configured",
        epilog="example:\n  smc-mj init my_suite && cd my_suite && pytest",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("dir", help="the directory to write (new or empty)")
    p.add_argument("--force", action="store_true", help="write into a directory that is not empty")
    p.add_argument("--workers", type=int, default=0, help="processes for the golden runs (default: all cores)")
    p.set_defaults(func=cmd_init)
    p = sub.add_parser(
        "bench",
        help="closed-loop and render throughput as ratios (one run)",
        epilog="example:\n  " + "smc-mj bench --steps 20000",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--steps", type=int, default=20000, help="physics steps per timing")
    p.add_argument(
        "--sweep-duration", type=float, default=2.0, help="simulated seconds of each run in the batch and sweep timings"
    )
    p.add_argument("--out", default="renders/bench.json", help="the JSON file to write")
    p.set_defaults(func=cmd_bench)
    p = sub.add_parser(
        "compare",
        help="the thesis' designs beside super-twisting, ADRC and LQR on the same plants",
        epilog="example:\n  smc-mj compare --out renders/compare\n"
        "  smc-mj compare mm_cartpole_eid --margins --out renders/compare_cartpole",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "scenarios",
        nargs="*",
        help="thesis scenarios (with their shipped baselines) or baseline scenarios (with the "
        "scenario they extend); default: every shipped group",
    )
    p.add_argument(
        "--margins", action="store_true", help="also measure the thesis scenario's declared plant margins for every row"
    )
    p.add_argument("--workers", type=int, default=0, help="processes (default: all cores)")
    p.add_argument("--out", default="renders/compare", help="the directory for compare.json, compare.md and the plots")
    p.set_defaults(func=cmd_compare)
    p = sub.add_parser(
        "report",
        help="one HTML page for run directories",
        epilog="example:\n  "
        + "smc-mj report renders/ch3_pendulum_ude2_dist renders/ch3_pendulum_ude2_dist_analytic --out "
        "renders/report.html",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("dirs", nargs="+", help="run directories written by smc-mj run")
    p.add_argument("--out", default="renders/report.html", help="the HTML file to write")
    p.set_defaults(func=cmd_report)
    return parser


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2."""

    def error(self, message):
        print(f"smc-mj: {message}", file=sys.stderr)
        raise SystemExit(2)


EXIT_CODES = """exit codes:
  0    ok
  1    a check failed or a plant diverged (sweep: any run failed a check, diverged or
       failed, with the counts; --allow-failures makes them data; margin: the scenario
       itself fails the criterion; golden: a metric out of its band or a margin shrank)
  2    bad input or environment (one line naming the file, the field and the fix)
  130  interrupted (Ctrl-C); what was kept is printed"""


def _quiet_libraries() -> None:
    """MuJoCo's warnings reach Python through absl's logger; the plant turns each into a
    :class:`~smc_mj.errors.PlantDiverged` (one line), so absl's copy is not printed."""
    import logging

    logging.getLogger("absl").setLevel(logging.ERROR)


def _exit_interrupted() -> None:
    """End an interrupted command line now (exit 130), its output flushed: the process
    pools whose workers Ctrl-C killed are not joined at exit, where the pool's feeder thread
    can block forever on a pipe no killed worker reads (it did, under load)."""
    import os

    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(130)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    _quiet_libraries()
    from smc_mj.outputs import progress

    progress.QUIET["on"] = args.quiet
    try:
        from smc_mj.harness.compiled import mode

        mode()  # a bad SMC_MJ_COMPILED is the environment's error, before any file is read
        return args.func(args)
    except SmcMjError as err:
        _close_bar()
        print(f"smc-mj: {err}", file=sys.stderr)
        if err.exit_code == 130 and argv is None:
            _exit_interrupted()
        return err.exit_code
    except KeyboardInterrupt:
        _close_bar()
        print("smc-mj: interrupted; nothing was written to the run's output", file=sys.stderr)
        if argv is None:
            _exit_interrupted()
        return 130
    except BrokenPipeError:  # the reader went away (smc-mj list | head): not an error of ours
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
