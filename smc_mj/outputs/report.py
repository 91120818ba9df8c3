"""A static HTML validation report over run directories (``smc-mj report``).

For each run: its description, the disturbance labels (matched/mismatched
relative to the control model), the metrics and checks, the PNG plots and the
video. For every thesis table that a run reproduces (``metrics.thesis_table``
in its scenario) the thesis' number is put beside ours.

The page can be sent: the plots are inlined (``data:`` URIs) and the videos are copied
into ``<report>_assets/`` beside it, which the page references relatively; a table of
contents links every section.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from smc_mj.errors import ConfigError, OutputError
from smc_mj.harness.metrics import label
from smc_mj.studies.ledger import thesis_value
from smc_mj.studies.reproduce import thesis_tables

PLOTS = ("states.png", "control.png", "sigma.png", "estimation.png", "state_error.png")
# The run table's metrics in this order, each shown only where the run has it (a metric
# that does not apply to a run is not in its metrics.json).
SHOWN = (
    "rms_sigma",
    "ub_sigma",
    "rms_tracking",
    "ub_tracking",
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
    "bound_e_tilde_theorem",
    "bound_sigma_theorem",
    "bound_tracking_theorem",
    "mismatch_residual",
    "hold_y",
    "hold_u",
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


def write_report(dirs: list[Path], out: Path) -> Path:
    """Write the report to ``out`` and return it: one HTML page (a Jinja2 template,
    autoescaped) with the plots inlined and the videos copied into ``<out>_assets/``."""
    from smc_mj.atomic import prepare_parent, write_bytes

    out = Path(out)
    if out.is_dir():
        raise OutputError(f"report --out {out}: is a directory; give the HTML file to write")
    prepare_parent(out, what="report --out")
    tables = thesis_tables()
    runs, sweeps, searches = [], [], []
    for d in dirs:
        if not d.exists():
            raise ConfigError(f"{d}: no such directory (give run directories written by smc-mj run or smc-mj sweep)")
        if not d.is_dir():
            raise ConfigError(f"{d}: is a file, not a run directory")
        if (d / "results.csv").exists():
            sweeps.append(d)
            continue
        if (d / "margin.json").exists() or (d / "tune.json").exists() or (d / "compare.json").exists():
            searches.append(d)
            continue
        mfile = d / "metrics.json"
        if not mfile.exists():
            raise ConfigError(
                f"{d}: no metrics.json, results.csv, margin.json, tune.json or compare.json (not "
                "a directory written by smc-mj run, sweep, margin, tune or compare)"
            )
        runs.append((d, json.loads(mfile.read_text())))
    from smc_mj.outputs import progress

    assets = out.parent / f"{out.stem}_assets"
    sections = [
        *thesis_sections(runs, tables),
        *ledger_sections(runs, tables),
        *twins_sections(runs),
        *limits_sections(runs),
    ]
    work = (
        [(sweep_section, (d,)) for d in sweeps]
        + [(_search_section(d), (d,)) for d in searches]
        + [(run_section, (d, r, assets)) for d, r in runs]
    )
    sections += [make(*a) for make, a in progress.over(work, "report")]  # plots, videos
    for i, s in enumerate(sections):
        s.id = f"s{i}"
    status = [r.get("status", "ok") for _, r in runs]
    summary = (
        f"{len(runs)} runs ({status.count('ok')} ok, {status.count('check failed')} "
        f"check failed, {status.count('diverged')} diverged), {len(sweeps)} sweeps, "
        f"{len(searches)} margin or tuning searches"
    )
    page = _template().render(title="smc_mj validation report", summary=summary, sections=sections)
    write_bytes(out, page.encode())
    return out


def _template():
    import jinja2

    env = jinja2.Environment(
        loader=jinja2.PackageLoader("smc_mj.outputs", "templates"), autoescape=True, undefined=jinja2.StrictUndefined
    )
    return env.get_template("report.html.j2")


def _data_uri(path: Path) -> str:
    """A PNG inlined as a ``data:`` URI."""
    import base64

    return "data:image/png;base64," + base64.b64encode(Path(path).read_bytes()).decode("ascii")


def run_section(d: Path, r: dict, assets: Path) -> Section:
    """One run: description, status, disturbances, its metrics with units, checks, the
    plots and the video (copied into ``assets``)."""
    from smc_mj.atomic import prepare_parent, write_bytes
    from smc_mj.harness.metrics import METRICS

    status = r.get("status", "ok")
    s = Section("", r["scenario"], status=status, paras=[Cell(r["description"])])
    if status == "diverged":
        dv = r.get("diverged") or {}
        joint = f" in joint {dv['joint']}" if dv.get("joint") else ""
        s.paras.append(
            Cell(
                f"diverged at t = {_fmt(dv.get('time'))} s{joint}: "
                f"{dv.get('message', '')}; the plots show the run up to the divergence",
                "fail",
            )
        )
    if r.get("disturbances"):
        s.paras.append(Cell("disturbances: " + ", ".join(f"{k} ({v})" for k, v in r["disturbances"].items())))
    for v in (r.get("assumptions") or {}).get("violations", []):
        s.paras.append(Cell(f"built outside Assumption {v['assumption']} (assumptions = warn): {v['what']}", "fail"))
    m, units = r.get("metrics") or {}, r.get("units") or {}
    shown = [k for k in SHOWN if k in m and (isinstance(m[k], bool) or _finite(m[k]))]
    if shown:
        tab = Table(["metric", "value", "unit", "what it is"])
        for k in shown:
            info = METRICS.get(k)
            tab.add(k, m[k], units.get(k, "") if units.get(k) != "1" else "-", info.description if info else "")
        s.tables.append(tab)
    for c in r.get("checks", []):
        s.checks.append(
            Cell(
                f"{c['check']}: {'pass' if c['passed'] else 'FAIL'} ({_fmt(c['value'])})",
                "pass" if c["passed"] else "fail",
            )
        )
    s.images = [{"src": _data_uri(d / p), "alt": f"{r['scenario']}: {p}"} for p in PLOTS if (d / p).exists()]
    if (d / "video.mp4").exists():
        copy = assets / f"{r['scenario']}.mp4"
        prepare_parent(copy, what="report --out")
        write_bytes(copy, (d / "video.mp4").read_bytes())
        v = r.get("video") or {}
        dur = v["frames"] / v["fps"] if v.get("frames") and v.get("fps") else ""
        s.videos.append({"src": f"{assets.name}/{copy.name}", "duration": dur})
    return s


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

    meta = json.loads((d / "sweep.json").read_text()) if (d / "sweep.json").exists() else {}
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
    units = json.loads((d / "units.json").read_text()) if (d / "units.json").exists() else {}
    s.images = [{"src": _data_uri(p), "alt": p.name} for p in sweep_plots(d, units=units)]
    return s


def margin_section(d: Path) -> Section:
    """A margin search (``smc-mj margin``): each margin with the runs that bracket it and
    the theory's limit where it speaks, and the plot (1-D bars, or the 2-D safe region)."""
    from smc_mj.studies import margin

    rec = json.loads((d / "margin.json").read_text())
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
    rec = json.loads((d / "tune.json").read_text())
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


