"""What the fits share: the residual of a cell against the thesis (in decades, within a
factor), the fit's result, the optuna search over a space with trend constraints, and the
pool that runs a round of scenarios."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from smc_mj.errors import ConfigError

FACTOR = 2.0
TABLES = ("table_2", "table_4_3", "table_4", "table_5")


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


def _scenario_job(job) -> dict:
    """One (scenario, overrides) run's metrics (``{}`` when it failed or diverged)."""
    from smc_mj.studies.golden import metrics_of

    scenario, overrides = job
    m = metrics_of(scenario, overrides)
    return m if m.get("status") == "ok" else {}


def _scenario_jobs(jobs) -> list[dict]:
    return [_scenario_job(j) for j in jobs]


def _pooled(work, workers: int):
    """``items -> work(items)`` with the items split over ``workers`` processes (the
    parts concatenated in order)."""
    if workers == 1:
        return work

    def run(items):
        from smc_mj.studies.sweep import worker_pool

        chunks = [c for c in np.array_split(np.arange(len(items)), workers) if c.size]
        with worker_pool(len(chunks)) as pool:
            parts = list(pool.map(work, [[items[i] for i in c] for c in chunks]))
        return [x for part in parts for x in part]

    return run
