"""The report's sections beyond one run: the thesis tables beside ours, the ledger's verdicts, the
MuJoCo-analytic twins, the theory's limits, sweeps, margins, comparisons and tuning studies."""

from __future__ import annotations

from pathlib import Path

from smc_mj.harness.metrics import label
from smc_mj.inputs import read_json
from smc_mj.outputs.report_parts import DASH, Cell, Section, Table, _data_uri, _finite, _fmt, _verdict
from smc_mj.outputs.sweep_plots import sweep_plots
from smc_mj.studies.ledger import thesis_value
from smc_mj.studies.sweep import SWEEP_FIX


def thesis_sections(runs, tables) -> list[Section]:
    """The thesis tables a run reproduces: whole tables (runs mapping columns) in the
    thesis' rows and columns, and single cells beside ours."""
    comp, whole = [], {}
    for _, r in runs:
        th = r.get("thesis") or {}
        if th.get("table") and th.get("columns"):  # reproduced column by column
            whole.setdefault(th["table"], {})[str(th.get("row"))] = r
        elif th.get("table"):
            metric = th.get("metric") or "rms_sigma"
            ours = (r.get("metrics") or {}).get(metric)
            comp.append(
                (
                    th["table"],
                    th.get("row"),
                    th.get("column"),
                    r["scenario"],
                    f"{DASH} ({r.get('status', 'ok')})" if ours is None else ours,
                    thesis_value(tables, th["table"], th.get("row"), th.get("column")),
                    label(metric, (r.get("units") or {}).get(metric, "")),
                )
            )
    out = [table_section(key, tables.get(key), whole[key]) for key in sorted(whole)]
    if comp:
        tab = Table(["table", "row", "column", "scenario", "ours", "thesis", "metric"])
        for tab_key, row, col, scen, ours, theirs, metric in sorted(comp, key=lambda c: (c[0], str(c[1]))):
            tab.add(
                Cell(tab_key, title=tables.get(tab_key, {}).get("title", tab_key)),
                row,
                str(col),
                scen,
                ours,
                theirs,
                metric,
            )
        out.append(Section("", "Thesis tables beside ours", tables=[tab]))
    return out


def ledger_sections(runs, tables) -> list[Section]:
    """The thesis ledger for the cells these runs reproduce: ours, the thesis', the ratio,
    the verdict and the reason; then the thesis' orderings and whether ours follows."""
    from smc_mj.studies import ledger

    by_name = {r["scenario"]: r["metrics"] for _, r in runs if r.get("metrics")}
    cells, trends = ledger.load()
    rows = ledger.evaluate([c for c in cells if c.scenario in by_name], by_name.get, tables)
    figures = [c for c in ledger.claims() if c.scenario in by_name and c.versus in by_name]
    if not rows and not figures:
        return []
    counts = {v: sum(r.verdict == v for r in rows) for v in ledger.VERDICTS}
    s = Section("", "Thesis ledger", paras=[Cell(", ".join(f"{n} {v}" for v, n in counts.items()))])
    if figures:
        ft = Table(
            ["figure", "the thesis says", "metric", "ratio", "needed", "ours", "why not"],
            caption="Figure cases: the metric of the first run over the second's.",
        )
        for c in figures:
            ratio = ledger.claim_ratio(c, by_name.get)
            ok = ledger.claim_holds(c, ratio)
            need = f"in [{c.value[0]:g}, {c.value[1]:g}]" if c.relation == "within" else f"{c.relation} {c.value:g}"
            ft.add(
                c.figure,
                f"{c.text} ({c.scenario} / {c.versus})",
                c.metric,
                DASH if ratio is None else ratio,
                need,
                _verdict(ok, "holds", "does not"),
                "" if ok else c.reason,
            )
        s.tables.append(ft)
    tab = Table(["table", "row", "column", "scenario", "ours", "thesis", "ratio", "verdict", "reason"])
    for r in rows:
        c = r.cell
        cls = {"within factor": "pass", "unexplained": "fail"}.get(r.verdict, "")
        tab.add(c.table, c.row, c.column, c.scenario, r.ours, r.thesis, r.ratio, Cell(r.verdict, cls), c.reason)
    s.tables.append(tab)
    shown = [
        t
        for t in trends
        if all(c.scenario in by_name for c in cells if c.table == t.table and c.column == t.column and c.row in t.rows)
    ]
    if shown:
        tt = Table(["table", "column", "thesis", "ours", "why not"])
        for t in shown:
            ok = ledger.trend_holds(t, ledger.trend_value_of(cells, by_name.get, t))
            tt.add(
                t.table,
                t.column,
                f"{'rises' if t.direction == 'up' else 'falls'} along {', '.join(t.rows)}",
                _verdict(ok, "follows", "does not"),
                "" if ok else t.reason,
            )
        s.tables.append(tt)
    return [s]


TWIN_METRICS = ("rms_tracking", "ub_tracking", "rms_e_tilde", "ub_e_tilde", "rms_x_tilde", "rms_u", "peak_u")


