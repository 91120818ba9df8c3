"""The golden-metric regression suite and a proof that its bands bite."""

import json
from importlib import metadata

import pytest

from smc_mj import golden
from smc_mj.cli import main


def _metrics(tmp_path, name, *sets):
    args = ["run", name, "--out", str(tmp_path / name)]
    for s in sets:
        args += ["--set", s]
    main(args)
    return json.loads((tmp_path / name / "metrics.json").read_text())["metrics"]


def _inside(metrics, name):
    return all(ok for *_, ok in golden.compare(metrics, golden.load(name)))


@pytest.mark.parametrize("name, k_field, k", [("ch2_ude1_sin_tau1ms", "controller.k", 5.0),
                                              ("ch3_pendulum_ude1_dist", "controller.k", 5.0)])
def test_bands_bite_on_a_ten_percent_gain_change_and_a_doubled_tau(tmp_path, name, k_field, k):
    assert _inside(_metrics(tmp_path, name), name)  # the scenario as shipped is inside
    assert not _inside(_metrics(tmp_path / "k", name, f"{k_field}={1.1 * k}"), name)
    tau = golden.load(name)  # noqa: F841  (the golden file exists for this scenario)
    spec_tau = {"ch2_ude1_sin_tau1ms": 1e-3, "ch3_pendulum_ude1_dist": 5e-3}[name]
    assert not _inside(_metrics(tmp_path / "tau", name, f"controller.ude.tau={2 * spec_tau}"), name)


def test_golden_files_record_the_mujoco_version_and_cover_every_scenario():
    from smc_mj.scenario import list_scenarios
    names = [n for n, _ in list_scenarios()]
    for n in names:
        g = golden.load(n)
        assert g["mujoco"] and g["metrics"], n
        assert all(m["rtol"] > 0 for m in g["metrics"].values())
    assert len(names) >= 30
    assert g["mujoco"].split(".")[0] == metadata.version("mujoco").split(".")[0]


@pytest.mark.slow
def test_every_shipped_scenario_is_inside_its_golden_band():
    assert main(["golden"]) == 0
