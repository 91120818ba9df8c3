"""Robust gain tuning (``smc-mj tune``): the gains that minimise the worst case (or a
percentile) of a metric over a robust sample of the plant's uncertainty.

* **Parameters** (:func:`parse_param`): ``FIELD=LO,HI`` of a scenario's numeric
  field (a list field such as ``controller.observer.poles`` is tuned by a factor on
  the scenario's list, as the golden bands perturb it); searched on a log scale when
  ``LO > 0`` and ``HI/LO >= 10``.
* **Robust sample**: ``--robust FIELD=SPEC`` in the sweep's forms
  (:func:`smc_mj.studies.sweep.parse_vary`: values, ``uniform(a,b)``, ``normal(mu,sd)``...),
  ``--samples`` draws from one generator seeded with ``--seed``. The same sample
  serves every trial (common random numbers), so trials differ by their gains only.
* **Objective**: the sample's largest value of the metric (or its ``--percentile``,
  taken as a sample value, never interpolated); a run that diverges, fails or has no
  finite value counts as ``inf``.
* **Trials**: optuna's TPE (default) or CMA-ES sampler, asked and told one trial at a
  time; each trial is one batched sweep of the sample (:func:`smc_mj.studies.runs.point_runner`
  on the sweep machinery). Trial ``i`` is asked with the sampler seeded ``seed + i``
  over the stored history, so the same seed gives the same trials, and an interrupted
  study resumed from its SQLite storage (``DIR/study.db``) continues exactly as if it
  had not stopped. The first trial is the scenario's own gains when they lie in the
  ranges, so the best is never worse than the start on the sample.

Writes ``DIR/best.toml`` (a scenario that ``extends`` the original with the best gains),
``DIR/trials.csv`` (the history), ``DIR/convergence.png`` and ``DIR/tune.json``.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from smc_mj.errors import ConfigError
from smc_mj.studies.tune_plan import SAMPLERS, Param, Plan, parse_param, plan  # noqa: F401

STUDY = "smc-mj-tune"  # the optuna study's name in DIR/study.db


def objective_value(rows: list[dict], metric: str, percentile: float | None) -> tuple[float, int]:
    """``(objective, runs that count as inf)`` of one trial's rows."""
    vals = []
    for r in rows:
        v = r.get(metric) if r.get("status") == "ok" else None
        vals.append(
            float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else math.inf
        )
    bad = sum(not math.isfinite(v) for v in vals)
    if percentile is None:
        return max(vals), bad
    return float(np.percentile(vals, percentile, method="higher")), bad


def _sampler(kind: str, seed: int):
    import optuna

    if kind == "tpe":
        return optuna.samplers.TPESampler(seed=seed, multivariate=True)
    return optuna.samplers.CmaEsSampler(seed=seed)


def run_study(
    p: Plan,
    *,
    trials: int,
    out: Path,
    workers: int = 0,
    backend: str = "local",
    scheduler: str | None = None,
    force: bool = False,
    on_trial=None,
) -> dict:
    """Run (or resume) ``p`` to ``trials`` complete trials in ``out`` and write its
    results; returns the ``tune.json`` record. Ctrl-C fails the trial in flight and
    raises :class:`~smc_mj.errors.Interrupted` saying what was kept. ``out`` is locked
    while the study runs (:class:`~smc_mj.atomic.DirLock`); the trials a killed process
    left running are failed on resume, an enqueued start among them enqueued again."""
    from smc_mj.atomic import DirLock
    from smc_mj.errors import OutputError

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputError(f"--out {out}: is a file, not a directory; choose another path")
    with DirLock(out):
        return _run_locked(
            p,
            trials=trials,
            out=out,
            workers=workers,
            backend=backend,
            scheduler=scheduler,
            force=force,
            on_trial=on_trial,
        )


