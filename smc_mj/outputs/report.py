"""A static HTML validation report over run directories (``smc-mj report``).

For each run: its description, the disturbance labels (matched/mismatched
relative to the control model), the metrics and checks, the PNG plots and the
video. For every thesis table that a run reproduces (``metrics.thesis_table``
in its scenario) the thesis' number is put beside ours.

The page can be sent: the plots are inlined (``data:`` URIs) and the videos are copied
into ``<report>_assets/`` beside it, which the page references relatively; a table of
contents links every section.

The sections are in :mod:`smc_mj.outputs.report_sections`, the types and formatting in
:mod:`smc_mj.outputs.report_parts`, the sweep plots in :mod:`smc_mj.outputs.sweep_plots`;
their names stay importable from here.
"""

from __future__ import annotations

from pathlib import Path

from smc_mj.errors import ConfigError, OutputError
from smc_mj.inputs import interpreting, read_json
from smc_mj.outputs.report_parts import DASH, PLOTS, SHOWN, Cell, Section, Table, _data_uri, _finite, _fmt  # noqa: F401
from smc_mj.outputs.report_sections import (  # noqa: F401
    LIMIT_CLAIMS,
    TWIN_METRICS,
    _search_section,
    compare_sections,
    ledger_sections,
    limits_sections,
    margin_section,
    sweep_section,
    table_section,
    thesis_sections,
    tune_section,
    twins_sections,
)
from smc_mj.outputs.sweep_plots import sweep_plots  # noqa: F401
from smc_mj.studies.reproduce import thesis_tables
from smc_mj.studies.sweep import SWEEP_FIX

#: what to do about a run directory's record that cannot be read
RUN_FIX = "run the scenario again with smc-mj run, or leave the directory out"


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
        runs.append((d, read_json(mfile, what="run record", fix=RUN_FIX)))
    for d, r in runs:  # each record read alone first, so that a malformed one is named
        with interpreting(d / "metrics.json", what="run record", fix=RUN_FIX):
            one = [(d, r)]
            thesis_sections(one, tables), ledger_sections(one, tables), limits_sections(one), twins_sections(one)
    from smc_mj.outputs import progress

    assets = out.parent / f"{out.stem}_assets"
    sections = [
        *thesis_sections(runs, tables),
        *ledger_sections(runs, tables),
        *twins_sections(runs),
        *limits_sections(runs),
    ]
    work = (
        [(sweep_section, (d,), (d, "sweep directory", SWEEP_FIX)) for d in sweeps]
        + [(_search_section(d), (d,), (d, "search directory", "run its smc-mj command again")) for d in searches]
        + [(run_section, (d, r, assets), (d / "metrics.json", "run record", RUN_FIX)) for d, r in runs]
    )
    for make, a, (path, what, fix) in progress.over(work, "report"):  # plots, videos
        with interpreting(path, what=what, fix=fix):
            sections.append(make(*a))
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


def run_section(d: Path, r: dict, assets: Path) -> Section:
    """One run: description, status, disturbances, its metrics with units, checks, the
    plots and the video (copied into ``assets``)."""
    from smc_mj.atomic import prepare_parent, write_bytes
    from smc_mj.harness.metrics import METRICS

    status = r.get("status", "ok")
    s = Section("", r["scenario"], status=status, paras=[Cell(r["description"])])
    ctl = r.get("controller")  # the family's label (runs written before it was recorded have none)
    if ctl:
        s.paras.append(Cell(f"controller: {ctl['label']} (controller.type = {ctl['type']!r})"))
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
    bd = r.get("bound") or {}
    if bd.get("verdict"):  # holds in green, violated in red, not applicable with its reasons
        why = f": {'; '.join(bd['reasons'])}" if bd.get("reasons") else ""
        cls = {"holds": "pass", "violated": "fail"}.get(bd["verdict"], "")
        s.paras.append(Cell(f"theorem bound {bd.get('source', '')}: {bd['verdict'].upper()}{why}", cls))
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