def twins_sections(runs) -> list[Section]:
    """Each MuJoCo run beside its analytic twin (the scenario ``NAME_analytic``: the same
    design on the thesis' own model), metric by metric with the ratio physics / model."""
    by_name = {r["scenario"]: r for _, r in runs}
    pairs = [
        (by_name[n.removesuffix("_analytic")], r)
        for n, r in sorted(by_name.items())
        if n.endswith("_analytic") and n.removesuffix("_analytic") in by_name
    ]
    if not pairs:
        return []
    tab = Table(
        ["scenario", "metric", "MuJoCo", "analytic", "ratio"],
        caption="The same design on the MuJoCo plant and on the thesis' analytic model "
        "(its twin scenario); ratio = MuJoCo / analytic.",
    )
    for mj, an in pairs:
        for k in TWIN_METRICS:
            a, b = (mj.get("metrics") or {}).get(k), (an.get("metrics") or {}).get(k)
            if a is None and b is None:
                continue
            ratio = a / b if _finite(a) and _finite(b) and b != 0 else None
            tab.add(
                mj["scenario"],
                label(k, (mj.get("units") or {}).get(k, "")),
                DASH if a is None else a,
                DASH if b is None else b,
                DASH if ratio is None else ratio,
            )
    return [Section("", "Physics beside the thesis' model", tables=[tab])]


# Where the thesis claims that its control stays within (practical) limits.
LIMIT_CLAIMS = {
    "ch2": "Sec. 2.6 / Fig. 2.3: the modified surface keeps the initial control within limits",
    "ch3": 'Sec. 3.8.2: "the control is smooth and within practical limits" (Figs. 3.6-3.7)',
    "ch5": 'Sec. 5.8, after Tables 5.2-5.3: "the control (u) is also within limits"',
}


def limits_sections(runs) -> list[Section]:
    """The "control within limits" table: per run with a hardware range, the actuator
    mode, the range, the peak demand, the share of samples past the limit and the verdict,
    grouped by chapter beside the thesis' claim."""
    rows = [
        (r["scenario"].split("_")[0], r) for _, r in runs if (r.get("metrics") or {}).get("within_limits") is not None
    ]
    if not rows:
        return []
    tab = Table(
        ["chapter", "thesis' claim", "scenario", "actuators", "range", "peak demand", "% samples past", "verdict"],
        caption="The demand is the controller's input before the actuator range; under "
        "hardware actuators the applied input is clipped to the range, under ideal "
        "ones (a thesis simulation reproduced unconstrained) it is not, and the "
        "verdict says whether the hardware would have clipped it.",
    )
    for ch, r in sorted(rows, key=lambda c: (c[0], c[1]["scenario"])):
        m, act = r["metrics"], r.get("actuators") or {}
        unit = (r.get("units") or {}).get("peak_u_demand", "")
        rng = "; ".join(f"[{_fmt(a)}, {_fmt(b)}]" for a, b in (act.get("range") or []))
        if act.get("moves_with_driver"):
            rng += " less the driver's angle"
        tab.add(
            ch,
            LIMIT_CLAIMS.get(ch, "-"),
            r["scenario"],
            str(act.get("mode")),
            f"{rng} {unit}".strip(),
            f"{_fmt(m['peak_u_demand'])} {unit}".strip(),
            100 * m["limit_fraction"],
            _verdict(bool(m["within_limits"]), "within", "exceeds"),
        )
    return [Section("", "Control within limits: the thesis' claim on the hardware ranges", tables=[tab])]


def table_section(key: str, table: dict | None, runs_by_row: dict) -> Section:
    """One thesis table in its own rows and columns, each value cell ``ours`` over the
    thesis' figure; rows no run reproduced show a dash for ours. The columns a run's
    scenario maps (``metrics.thesis_columns``) decide which of our metrics fills each."""
    if table is None:
        return Section("", key, paras=[Cell("(not a thesis table)")])
    cols = table["columns"]
    nlab = 2 if table["rows"] and isinstance(table["rows"][0][1], str) else 1
    extra = ("stopping_time", "stopping_distance")
    show_extra = any(_finite((r.get("metrics") or {}).get(k)) for r in runs_by_row.values() for k in extra)
    tab = Table(
        [*cols, "scenario", *(f"{k} (ours) [{'s' if k == 'stopping_time' else 'm'}]" for k in extra if show_extra)],
        caption="each cell: ours / thesis (columns marked e-3 converted to plain units)",
    )
    for row in table["rows"]:
        label = str(row[nlab - 1])
        run = runs_by_row.get(label) or (runs_by_row.get(str(row[0])) if nlab == 2 else None)
        metrics = (run or {}).get("metrics") or {}
        mapping = (run or {}).get("thesis", {}).get("columns") or {}
        cells = [str(v) for v in row[:nlab]]
        for col in cols[nlab:]:
            theirs = thesis_value({key: table}, key, label, col)
            ours = metrics.get(mapping[col]) if col in mapping else None
            cells.append(f"{_fmt(ours) if ours is not None else DASH} / {_fmt(theirs)}")
        cells.append(run["scenario"] if run else DASH)
        if show_extra:
            cells += [_fmt(metrics[k]) if k in metrics else DASH for k in extra]
        tab.add(*cells)
    return Section("", f"{key}: {table.get('title', '')}", tables=[tab])


