"""The golden-metric regression suite and the proof that its bands bite.

Bands are measured (:mod:`smc_mj.studies.golden`): half the smallest significant move that
any tunable field +-10 % causes. The record-level bite matrix is checked for every
shipped scenario in the default run (no simulation); the slow job re-measures a
deterministic sample of it and runs every scenario against its band.
"""

import zlib
from importlib import metadata

import pytest

from smc_mj.cli import main
from smc_mj.errors import ConfigError
from smc_mj.scenario import list_scenarios, load_scenario
from smc_mj.studies import golden

NAMES = [n for n, _ in list_scenarios()]


def test_every_scenario_has_a_measured_band_record_whose_bite_matrix_passes():
    assert len(NAMES) >= 60
    for n in NAMES:
        rec = golden.load(n)
        assert rec["band_rule"] == golden.BAND_RULE, n
        assert rec["mujoco"].split(".")[0] == metadata.version("mujoco").split(".")[0]
        spec, _ = load_scenario(n)
        fields = golden.tunable_fields(spec)
        assert fields and rec["bites"], n
        assert {golden.field_of(lab) for lab in rec["bites"]} <= set(fields), n
        insensitive = spec.metrics.insensitive  # the scenario is the source of truth
        assert golden.unbitten(rec, insensitive) == [], (n, golden.unbitten(rec, insensitive))
        for name, band in rec["metrics"].items():  # every band is above its noise floor
            assert band["atol"] > band["floor"] and band["rtol"] == 0.0, (n, name)
        for lab, names in rec["bites"].items():  # the moves recorded really leave the bands
            for m in names:  # None: the perturbed run diverged or could not be built
                d = rec["sensitivity"][lab][m]
                assert d is None or d > rec["metrics"][m]["atol"], (n, lab, m)
        for field, why in insensitive.items():  # declared with a reason, and truly idle
            assert field in fields and len(why) > 20, (n, field)
            for lab in (lab for lab in rec["bites"] if golden.field_of(lab) == field):
                assert rec["bites"][lab] == [], (n, lab, "declared insensitive but it bites")


def test_metrics_that_cannot_move_are_not_banded():
    """The issue's examples: x_tilde without an observer (exact zero), ub_tracking of
    the ABS rig (the initial reference step, 12.0 in every file)."""
    rec = golden.load("ch2_ude2_sin")
    assert "rms_x_tilde" not in rec["metrics"] and "ub_x_tilde" not in rec["metrics"]
    for n in (n for n in NAMES if n.startswith("ch4_abs")):
        assert "ub_tracking" not in golden.load(n)["metrics"], n


def test_rounding_probes_set_the_floor_of_a_metric_rounding_moves():
    """Two runs with every tunable field moved by a relative 1e-12 measure how far
    rounding alone moves each metric; a metric they move as far as the +-10 % fields do
    is information, not a band (CI's libraries moved the ch. 6 nominal share of samples
    meeting (6.18) 1 % out of a one-sample band)."""
    jobs, labels = golden.plan("ch6_ecp220_T10ms_nominal")
    assert labels[-2:] == ["rounding-", "rounding+"] and not any(lab.startswith("seed") for lab in labels)
    probe = jobs[-1][1]
    assert "controller.k=2.000000000002" in probe and len(probe) == 4  # every field but the period
    ok = {"status": "ok"}
    res = {
        "base": {**ok, "rms_sigma": 1.0, "chattering": 10.0},
        "f+10%": {**ok, "rms_sigma": 1.5, "chattering": 12.0},
        "rounding+": {**ok, "rms_sigma": 1.1, "chattering": 10.0},
    }
    rec = golden.make_golden(res, mujoco_version="x")
    assert "rms_sigma" not in rec["metrics"] and rec["information"]["rms_sigma"] == 1.0  # 0.5 < 2 x 3 x 0.1
    assert rec["spread"] == {"rms_sigma": pytest.approx(0.1)} and list(rec["sensitivity"]) == ["f+10%"]
    assert rec["metrics"]["chattering"] == {"value": 10.0, "atol": 1.0, "rtol": 0.0, "floor": pytest.approx(1e-5)}
    res["rounding+"] = {"status": "diverged", "reason": "x"}  # a probe that fails is the scenario's edge
    with pytest.raises(ConfigError, match="rounding probe rounding\\+"):
        golden.make_golden(res, mujoco_version="x")
    # the shipped record: the share is information, its spread recorded; the bands that stay bite
    rec = golden.load("ch6_ecp220_T10ms_nominal")
    assert "sliding_condition_share" in rec["information"] and rec["spread"]["sliding_condition_share"] > 1e-3
    assert "quasi_sliding_band" in rec["metrics"] and golden.unbitten(rec) == []


