"""A multi-process command killed with SIGKILL (an out-of-memory killer, a CI timeout):
no worker outlives it, no lock holds its directory, nothing is half-written, and the same
command resumes with every run exactly once."""

import csv
import json
import os
import signal
import sqlite3
import time
import uuid
from pathlib import Path

import numpy as np
import pytest
from cli_process import popen

from smc_mj.cli import main

SHORT = ["duration=0.6", "metrics.window=[0.2,0.6]"]
SWEEP_POINTS = 12


def _sweep_argv(out: Path) -> list[str]:
    return [
        "-q",
        "sweep",
        "ch2_ude1_sin_tau1ms",
        *[a for s in SHORT for a in ("--set", s)],
        "--vary",
        "controller.k=uniform(3,7)",
        "--samples",
        str(SWEEP_POINTS),
        "--workers",
        "2",
        "--batch",
        "0",
        "--out",
        str(out),
    ]


def _tune_argv(out: Path, trials: int) -> list[str]:
    """The tuning of tests/test_tune.py (two gains, a robust sample of two runs)."""
    from test_tune import _argv

    return _argv(out, trials)


def _tagged(tag: str) -> list[int]:
    """The pids of the live processes whose environment carries ``tag``."""
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            env = (d / "environ").read_bytes()
            state = (d / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if f"SMC_MJ_CRASH_TAG={tag}".encode() in env.split(b"\0") and state != "Z":
            pids.append(int(d.name))
    return pids


def _kill_parent_at(argv: list[str], *, delay: float, ready=None) -> float:
    """Start ``smc-mj ARGV``, SIGKILL the parent alone (not its process group) ``delay``
    seconds after ``ready()`` first holds (default: at once), and return how long its
    workers outlived it [s]; fails if any is alive 2 s later."""
    tag = uuid.uuid4().hex
    proc = popen(*argv, env={"SMC_MJ_CRASH_TAG": tag})
    deadline = time.monotonic() + 120
    while ready is not None and not ready() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(delay)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=30)
    t0 = time.monotonic()
    while (left := _tagged(tag)) and time.monotonic() - t0 < 2.0:
        time.sleep(0.02)
    gone = time.monotonic() - t0
    assert not left, f"{len(left)} processes outlived their killed parent by 2 s: {left}"
    return gone


def _rows(out: Path) -> int:
    return len(list((out / "rows").glob("*.json"))) if (out / "rows").is_dir() else 0


def _no_half_written(out: Path, *, resumed: bool = False) -> None:
    """Every file left is whole (the rows and the definition parse); after a resume no
    temporary of a killed write remains either."""
    for f in out.rglob("*.json"):
        json.loads(f.read_text())
    if resumed:
        assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")], sorted(out.rglob("*"))


def _sweep_is_complete_once(out: Path) -> None:
    with (out / "results.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    ids = [r["run_id"] for r in rows]
    assert len(ids) == SWEEP_POINTS and len(set(ids)) == SWEEP_POINTS
    assert all(r["status"] == "ok" for r in rows)


def test_a_killed_sweep_leaves_no_worker_and_the_same_command_resumes(tmp_path):
    out = tmp_path / "sw"
    _kill_parent_at(_sweep_argv(out), delay=0.3, ready=lambda: _rows(out) >= 1)
    assert 1 <= _rows(out) < SWEEP_POINTS
    _no_half_written(out)
    assert main(_sweep_argv(out)) == 0  # the lock died with its holder: no "another process"
    _sweep_is_complete_once(out)
    _no_half_written(out, resumed=True)


def _complete_trials(out: Path) -> int:
    try:
        with sqlite3.connect(out / "study.db", timeout=5) as db:
            return db.execute("SELECT count(*) FROM trials WHERE state = 'COMPLETE'").fetchone()[0]
    except sqlite3.Error:
        return 0


@pytest.mark.slow
def test_a_sweep_killed_at_twenty_random_moments_resumes_with_every_run_once(tmp_path):
    """Moments drawn from one seeded generator: half from the start (imports, design, the
    pool's start-up), half after a random number of finished runs (runs in flight)."""
    rng = np.random.default_rng(20261224)
    out = tmp_path / "sw"
    for i in range(20):
        if i % 2 == 0:
            _kill_parent_at(_sweep_argv(out), delay=float(rng.uniform(0.0, 4.0)))
        else:
            k = _rows(out) + int(rng.integers(0, 2))
            _kill_parent_at(_sweep_argv(out), delay=float(rng.uniform(0.0, 0.4)), ready=lambda k=k: _rows(out) >= k)
        if out.exists():
            _no_half_written(out)
        if _rows(out) >= SWEEP_POINTS:
            for f in list((out / "rows").glob("*.json"))[:4]:  # keep the kills landing mid-sweep
                f.unlink()
    assert main(_sweep_argv(out)) == 0
    _sweep_is_complete_once(out)
    _no_half_written(out, resumed=True)


@pytest.mark.slow
def test_a_tuning_killed_at_twenty_random_moments_resumes_with_every_trial_once(tmp_path):
    rng = np.random.default_rng(1224)
    out = tmp_path / "tu"
    trials = 8
    for i in range(20):
        if i % 2 == 0:
            _kill_parent_at(_tune_argv(out, trials), delay=float(rng.uniform(0.0, 4.0)))
        else:
            k = min(_complete_trials(out) + int(rng.integers(0, 2)), trials - 1)
            _kill_parent_at(
                _tune_argv(out, trials),
                delay=float(rng.uniform(0.0, 0.4)),
                ready=lambda k=k: _complete_trials(out) >= k,
            )
        if out.exists():
            _no_half_written(out)
    assert main(_tune_argv(out, trials)) == 0
    _no_half_written(out, resumed=True)
    with (out / "trials.csv").open(newline="") as f:
        numbers = [r["trial"] for r in csv.DictReader(f)]
    assert len(numbers) == trials and len(set(numbers)) == trials
    assert json.loads((out / "tune.json").read_text())["trials"] == trials
    with sqlite3.connect(out / "study.db") as db:
        states = dict(db.execute("SELECT state, count(*) FROM trials GROUP BY state").fetchall())
    assert states.get("COMPLETE") == trials and "RUNNING" not in states, states


def test_the_workers_of_a_pool_die_with_their_parent_even_without_the_command(tmp_path):
    """The pool itself, not the command's handlers: a parent killed while its workers wait."""
    import subprocess
    import sys

    tag = uuid.uuid4().hex
    code = (
        "import os, time\n"
        "from smc_mj.studies.sweep import worker_pool\n"
        "pool = worker_pool(2)\n"
        "list(pool.map(abs, [1, 2, 3, 4]))\n"
        "print(os.getpid(), flush=True)\n"
        "time.sleep(60)\n"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, env={**os.environ, "SMC_MJ_CRASH_TAG": tag}
    )
    proc.stdout.readline()
    assert len(_tagged(tag)) == 3  # the parent and its two workers
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    t0 = time.monotonic()
    while _tagged(tag) and time.monotonic() - t0 < 2.0:
        time.sleep(0.02)
    assert _tagged(tag) == []
