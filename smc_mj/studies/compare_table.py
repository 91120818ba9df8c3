"""A comparison's table and files: the columns, each column's winner, the headings and cells,
the Markdown tables, the overlaid plot per group, and ``compare.json``/``compare.md`` written
and read."""

from __future__ import annotations

from pathlib import Path

#: the table's columns: (key, heading, unit key of metric_units, higher is better)
COLUMNS = (
    ("error", "RMS error", "rms_tracking", False),
    ("rms_e_tilde", "RMS e - e_hat", "rms_e_tilde", False),
    ("rms_u", "RMS u", "rms_u", False),
    ("peak_u", "peak u", "peak_u", False),
    ("chattering", "chattering", "chattering", False),
    ("reaching_time", "reaching time", "reaching_time", False),
)


def margin_text(m: dict) -> str:
    """A margin cell: the margin, or why there is none."""
    if m["margin"] is not None:
        return f"{m['margin']:.3g}" + (" (to the range's end)" if m["status"] == "beyond_range" else "")
    return "fails at nominal" if m["status"] == "nominal_fails" else "n/a"


def winners(group: dict) -> dict[str, str | None]:
    """The scenario that wins each column of a group: the best value, unless another row
    ties it (to 1e-9 relative: then no row wins); ``None`` also where fewer than two rows
    have a value."""
    out: dict[str, str | None] = {}
    ok = [r for r in group["rows"] if r["status"] == "ok"]
    for key, _, _, higher in COLUMNS:
        out[key] = _best([(r[key], r["scenario"]) for r in ok if r.get(key) is not None], higher)
    for key, per in group.get("margins", {}).items():
        out[f"margin {key}"] = _best([(m["margin"], n) for n, m in per.items() if m["margin"] is not None], True)
    return out


def _best(vals: list[tuple[float, str]], higher: bool) -> str | None:
    if len(vals) < 2:  # nothing to win against
        return None
    v, n = max(vals) if higher else min(vals)
    ties = [x for x, _ in vals if abs(x - v) <= 1e-9 * max(abs(v), 1e-300)]
    return n if len(ties) == 1 else None


def headings(group: dict) -> list[str]:
    """A group's column headings after ``controller``: the metrics with their units, then
    its margins."""
    heads = [f"{h} [{group['units'][k]}]" if group["units"].get(k) else h for k, h, _, _ in COLUMNS]
    return heads + [f"margin {k}" for k in group.get("margins", {})]


def cells(group: dict, row: dict) -> list[tuple[str, bool, str]]:
    """A finished row's cells under :func:`headings`: ``(text, wins, note)`` each (``-``
    where the row has no value; a margin's note says why it has none)."""
    out = []
    for key, _, _, _ in COLUMNS:
        v = row.get(key)
        out.append(("-" if v is None else f"{v:.3g}", group["winners"].get(key) == row["scenario"], ""))
    for k, per in group.get("margins", {}).items():
        m = per[row["scenario"]]
        out.append((margin_text(m), group["winners"].get(f"margin {k}") == row["scenario"], m.get("reason", "")))
    return out


def row_name(row: dict, *, markdown: bool = False) -> str:
    """A row's name: its label and scenario, marked when it is the thesis' design."""
    if markdown:
        return f"{'**thesis:** ' if row.get('thesis') else ''}{row['label']} (`{row['scenario']}`)"
    return f"{'thesis: ' if row.get('thesis') else ''}{row['label']} ({row['scenario']})"


def markdown(result: dict) -> str:
    """The groups' tables in Markdown (the winner of each column in bold)."""
    lines = []
    for grp in result["groups"]:
        heads = headings(grp)
        lines += [f"### {grp['group']} ({grp['model']})", "", grp["description"], ""]
        lines += ["| controller | " + " | ".join(heads) + " |", "|---" * (1 + len(heads)) + "|"]
        for r in grp["rows"]:
            name = row_name(r, markdown=True)
            if r["status"] != "ok":
                lines.append(f"| {name} | {r['status']}: {r['reason']} |" + " |" * (len(heads) - 1))
                continue
            texts = [f"**{text}**" if wins else text for text, wins, _ in cells(grp, r)]
            lines.append(f"| {name} | " + " | ".join(texts) + " |")
        lines.append("")
    return "\n".join(lines)


def plot(group: dict, path: Path) -> Path:
    """The rows' error and input over time, overlaid (one figure per group)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    ok = [r for r in group["rows"] if r["status"] == "ok"]
    for r in sorted(ok, key=lambda r: bool(r.get("thesis"))):  # the thesis' design drawn on top
        tr, thesis = r["trace"], bool(r.get("thesis"))
        style = {"lw": 1.6 if thesis else 0.8, "alpha": 1.0 if thesis else 0.75, "zorder": 3 if thesis else 2}
        label = f"{r['label']} (thesis)" if thesis else r["label"]
        a1.plot(tr["t"], tr["error"], label=label, **style)
        a2.plot(tr["t"], tr["u"], label=label, **style)
    unit = group["units"].get("error", "")
    a1.set_ylabel(f"error [{unit}]" if unit else "error")
    a2.set_ylabel(f"u [{group['units'].get('rms_u', '')}]")
    a2.set_xlabel("t [s]")
    for a in (a1, a2):
        a.axvspan(*group["window"], color="0.92", zorder=0)
        a.grid(alpha=0.3)
    a1.legend(fontsize=8, loc="best")
    a1.set_title(f"{group['group']}: the thesis' design and the baselines (window shaded)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write(result: dict, out: Path) -> list[Path]:
    """``compare.json`` (without the traces), ``compare.md`` and one plot per group."""
    from smc_mj.atomic import write_json

    out.mkdir(parents=True, exist_ok=True)
    paths = [plot(g, out / f"{Path(g['group']).stem}.png") for g in result["groups"]]
    slim = {**result, "groups": [{**g, "rows": [_untraced(r) for r in g["rows"]]} for g in result["groups"]]}
    write_json(out / "compare.json", slim)
    (out / "compare.md").write_text(markdown(result))
    return [out / "compare.json", out / "compare.md", *paths]


def _untraced(row: dict) -> dict:
    """A row without its ``trace`` (the arrays the plot draws)."""
    return {k: v for k, v in row.items() if k != "trace"}


def read(out: Path) -> dict:
    from smc_mj.inputs import read_json

    return read_json(Path(out) / "compare.json", what="comparison record", fix="run smc-mj compare again")