#: the path each fast case takes with SMC_MJ_COMPILED=1: the compiled loop, except the
#: analytic ch. 3 example (no MuJoCo) and the dm_control cart-pole (its plant ends runs
#: early): the reference loop with compiled physics substeps
FORCED_PATH = {n: "loop" for n in golden.FAST_CASES} | {
    "ch3_example_observer": "reference (analytic)",
    "dmc_cartpole_eid": "substeps",
}
PATH_CASES = [(n, "0") for n in golden.FAST_CASES] + [
    (n, "1") for n in golden.FAST_CASES if FORCED_PATH[n] != "reference (analytic)"
]


def _expected_path(name: str, mode: str) -> str:
    if mode == "1" or FORCED_PATH[name] == "reference (analytic)":
        return FORCED_PATH[name]
    return "reference"


@pytest.mark.parametrize("name, mode", PATH_CASES)
def test_fast_cases_are_inside_their_bands_on_either_path(name, mode, monkeypatch):
    """One shortened case per controller family and plant in the default run, once on the
    Python reference path (SMC_MJ_COMPILED=0) and once on the compiled loop (=1), whatever
    the numba cache holds; a case that silently takes the other path fails."""
    monkeypatch.setenv("SMC_MJ_COMPILED", mode)
    m = golden.metrics_of(name, golden.FAST_CASES[name])
    assert m["status"] == "ok" and m["path"] == _expected_path(name, mode), m.get("path")
    rec = golden.load(name, golden.FAST_DIR)
    rows = golden.compare(m, rec)
    assert rows and all(ok for *_, ok in rows), [r for r in rows if not r[3]]


@pytest.mark.parametrize("mode", ["0", "1"])
def test_fast_case_bands_bite_on_a_ten_percent_gain_change(mode, monkeypatch):
    """Re-measured, not taken from the record, on either path: k + 10 % and tau + 10 %
    leave the band."""
    monkeypatch.setenv("SMC_MJ_COMPILED", mode)
    name = "ch2_ude1_sin_tau1ms"
    rec = golden.load(name, golden.FAST_DIR)
    base = golden.FAST_CASES[name]
    for over in ("controller.k=5.5", "controller.ude.tau=0.0011"):
        m = golden.metrics_of(name, [*base, over])
        assert m["path"] == _expected_path(name, mode)
        rows = golden.compare(m, rec)
        assert not all(ok for *_, ok in rows), over


def _sample(name: str, labels: list[str], k: int = 2) -> list[str]:
    """A deterministic sample of ``k`` perturbations of a scenario (rotating by name)."""
    start = zlib.crc32(name.encode()) % len(labels)
    return [labels[(start + i * max(len(labels) // k, 1)) % len(labels)] for i in range(k)]


@pytest.mark.slow
def test_the_bite_matrix_re_measured_on_a_deterministic_sample():
    """The full matrix (every field +-10 % of every scenario, about a thousand runs) is
    measured by ``smc-mj golden --update``; CI re-measures two perturbations per
    scenario, chosen by a hash of its name, and requires each to leave the band."""
    jobs, where = [], []
    for n in NAMES:
        rec = golden.load(n)
        spec, _ = load_scenario(n)
        plan_jobs, labels = golden.plan(n)
        by_label = dict(zip(labels, plan_jobs, strict=True))
        bite_labels = [lab for lab in rec["bites"] if golden.field_of(lab) not in spec.metrics.insensitive]
        for lab in _sample(n, sorted(bite_labels)):
            jobs.append(by_label[lab])
            where.append((n, lab))
    print(f"bite matrix: re-measuring {len(jobs)} perturbations (2 per scenario, sampled by name)")
    results = list(golden.run_many(jobs))
    unbitten = []
    for (n, lab), m in zip(where, results, strict=True):
        rows = golden.compare(m, golden.load(n))
        if all(ok for *_, ok in rows):
            unbitten.append((n, lab))
    assert unbitten == []


@pytest.mark.slow
def test_every_shipped_scenario_is_inside_its_golden_band():
    assert main(["golden"]) == 0