def sweep_section(d: Path) -> Section:
    """A sweep's run counts and its robustness plots (axes in the units ``smc-mj sweep``
    wrote to ``units.json``)."""
    from smc_mj.studies.sweep import read_table

    meta = read_json(d / "sweep.json", what="sweep definition", fix=SWEEP_FIX) if (d / "sweep.json").exists() else {}
    rows = read_table(d / "results.csv")
    counts = {s: sum(r["status"] == s for r in rows) for s in ("ok", "diverged", "failed")}
    npass = sum(r.get("checks_passed") == "True" for r in rows)
    s = Section(
        "",
        f"sweep: {meta.get('scenario', d.name)}",
        paras=[
            Cell(
                f"{len(rows)} runs: {counts['ok']} ok, {counts['diverged']} diverged, "
                f"{counts['failed']} failed; checks pass in {npass}"
            )
        ],
    )
    units = read_json(d / "units.json", what="sweep's units", fix=SWEEP_FIX) if (d / "units.json").exists() else {}
    s.images = [{"src": _data_uri(p), "alt": p.name} for p in sweep_plots(d, units=units)]
    return s


def margin_section(d: Path) -> Section:
    """A margin search (``smc-mj margin``): each margin with the runs that bracket it and
    the theory's limit where it speaks, and the plot (1-D bars, or the 2-D safe region)."""
    from smc_mj.studies import margin

    rec = read_json(d / "margin.json", what="margin record", fix="run smc-mj margin again")
    s = Section(
        "", f"margins: {rec['scenario']}", paras=[Cell(f"criterion: {rec['criterion']}; {len(rec['runs'])} runs")]
    )
    t = Table(
        ["field", "direction", "nominal", "safe (run)", "first unsafe (run)", "margin", "relative", "status", "theory"]
    )
    theory = {(x["field"], x["direction"]): x for x in rec.get("theory", [])}
    for m in rec["margins"]:
        th = theory.get((m["field"], m["direction"]))
        t.add(
            m["field"],
            m["direction"],
            m["nominal"],
            m["safe"],
            DASH if m["unsafe"] is None else m["unsafe"],
            m["margin"],
            DASH if m["relative"] is None else f"{m['relative']:.1%}",
            _verdict(m["status"] != "nominal_fails", m["status"], m["status"]),
            DASH if th is None else Cell(_fmt(th["limit"]), title=th["source"]),
        )
    if rec["margins"]:
        s.tables.append(t)
    png = d / "margin.png"
    if not png.exists():
        margin.plot(rec, png)
    s.images = [{"src": _data_uri(png), "alt": png.name}]
    return s


def _search_section(d: Path):
    if (d / "margin.json").exists():
        return margin_section
    return tune_section if (d / "tune.json").exists() else compare_sections


def compare_sections(d: Path) -> Section:
    """A comparison (``smc-mj compare``): per plant, the thesis' design and the baselines on
    the thesis scenario's ruler, the winner of each column marked, the overlaid plot."""
    from smc_mj.studies import compare

    rec = compare.read(d)
    s = Section("", "baselines beside the thesis", paras=[Cell(compare.__doc__.split("\n\n")[1].replace("\n", " "))])
    for grp in rec["groups"]:
        t = Table(["controller", *compare.headings(grp)], caption=f"{grp['group']}: {grp['description']}")
        for r in grp["rows"]:
            if r["status"] != "ok":
                t.add(Cell(compare.row_name(r)), Cell(f"{r['status']}: {r['reason']}", "fail"))
                continue
            row = [
                Cell(DASH if text == "-" else text, "pass" if wins else "", note or ("best" if wins else ""))
                for text, wins, note in compare.cells(grp, r)
            ]
            t.add(Cell(compare.row_name(r)), *row)
        s.tables.append(t)
        png = d / f"{grp['group']}.png"
        if png.exists():
            s.images.append({"src": _data_uri(png), "alt": png.name})
    return s


def tune_section(d: Path) -> Section:
    """A tuning study (``smc-mj tune``): the best gains beside the start, the convergence plot."""
    rec = read_json(d / "tune.json", what="tuning record", fix="run smc-mj tune again")
    df = rec["definition"]
    s = Section(
        "",
        f"tuning: {df['scenario']}",
        paras=[
            Cell(
                f"{rec.get('trials', 0)} trials ({df['sampler']}, seed {df['seed']}); "
                f"objective: {'max' if df['percentile'] is None else 'p' + str(df['percentile'])} "
                f"{df['objective']} over {df['samples']} sample(s) of "
                f"{', '.join(df['robust']) or 'the scenario alone'}"
            )
        ],
    )
    if rec.get("best"):
        t = Table(["", *rec["best"]["values"], df["objective"]])
        if rec.get("start"):
            t.add("start", *rec["start"]["params"].values(), rec["start"]["objective"])
        t.add("best", *rec["best"]["values"].values(), rec["best"]["objective"])
        s.tables.append(t)
    png = d / "convergence.png"
    if png.exists():
        s.images = [{"src": _data_uri(png), "alt": png.name}]
    return s
