"""MuJoCo's profiler timers are off while smc_mj steps (smc_mj.plants.timers): the same
trajectories, half the cost of a step on this machine, and the bindings' callback back
afterwards."""

import threading

import numpy as np
import pytest

from smc_mj.errors import ConfigError
from smc_mj.harness.runner import run_closed_loop
from smc_mj.plants import timers
from smc_mj.scenario import build, load_scenario

SHORT = ["duration=0.05", "metrics.window=[0.0,0.05]"]


def _run(name="mm_cartpole_eid"):
    b = build(load_scenario(name, overrides=SHORT)[0])
    seen = []  # the callback at every progress call, i.e. while the run steps
    rec = run_closed_loop(
        b.plant, b.controller, **b.run_kwargs, progress=lambda k, n: seen.append(timers._slot().value)
    )
    return rec.arrays(), seen, b.plant.data.timer[0]


def test_a_run_steps_without_the_timer_callback_and_puts_it_back(monkeypatch):
    monkeypatch.delenv(timers.ENV, raising=False)
    before = timers._slot().value
    assert before is not None  # the bindings install one
    off, seen, step_timer = _run()
    assert set(seen) == {None} and timers._slot().value == before
    assert step_timer.number > 0 and step_timer.duration == 0.0  # steps counted, none timed
    monkeypatch.setenv(timers.ENV, "1")  # kept: MjData.timer filled, the trajectory the same to the bit
    on, seen, step_timer = _run()
    assert set(seen) == {before} and step_timer.duration > 0.0
    assert off.keys() == on.keys()
    for k in off:
        np.testing.assert_array_equal(off[k], on[k], err_msg=k)


def test_overlapping_blocks_restore_the_callback_only_when_the_last_ends(monkeypatch):
    monkeypatch.delenv(timers.ENV, raising=False)
    before = timers._slot().value
    inside, go_on = threading.Event(), threading.Event()
    during = []

    def other():
        with timers.timers_off():
            inside.set()
            go_on.wait(5)
            during.append(timers._slot().value)

    t = threading.Thread(target=other)
    with timers.timers_off():
        t.start()
        inside.wait(5)
    during.append(timers._slot().value)  # this block ended first: the other still runs
    go_on.set()
    t.join(5)
    assert during == [None, None] and timers._slot().value == before


def test_a_bad_setting_is_refused_with_the_choices(monkeypatch):
    monkeypatch.setenv(timers.ENV, "yes")
    with pytest.raises(ConfigError, match=r"SMC_MJ_MUJOCO_TIMERS='yes': use 0 .* or 1"):
        _run()
