"""The design maths kept on disk (:mod:`smc_mj.control.design_store`): a second run designs
nothing and imports neither python-control nor scipy.signal, its record is the first's to
the bit, and a damaged or stale entry is a miss."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from smc_mj.control import design_store
from smc_mj.control.design import ObserverDesign, design_observer

RUN = """
import sys, json
import numpy as np
from smc_mj.scenario import load_scenario, build
from smc_mj.harness.runner import run_closed_loop
s, _ = load_scenario({name!r}, overrides=["duration=1.0", "metrics.window=[0.5,1.0]"])
b = build(s)
rec = run_closed_loop(b.plant, b.controller, **b.run_kwargs)
np.savez({out!r}, x=rec.x, u=rec.u, e_hat=rec.e_hat)
print(json.dumps(sorted(m for m in ("control", "scipy.signal") if m in sys.modules)))
"""


def _run(name, out, cache, **env):
    code = RUN.format(name=name, out=str(out))
    res = subprocess.run(
        [sys.executable, "-c", code],
        env={**os.environ, "SMC_MJ_CACHE": str(cache), "SMC_MJ_COMPILED": "0", **env},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    return res.stdout.strip().splitlines()[-1]


@pytest.mark.parametrize("name", ["ch3_pendulum_ude2_dist", "baseline_mm_ecp220_lqr"])
def test_a_second_run_designs_nothing_and_records_the_same_bits(tmp_path, name):
    cache = tmp_path / "cache"
    first = _run(name, tmp_path / "a.npz", cache)
    assert first == '["control", "scipy.signal"]'  # the first run designs: it needs both
    assert any((cache / "design").rglob("*.npz"))
    second = _run(name, tmp_path / "b.npz", cache)
    assert second == "[]"
    a, b = np.load(tmp_path / "a.npz"), np.load(tmp_path / "b.npz")
    for k in ("x", "u", "e_hat"):
        assert np.array_equal(a[k], b[k], equal_nan=True), k
    # the store off: the run designs again
    assert _run(name, tmp_path / "c.npz", cache, SMC_MJ_DESIGN_CACHE="0") == '["control", "scipy.signal"]'


def test_a_stored_design_round_trips_and_a_damaged_file_is_a_miss(tmp_path, monkeypatch):
    monkeypatch.setenv("SMC_MJ_CACHE", str(tmp_path))
    A = np.array([[0.0, 1.0], [-2.0, -3.0]])
    B, C = np.array([0.0, 1.0]), np.array([[1.0, 0.0]])
    d = design_observer.__wrapped__(A, B, C, [-10.0, -12.0, -14.0], order=1)
    path = tmp_path / "d.npz"
    design_store.save(path, d)
    back = design_store.load(path)
    assert type(back) is ObserverDesign
    for f in ("L", "K_chain", "J", "error_matrix", "eigenvalues"):
        assert np.array_equal(getattr(back, f), getattr(d, f)), f
    assert back.tau == d.tau and back.poles_placed is d.poles_placed and back.chain == d.chain
    path.write_bytes(b"not an npz")
    assert design_store.load(path) is design_store.MISSING
    assert design_store.load(tmp_path / "absent.npz") is design_store.MISSING


def test_the_key_changes_with_the_arguments_bits_and_the_function_and_the_code_digest_is_stable():
    from smc_mj.control.memo import exact_key

    k1 = design_store.path_for("f", exact_key((np.array([1.0, 2.0]),)))
    k2 = design_store.path_for("f", exact_key((np.array([1.0, 2.0 + 1e-15]),)))
    k3 = design_store.path_for("g", exact_key((np.array([1.0, 2.0]),)))
    assert len({k1, k2, k3}) == 3
    digest = design_store.code_digest()
    design_store.code_digest.cache_clear()
    try:
        assert design_store.code_digest() == digest  # the sources' digest, stable
    finally:
        design_store.code_digest.cache_clear()


CLI_RUN = """
import sys, json
from smc_mj.cli import main
rc = main(["--quiet", "run", {name!r}, "--out", {out!r}, "--set", "duration=1.0", "--set", "metrics.window=[0.5,1.0]"])
print(json.dumps([rc, sorted(m for m in ("control", "scipy.signal") if m in sys.modules)]))
"""


def test_a_second_eid_run_as_a_user_runs_it_imports_no_scipy_signal(tmp_path):
    """``smc-mj run`` of an EID scenario judges it by the equivalent input disturbance of the
    run (its sampled estimator and its replay, both discretised by the stored
    ``discretize``): the second run computes no discretisation, so neither it nor the
    design imports ``scipy.signal``; the replay's residual is the first run's to the bit."""
    seen = []
    for i in range(2):
        res = subprocess.run(
            [sys.executable, "-c", CLI_RUN.format(name="mm_cartpole_eid", out=str(tmp_path / f"r{i}"))],
            env={**os.environ, "SMC_MJ_CACHE": str(tmp_path / "cache"), "SMC_MJ_COMPILED": "0"},
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert res.returncode == 0, res.stderr[-2000:]
        seen.append(res.stdout.strip().splitlines()[-1])
    assert seen == ['[0, ["control", "scipy.signal"]]', "[0, []]"]
    import json

    m = [json.loads((tmp_path / f"r{i}" / "metrics.json").read_text())["metrics"] for i in range(2)]
    assert m[0]["eid_residual"] == m[1]["eid_residual"] and 0 < m[0]["eid_residual"] < 1e-6
