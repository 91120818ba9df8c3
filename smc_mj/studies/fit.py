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

from dataclasses import asdict

import numpy as np

from smc_mj.errors import ConfigError
from smc_mj.studies import reproduce
from smc_mj.studies.fit_common import (  # noqa: F401
    FACTOR,
    TABLES,
    FitResult,
    _pooled,
    _scenario_job,
    _scenario_jobs,
    residual,
    search,
    trend_misses,
)
from smc_mj.studies.fit_tables import (  # noqa: F401
    ABS_FIT,
    ABS_NOT_FITTED,
    ABS_SHIPPED,
    ABS_SPACE,
    CH5_DESIGN_SPEED,
    CH5_FIT,
    CH5_NOT_FITTED,
    CH5_RUN,
    CH5_SHIPPED,
    CH5_SPACE,
    ScenarioFit,
    abs_overrides,
    ch5_feasible,
    ch5_overrides,
    fit_abs,
    fit_ch5,
    fit_scenarios,
    ledger_cells,
    ledger_trends,
)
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


def _evaluate(chunk: list[Ch2Settings]) -> np.ndarray:
    with np.errstate(all="ignore"):
        return ch2_values(chunk)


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
