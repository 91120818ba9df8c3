"""The fits of Tables 4.2-4.5 (the ABS rig's unstated settings) and 5.2-5.5 (the steering
controllers'): each table's space, the overrides a point makes, the ledger's cells and trends."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from smc_mj.errors import ConfigError
from smc_mj.studies import reproduce
from smc_mj.studies.fit_common import FitResult, _pooled, _scenario_jobs, search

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
