"""A static HTML validation report over run directories (``smc-mj report``).

For each run: its description, the disturbance labels (matched/mismatched
relative to the control model), the metrics and checks, the PNG plots and the
video. For every thesis table that a run reproduces (``metrics.thesis_table``
in its scenario) the thesis' number is put beside ours.
"""

from __future__ import annotations

import html
import json
import os
from pathlib import Path

from smc_mj.reproduce import thesis_tables

PLOTS = ("states.png", "control.png", "sigma.png", "estimation.png", "state_error.png")
SHOWN = ("rms_sigma", "ub_sigma", "rms_tracking", "ub_tracking", "rms_e_tilde", "ub_e_tilde",
         "rms_x_tilde", "rms_u", "peak_u", "initial_u", "chattering", "reaching_time",
         "bound_e_tilde", "within_bound")


def _fmt(v) -> str:
    if isinstance(v, bool) or v is None:
        return html.escape(str(v))
    try:
        return f"{float(v):.4g}"
    except (TypeError, ValueError):
        return html.escape(str(v))


def thesis_value(tables: dict, table: str, row: str, column: str | None):
    """The thesis' figure for ``table`` / ``row`` (first column's value) / ``column``."""
    t = tables.get(table)
    if t is None:
        return None
    cols = t["columns"]
    j = cols.index(column) if column in cols else 1
    for r in t["rows"]:
        if str(r[0]) == str(row) or (isinstance(r[0], (int, float)) and row is not None
                                      and _same_number(r[0], row)):
            return r[j]
    return None


def _same_number(a, b) -> bool:
    try:
        return abs(float(a) - float(b)) <= 1e-12 * max(abs(float(a)), 1.0)
    except ValueError:
        return False


def write_report(dirs: list[Path], out: Path) -> Path:
    """Write the report to ``out`` and return it (paths to plots/videos are relative)."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tables = thesis_tables()
    runs = []
    for d in dirs:
        mfile = d / "metrics.json"
        if not mfile.exists():
            raise FileNotFoundError(f"{d}: no metrics.json (not a run directory written by smc-mj run)")
        runs.append((d, json.loads(mfile.read_text())))
    comp = []
    for d, r in runs:
        th = r.get("thesis") or {}
        if th.get("table"):
            ours = r["metrics"].get(th.get("metric") or "rms_sigma")
            comp.append((th["table"], th.get("row"), th.get("column"), r["scenario"], ours,
                         thesis_value(tables, th["table"], th.get("row"), th.get("column"))))
    parts = ["<!doctype html><html><head><meta charset='utf-8'><title>smc_mj validation report</title>",
             "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}"
             "table{border-collapse:collapse}td,th{border:1px solid #bbb;padding:2px 6px;font-size:13px}"
             "img{max-width:520px}.fail{color:#b00}.pass{color:#070}</style></head><body>",
             "<h1>smc_mj validation report</h1>"]
    if comp:
        parts.append("<h2>Thesis tables beside ours</h2><table><tr><th>table</th><th>row</th>"
                     "<th>column</th><th>scenario</th><th>ours</th><th>thesis</th></tr>")
        for tab, row, col, scen, ours, theirs in sorted(comp, key=lambda c: (c[0], str(c[1]))):
            title = html.escape(tables.get(tab, {}).get("title", tab))
            parts.append(f"<tr><td title='{title}'>{html.escape(tab)}</td><td>{_fmt(row)}</td>"
                         f"<td>{html.escape(str(col))}</td><td>{html.escape(scen)}</td>"
                         f"<td>{_fmt(ours)}</td><td>{_fmt(theirs)}</td></tr>")
        parts.append("</table>")
    for d, r in runs:
        rel = lambda name: html.escape(os.path.relpath(d / name, out.parent))  # noqa: E731
        parts.append(f"<h2>{html.escape(r['scenario'])}</h2><p>{html.escape(r['description'])}</p>")
        if r.get("disturbances"):
            parts.append("<p>disturbances: " + ", ".join(
                f"{html.escape(k)} ({html.escape(v)})" for k, v in r["disturbances"].items()) + "</p>")
        parts.append("<table><tr>" + "".join(f"<th>{k}</th>" for k in SHOWN) + "</tr><tr>"
                     + "".join(f"<td>{_fmt(r['metrics'].get(k))}</td>" for k in SHOWN) + "</tr></table>")
        for c in r.get("checks", []):
            cls = "pass" if c["passed"] else "fail"
            parts.append(f"<div class='{cls}'>{html.escape(c['check'])}: "
                         f"{'pass' if c['passed'] else 'FAIL'} ({_fmt(c['value'])})</div>")
        for p in PLOTS:
            if (d / p).exists():
                parts.append(f"<img src='{rel(p)}' alt='{p}'>")
        if (d / "video.mp4").exists():
            parts.append(f"<div><video controls width='640' src='{rel('video.mp4')}'></video></div>")
    parts.append("</body></html>")
    out.write_text("\n".join(parts))
    return out
