"""Property-based test of the scenario schema (hypothesis).

Random mutations of the shipped scenarios (a key dropped, a wrong type, an
out-of-range number, an unknown registry name, NaN/Inf, a huge list) must give
either a valid run or exit code 2 with one line and no traceback: never rc 0 with
NaN results, never an unhandled exception, never a hang. Each example is a short
run (a few dozen control periods) so that the whole test stays bounded; the draws
are derandomised so CI sees the same examples every time.
"""

import contextlib
import io
import json
import math
import re
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from smc_mj.cli import main
from smc_mj.scenario import _read_toml, list_scenarios, scenario_path

NAMES = [n for n, _ in list_scenarios()]
BAR = re.compile(r"\[[# ]{30}\] ")
MUTATIONS = ("drop", "wrong_type", "out_of_range", "unknown_name", "nan", "inf", "huge_list")


def _toml_key(k) -> str:
    return json.dumps(str(k))


def _toml(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def write_toml(data: dict) -> str:
    return "".join(f"{_toml_key(k)} = {_toml(v)}\n" for k, v in data.items())


def _paths(node, prefix=()):
    """Every path to a value in the nested scenario (tables, lists and leaves)."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield (*prefix, k)
            yield from _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node[:3]):
            yield (*prefix, i)
            yield from _paths(v, (*prefix, i))


def _short(name: str) -> dict:
    data = _read_toml(scenario_path(name))
    data.pop("extends", None)
    T = float(data["control_period"])
    data["duration"] = float(min(float(data["duration"]), 40 * T, 0.2))
    data.setdefault("metrics", {})
    data["metrics"]["window"] = [0.0, data["duration"]]
    data["metrics"]["checks"] = []
    return data


@st.composite
def mutated(draw):
    name = draw(st.sampled_from(NAMES))
    data = _short(name)
    path = draw(st.sampled_from(sorted(_paths(data), key=str)))
    op = draw(st.sampled_from(MUTATIONS))
    parent = data
    for p in path[:-1]:
        parent = parent[p]
    key = path[-1]
    if op == "drop":
        if isinstance(parent, list):
            parent.pop(key)
        else:
            del parent[key]
    else:
        parent[key] = {
            "wrong_type": draw(st.sampled_from(["text", True, {"a": 1}, [1, "b"]])),
            "out_of_range": draw(st.sampled_from([-1.0, 0.0, -1e9, 1e12, -1, 10**12])),
            "unknown_name": "no_such_name",
            "nan": math.nan,
            "inf": draw(st.sampled_from([math.inf, -math.inf])),
            "huge_list": [0.0] * 100_000,
        }[op]
    return name, path, op, data


@pytest.mark.slow  # 120 examples, about a minute on this machine
@pytest.mark.filterwarnings("error::RuntimeWarning")
@settings(
    max_examples=120,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(case=mutated())
def test_mutated_scenarios_run_or_fail_in_one_line(tmp_path, case):
    check_case(tmp_path, case)


def _mutate(name: str, path: tuple, value) -> dict:
    data = _short(name)
    parent = data
    for p in path[:-1]:
        parent = parent[p]
    if value is None:
        del parent[path[-1]]
    else:
        parent[path[-1]] = value
    return data


# Examples the fuzzing found (kept so that the default run re-checks them): an
# unstable reference model overflowed its ZOH discretisation / simulation.
FOUND = [
    ("ch2_flexible_joint_tau10ms", ("controller", "model", "A_m", 1, 1), 1e12),
    ("ch2_flexible_joint_tau10ms", ("controller", "model", "A_m", 1, 0), 1e12),
    ("ch3_example_case1", ("reference",), None),  # dropped: the model's free response
    # a nearly unobservable output: scipy's place_poles refuses where the rank test passed
    ("ch5_steering_dlc_case1_mu0p3", ("controller", "observer", "C", 0, 0), 0.0),
    # the analytic plant's RK4 overflows: PlantDiverged (rc 1), not a RuntimeWarning
    ("ch3_example_case1", ("analytic", "g_uncertainty"), -1e9),
    # b = [0, 0]: b^T g = 0, the law divides by it; rc 2 naming the surface vector
    ("ch3_pendulum_ude1_dist_state_feedback", ("controller", "b", 1), 0.0),
]


@pytest.mark.filterwarnings("error::RuntimeWarning")
@pytest.mark.parametrize("name, path, value", FOUND)
def test_found_examples(tmp_path, name, path, value, capsys):
    op = "drop" if value is None else "out_of_range"
    check_case(tmp_path, (name, path, op, _mutate(name, path, value)))


def test_unstable_reference_model_is_refused_in_one_line(tmp_path, capsys):
    name, path, value = FOUND[1]
    f = tmp_path / "m.toml"
    f.write_text(write_toml(_mutate(name, path, value)))
    assert main(["run", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("smc-mj: ") and "controller.model" in err and "unstable" in err, err
    assert "1e+06" in err  # the eigenvalue sqrt(1e12) that makes it so


def check_case(tmp_path, case):
    name, path, op, data = case
    f = tmp_path / "mutated.toml"
    f.write_text(write_toml(data))
    out = tmp_path / "out"
    err, std = io.StringIO(), io.StringIO()
    t0 = time.monotonic()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(std):
        try:
            rc = main(["run", str(f), "--out", str(out)])
        except SystemExit as exc:  # argparse
            rc = exc.code
    assert time.monotonic() - t0 < 60, (name, path, op)
    lines = [ln for ln in err.getvalue().splitlines() if ln.strip() and not BAR.search(ln)]
    where = f"{name}: {op} at {'.'.join(map(str, path))}: rc {rc}, stderr {err.getvalue()!r}"
    assert rc in (0, 1, 2), where
    if rc == 2:
        assert len(lines) == 1 and lines[0].startswith("smc-mj: "), where
        return
    res = json.loads(
        (out / "metrics.json").read_text(), parse_constant=lambda c: pytest.fail(f"{where}: bare {c} in metrics.json")
    )
    if rc == 0:
        assert res["status"] == "ok", where
        assert res["metrics"]["rms_u"] is not None and np.isfinite(res["metrics"]["rms_u"]), where
        x = np.load(out / "trajectory.npz", allow_pickle=False)["x"]
        assert np.isfinite(x).all(), where
    else:
        assert res["status"] in ("diverged", "check failed") and len(lines) <= 1, where
