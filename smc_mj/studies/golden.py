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

import json
import math
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from smc_mj.scenario.vary import field_value  # noqa: F401  (importable from here too)

GOLDEN_DIR = Path(__file__).resolve().parents[2] / "tests" / "golden"
FAST_DIR = GOLDEN_DIR / "fast"

#: metrics that carry bands when they move (run-quality numbers, not design inputs)
CANDIDATES = (
    "rms_sigma",
    "ub_sigma",
    "rms_tracking",
    "ub_tracking",
    "rms_e_tilde",
    "ub_e_tilde",
    "rms_x_tilde",
    "ub_x_tilde",
    "rms_u",
    "peak_u",
    "peak_u_all",
    "initial_u",
    "chattering",
    "reaching_time",
    "rms_x1_error",
    "ub_x1_error",
    "rms_y_tilde",
    "rms_y_tilde_last",
    "ub_sigma_smooth",
    "ub_e_tilde_smooth",
    "sliding_condition_share",
    "quasi_sliding_band",
    "stopping_time",
    "stopping_distance",
    "peak_lateral_offset",
)
STEP = 0.10  # the perturbation of every tunable field
PLATFORM_RTOL = 1e-6  # relative floor: rounding across BLAS builds and machines
NOISE_FACTOR = 3.0  # the floor is this many spreads (seed runs and rounding probes)
ROUNDING = 1e-12  # the rounding probes' relative move of every tunable field
SIGNIFICANT = 2.0  # a move counts when it exceeds this many floors
BAND_FRACTION = 0.5  # the band is this fraction of the smallest significant move
BAND_RULE = (
    f"fields +-{STEP:.0%}; floor = max({NOISE_FACTOR:g} x spread of seeds and fields +-{ROUNDING:g}, "
    f"{PLATFORM_RTOL:g} |golden|, 1e-12); significant move > {SIGNIFICANT:g} floors; "
    f"band = {BAND_FRACTION:g} x smallest significant move"
)

MARGIN_BAND = 2.0  # a declared margin's band is this many widths of its final bracket

#: the default test run's golden coverage: one fast case per controller family and plant
#: (shortened runs; their own bands under tests/golden/fast/)
FAST_CASES = {
    "ch2_ude1_sin_tau1ms": ["duration=2.5", "metrics.window=[1.0,2.5]"],
    "ch2_sat_sin_eps0p2": ["duration=2.5", "metrics.window=[1.0,2.5]"],
    "ch2_flexible_joint_tau1ms": ["duration=1.5", "metrics.window=[0.5,1.5]"],
    "ch3_example_observer": ["duration=2.0", "metrics.window=[1.0,2.0]"],
    "ch3_pendulum_ude1_dist": ["duration=2.0", "metrics.window=[1.0,2.0]"],
    "ch4_abs_case1_nominal": ["duration=0.8", "metrics.window=[0.0,0.8]"],
    "ch5_steering_dlc_case1_mu0p5": ["duration=3.0", "metrics.window=[0.0,3.0]"],
    "ch6_ecp220_T10ms_order1": ["duration=3.0", "metrics.window=[1.0,3.0]"],
    "mm_cartpole_eid": ["duration=2.0", "metrics.window=[1.0,2.0]"],
    "dmc_cartpole_eid": ["duration=4.0", "metrics.window=[2.0,4.0]"],
    "baseline_mm_ecp220_sta": ["duration=5.0", "metrics.window=[2.0,5.0]"],
    "baseline_mm_ecp220_adrc": ["duration=5.0", "metrics.window=[2.0,5.0]"],
    "baseline_mm_ecp220_lqr": ["duration=5.0", "metrics.window=[2.0,5.0]"],
}


# ----------------------------------------------------------------------------- fields


def tunable_fields(spec) -> list[str]:
    """The ``--set`` paths of the tunable fields of a scenario's controller family
    (``controller.observer.poles`` scales every pole; ``controller.s.0`` is the
    surface weight of the first state)."""
    c = spec.controller
    kind = c.type
    out = []
    if kind == "boundary_layer":
        out += ["controller.k", "controller.rho", "controller.eps"]
        if c.s[0] != 0:
            out.append("controller.s.0")
        if c.inner == "ude" and c.ude is not None:
            out.append("controller.ude.tau")
        if c.alpha is not None:
            out.append("controller.alpha")
    elif kind == "model_following":
        out.append("controller.k")
        if c.ude is not None:
            out.append("controller.ude.tau")
    elif kind == "smc_eid":
        out.append("controller.k_l")
        if c.k_s > 0:
            out += ["controller.k_s", "controller.eps"]
        if c.sliding_poles is not None:  # a designed surface: its sliding poles
            out.append("controller.sliding_poles")
        elif c.S is not None and c.S[0] != 0:  # the surface weight (a zero entry has none)
            out.append("controller.S.0")
    elif kind == "delta_model_following":
        out += ["controller.k", "control_period"]
        if c.ude is not None:
            out.append("controller.ude.tau")
    elif kind == "super_twisting":
        out += ["controller.lipschitz"] if c.lipschitz is not None else ["controller.k1", "controller.k2"]
        if c.s[0] != 0:
            out.append("controller.s.0")
    elif kind == "adrc":
        out += ["controller.omega_c", "controller.omega_o"]
    elif kind == "lqr":
        out.append("controller.bandwidth" if c.bandwidth is not None else "controller.r")
    if kind in ("super_twisting", "lqr") and c.omega_o is not None:  # the state observer's bandwidth
        out.append("controller.omega_o")
    model = getattr(c, "model", None)
    if model is not None and model.wn is not None:
        out += ["controller.model.wn", "controller.model.zeta"]
    obs = getattr(c, "observer", None)
    if obs is not None:
        out.append("controller.observer.poles")
        if obs.tau is not None:
            out.append("controller.observer.tau")
    return out


