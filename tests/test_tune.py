"""Robust gain tuning (smc_mj.studies.tune, smc-mj tune)."""

from __future__ import annotations

import json
import math

import pytest

from smc_mj import cli
from smc_mj.cli import main
from smc_mj.scenario import load_scenario
from smc_mj.studies import sweep, tune
from smc_mj.studies.runs import sweep_worker

SHORT = ["duration=1.0", "metrics.window=[0.5,1.0]"]
PARAMS = ["controller.k=0.2,50", "controller.ude.tau=2e-4,2e-2"]
ROBUST = ["perturbations.0.value=uniform(1,5)"]


def _argv(out, trials, *extra):
    return [
        "-q",
        "tune",
        "ch2_ude1_sin_tau1ms",
        *[a for s in SHORT for a in ("--set", s)],
        *[a for p in PARAMS for a in ("--param", p)],
        "--objective",
        "rms_sigma",
        "--robust",
        ROBUST[0],
        "--samples",
        "2",
        "--trials",
        str(trials),
        "--workers",
        "2",
        "--out",
        str(out),
        *extra,
    ]


def test_objective_is_the_worst_case_or_a_sample_percentile_and_failures_are_inf():
    rows = [{"status": "ok", "m": 1.0}, {"status": "ok", "m": 3.0}, {"status": "ok", "m": 2.0}]
    assert tune.objective_value(rows, "m", None) == (3.0, 0)
    assert tune.objective_value(rows, "m", 50) == (2.0, 0)  # a sample value, not interpolated
    rows.append({"status": "diverged"})
    assert tune.objective_value(rows, "m", None) == (math.inf, 1)
    assert tune.objective_value(rows, "m", 50) == (3.0, 1)


