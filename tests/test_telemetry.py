"""What a run records of the controller is what the controller used at that sample.

The telemetry a controller leaves after ``update`` is read by the loop after the update has
advanced the controller's states (observer, UDE, surface, integral). A telemetry array that is
a view of one of those states is silently the next sample's value in the record (the bug the
recorded ``e_hat`` of the observer-controllers and ADRC had). Checked on every shipped
scenario's controller: no telemetry array shares memory with any array the controller holds.
"""

import dataclasses

import numpy as np
import pytest

from smc_mj.harness.runner import run_analytic, run_closed_loop
from smc_mj.scenario import build, load_scenario
from smc_mj.scenario.files import list_scenarios

SCENARIOS = [name for name, _ in list_scenarios()]


def _held_arrays(obj, path="controller", depth=0, seen=None):
    """``(path, array)`` of every numpy array reachable from ``obj`` through smc_mj objects,
    lists, tuples and dicts (the telemetry itself left out)."""
    seen = set() if seen is None else seen
    if id(obj) in seen or depth > 6:
        return
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        yield path, obj
    elif isinstance(obj, dict):
        for k, v in obj.items():
            yield from _held_arrays(v, f"{path}[{k!r}]", depth + 1, seen)
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            yield from _held_arrays(v, f"{path}[{i}]", depth + 1, seen)
    elif type(obj).__module__.startswith("smc_mj") and hasattr(obj, "__dict__"):
        for k, v in vars(obj).items():
            if k != "telemetry":
                yield from _held_arrays(v, f"{path}.{k}", depth + 1, seen)


@pytest.mark.parametrize("name", SCENARIOS)
def test_no_telemetry_array_is_a_view_of_the_controllers_state(monkeypatch, name):
    monkeypatch.setenv("SMC_MJ_COMPILED", "0")  # the reference path reads the telemetry
    b = build(load_scenario(name)[0])
    c, shared, samples = b.controller, [], []
    update = c.update

    def checked(t, y, ref=None):
        u = update(t, y, ref)
        tel = c.telemetry
        held = list(_held_arrays(c))
        for f in dataclasses.fields(tel):
            v = getattr(tel, f.name)
            if isinstance(v, np.ndarray):
                shared.extend((f.name, p) for p, a in held if np.shares_memory(v, a))
        samples.append(t)
        return u

    monkeypatch.setattr(c, "update", checked)
    run = run_analytic if b.analytic else run_closed_loop
    run(b.plant, c, **{**b.run_kwargs, "duration": 3 * b.plant.control_period})
    assert len(samples) == 3
    assert shared == [], f"telemetry fields that are views of the controller's state: {sorted(set(shared))}"
