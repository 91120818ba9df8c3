"""Pages generated at build time (mkdocs-gen-files), so the site cannot drift from the code:

* ``index.md``, the start page, from the README's introduction and quick start (one text)
  and the manual's ``usage.md``;
* ``cli.md`` from the argparse parsers (``smc-mj COMMAND --help`` of every command);
* ``chapters/*.md``: what the chapter proposes, its scenarios (``smc-mj list``), our
  numbers beside the thesis' with the ledger's verdicts (the golden values, as the
  ledger test reads them), its figure cases, its guarded margins, and a video rendered
  now (``smc-mj run --render``; when GL or ffmpeg is missing the page says so);
* ``reference/``: one page per module of the package (mkdocstrings), with its nav.

Set ``SMC_MJ_DOCS_VIDEOS=0`` to skip the videos (a quick local build).
"""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

import mkdocs_gen_files

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def readme_section(title: str) -> str:
    """The README's section under the heading ``title`` (to the next heading of its level
    or higher; ``#`` lines inside fenced code are comments, not headings), without the
    heading."""
    lines = README.split("\n")
    fence, start, level = False, None, 0
    for i, line in enumerate(lines):
        if line.startswith("```"):
            fence = not fence
            continue
        m = None if fence else re.match(r"^(#+) (.*?)\s*$", line)
        if m is None:
            continue
        if start is None and m.group(2) == title:
            start, level = i + 1, len(m.group(1))
        elif start is not None and len(m.group(1)) <= level:
            return "\n".join(lines[start:i])
    if start is None:
        raise SystemExit(f"docs/gen_pages.py: README has no section {title!r}")
    return "\n".join(lines[start:])


def write(path: str, text: str) -> None:
    with mkdocs_gen_files.open(path, "w") as f:
        f.write(text)


# ----------------------------------------------------------------------------- README pages

intro = README.split("\n## ", 1)[0].split("\n", 1)[1]  # the text above the first section
# the start page is the README's (one text); the manual's pages (usage.md, margins.md, ...)
# are written by hand in docs/
write(
    "index.md",
    "# smc_mj\n"
    + intro
    + "\n## Getting started\n"
    + readme_section("Quick start")
    + "\n## Using it\n"
    + (ROOT / "docs" / "usage.md").read_text().split("\n", 1)[1],
)

# ----------------------------------------------------------------------------- CLI reference

from smc_mj.cli import build_parser  # noqa: E402

parser = build_parser()
sub = next(a for a in parser._actions if a.dest == "command")
lines = [
    "# CLI reference",
    "",
    "Every command's `--help`, as `smc-mj` prints it (generated from the argparse parsers).",
    "",
    "```text",
    parser.format_help().strip(),
    "```",
]
for name, p in sub.choices.items():
    lines += ["", f"## `smc-mj {name}`", "", "```text", p.format_help().strip(), "```"]
write("cli.md", "\n".join(lines) + "\n")

# ----------------------------------------------------------------------------- chapters

from smc_mj.scenario import list_scenarios  # noqa: E402
from smc_mj.studies import golden, ledger  # noqa: E402
from smc_mj.studies.reproduce import thesis_tables  # noqa: E402

