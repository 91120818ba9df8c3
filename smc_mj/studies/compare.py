"""``smc-mj compare``: the thesis' design beside the baselines, on the same plant and ruler.

A *group* is a thesis scenario, the thesis' own conventional SMC on the same case where it
ships one (:data:`CONVENTIONAL`), the baseline scenarios that ``extends`` it changing
only the controller (the baseline families: super-twisting, ADRC, LQR, any family with
:attr:`~smc_mj.families.Family.baseline`), and the designs beyond the thesis shipped on the
same case (:data:`BEYOND`: the terminal SMC). Every row of a group runs the same plant,
disturbances, perturbations, sampling and actuator range, and is measured with the thesis
scenario's ruler over its window:

* ``error``: the RMS of the thesis scenario's tracking error (the model-following error
  ``x_1 - x_m1`` against the same reference model, or its ``metrics.tracking_output``)
  computed on each row's own run; for a scenario with neither, the first state less its
  set point ``metrics.x1_reference`` (the regulation cases' position, the ABS slip error);
* ``rms_e_tilde`` where the controller estimates the disturbance (the UDE/EID/DO, the
  super-twisting integral, ADRC's extended state; LQR makes no estimate), ``rms_u``,
  ``peak_u``, ``chattering`` (total variation of ``u`` per second) and ``reaching_time``
  (sliding-mode rows: the first time after which ``|sigma|`` stays in its 5 % band);
* the margins the thesis scenario declares (``[[margins]]``) on fields every row has (the
  plant's perturbations and disturbances, not a controller's gains), with ``--margins``:
  how far the field may move before the row's own error doubles (the thesis criterion's
  thresholds set at twice the row's nominal values, :func:`row_criterion`).

Lower wins every column (for a margin, higher). :func:`compare` returns the groups'
tables; :func:`write` saves ``compare.json``, ``compare.md`` and, per group, the overlaid
error and input (``<group>.png``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from smc_mj.errors import ConfigError
from smc_mj.studies.compare_table import (  # noqa: F401
    COLUMNS,
    cells,
    headings,
    margin_text,
    markdown,
    plot,
    read,
    row_name,
    winners,
    write,
)

#: the thesis' own conventional SMC on the same case, a row beside the baselines (the sign
#: law with a boundary layer, sat inside; plain SMC with a Luenberger observer, no estimate)
CONVENTIONAL = {
    "ch2_ude1_sin_tau1ms": ["ch2_sat_sin_eps0p02"],
    "ch6_ecp220_T10ms_order1": ["ch6_ecp220_T10ms_plain_smc"],
    "mm_cartpole_eid": ["mm_cartpole_smc"],
    "mm_ecp220_eid": ["mm_ecp220_smc"],
    "mm_flexible_joint_eid": ["mm_flexible_joint_smc"],
}
#: the designs beyond the thesis on the same case, rows after the baselines
BEYOND = {
    "ch2_ude1_sin_tau1ms": ["tsmc_ch2_sin_tau1ms"],
    "ch3_pendulum_ude2_dist": ["tsmc_ch3_pendulum_dist"],
}


def label_of(spec) -> str:
    """A row's name: the controller as the table shows it (its family's label)."""
    from smc_mj.families import family_of

    return family_of(spec.controller.type).label(spec.controller)


POINTS = 1500  # samples kept per trace for the overlay plots


def is_baseline(spec) -> bool:
    """Whether the scenario's controller is compared as a baseline row."""
    from smc_mj.families import family_of

    return family_of(spec.controller.type).baseline


def base_of(path: Path) -> str | None:
    """The scenario a baseline file ``extends`` (its group), by name."""
    from smc_mj.inputs import read_toml

    data = read_toml(path, what="baseline scenario file", fix="fix it or remove it from the comparison")
    ext = data.get("extends")
    return None if ext is None else Path(str(ext)).stem


def shipped_groups() -> dict[str, list[str]]:
    """Every shipped thesis scenario that has baselines, with them: ``thesis -> [thesis,
    baseline, ...]`` (sorted)."""
    from smc_mj.scenario import SCENARIOS_DIR, list_scenarios, load_scenario

    out: dict[str, list[str]] = {}
    for name, _ in list_scenarios():
        spec, path = load_scenario(name)
        if is_baseline(spec):
            out.setdefault(base_of(path), []).append(name)
    missing = [g for g in out if not (SCENARIOS_DIR / f"{g}.toml").exists()]
    if missing:
        raise ConfigError(f"baselines extend {', '.join(missing)}, which are not shipped scenarios")
    return {g: [g, *CONVENTIONAL.get(g, []), *sorted(v), *BEYOND.get(g, [])] for g, v in sorted(out.items())}