def perturbation(spec, field: str, factor: float, *, timestep: float | None = None) -> str | None:
    """The ``--set`` override scaling ``field`` by ``factor`` (``None`` when the scaled
    value is not admissible, e.g. a control period off the MJCF timestep grid)."""
    from smc_mj.studies.sweep import toml_value

    v = field_value(spec.model_dump(), field)
    if field == "control_period":
        if timestep is None:
            return None
        n = round(v * factor / timestep)
        new = n * timestep
        if n < 1 or abs(new - v) < 0.5 * timestep:
            return None
        return f"control_period={new!r}"
    if isinstance(v, list):
        return f"{field}={toml_value([x * factor for x in v])}"
    return f"{field}={toml_value(float(v) * factor)}"


def is_stochastic(spec) -> bool:
    """True when the scenario's runs depend on its seed (noise signals, sensor noise)."""
    text = json.dumps(spec.model_dump(mode="json"))
    return '"type": "noise"' in text or any(m.noise_std > 0 for m in spec.measurement)


# ----------------------------------------------------------------------------- running


def metrics_of(scenario: str, overrides: list[str]) -> dict:
    """The metrics of one run (no files written); ``{"status": "diverged", ...}`` when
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
    return {"status": "ok", **{k: m[k] for k in CANDIDATES if k in m}}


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
    from smc_mj.studies.sweep import _worker_init

    with ProcessPoolExecutor(max_workers=workers, initializer=_worker_init) as pool:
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


def is_spread_label(label: str) -> bool:
    """True for the runs of :func:`plan` that measure the noise floor (seeds, rounding
    probes), false for the base run and the field perturbations."""
    return label.startswith(("seed", "rounding"))


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def unbitten(record: dict, insensitive: dict | None = None) -> list[str]:
    """Perturbations that take no metric out of its band, less the fields declared
    insensitive (``insensitive``, default the record's): empty for bands that bite."""
    skip = record["insensitive"] if insensitive is None else insensitive
    return [lab for lab, names in record["bites"].items() if not names and field_of(lab) not in skip]


def field_of(label: str) -> str:
    """The field of a perturbation label ``"controller.k+10%"``."""
    return label[: -len(f"+{STEP:.0%}")]


def band_range(band: dict) -> tuple[float, float]:
    """``(lowest, highest)`` value inside one metric's band of a record
    (``value -+ (atol + rtol |value|)``)."""
    half = band["atol"] + band["rtol"] * abs(band["value"])
    return band["value"] - half, band["value"] + half


def compare(metrics: dict, golden: dict) -> list[tuple[str, float, float, bool]]:
    """``(metric, value, golden, inside)`` for every banded metric."""
    rows = []
    for name, g in golden["metrics"].items():
        v = metrics.get(name)
        v = float("nan") if v is None else v
        lo, hi = band_range(g)
        rows.append((name, float(v), g["value"], bool(_finite(v) and lo <= v <= hi)))
    return rows


def band_table(rows: list[tuple[str, float, float, bool]], record: dict, *, indent: str = "  ") -> list[str]:
    """The out-of-band rows of :func:`compare` as a table (metric, value, band, golden),
    one line each after a header; empty when every metric is inside its band."""
    out = [r for r in rows if not r[3]]
    if not out:
        return []
    lines = [f"{indent}{'metric':<22} {'value':>14} {'band':>12} {'golden':>14}"]
    for name, v, g, _ in out:
        lo, hi = band_range(record["metrics"][name])
        band = "+-" + format((hi - lo) / 2, ".3g")
        lines.append(f"{indent}{name:<22} {v:>14.6g} {band:>12} {g:>14.6g}")
    return lines


def record_path(name: str, directory: Path = GOLDEN_DIR) -> Path:
    """Where the golden record of a scenario lives: ``<directory>/<name>.json``, the name
    being a shipped scenario's or a scenario file's stem."""
    stem = Path(name).stem if str(name).endswith(".toml") else str(name)
    return Path(directory) / f"{stem}.json"


def load(name: str, directory: Path = GOLDEN_DIR) -> dict:
    """A scenario's golden record; a missing one is a one-line error saying how to make it."""
    path = record_path(name, directory)
    if not path.exists():
        from smc_mj.errors import ConfigError

        raise ConfigError(
            f"{path}: no golden record for {name}; make it with smc-mj golden --update {name}"
            + ("" if Path(directory) == GOLDEN_DIR else f" --golden-dir {directory}")
        )
    return json.loads(path.read_text())


def save(name: str, record: dict, directory: Path = GOLDEN_DIR) -> Path:
    from smc_mj.atomic import write_json

    Path(directory).mkdir(parents=True, exist_ok=True)
    return write_json(record_path(name, directory), record, sort_keys=True)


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