CHAPTERS = {
    "ch2": (
        "Chapter 2: sliding-mode control with the UDE",
        "ch2_",
        ("table_2_1", "table_2_2", "table_2_3"),
        "ch2_ude1_sin_tau1ms",
        "Sliding-mode control of an uncertain linear plant (2.49) whose lumped uncertainty "
        "$e$ is estimated by the uncertainty and disturbance estimator: a low-pass filter "
        "$G_f(s) = 1/(\\tau s + 1)^k$ applied to what $\\sigma$'s dynamics say about $e$, "
        "so that $u_n = -\\hat e$ replaces the discontinuous switching term inside a "
        "boundary layer. Tables 2.1-2.3 compare the saturation law with the first- and "
        "second-order UDE; (2.47)-(2.48) bound $\\tilde e$ and $\\sigma$ by "
        "$\\tau \\mu$. Also the Quanser flexible joint (section 2.8).",
    ),
    "ch3": (
        "Chapter 3: the observer-controller",
        "ch3_",
        (),
        "ch3_pendulum_ude2_dist",
        "Model following with the UDE when only outputs are measured: an extended observer "
        "(3.45)-(3.58) estimates the state and the lumped uncertainty together, and the "
        "model-following law (3.52)-(3.55) runs on the estimates (section 3.8.2: 'the "
        "estimated states are used in the control design'). The chapter's example "
        "(3.79)-(3.84) has no physical model; the inverted pendulum (3.85) runs on the "
        "MuJoCo cart-pole with only the hinge angle sensed.",
    ),
    "ch4": (
        "Chapter 4: SMC + EID on the ABS rig",
        "ch4_",
        ("table_4_3", "table_4_4"),
        "ch4_abs_case1_nominal",
        "The equivalent input disturbance: a disturbance anywhere in the plant (matched or "
        "not) is replaced by the input that would have the same effect on the output, "
        "estimated by an observer with a low-pass filter (4.16)-(4.29), and cancelled. On "
        "the Inteco ABS rig the wheel slip is regulated to 0.2 under mass changes (Table "
        "4.3) and road gradients (Table 4.4).",
    ),
    "ch5": (
        "Chapter 5: SMC + DO for active steering",
        "ch5_",
        ("table_5_2", "table_5_3"),
        "ch5_steering_dlc_case1_mu0p5",
        "The EID estimated by a disturbance observer of any order (5.13)-(5.22) on a "
        "single-track vehicle: the yaw rate tracks a reference through lane changes as "
        "the road's adhesion and the vehicle's mass change (Tables 5.2-5.3).",
    ),
    "ch6": (
        "Chapter 6: the delta-operator design",
        "ch6_",
        (),
        "ch6_ecp220_T10ms_order1",
        "The discrete design in the delta operator $\\delta = (q - 1)/T$: model following "
        "(6.20)-(6.25) with the delta-domain UDE (6.35), (6.52) and its observer form "
        "(6.55)-(6.66), on the ECP 220 motion test-bed at T = 10 and 20 ms; the discrete "
        "sliding condition (6.29) needs $k < 2/T$ and the observer's eigenvalues must lie "
        "in the circle of centre $-1/T$ and radius $1/T$ (section 6.6).",
    ),
    "mismatched": (
        "Beyond the thesis: mismatched disturbances",
        ("mm_", "dmc_"),
        (),
        "mm_cartpole_eid",
        "Disturbances outside the input's range on three plants (a pole-tip force on the "
        "4-state cart-pole, an arm torque on the flexible joint, a load behind the ECP 220's "
        "compliant belt), each with plain SMC, the UDE and SMC + EID; and the same tip force "
        "on dm_control's own suite cart-pole, read as a bare MJCF (`dmc_cartpole_eid`). The "
        "label matched / mismatched is computed from MuJoCo against range(B).",
    ),
}

TABLES = thesis_tables()
CELLS, TRENDS = ledger.load()
CLAIMS = ledger.claims()


def golden_metrics(name: str) -> dict | None:
    """A scenario's golden values (banded and information), as the ledger test reads them."""
    from smc_mj.errors import ConfigError

    try:
        rec = golden.load(name)
    except ConfigError:  # no record (yet)
        return None
    return {**{k: v["value"] for k, v in rec["metrics"].items()}, **rec.get("information", {})}


def fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def cell_text(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


VIDEOS = os.environ.get("SMC_MJ_DOCS_VIDEOS", "1") != "0"


def video(name: str) -> str:
    """Render ``name`` now and put its video on the page (or say why there is none)."""
    if not VIDEOS:
        return f"*(Video skipped in this build: `SMC_MJ_DOCS_VIDEOS=0`. `smc-mj run {name} --render` makes it.)*\n"
    import contextlib
    import io

    from smc_mj.cli import main

    with tempfile.TemporaryDirectory() as tmp:
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            rc = main(["-q", "run", name, "--render", "--out", f"{tmp}/run"])
        mp4 = Path(tmp) / "run" / "video.mp4"
        if not mp4.exists():
            why = err.getvalue().strip().splitlines()[-1:] or [f"exit {rc}"]
            return f"*(No video in this build: {cell_text(why[0])})*\n"
        with mkdocs_gen_files.open(f"videos/{name}.mp4", "wb") as f:
            f.write(mp4.read_bytes())
    return (
        f'<video controls preload="metadata" width="640" src="../../videos/{name}.mp4"></video>\n\n'
        f"`smc-mj run {name} --render` (rendered when this site was built).\n"
    )


for key, (title, prefix, tables, shown, text) in CHAPTERS.items():
    out = [f"# {title}", "", text, ""]
    scen = [(n, d) for n, d in list_scenarios() if n.startswith(prefix)]
    out += ["## Scenarios", "", "| scenario | what |", "| --- | --- |"]
    out += [f"| `{n}` | {cell_text(d)} |" for n, d in scen]
    names = {n for n, _ in scen}
    rows = ledger.evaluate([c for c in CELLS if c.table in tables], golden_metrics, TABLES)
    if rows:
        counts = {v: sum(r.verdict == v for r in rows) for v in ledger.VERDICTS}
        out += [
            "",
            "## Ours beside the thesis",
            "",
            "Each reproduced cell (the scenario's golden value), the thesis' figure, the ratio and "
            "the ledger's verdict: " + ", ".join(f"{n} {v}" for v, n in counts.items()) + ".",
            "",
            "| table | row | column | scenario | ours | thesis | ratio | verdict | reason |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        for r in rows:
            c = r.cell
            out.append(
                f"| {c.table} | {c.row} | {c.column} | `{c.scenario}` | {fmt(r.ours)} | {fmt(r.thesis)} | "
                f"{fmt(r.ratio)} | {r.verdict} | {cell_text(c.reason)} |"
            )
        trends = [t for t in TRENDS if t.table in tables]
        if trends:
            out += [
                "",
                "The thesis' orderings:",
                "",
                "| table | column | thesis | ours | why not |",
                "| --- | --- | --- | --- | --- |",
            ]
            for t in trends:
                ok = ledger.trend_holds(t, ledger.trend_value_of(CELLS, golden_metrics, t))
                out.append(
                    f"| {t.table} | {t.column} | {'rises' if t.direction == 'up' else 'falls'} along "
                    f"{', '.join(t.rows)} | {'follows' if ok else 'does not'} | {'' if ok else cell_text(t.reason)} |"
                )
    figs = [c for c in CLAIMS if c.scenario in names]
    if figs:
        out += [
            "",
            "## The thesis' figure cases",
            "",
            "| figure | the thesis says | metric | ratio | needed | ours | why not |",
            "| --- | --- | --- | --- | --- | --- | --- |",
        ]
        for c in figs:
            ratio = ledger.claim_ratio(c, golden_metrics)
            ok = ledger.claim_holds(c, ratio)
            need = f"in [{c.value[0]:g}, {c.value[1]:g}]" if c.relation == "within" else f"{c.relation} {c.value:g}"
            out.append(
                f"| {c.figure} | {cell_text(c.text)} (`{c.scenario}` / `{c.versus}`) | {c.metric} | {fmt(ratio)} | "
                f"{need} | {'holds' if ok else 'does not'} | {'' if ok else cell_text(c.reason)} |"
            )
    guarded = [(n, golden.load(n).get("margins", {})) for n in sorted(names) if golden_metrics(n) is not None]
    guarded = [(n, m) for n, m in guarded if m]
    if guarded:
        out += [
            "",
            "## Guarded margins",
            "",
            "How far a field may move before the criterion fails (`smc-mj golden` fails when a margin "
            "shrinks past its band; see [margins](../margins.md)).",
            "",
            "| scenario | field | direction | criterion | value | safe to | first unsafe | band |",
            "| --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        for n, ms in guarded:
            for k, m in ms.items():
                field, direction = k.split(":")
                out.append(
                    f"| `{n}` | `{field}` | {direction} | {cell_text(m['criterion'])} | {fmt(m['nominal'])} | "
                    f"{fmt(m['safe'])} | {fmt(m['unsafe'])} | {fmt(golden.margin_band(m))} |"
                )
    out += ["", "## Video", "", video(shown)]
    write(f"chapters/{key}.md", "\n".join(out) + "\n")

# ----------------------------------------------------------------------------- API reference

nav = mkdocs_gen_files.Nav()
for path in sorted((ROOT / "smc_mj").rglob("*.py")):
    rel = path.relative_to(ROOT).with_suffix("")
    parts = tuple(rel.parts)
    if parts[-1] == "__main__" or any(p.startswith("_") and p != "__init__" for p in parts):
        continue
    if parts[-1] == "__init__":
        parts = parts[:-1]
    doc = Path("reference", *parts).with_suffix(".md") if len(parts) > 1 else Path("reference", "index.md")
    if len(parts) > 1 and (ROOT / Path(*parts)).is_dir():
        doc = Path("reference", *parts, "index.md")
    nav[parts[1:] or ("smc_mj",)] = doc.relative_to("reference").as_posix()
    write(doc.as_posix(), f"# `{'.'.join(parts)}`\n\n::: {'.'.join(parts)}\n")
with mkdocs_gen_files.open("reference/SUMMARY.md", "w") as f:
    f.writelines(nav.build_literate_nav())
