"""Golden metrics: regression bands set from each metric's measured sensitivity.

``tests/golden/<scenario>.json`` holds, per banded metric, the value recorded by
``smc-mj golden --update`` and a band ``|value - golden| <= atol + rtol |golden|``.
The bands are not fixed constants. ``--update`` runs the scenario as shipped, once
with every tunable field of its controller family (:func:`tunable_fields`: the
gains ``k``, ``k_l``, ``k_s``, the layer ``eps`` and ``rho``, the UDE/EID ``tau``,
the observer poles, the surface weight, the reference model's ``wn`` and ``zeta``,
the delta period; for the baselines the super-twisting gains or their ``lipschitz``
bound, ADRC's ``omega_c`` and ``omega_o``, the LQR's ``bandwidth`` or ``r``) at -10 %
and +10 %, twice more with every one of those fields moved by a relative 1e-12 (the
*rounding probes*), and, when the scenario has random inputs, with two more seeds.
Then, per metric (:data:`CANDIDATES`):

* the noise floor is ``max(3 x the spread, 1e-6 |golden|, 1e-12)``, the spread being
  the widest move of the seed runs and the rounding probes. Runs are bit-identical for
  one seed on one machine, but another machine's (or library version's) rounding moves
  a switching law's trajectory, and a metric that counts samples near the sliding
  surface can move by percents under it (the ch. 6 nominal run's share of samples
  meeting (6.18) moves 3 % under a 1e-12 gain change): the probes measure that
  amplification per metric and scenario, where a fixed relative floor would guess it;
  the relative 1e-6 stays as the floor of the well-conditioned metrics;
* a move is *significant* when it exceeds twice that floor;
* the band is half the smallest significant move, so every perturbation that
  moves the metric significantly leaves it; a metric that no perturbation moves
  significantly is not banded (kept in the record as information).

The record also holds the whole sensitivity matrix (every perturbation's move of
every metric), the spread per metric (the widest move of the seed runs and rounding
probes, where it is not zero), the fields a scenario declares insensitive
(``metrics.insensitive``, with the reason) and the band rule, so the bite matrix
(every field +-10 % takes at least one metric out of its band) can be checked
from the record and re-measured (``tests/test_golden.py``).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from smc_mj.scenario.vary import field_value  # noqa: F401  (importable from here too)
from smc_mj.studies.golden_bands import (  # noqa: F401
    _finite,
    band_range,
    band_table,
    compare,
    field_of,
    is_spread_label,
    load,
    record_fix,
    record_path,
    save,
    unbitten,
)
from smc_mj.studies.golden_fields import (  # noqa: F401
    BAND_FRACTION,
    BAND_RULE,
    CANDIDATES,
    FAST_CASES,
    FAST_DIR,
    GOLDEN_DIR,
    MARGIN_BAND,
    NOISE_FACTOR,
    PLATFORM_RTOL,
    ROUNDING,
    SIGNIFICANT,
    STEP,
    is_stochastic,
    perturbation,
    tunable_fields,
)

# ----------------------------------------------------------------------------- running


def metrics_of(scenario: str, overrides: list[str]) -> dict:
    """The metrics of one run (no files written) and the ``path`` that ran it
    (:attr:`~smc_mj.harness.record.Record.path`); ``{"status": "diverged", ...}`` when
    the plant diverges."""
    import numpy as np

    from smc_mj.errors import ConfigError, PlantDiverged
    from smc_mj.harness.runner import run_analytic, run_closed_loop
    from smc_mj.scenario import build, load_scenario, run_metrics

    try:
        spec, path = load_scenario(scenario, overrides=overrides)
        built = build(spec, where=str(path))
    except ConfigError as err:  # e.g. poles whose derived filter rate is not positive
        return {"status": "failed", "reason": str(err)}
    run = run_analytic if built.analytic else run_closed_loop
    try:
        rec = run(built.plant, built.controller, **built.run_kwargs)
    except PlantDiverged as err:
        return {"status": "diverged", "reason": str(err)}
    with np.errstate(all="ignore"):
        m = run_metrics(built, rec)
    return {"status": "ok", "path": rec.path, **{k: m[k] for k in CANDIDATES if k in m}}


def _job(args):
    return metrics_of(*args)


def run_many(jobs: list, *, workers: int = 0, job=_job):
    """``job`` (default :func:`metrics_of` of ``(scenario, overrides)``; any picklable
    module-level function) for every entry of ``jobs``, over the cores; yields the results
    in the order of ``jobs`` as they become available."""
    workers = workers or os.cpu_count() or 1
    if workers == 1 or len(jobs) == 1:
        yield from (job(j) for j in jobs)
        return
    from smc_mj.studies.sweep import worker_pool

    with worker_pool(workers) as pool:
        yield from pool.map(job, jobs, chunksize=1)


def plan(
    scenario: str, base: list[str] = (), *, seeds: tuple[int, ...] | None = None
) -> tuple[list[tuple[str, list[str]]], list[str]]:
    """The runs that set a scenario's bands: ``(jobs, labels)``; label ``"base"``, then
    ``"FIELD-10%"``/``"FIELD+10%"`` per tunable field, the rounding probes
    ``"rounding-"``/``"rounding+"`` (every field moved by a relative :data:`ROUNDING`),
    then, for a stochastic scenario,
    ``"seed+1"``, ``"seed+2"`` or, given ``seeds`` (a project's ``[tool.smc-mj] seeds``),
    ``"seed=S"`` for each of them other than the scenario's own."""
    from smc_mj.scenario import build, load_scenario

    spec, _ = load_scenario(scenario, overrides=list(base))
    built = build(spec)
    timestep = getattr(built.plant, "timestep", None)
    jobs, labels = [(scenario, list(base))], ["base"]
    fields = tunable_fields(spec)
    for field in fields:
        for sign, factor in (("-", 1 - STEP), ("+", 1 + STEP)):
            o = perturbation(spec, field, factor, timestep=timestep)
            if o is not None:
                jobs.append((scenario, [*base, o]))
                labels.append(f"{field}{sign}{STEP:.0%}")
    for sign, factor in (("-", 1 - ROUNDING), ("+", 1 + ROUNDING)):
        # every field at once (the control period has no admissible move this small)
        probe = [o for f in fields if (o := perturbation(spec, f, factor, timestep=timestep)) is not None]
        if probe:
            jobs.append((scenario, [*base, *probe]))
            labels.append(f"rounding{sign}")
    if is_stochastic(spec):
        if seeds is None:
            others = [(spec.seed + d, f"seed+{d}") for d in (1, 2)]
        else:
            others = [(s, f"seed={s}") for s in seeds if s != spec.seed]
        for s, lab in others:
            jobs.append((scenario, [*base, f"seed={s}"]))
            labels.append(lab)
    return jobs, labels


def record_of(scenario: str, results: dict[str, dict], base=()) -> dict:
    """The golden record of ``scenario`` from the runs of its :func:`plan` (``label ->
    metrics``), with this mujoco's version and the scenario's declared insensitive fields."""
    from importlib import metadata

    from smc_mj.scenario import load_scenario

    spec, _ = load_scenario(scenario)
    return make_golden(
        results, mujoco_version=metadata.version("mujoco"), insensitive=spec.metrics.insensitive, overrides=list(base)
    )


def update(
    scenario: str, base=(), *, workers: int = 0, directory: Path = GOLDEN_DIR, seeds: tuple[int, ...] | None = None
) -> tuple[dict, Path]:
    """Measure one scenario's bands (:func:`plan`, :func:`record_of`) and save them."""
    jobs, labels = plan(scenario, list(base), seeds=seeds)
    results = dict(zip(labels, run_many(jobs, workers=workers), strict=True))
    rec = record_of(scenario, results, base)
    return rec, save(scenario, rec, directory)


def make_golden(
    results: dict[str, dict], *, mujoco_version: str, insensitive: dict | None = None, overrides: list[str] = ()
) -> dict:
    """The golden record from the runs of :func:`plan` (``label -> metrics``)."""
    from smc_mj.errors import ConfigError

    base = results["base"]
    if base.get("status") != "ok":
        raise ConfigError(f"golden: the scenario as shipped did not run ({base.get('reason')})")
    for k, v in results.items():
        if k.startswith("rounding") and v.get("status") != "ok":
            raise ConfigError(
                f"golden: the rounding probe {k} ({ROUNDING:g} on every field) did not run ({v.get('reason')}): "
                "the scenario as shipped sits on the edge of what it tests; move it inside"
            )
    perts = {k: v for k, v in results.items() if k != "base" and not is_spread_label(k)}
    spreads = [v for k, v in results.items() if is_spread_label(k)]
    metrics, moves = {}, {lab: {} for lab in perts}
    info, noise = {}, {}
    for name in CANDIDATES:
        g = base.get(name)
        if not _finite(g):
            continue
        spread = max([abs(s[name] - g) for s in spreads if _finite(s.get(name))], default=0.0)
        if spread:
            noise[name] = spread
        floor = max(NOISE_FACTOR * spread, PLATFORM_RTOL * abs(g), 1e-12)
        sig = []
        for lab, m in perts.items():
            v = m.get(name)
            # a run that diverges or cannot be built is a move no band misses
            d = abs(v - g) if m.get("status") == "ok" and _finite(v) else math.inf
            moves[lab][name] = d
            if d > SIGNIFICANT * floor:
                sig.append(d)
        if sig and math.isfinite(min(sig)):
            metrics[name] = {"value": float(g), "atol": BAND_FRACTION * min(sig), "rtol": 0.0, "floor": floor}
        else:
            info[name] = float(g)
    bites = {
        lab: sorted(n for n, d in mv.items() if n in metrics and d > metrics[n]["atol"]) for lab, mv in moves.items()
    }
    return {
        "mujoco": mujoco_version,
        "band_rule": BAND_RULE,
        "overrides": list(overrides),
        "metrics": metrics,
        "information": info,
        "spread": noise,
        "sensitivity": {
            lab: {n: (d if math.isfinite(d) else None) for n, d in mv.items()} for lab, mv in moves.items()
        },
        "bites": bites,
        "insensitive": dict(insensitive or {}),
    }


# ----------------------------------------------------------------------------- margins


def margin_of(scenario: str, decl, base=(), *, workers: int = 0, pool=None) -> dict:
    """A declared margin (:class:`~smc_mj.scenario.MarginSpec`) of ``scenario`` measured
    (:func:`smc_mj.studies.margin.measure` from the field's value to ``decl.limit``), as the
    golden record keeps it."""
    from smc_mj.scenario import load_scenario
    from smc_mj.studies.margin import measure

    base = [*base, *decl.set]
    spec, _ = load_scenario(scenario, overrides=base)
    try:
        v = field_value(spec.model_dump(), decl.field)
    except (KeyError, IndexError, ValueError, TypeError):
        from smc_mj.errors import ConfigError

        raise ConfigError(
            f"{scenario}: margins {decl.key}: the scenario has no value at "
            f"{decl.field} (give it one in the margin's set)"
        ) from None
    lo, hi = (v, decl.limit) if decl.direction == "up" else (decl.limit, v)
    rec = measure(
        scenario,
        [f"{decl.field}={lo!r},{hi!r}"],
        base=base,
        criterion=decl.criterion,
        directions={decl.field: (decl.direction,)},
        tol=decl.tol,
        workers=workers,
        pool=pool,
    )
    m = rec["margins"][0]
    keep = ("nominal", "limit", "safe", "unsafe", "margin", "relative", "bracket", "status")
    return {**{k: m[k] for k in keep}, "criterion": rec["criterion"], "runs": len(rec["runs"]), "theory": rec["theory"]}


def margin_band(m: dict) -> float:
    """The band of a recorded margin: :data:`MARGIN_BAND` widths of its final bracket
    (the boundary lies somewhere in it; reruns are bit-identical, so the bracket is the
    whole uncertainty), floored at the platform's rounding."""
    return MARGIN_BAND * m["bracket"] + PLATFORM_RTOL * abs(m["nominal"])


def margins_of(scenario: str, spec, base=(), *, workers: int = 0) -> dict:
    """Every declared margin of a scenario, ``key -> record`` (one process pool for all)."""
    from smc_mj.studies.sweep import worker_pool

    if not spec.margins:
        return {}
    pool = worker_pool(workers)
    try:
        return {d.key: margin_of(scenario, d, base, workers=workers, pool=pool) for d in spec.margins}
    finally:
        pool.shutdown(wait=True)


def compare_margins(now: dict, golden: dict) -> list[tuple[str, float, float, float, bool]]:
    """``(key, margin, golden margin, band, kept)`` per recorded margin: kept unless the
    margin shrank by more than its band (a margin that grew is kept: update to record it)."""
    rows = []
    for key, g in golden.items():
        m = now.get(key)
        v = float("nan") if m is None or m["status"] == "nominal_fails" else m["margin"]
        band = margin_band(g)
        rows.append((key, v, g["margin"], band, bool(_finite(v) and v >= g["margin"] - band)))
    return rows