def test_params_parse_and_bad_inputs_are_one_line_errors(capsys):
    spec, _ = load_scenario("ch3_pendulum_ude2_dist")
    p = tune.parse_param("controller.observer.poles=0.5,2", spec)
    assert p.scale and p.value(2.0) == [-300.0, -400.0, -500.0, -600.0] and p.start() == 1.0
    assert not p.log and tune.parse_param("controller.k=0.5,50", spec).log
    assert cli.SAMPLER_CHOICES == tune.SAMPLERS
    for argv, msg in (
        (["--param", "controller.k=5,1"], "needs finite LO < HI"),
        (["--param", "perturbations.0.scale=1,2"], "list entry cannot be tuned"),
        (["--param", "controller.nope=1,2"], "no such field"),
        (["--param", "controller.k=1,2", "--objective", "rms_sigmaa"], "did you mean"),
        (["--param", "controller.k=0,2"], "not a valid scenario"),
        (
            ["--param", "controller.k=1,2", "--robust", "perturbations.0.scale=uniform(-2,1)", "--samples", "4"],
            "not a valid scenario",
        ),
        (["--param", "controller.k=1,2", "--percentile", "120"], "--percentile"),
    ):
        if "--objective" not in argv:
            argv = [*argv, "--objective", "rms_tracking"]
        assert main(["tune", "ch3_pendulum_ude2_dist", *argv, "--out", "/tmp/never"]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and msg in err, err


def test_same_seed_same_trials_and_a_resumed_study_continues_as_if_uninterrupted(tmp_path):
    assert main(_argv(tmp_path / "a", 3)) == 0
    assert main(_argv(tmp_path / "b", 2)) == 0
    assert main(_argv(tmp_path / "b", 3)) == 0  # resumed from study.db to 3 trials
    a, b = ((tmp_path / d / "trials.csv").read_text() for d in "ab")
    assert a == b and len(a.splitlines()) == 4
    rec = json.loads((tmp_path / "a" / "tune.json").read_text())
    assert rec["start"]["params"] == {"controller.k": 5.0, "controller.ude.tau": 0.001}
    assert rec["best"]["objective"] <= rec["start"]["objective"]
    # the best scenario loads, extends the original and reproduces the best objective
    best, _ = load_scenario(tmp_path / "a" / "best.toml")
    assert best.controller.k == rec["best"]["values"]["controller.k"]
    pts = sweep.expand([sweep.parse_vary(ROBUST[0])], samples=2, seed=0)
    worst = max(sweep_worker(str(tmp_path / "a" / "best.toml"), sweep.overrides_of(p), None)["rms_sigma"] for p in pts)
    assert worst == rec["best"]["objective"]
    assert (tmp_path / "a" / "convergence.png").stat().st_size > 5000
    # another definition in the same directory is refused, --force discards it
    assert main(_argv(tmp_path / "a", 3, "--seed", "1")) == 2
    assert main(_argv(tmp_path / "a", 1, "--seed", "1", "--force")) == 0


@pytest.mark.slow
def test_tuning_from_poor_gains_beats_the_start_and_the_shipped_gains_on_a_held_out_sample(tmp_path):
    """ch. 2 (2.49) with k = 0.5 and tau = 20 ms (poor): 24 TPE trials over a robust
    sample of 4 spring stiffnesses; then 8 fresh stiffnesses (another seed) judge the
    tuned gains, the poor start and the shipped k = 5, tau = 1 ms by their worst case."""
    base = ["duration=2.5", "metrics.window=[1.0,2.5]"]
    poor = ["controller.k=0.5", "controller.ude.tau=0.02"]
    out = tmp_path / "t"
    argv = [
        "-q",
        "tune",
        "ch2_ude1_sin_tau1ms",
        *[a for s in base + poor for a in ("--set", s)],
        *[a for p in PARAMS for a in ("--param", p)],
        "--objective",
        "rms_sigma",
        "--robust",
        ROBUST[0],
        "--samples",
        "4",
        "--trials",
        "24",
        "--workers",
        "2",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    held = sweep.expand([sweep.parse_vary(ROBUST[0])], samples=8, seed=12345)

    def worst(scenario, extra):
        return max(sweep_worker(scenario, [*base, *extra, *sweep.overrides_of(p)], None)["rms_sigma"] for p in held)

    tuned = worst(str(out / "best.toml"), [])
    start = worst("ch2_ude1_sin_tau1ms", poor)
    shipped = worst("ch2_ude1_sin_tau1ms", [])
    assert tuned < 0.5 * shipped and tuned < 0.1 * start, (tuned, shipped, start)


def test_ctrl_c_keeps_the_finished_trials_and_the_same_command_resumes(tmp_path):
    import os
    import signal
    import sqlite3
    import time

    from cli_process import popen

    out = tmp_path / "i"
    proc = popen(*_argv(out, 500))  # Ctrl-C means Ctrl-C even where the tests run with SIGINT ignored

    def complete():  # read the study's storage directly (no second optuna engine on it)
        try:
            with sqlite3.connect(out / "study.db", timeout=5) as db:
                return db.execute("SELECT count(*) FROM trials WHERE state = 'COMPLETE'").fetchone()[0]
        except sqlite3.Error:  # not created yet
            return 0

    deadline = time.monotonic() + 240
    while complete() < 2 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.2)
    if proc.poll() is not None:
        out_, err_ = proc.communicate()
        raise AssertionError(f"the study ended (rc {proc.returncode}) before it could be interrupted: {err_[-3000:]}")
    os.killpg(proc.pid, signal.SIGINT)  # a terminal's Ctrl-C: the command and its pool's workers
    _, err = proc.communicate(timeout=240)  # the trials in flight end first; slow under load
    assert proc.returncode == 130, err
    kept = complete()
    assert kept >= 2
    assert f"interrupted: {kept} of 500 trials kept" in err and "run the same command again" in err
    assert main(_argv(out, kept + 1)) == 0
    assert len((out / "trials.csv").read_text().splitlines()) == kept + 2  # header + trials


def test_a_ctrl_c_dropped_inside_a_finaliser_still_stops_the_study_at_the_next_trial():
    """Python drops a KeyboardInterrupt raised inside a weakref callback or ``__del__``; the
    study's SIGINT handler also sets a flag its loop checks, and puts the handler back."""
    import signal

    from smc_mj.studies.tune import _CtrlC

    before = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        c = _CtrlC()
        assert c.check(3) == 3
        try:
            signal.getsignal(signal.SIGINT)(signal.SIGINT, None)  # where it lands, it is swallowed
        except KeyboardInterrupt:
            pass
        with pytest.raises(KeyboardInterrupt):
            c.check(3)
        c.restore()
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a caller that ignores SIGINT keeps it ignored
        assert _CtrlC().previous is None and signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, before)