def _run_locked(p: Plan, *, trials, out: Path, workers, backend, scheduler, force, on_trial) -> dict:
    import optuna

    from smc_mj.atomic import remove_stale_temporaries, write_json
    from smc_mj.errors import Interrupted, OutputError
    from smc_mj.inputs import read_json
    from smc_mj.studies.runs import point_runner
    from smc_mj.studies.sweep import worker_pool

    if trials < 1:
        raise ConfigError(f"--trials: must be >= 1, got {trials}")
    out.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(out)
    meta, db = out / "tune.json", out / "study.db"
    if meta.exists() or db.exists():
        old = (
            read_json(meta, what="tuning record", fix="give a new --out, or --force").get("definition")
            if meta.exists()
            else None
        )
        if old != p.definition:
            if not force:
                raise OutputError(
                    f"--out {out}: holds another tuning (a different scenario, "
                    "--set, --param, --robust, --samples, --seed, --objective, "
                    "--percentile or --sampler); give a new --out, or --force to "
                    "discard it"
                )
            db.unlink(missing_ok=True)
    write_json(meta, {"definition": p.definition, "status": "running"})
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = f"sqlite:///{db}"
    study = _open_study(storage, db)
    _fail_abandoned(study)
    if not study.trials:
        start = {prm.field: prm.start() for prm in p.params}
        if all(v is not None for v in start.values()):
            study.enqueue_trial(start)
    dists = {prm.field: prm.distribution() for prm in p.params}
    workers = workers or os.cpu_count() or 1
    pool = worker_pool(workers) if backend == "local" else None
    ctrl_c = _CtrlC()
    try:
        run = point_runner(p.scenario, p.base, workers=workers, backend=backend, scheduler=scheduler, pool=pool)
        while (done := ctrl_c.check(_complete(study))) < trials:
            study = optuna.load_study(
                study_name=STUDY,
                storage=storage,
                sampler=_sampler(p.definition["sampler"], p.definition["seed"] + done),
            )
            trial = study.ask(dists)
            try:
                gains = {prm.field: prm.value(trial.params[prm.field]) for prm in p.params}
                rows = run([{**pt, **gains} for pt in p.sample])
            except BaseException:
                study.tell(trial, state=optuna.trial.TrialState.FAIL)
                raise
            value, bad = objective_value(rows, p.metric, p.percentile)
            trial.set_user_attr("inf_runs", bad)
            study.tell(trial, value)
            if on_trial is not None:
                on_trial(done + 1, trials, value, _best_value(study))
    except KeyboardInterrupt:
        ctrl_c.restore()
        if pool is not None:  # wherever Ctrl-C landed (asking, telling, running), the workers stop now
            from smc_mj.studies.sweep import kill_pool

            kill_pool(pool)
        raise Interrupted(
            f"interrupted: {_complete(study)} of {trials} trials kept in {db}; run the same command again to resume"
        ) from None
    finally:
        ctrl_c.restore()
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)
    return write_results(p, study, out)


class _CtrlC:
    """Ctrl-C that is not lost: Python raises KeyboardInterrupt wherever the main thread is,
    and where that is a weakref callback or a ``__del__`` (the optuna and SQLAlchemy objects
    a trial lets go of) the exception is printed and dropped. While the study runs, SIGINT
    also sets a flag, and :meth:`check` raises at the next trial's boundary. Installed only
    over Python's default handler (a SIGINT the caller ignores stays ignored)."""

    def __init__(self):
        import signal
        import threading

        self.hit = False
        self.previous = None
        if threading.current_thread() is threading.main_thread():
            if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
                self.previous = signal.signal(signal.SIGINT, self._on_sigint)

    def _on_sigint(self, signum, frame):
        self.hit = True
        raise KeyboardInterrupt

    def check(self, value):
        """``value``, unless a Ctrl-C was dropped on its way: then KeyboardInterrupt."""
        if self.hit:
            raise KeyboardInterrupt
        return value

    def restore(self) -> None:
        if self.previous is not None:
            import signal

            signal.signal(signal.SIGINT, self.previous)
            self.previous = None


def _open_study(storage: str, db: Path):
    """The study in ``db`` (created when empty); a file that is no study is one line."""
    import optuna
    from sqlalchemy.exc import SQLAlchemyError

    try:
        study = optuna.create_study(study_name=STUDY, storage=storage, direction="minimize", load_if_exists=True)
        study.trials  # noqa: B018  (read once here: a table of another shape fails now)
        return study
    except (SQLAlchemyError, optuna.exceptions.OptunaError, RuntimeError, ValueError, KeyError) as err:
        reason = " ".join(str(getattr(err, "orig", None) or err).split())[:160]
        raise ConfigError(
            f"{db}: not a tuning study smc-mj writes ({reason}); delete it, or give a new --out"
        ) from None


def _fail_abandoned(study) -> None:
    """Fail the trials a killed process left RUNNING (this process holds the lock, so no
    other runs them) and enqueue an abandoned enqueued one (the start) again."""
    import optuna

    for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        study.tell(t.number, state=optuna.trial.TrialState.FAIL)
        if "fixed_params" in t.system_attrs:
            study.enqueue_trial(t.system_attrs["fixed_params"])


def _complete(study) -> int:
    import optuna

    return sum(t.state == optuna.trial.TrialState.COMPLETE for t in study.trials)