def groups_of(names: list[str]) -> dict[str, list[str]]:
    """The groups of the given scenarios: each baseline joins the scenario it extends, a
    thesis scenario brings its shipped baselines, and any other scenario that extends a
    shipped group's thesis scenario (a user's own family on the thesis' case) joins that
    group, after its shipped rows; order kept, duplicates dropped."""
    from smc_mj.scenario import load_scenario

    shipped = None
    out: dict[str, list[str]] = {}
    for n in names:
        spec, path = load_scenario(n)
        if is_baseline(spec):
            g = base_of(path)
            if g is None:
                raise ConfigError(f"{path}: a baseline compares with the scenario it extends; it extends none")
            out.setdefault(g, [g])
            if n not in out[g]:
                out[g].append(n)
        else:
            if shipped is None:
                shipped = shipped_groups()
            base = base_of(path)
            if n not in shipped and base in shipped:  # a design of one's own on a shipped case: joins its group
                members = [*shipped[base], n]
                n = base
            else:
                members = shipped.get(n, [n])
            out.setdefault(n, [n])
            out[n] += [m for m in members if m not in out[n]]
    return out


def _row(job) -> dict:
    """One row: ``(scenario, thesis scenario)`` -> metrics, the ruler and its traces."""
    name, thesis = job
    from smc_mj.errors import PlantDiverged
    from smc_mj.harness.runner import run_analytic, run_closed_loop
    from smc_mj.scenario import build, load_scenario, run_metrics, tracking_error

    spec, _ = load_scenario(name)
    built = build(spec, where=name)
    tspec, _ = load_scenario(thesis)
    tbuilt = build(tspec, where=thesis)
    run = run_analytic if built.analytic else run_closed_loop
    row = {"scenario": name, "controller": spec.controller.type, "label": label_of(spec), "thesis": name == thesis}
    try:
        rec = run(built.plant, built.controller, **built.run_kwargs)
    except PlantDiverged as err:
        return {**row, "status": "diverged", "reason": str(err)}
    with np.errstate(all="ignore"):
        m = run_metrics(built, rec)
    err = _ruler(tbuilt, rec, tracking_error)
    lo, hi = tspec.metrics.window
    win = (rec.t >= lo) & (rec.t <= hi)
    step = max(1, rec.t.size // POINTS)
    sliding = built.family.sliding
    estimates = bool(np.any(np.isfinite(rec.e_hat) & (rec.e_hat != 0)))  # a row with no estimate has no e - e_hat
    return {
        **row,
        "status": "ok",
        "error": float(np.sqrt(np.mean(err[win] ** 2))),
        "rms_e_tilde": _finite(m.get("rms_e_tilde")) if estimates else None,
        "rms_u": _finite(m.get("rms_u")),
        "peak_u": _finite(m.get("peak_u")),
        "chattering": _finite(m.get("chattering")),
        "reaching_time": _finite(m.get("reaching_time")) if sliding else None,
        "within_limits": bool(m.get("within_limits", True)),
        "metrics": {k: v for k, v in m.items() if isinstance(v, bool) or _finite(v) is not None},
        "trace": {"t": rec.t[::step].tolist(), "error": err[::step].tolist(), "u": rec.u[::step, 0].tolist()},
    }


def _ruler(tbuilt, rec, tracking_error) -> np.ndarray:
    """The thesis scenario's error on a row's run: its declared ``tracking_output`` or its
    model-following error, else the first state from its set point (``metrics.x1_reference``:
    the ABS rig's slip error, the regulation cases' position)."""
    if tbuilt.model is not None and rec.ref.shape[1] == 0:
        raise ConfigError(
            f"{tbuilt.spec.description}: the thesis scenario follows a model but the row has no reference"
        )
    if tbuilt.model is None and tbuilt.spec.metrics.tracking_output is None:
        return rec.x[:, 0] - tbuilt.spec.metrics.x1_reference
    return np.asarray(tracking_error(tbuilt, rec), dtype=float).reshape(-1)


def _unit_key(tspec, tbuilt, key: str) -> str:
    """The metric whose unit a column carries: the ruler's is the first state's when the
    ruler is the first state's error (:func:`_ruler`)."""
    if key == "rms_tracking" and tbuilt.model is None and tspec.metrics.tracking_output is None:
        return "rms_x1_error"
    return key


def _finite(v):
    return float(v) if isinstance(v, (int, float)) and np.isfinite(v) else None


def compare(names: list[str] | None = None, *, workers: int = 0, margins: bool = False, on_done=None) -> dict:
    """The comparison of ``names`` (default: every shipped group), ``{"groups": [...]}``
    each with its rows and the winner of each column (:data:`COLUMNS`); ``on_done(k, n)``
    after each of the ``n`` runs (:func:`smc_mj.outputs.progress.callback`)."""
    from smc_mj.scenario import build, load_scenario, run_units

    groups = shipped_groups() if not names else groups_of(names)
    jobs = [(n, g) for g, members in groups.items() for n in members]
    rows = iter(_run(jobs, workers, on_done))
    out = []
    for g, members in groups.items():
        tspec, _ = load_scenario(g)
        built_t = build(tspec)
        units = run_units(built_t)
        grp = {
            "group": g,
            "model": tspec.model,
            "description": tspec.description,
            "window": list(tspec.metrics.window),
            "units": {k: units.get(_unit_key(tspec, built_t, u), "") for k, _, u, _ in COLUMNS},
            "rows": [next(rows) for _ in members],
        }
        if margins:
            grp["margins"] = _margins(g, grp["rows"], workers)
        grp["winners"] = winners(grp)
        out.append(grp)
    return {"columns": [c[0] for c in COLUMNS], "groups": out}


def _run(jobs, workers, on_done):
    from smc_mj.studies.golden import run_many

    for i, r in enumerate(run_many(jobs, workers=workers, job=_row)):
        if on_done is not None:
            on_done(i + 1, len(jobs))
        yield r


MARGIN_FACTOR = 2.0  # a row's margin ends where its criterion metric reaches this many times its own nominal


def row_criterion(thesis_criterion: list[str], nominal: dict) -> list[str] | None:
    """The thesis margin's criterion made relative to one row: each ``metric < value``
    becomes ``metric < MARGIN_FACTOR x`` the row's own nominal value (its own error may
    double, whatever it is), truth-valued checks (``within_limits``) stay; ``None`` when
    the row lacks one of the metrics."""
    from smc_mj.harness.metrics import CHECK_RE

    out = []
    for c in thesis_criterion:
        m = CHECK_RE.match(c)
        if m is None:  # a truth-valued metric, or "diverged"
            out.append(c)
            continue
        name, op = m.group(1), m.group(2)
        if name not in nominal or isinstance(nominal[name], bool) or op not in ("<", "<="):
            return None
        out.append(f"{name} {op} {MARGIN_FACTOR * float(nominal[name])!r}")
    return out


def _margins(thesis: str, rows: list[dict], workers: int) -> dict:
    """The thesis scenario's declared margins on plant fields (not a controller's own, nor
    the control period), measured for every row with the thesis' criterion (declared, else
    its checks) made relative to the row (:func:`row_criterion`: how far the field may move
    before the row's own error doubles): ``{key: {scenario: {"margin": float | None,
    "status": ..., "criterion": [...]}}}``, the status of :func:`smc_mj.studies.margin.measure`
    or ``not_applicable`` (the row has no such field, e.g. a sensor's delay on a
    state-feedback row, or lacks the criterion's metric), with the reason."""
    from smc_mj.scenario import load_scenario
    from smc_mj.studies.golden import margin_of
    from smc_mj.studies.sweep import worker_pool

    spec, _ = load_scenario(thesis)
    shared = [d for d in spec.margins if not (d.field.startswith("controller.") or d.field == "control_period")]
    out: dict[str, dict] = {}
    if not shared:
        return out
    pool = worker_pool(workers)
    try:
        for d in shared:
            out[d.key] = {}
            for r in rows:
                crit = (
                    None
                    if r["status"] != "ok"
                    else row_criterion(d.criterion or list(spec.metrics.checks), r["metrics"])
                )
                if crit is None:
                    out[d.key][r["scenario"]] = {"margin": None, "status": "not_applicable", "reason": "no nominal run"}
                    continue
                try:
                    m = margin_of(r["scenario"], d.model_copy(update={"criterion": crit}), workers=workers, pool=pool)
                except ConfigError as err:
                    out[d.key][r["scenario"]] = {"margin": None, "status": "not_applicable", "reason": str(err)}
                    continue
                found = m["status"] != "nominal_fails"
                out[d.key][r["scenario"]] = {
                    "margin": m["margin"] if found else None,
                    "status": m["status"],
                    "criterion": crit,
                }
    finally:
        pool.shutdown(wait=True)
    return out
