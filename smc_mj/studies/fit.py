"""``smc-mj fit``: recover the settings the thesis leaves unstated from its own tables.

Chapter 2 (``table_2``): the thesis states the plant (2.49), ``x0``, the surface, ``k``,
``eps`` and ``tau``, but not ``rho``, ``alpha``, the disturbances' amplitudes, the
sinusoid's frequency, the sawtooth's period or the RMS window. :func:`fit_ch2` searches
them (:class:`~smc_mj.studies.reproduce.Ch2Settings`, ranges in :data:`CH2_SPACE`) with optuna's
seeded TPE sampler for the one set that reproduces the 13 distinct cells of Tables
2.1-2.3 together, on the analytic plant (which matches MuJoCo's ``msd`` to 4 digits,
``smc-mj check-models``). Each round asks a batch of candidates and simulates them all
at once (every candidate is two runs of one batched controller), split over worker
processes. The residual is the RMS of ``log10(ours / thesis)`` over the cells; a set is
*consistent* when every cell lies within a factor of 2.

Chapter 4 (``table_4_3``): :func:`fit_abs` searches the settings of the ABS scenarios
that are ours, not the thesis' (:data:`ABS_SPACE`: the surface weight, alpha, the sat
layer, the EID's start; the thesis fixes k_l, k_s, the observer poles and so tau),
against Table 4.3's slip error, u and y - y_hat columns, running the six mass cases on
the MuJoCo rig per candidate.

Chapter 5 (``table_5``): :func:`fit_ch5` searches the steering scenarios' settings that
are ours (:data:`CH5_SPACE`: the driver's manoeuvre, the sat layer, the adhesion of the
reference yaw rate) against Tables 5.2 and 5.3 together, fourteen MuJoCo vehicle runs
per candidate.

All searches are seeded (optuna's TPE sampler): the same seed gives the same result.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from smc_mj.errors import ConfigError
from smc_mj.studies import reproduce
from smc_mj.studies.reproduce import Ch2Settings

# (name, low, high, log scale): generous ranges around every plausible choice; rho
# must bound |e| (Assumption 2.1), which the report checks for the best set.
CH2_SPACE = (
    ("rho", 0.5, 500.0, True),
    ("alpha", 1.0, 200.0, True),
    ("sin_amplitude", 0.05, 50.0, True),
    ("sin_frequency", 0.02, 5.0, True),
    ("saw_amplitude", 0.05, 50.0, True),
    ("saw_period", 0.1, 10.0, True),
    ("window_start", 0.5, 5.5, False),
)
EPSILONS, TAUS = (0.02, 0.2, 2.0), (0.001, 0.01, 0.1)
FACTOR = 2.0
TABLES = ("table_2", "table_4_3", "table_4", "table_5")


def ch2_cells() -> list[tuple[str, str, str, float]]:
    """``(table, row, column, thesis value)`` of the 13 distinct cells of Tables 2.1-2.3
    (Table 2.3's sat and UDE1 rows are Table 2.1's and 2.2's first sinusoidal cells)."""
    th = reproduce.thesis_tables()
    out = []
    for key in ("table_2_1", "table_2_2"):
        for row, sin, saw in th[key]["rows"]:
            out += [
                (key, f"{row:g}", "rms_sigma_sinusoidal", float(sin)),
                (key, f"{row:g}", "rms_sigma_sawtooth", float(saw)),
            ]
    ude2 = next(r for r in th["table_2_3"]["rows"] if r[0] == "ude2")
    return [*out, ("table_2_3", "ude2", "rms_sigma", float(ude2[1]))]


def ch2_values(
    settings: list[Ch2Settings], *, duration: float = reproduce.DURATION, period: float | None = None
) -> np.ndarray:
    """Our value of every :func:`ch2_cells` cell for each settings ``(N, 13)``: the sat
    law at the three eps in one batch, the first-order UDE at each tau, the second-order
    UDE; ``rho`` and ``alpha`` per run of the batch."""
    n = len(settings)
    rep = [s for _ in EPSILONS for s in settings]
    rec = reproduce.run("sat", eps=np.repeat(EPSILONS, 2 * n), settings=rep, duration=duration, period=period)
    sat = reproduce.rms_sigma(rec).reshape(len(EPSILONS), n, 2)  # eps, settings, [sin, saw]
    cols = [sat[i, :, j] for i in range(len(EPSILONS)) for j in (0, 1)]
    for tau in TAUS:
        r = reproduce.rms_sigma(
            reproduce.run("ude", tau=tau, settings=settings, duration=duration, period=period)
        ).reshape(n, 2)
        cols += [r[:, 0], r[:, 1]]
    ude2 = reproduce.rms_sigma(
        reproduce.run("ude", order=2, settings=settings, duration=duration, period=period)
    ).reshape(n, 2)
    cols.append(ude2[:, 0])
    return np.stack(cols, axis=1)


def ch2_growth(values) -> dict:
    """How the sinusoidal columns grow along the table, per step (a decade of eps or of
    tau): ``{"table_2_1": [g1, g2], "table_2_2": [...]}`` for one row of
    :func:`ch2_values` (or the thesis' cells). In the sampled boundary layer sigma is
    at most proportional to eps (``sigma ~ e / (k + rho s b / eps)``) and the first-order
    UDE's error at most to tau (``e - e_hat ~ tau e'``), so no setting grows a column by
    more than 10 per decade in the regime where sigma stays inside the layer."""
    v = np.asarray(values, dtype=float)
    return {
        "table_2_1": [float(v[2] / v[0]), float(v[4] / v[2])],
        "table_2_2": [float(v[8] / v[6]), float(v[10] / v[8])],
    }


def residual(values: np.ndarray, thesis: np.ndarray) -> np.ndarray:
    """RMS of ``log10(ours / thesis)`` per row of ``values`` (``inf`` for a non-finite or
    non-positive value: a run that left the layer for good or diverged)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.log10(values / thesis)
    r = np.where(np.isfinite(r), r, np.inf)
    return np.sqrt(np.mean(r**2, axis=-1))


@dataclass(frozen=True)
class FitResult:
    """The best settings found and the shipped ones (``{name: value}``), their value of
    each cell, their objective (``residual``: the RMS log10 ratio over the fitted cells
    plus 1 per missed ordering, :func:`search`), the cells outside the factor, the
    search's size. ``fitted`` marks the cells in the objective (the others are reported
    only)."""

    table: str
    cells: tuple[tuple[str, str, str, float], ...]
    best: dict
    values: tuple[float, ...]
    residual: float
    shipped: dict
    shipped_values: tuple[float, ...]
    shipped_residual: float
    trials: int
    seed: int
    fitted: tuple[bool, ...] = ()

    @property
    def consistent(self) -> bool:
        return not self.outside()

    def outside(self, values=None) -> list[int]:
        """Indices of the fitted cells outside the factor (of ``values``; default the
        best's)."""
        v = self.values if values is None else values
        fitted = self.fitted or (True,) * len(self.cells)
        return [
            i
            for i, (a, c, f) in enumerate(zip(v, self.cells, fitted, strict=True))
            if f and not (c[3] / FACTOR <= a <= c[3] * FACTOR)
        ]

    def as_dict(self) -> dict:
        fitted = self.fitted or (True,) * len(self.cells)
        return {
            "table": self.table,
            "trials": self.trials,
            "seed": self.seed,
            "factor": FACTOR,
            "best": self.best,
            "objective": self.residual,
            "shipped": self.shipped,
            "shipped_objective": self.shipped_residual,
            "consistent": self.consistent,
            "cells": [
                {
                    "table": t,
                    "row": r,
                    "column": c,
                    "thesis": th,
                    "fitted": f,
                    "best": v,
                    "ratio": v / th,
                    "shipped": s,
                    "shipped_ratio": s / th,
                }
                for (t, r, c, th), v, s, f in zip(self.cells, self.values, self.shipped_values, fitted, strict=True)
            ],
        }


def _evaluate(chunk: list[Ch2Settings]) -> np.ndarray:
    with np.errstate(all="ignore"):
        return ch2_values(chunk)


def trend_misses(values: np.ndarray, trends) -> np.ndarray:
    """Per row of ``values``, how many of ``trends`` (``(cell indices in order,
    "up"/"down")``, the thesis' orderings) ours does not follow."""
    v = np.atleast_2d(values)
    out = np.zeros(len(v))
    for idx, direction in trends:
        steps = np.diff(v[:, list(idx)], axis=1)
        ok = (steps > 0).all(axis=1) if direction == "up" else (steps < 0).all(axis=1)
        out += ~ok
    return out


def search(
    space, shipped: dict, evaluate, thesis, *, trials: int, batch: int, seed: int, progress=None, fitted=None, trends=()
):
    """Seeded optuna TPE over ``space`` minimising :func:`residual` over the ``fitted``
    cells plus 1 for each of the thesis' ``trends`` ours does not follow
    (:func:`trend_misses`: an ordering the thesis states outweighs any gain in magnitude).

    ``space`` entries are ``(name, low, high, log)`` (a float) or ``(name, choices)``.
    Every combination of the choices gets its own TPE study over the floats (a binary
    choice inside one TPE study is dropped after one unlucky sample), and each round asks
    every study for its share of the ``batch``. ``evaluate(list of {name: value}) ->
    (N, cells)`` simulates a round's candidates together. The shipped settings are the
    first trial, so the search can only improve on them. Returns ``(best params, best
    values, best objective, shipped values, shipped objective, trials)``."""
    import itertools

    import optuna

    if trials < 1 or batch < 1:
        raise ConfigError(f"fit: --trials and --batch must be >= 1 (got {trials}, {batch})")
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    thesis = np.asarray(thesis, dtype=float)
    sel = np.ones(thesis.size, bool) if fitted is None else np.asarray(fitted, bool)
    floats = [e for e in space if len(e) == 4]
    choices = [e for e in space if len(e) == 2]
    combos = [
        dict(zip([c[0] for c in choices], vals, strict=True)) for vals in itertools.product(*[c[1] for c in choices])
    ]
    share = max(1, batch // len(combos))
    studies = []
    for i, combo in enumerate(combos):
        sampler = optuna.samplers.TPESampler(
            seed=seed + i, multivariate=True, n_startup_trials=min(max(share, 8), trials)
        )
        studies.append(optuna.create_study(direction="minimize", sampler=sampler))
        if all(shipped[k] == v for k, v in combo.items()):
            studies[-1].enqueue_trial({e[0]: shipped[e[0]] for e in floats})
            first = i
    best = (np.inf, None, None)
    shipped_values = None
    done, rounds = 0, math.ceil(trials / (share * len(combos)))
    for k in range(rounds):
        asked = []
        for i, study in enumerate(studies):
            for _ in range(min(share, trials - done - len(asked))):
                t = study.ask()
                asked.append(
                    (i, t, {**combos[i], **{e[0]: t.suggest_float(e[0], e[1], e[2], log=e[3]) for e in floats}})
                )
        values = np.asarray(evaluate([p for *_, p in asked]), dtype=float)
        res = residual(values[:, sel], thesis[sel]) + trend_misses(values, trends)
        for (i, t, params), r, v in zip(asked, res, values, strict=True):
            r = float(r) if np.isfinite(r) else 1e9
            studies[i].tell(t, r)
            if i == first and t.number == 0:
                shipped_values = v
            if r < best[0]:
                best = (r, params, v)
        done += len(asked)
        if progress is not None:
            progress(k + 1, rounds)
    shipped_objective = (residual(shipped_values[None, sel], thesis[sel]) + trend_misses(shipped_values, trends))[0]
    return best[1], best[2], float(best[0]), shipped_values, float(shipped_objective), done


def fit_ch2(
    *, trials: int = 256, batch: int = 64, seed: int = 0, workers: int = 1, progress=None, evaluate=None
) -> FitResult:
    """Search :data:`CH2_SPACE` for the settings that reproduce Tables 2.1-2.3 together.

    ``trials`` candidates in rounds of ``batch`` (optuna TPE, seeded: the same seed gives
    the same search), each round's candidates simulated together and split over
    ``workers`` processes. ``progress(k, n)`` after each round. ``evaluate(settings
    list) -> (N, 13)`` replaces the simulation (tests).
    """
    if workers < 1:
        raise ConfigError(f"fit: --workers must be >= 1 (got {workers})")
    cells = tuple(ch2_cells())
    run = evaluate or _pooled(_evaluate, workers)
    shipped = asdict(reproduce.SHIPPED)
    best, values, res, svalues, sres, done = search(
        CH2_SPACE,
        shipped,
        lambda ps: run([Ch2Settings(**p) for p in ps]),
        [c[3] for c in cells],
        trials=trials,
        batch=batch,
        seed=seed,
        progress=progress,
    )
    return FitResult(
        "table_2",
        cells,
        asdict(Ch2Settings(**best)),
        tuple(map(float, values)),
        res,
        shipped,
        tuple(map(float, svalues)),
        sres,
        done,
        seed,
    )


# ------------------------------------------------------------------ Table 4.3 (ABS rig)

# Ours in the ch. 4 scenarios, not the thesis' (it states k_l = 10, k_s = 2, the observer
# poles and so tau, lambda_d = 0.2, 1700 rpm): the surface weight w of S = [w, 1] (with
# the reference r = 0.2 w that goes with it), alpha, the sat layer eps and the EID's start.
ABS_SPACE = (
    ("surface_weight", 5.0, 300.0, True),
    ("alpha", 1.0, 100.0, True),
    ("eps", 0.005, 1.0, True),
    ("d_hat0", -0.8, 0.0, False),
)
ABS_SHIPPED = {"surface_weight": 262.2, "alpha": 5.194, "eps": 0.03944, "d_hat0": -0.6084}
ABS_NOT_FITTED = ("sigma",)  # ours is sigma = S (x_hat - x_d): another definition


def abs_overrides(p: dict) -> list[str]:
    """The scenario ``--set`` overrides of one ABS candidate."""
    w = p["surface_weight"]
    return [
        f"controller.S=[{w!r}, 1.0]",
        f"reference.value={0.2 * w!r}",
        f"controller.alpha={p['alpha']!r}",
        f"controller.eps={p['eps']!r}",
        f"controller.observer.d_hat0=[{p['d_hat0']!r}]",
    ]


def ledger_cells(table: str):
    """The ledger's cells of ``table`` as ``(table, row, column, thesis)`` with the
    scenario and metric of each."""
    from smc_mj.studies import ledger

    tables = reproduce.thesis_tables()
    out = []
    for c in ledger.load()[0]:
        if c.table == table:
            out.append(
                (
                    (c.table, c.row, c.column, float(ledger.thesis_value(tables, c.table, c.row, c.column))),
                    c.scenario,
                    c.metric,
                )
            )
    return out


def _scenario_job(job) -> dict:
    """One (scenario, overrides) run's metrics (``{}`` when it failed or diverged)."""
    from smc_mj.studies.golden import metrics_of

    scenario, overrides = job
    m = metrics_of(scenario, overrides)
    return m if m.get("status") == "ok" else {}


def ledger_trends(cells, tables, fitted) -> list[tuple[tuple[int, ...], str]]:
    """The ledger's orderings over fitted columns of ``tables`` as ``(cell indices in
    the ordering's row order, direction)``."""
    from smc_mj.studies import ledger

    at = {(c[0][0], c[0][2], c[0][1]): i for i, c in enumerate(cells)}
    out = []
    for tr in ledger.load()[1]:
        idx = [at.get((tr.table, tr.column, r)) for r in tr.rows]
        if tr.table in tables and None not in idx and all(fitted[i] for i in idx):
            out.append((tuple(idx), tr.direction))
    return out


@dataclass(frozen=True)
class ScenarioFit:
    """A search over settings of ours in shipped MuJoCo scenarios: the ``space``
    (:func:`search`), the ``shipped`` values, ``overrides(params) -> [--set ...]``, the
    ledger columns reported but not fitted, and ``feasible(params) -> bool`` (a
    candidate it refuses is not simulated and scores as a failed run)."""

    space: tuple
    shipped: dict
    overrides: Callable[[dict], list[str]]
    not_fitted: tuple[str, ...] = ()
    feasible: Callable[[dict], bool] | None = None


def fit_scenarios(
    spec: ScenarioFit, tables, *, trials: int, batch: int, seed: int = 0, workers: int = 1, progress=None, evaluate=None
) -> FitResult:
    """Search ``spec.space`` for the settings that bring the ledger's cells of ``tables``
    closest to the thesis while keeping the orderings it states; each candidate runs
    every scenario of those cells once (``--set`` overrides). ``evaluate(jobs) ->
    [metrics dict]`` replaces the runs (tests)."""
    if workers < 1:
        raise ConfigError(f"fit: --workers must be >= 1 (got {workers})")
    cells = [c for table in tables for c in ledger_cells(table)]
    scenarios = sorted({scen for _, scen, _ in cells})
    fitted = tuple(c[0][2] not in spec.not_fitted for c in cells)
    trends = ledger_trends(cells, tables, fitted)
    run = evaluate or _pooled(_scenario_jobs, workers)

    def simulate(params):
        ok = [spec.feasible is None or spec.feasible(p) for p in params]
        jobs = [(scen, spec.overrides(p)) for p, f in zip(params, ok, strict=True) if f for scen in scenarios]
        out = iter(run(jobs))
        by = [dict(zip(scenarios, [next(out) for _ in scenarios], strict=True)) if f else {} for f in ok]
        return np.array([[float(b.get(scen, {}).get(metric, np.nan)) for _, scen, metric in cells] for b in by])

    best, values, res, svalues, sres, done = search(
        spec.space,
        spec.shipped,
        simulate,
        [c[0][3] for c in cells],
        trials=trials,
        batch=batch,
        seed=seed,
        progress=progress,
        fitted=fitted,
        trends=trends,
    )
    name = tables[0] if len(tables) == 1 else tables[0].rsplit("_", 1)[0]
    return FitResult(
        name,
        tuple(c[0] for c in cells),
        best,
        tuple(map(float, values)),
        res,
        dict(spec.shipped),
        tuple(map(float, svalues)),
        sres,
        done,
        seed,
        fitted,
    )


ABS_FIT = ScenarioFit(ABS_SPACE, ABS_SHIPPED, abs_overrides, ABS_NOT_FITTED)


def fit_abs(
    *,
    tables=("table_4_3",),
    trials: int = 48,
    batch: int = 8,
    seed: int = 0,
    workers: int = 1,
    progress=None,
    evaluate=None,
) -> FitResult:
    """Search :data:`ABS_SPACE` against ``tables`` (Table 4.3, and 4.4 with
    ``table_4``): the sigma column is reported, not fitted (another definition); each
    candidate runs every case of the tables on the MuJoCo rig once."""
    return fit_scenarios(
        ABS_FIT, tables, trials=trials, batch=batch, seed=seed, workers=workers, progress=progress, evaluate=evaluate
    )


# ------------------------------------------------------------ Tables 5.2-5.3 (steering)

# Ours in the ch. 5 scenarios, not the thesis' (it states the vehicle, the observer poles,
# k_l, k_s, the cases and the wind, not the driver's steering): the manoeuvre's amplitude
# [rad], sine length [s], the double lane change's hold [s] and shape (sine or smooth),
# the sat layer eps [rad/s] (up to a layer the run never leaves: the linear law), the
# adhesion of the nominal model (5.76) (which has no mu: 1 as shipped) with the observer's
# a_y row that goes with it, and the adhesion the reference yaw rate (5.77)-(5.78) is
# built on.
CH5_SPACE = (
    ("amplitude", 0.005, 0.2, True),
    ("period", 1.5, 6.0, False),
    ("hold", 0.0, 3.0, False),
    ("eps", 0.001, 10.0, True),
    ("design_mu", 0.2, 1.0, False),
    ("reference_adhesion", ("design", "road")),
    ("shape", ("sine", "smooth")),
)
# shipped (scenarios/_ch5_steering.toml): the best of the 96-setting search (seed 0) from
# amplitude 0.02, period 3, hold 1, eps 0.01, design_mu 1, design reference, sine
CH5_SHIPPED = {
    "amplitude": 0.0887,
    "period": 5.217,
    "hold": 1.393,
    "eps": 6.509,
    "design_mu": 0.3174,
    "reference_adhesion": "road",
    "shape": "smooth",
}
CH5_NOT_FITTED = ("u_rms",)  # the thesis' u column is not one physical quantity (ledger)
CH5_DESIGN_SPEED = 40.0  # m/s, the scenarios' design point


def ch5_overrides(p: dict) -> list[str]:
    """The scenario ``--set`` overrides of one steering candidate (the observer's C at the
    candidate's design adhesion, (5.75))."""
    from smc_mj.plants.analytic import Bicycle

    C = Bicycle().matrices(CH5_DESIGN_SPEED, p["design_mu"])[2]
    return [
        f"vehicle.manoeuvre.amplitude={p['amplitude']!r}",
        f"vehicle.manoeuvre.period={p['period']!r}",
        f"vehicle.manoeuvre.hold={p['hold']!r}",
        f'vehicle.manoeuvre.shape="{p["shape"]}"',
        f"controller.eps={p['eps']!r}",
        f"vehicle.design_mu={p['design_mu']!r}",
        f"controller.observer.C={[[float(v) for v in row] for row in C]!r}",
        f'vehicle.reference_adhesion="{p["reference_adhesion"]}"',
    ]


CH5_RUN = (1.0, 14.0, 1.0)  # s: the manoeuvre's start, the DLC runs' duration, calm after


def ch5_feasible(p: dict) -> bool:
    """The double lane change (two sines and the hold) ends a second before its run does
    (and the single lane change, shorter, inside its 10 s)."""
    start, duration, calm = CH5_RUN
    return start + 2 * p["period"] + p["hold"] <= duration - calm and start + p["period"] <= 10.0


CH5_FIT = ScenarioFit(CH5_SPACE, CH5_SHIPPED, ch5_overrides, CH5_NOT_FITTED, ch5_feasible)


def fit_ch5(
    *, trials: int = 48, batch: int = 8, seed: int = 0, workers: int = 1, progress=None, evaluate=None
) -> FitResult:
    """Search :data:`CH5_SPACE` against Tables 5.2 and 5.3 together (14 runs per
    candidate on the MuJoCo vehicle; the u column reported, not fitted)."""
    return fit_scenarios(
        CH5_FIT,
        ("table_5_2", "table_5_3"),
        trials=trials,
        batch=batch,
        seed=seed,
        workers=workers,
        progress=progress,
        evaluate=evaluate,
    )


def _scenario_jobs(jobs) -> list[dict]:
    return [_scenario_job(j) for j in jobs]


def _pooled(work, workers: int):
    """``items -> work(items)`` with the items split over ``workers`` processes (the
    parts concatenated in order)."""
    if workers == 1:
        return work

    def run(items):
        from concurrent.futures import ProcessPoolExecutor

        chunks = [c for c in np.array_split(np.arange(len(items)), workers) if c.size]
        with ProcessPoolExecutor(max_workers=len(chunks)) as pool:
            parts = list(pool.map(work, [[items[i] for i in c] for c in chunks]))
        return [x for part in parts for x in part]

    return run