def _best_value(study) -> float:
    import optuna

    vals = [t.value for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    return min(vals) if vals else math.inf


def write_results(p: Plan, study, out: Path) -> dict:
    """``best.toml``, ``trials.csv``, ``convergence.png`` and ``tune.json`` of a study."""
    import csv
    import io

    import optuna

    from smc_mj.atomic import write_bytes, write_json

    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    done.sort(key=lambda t: t.number)
    best = min(done, key=lambda t: (t.value, t.number))
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["trial", *[prm.field for prm in p.params], "objective", "inf_runs", "best_so_far"])
    so_far = math.inf
    for t in done:
        so_far = min(so_far, t.value)
        w.writerow(
            [
                t.number,
                *[repr(t.params[prm.field]) for prm in p.params],
                repr(t.value),
                t.user_attrs.get("inf_runs", 0),
                repr(so_far),
            ]
        )
    write_bytes(out / "trials.csv", buf.getvalue().encode())
    best_gains = {prm.field: prm.value(best.params[prm.field]) for prm in p.params}
    start = next(  # the enqueued start (trial 0, or re-enqueued after a kill)
        (
            t
            for t in done
            if "fixed_params" in t.system_attrs and all(t.params[prm.field] == prm.start() for prm in p.params)
        ),
        None,
    )
    toml_path = write_best(p, best_gains, best.value, start.value if start else None, out / "best.toml")
    plot_convergence(done, p, out / "convergence.png")
    rec = {
        "definition": p.definition,
        "status": "done",
        "trials": len(done),
        "best": {
            "trial": best.number,
            "objective": best.value,
            "params": best.params,
            "values": best_gains,
            "inf_runs": best.user_attrs.get("inf_runs", 0),
        },
        "start": None if start is None else {"objective": start.value, "params": start.params},
        "best_scenario": str(toml_path),
    }
    write_json(out / "tune.json", rec)
    return rec


def write_best(p: Plan, gains: dict, value: float, start: float | None, path: Path) -> Path:
    """A scenario that ``extends`` the original with the ``--set`` overrides and the best
    gains: every top-level table they touch written whole from the tuned scenario's
    validated fields (so nothing else changes); checked by loading it back."""
    from smc_mj.atomic import write_bytes
    from smc_mj.scenario import SCENARIOS_DIR, load_scenario
    from smc_mj.studies import sweep

    spec, _ = load_scenario(p.scenario, overrides=[*p.base, *sweep.overrides_of(gains)])
    data = spec.model_dump(mode="json", exclude_none=True)
    touched = sorted({o.split("=", 1)[0].split(".")[0] for o in p.base} | {f.split(".")[0] for f in gains})
    src = Path(p.path).resolve()
    if src.parent == SCENARIOS_DIR.resolve():
        extends = src.name  # a shipped scenario, found by name
    else:
        extends = os.path.relpath(src, path.parent.resolve())
    what = (
        f"the {'worst case' if p.percentile is None else f'{p.percentile:g}th percentile'} "
        f"of {p.metric} over {len(p.sample)} run(s)"
    )
    lines = [
        f"# smc-mj tune: {what}",
        f"# robust sample: {', '.join(p.definition['robust']) or 'the scenario alone'} "
        f"(--samples {p.definition['samples']}, --seed {p.definition['seed']})",
        f"# best {value:.6g}"
        + ("" if start is None else f" (the start, the scenario's gains with its --set: {start:.6g})"),
        *[f"# {k} = {sweep.toml_value(v)}" for k, v in gains.items()],
        f"extends = {json.dumps(extends)}",
        f"description = {json.dumps(spec.description + ' (tuned by smc-mj tune)')}",
    ]
    for key in touched:
        if key not in ("description", "extends"):
            lines.append(f"{key} = {sweep.toml_value(data[key])}")
    write_bytes(path, ("\n".join(lines) + "\n").encode())
    check, _ = load_scenario(path)
    from smc_mj.scenario.vary import field_value

    for f, v in gains.items():
        if field_value(check.model_dump(), f) != v:
            raise ConfigError(f"tune: {path} does not load back to {f} = {v!r}")  # pragma: no cover
    return path


def plot_convergence(trials, p: Plan, path: Path) -> Path:
    """Each trial's objective and the best so far (trials whose sample had a diverged or
    failed run at the top, marked x)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = np.array([t.number for t in trials])
    v = np.array([t.value for t in trials], dtype=float)
    fin = np.isfinite(v)
    fig, ax = plt.subplots(figsize=(7, 3.5), layout="constrained")
    if fin.any():
        ax.scatter(n[fin], v[fin], s=14, c="tab:blue", label="trial")
        best = np.minimum.accumulate(np.where(fin, v, np.inf))
        ax.step(n[np.isfinite(best)], best[np.isfinite(best)], where="post", c="tab:green", label="best so far")
        top = np.nanmax(v[fin])
        if (~fin).any():
            ax.scatter(n[~fin], np.full((~fin).sum(), top), marker="x", c="tab:red", label="a run diverged or failed")
        if (v[fin] > 0).all() and v[fin].max() / v[fin].min() > 30:
            ax.set_yscale("log")
    ax.set_xlabel("trial")
    ax.set_ylabel(f"{'max' if p.percentile is None else f'p{p.percentile:g}'} {p.metric}")
    ax.set_title(f"smc-mj tune {Path(p.scenario).name}", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
