"""``smc-mj validate``, ``fit`` and ``check-models``: the analytic reproductions against the
thesis, the fit of its unstated settings, and the MJCF models against the thesis' models."""

from __future__ import annotations

from smc_mj.cli.common import _close_bar, _fmt, _progress, _setting
from smc_mj.errors import ConfigError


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