def sweep_plots(
    sweep_dir: Path, *, metrics=("rms_sigma", "rms_tracking", "ub_e_tilde", "rms_u"), units: dict | None = None
) -> list[Path]:
    """Robustness plots of a sweep: each metric (with its unit from ``units``) against each
    varied field, with the worst case and the 10-90 % percentile band per value (binned
    for random fields), runs whose checks pass in green, failing in red, diverged marked
    on the axis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from smc_mj.studies.sweep import read_table

    rows = read_table(sweep_dir / "results.csv")
    fields = [k for k in rows[0] if k.startswith("in:")] if rows else []
    paths = []
    for col in fields:
        xs_all = np.array([_num(r[col]) for r in rows])
        ok = np.array([r["status"] == "ok" for r in rows])
        passed = np.array([r.get("checks_passed") == "True" for r in rows])
        shown = [
            m
            for m in metrics
            if any(_num(r.get(m, "nan")) == _num(r.get(m, "nan")) for r in rows if r["status"] == "ok")
        ]
        if not shown or not np.isfinite(xs_all).any():
            continue
        fig, axes = plt.subplots(
            len(shown), 1, figsize=(7, 2.3 * len(shown)), sharex=True, squeeze=False, layout="constrained"
        )
        pos = xs_all[np.isfinite(xs_all)]
        log = bool(pos.size and (pos > 0).all() and pos.max() / pos.min() >= 30)  # log-spread samples
        for ax, m in zip(axes[:, 0], shown, strict=True):
            ys = np.array([_num(r.get(m, "nan")) for r in rows])
            if (ok & passed).any():
                ax.scatter(xs_all[ok & passed], ys[ok & passed], s=12, c="tab:green", label="checks pass")
            if (ok & ~passed).any():
                ax.scatter(xs_all[ok & ~passed], ys[ok & ~passed], s=12, c="tab:red", label="checks fail")
            if (~ok).any():
                ax.scatter(
                    xs_all[~ok],
                    np.full((~ok).sum(), np.nanmin(ys[ok]) if ok.any() else 0),
                    marker="x",
                    c="k",
                    label="diverged/failed",
                )
            centers, lo, hi, worst = _bands(xs_all[ok], ys[ok], log=log)
            if len(centers) > 1:
                ax.fill_between(centers, lo, hi, alpha=0.2, color="tab:blue", label="10-90 %")
                ax.plot(centers, worst, "--", color="tab:blue", lw=1, label="worst case")
            ax.set_ylabel(label(m, (units or {}).get(m, "")))
            ax.grid(alpha=0.3)
        axes[0, 0].legend(fontsize=7, loc="best")
        if log:
            axes[-1, 0].set_xscale("log")
        axes[-1, 0].set_xlabel(col[3:] + (" (log scale)" if log else ""))
        path = sweep_dir / f"sweep_{col[3:].replace('.', '_')}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)
    return paths


def _num(text) -> float:
    try:
        return float(json.loads(text)) if isinstance(text, str) else float(text)
    except (ValueError, TypeError):
        return float("nan")


def _bands(x, y, nbins: int = 12, *, log: bool = False):
    """Per value (or per bin of a random field: equal widths, in log space for ``log``)
    the 10-90 % band and the worst case; the first and last bins reach the smallest and
    largest sample, so the band covers the sampled range."""
    import numpy as np

    good = np.isfinite(x) & np.isfinite(y)
    x, y = x[good], y[good]
    if x.size == 0:
        return [], [], [], []
    uniq = np.unique(x)
    edges = (
        uniq
        if uniq.size <= nbins
        else (np.geomspace(x.min(), x.max(), nbins + 1) if log else np.linspace(x.min(), x.max(), nbins + 1))
    )
    centers, lo, hi, worst = [], [], [], []
    if uniq.size <= nbins:
        for u in uniq:
            sel = y[x == u]
            centers.append(u)
            lo.append(np.percentile(sel, 10))
            hi.append(np.percentile(sel, 90))
            worst.append(sel.max())
    else:
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            sel = y[(x >= a) & (x <= b)]
            if sel.size:
                centers.append(np.sqrt(a * b) if log else 0.5 * (a + b))
                lo.append(np.percentile(sel, 10))
                hi.append(np.percentile(sel, 90))
                worst.append(sel.max())
        if centers:  # the end bins drawn out to the end samples
            centers[0], centers[-1] = x.min(), x.max()
    return centers, lo, hi, worst
