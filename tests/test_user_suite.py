"""A user's own regression suite: [tool.smc-mj], smc-mj golden on their files and
directories, the pytest plugin, smc-mj init."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from smc_mj.cli import main
from smc_mj.errors import ConfigError
from smc_mj.scenario import project

ROOT = Path(__file__).resolve().parents[1]


def pytest_in(d: Path, *args: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST_")}
    return subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *args],
        cwd=d,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_the_project_table_is_strict_and_this_repository_has_none(tmp_path):
    assert project.find(ROOT) is None
    f = tmp_path / "pyproject.toml"
    f.write_text('[tool.smc-mj]\nscenarios = ["s"]\ngoldn_dir = "g"\n')
    with pytest.raises(ConfigError, match=r"goldn_dir: unknown key; valid: scenarios, golden_dir, seeds"):
        project.load(f)
    f.write_text('[tool.smc-mj]\nscenarios = "s"\n')
    with pytest.raises(ConfigError, match="scenarios: a list of paths"):
        project.load(f)
    f.write_text('[tool.smc-mj]\nscenarios = ["s"]\n')
    p = project.find(tmp_path / "deeper" / "still")
    assert p.root == tmp_path and p.golden_dir == tmp_path / "golden" and p.scenarios == (tmp_path / "s",)
    assert p.seeds is None
    for bad in ("[1, 1]", "[-1]", "[]", '"3"', "[true]"):
        f.write_text(f"[tool.smc-mj]\nseeds = {bad}\n")
        with pytest.raises(ConfigError, match=r"pyproject.toml: \[tool.smc-mj\] seeds: a list of distinct seeds"):
            project.load(f)
    f.write_text("[tool.smc-mj]\nseeds = [0, 7, 9]\n")
    assert project.load(f).seeds == (0, 7, 9)


def test_the_project_seeds_set_the_noise_floor_runs_of_a_stochastic_scenario():
    from smc_mj.studies import golden

    name = "ch3_pendulum_ude2_dist_encoder"  # encoder noise: its runs depend on the seed (0)
    jobs, labels = golden.plan(name)
    assert labels[-2:] == ["seed+1", "seed+2"] and jobs[-1] == (name, ["seed=2"])
    jobs, labels = golden.plan(name, seeds=(0, 7, 9))  # its own seed is the base run, not a spread sample
    assert labels[-2:] == ["seed=7", "seed=9"] and [j[1] for j in jobs[-2:]] == [["seed=7"], ["seed=9"]]
    assert sum(lab.startswith("seed") for lab in labels) == 2
    # a deterministic scenario has no seed runs whatever the project says
    assert not any(lab.startswith("seed") for lab in golden.plan("ch3_pendulum_ude2_dist", seeds=(5, 6))[1])
    # make_golden takes both label forms as the seed spread: a 3-sigma floor from the widest seed
    base = {"status": "ok", "rms_sigma": 1.0}
    res = {"base": base, "f+10%": {"status": "ok", "rms_sigma": 2.0}, "seed=7": {"status": "ok", "rms_sigma": 1.1}}
    rec = golden.make_golden(res, mujoco_version="x")
    assert (
        rec["metrics"]["rms_sigma"]["floor"] == pytest.approx(0.3)
        and rec["metrics"]["rms_sigma"]["atol"] == 0.5
        and list(rec["sensitivity"]) == ["f+10%"]
    )


@pytest.fixture(scope="module")
def starter(tmp_path_factory):
    d = tmp_path_factory.mktemp("suite") / "my_suite"
    assert main(["-q", "init", str(d), "--workers", "2"]) == 0
    return d


@pytest.mark.slow  # four pytest runs of the suite (~60 s); the wheel test does init + pytest too
def test_init_writes_a_project_whose_suite_passes_and_bites(starter, tmp_path):
    import shutil

    d = tmp_path / "copy"
    shutil.copytree(starter, d)
    for f in (
        "models/robot.xml",
        "scenarios/robot_smc_ude.toml",
        "pyproject.toml",
        "README.md",
        "golden/robot_smc_ude.json",
    ):
        assert (d / f).exists(), f
    assert "[tool.smc-mj]" in (d / "pyproject.toml").read_text() and "pytest" in (d / "README.md").read_text()
    res = pytest_in(d, "--junitxml", str(d / "j.xml"), "-n", "2")
    assert res.returncode == 0, res.stdout[-3000:]
    xml = (d / "j.xml").read_text()
    assert 'name="robot_smc_ude"' in xml and 'name="robot_smc_ude[robustness]"' in xml
    res = pytest_in(d, "-k", "robustness")
    assert res.returncode == 0 and "1 passed, 1 deselected" in res.stdout, res.stdout[-2000:]
    scen = d / "scenarios" / "robot_smc_ude.toml"
    scen.write_text(scen.read_text().replace("k = 5.0", "k = 6.0"))  # a 20 % gain change
    res = pytest_in(d)
    assert res.returncode == 1
    assert "banded metrics out of their golden bands" in res.stdout and "rms_sigma" in res.stdout
    assert "metric" in res.stdout and "golden" in res.stdout and "band" in res.stdout
    # an intended change: the bands are measured again, and the suite passes on them
    assert pytest_in(d, "--smc-update-golden").returncode == 0
    assert pytest_in(d).returncode == 0
    # smc-mj golden reads the same project (its scenarios, its golden directory)
    cwd = os.getcwd()
    try:
        os.chdir(d)
        assert main(["-q", "golden"]) == 0
        scen.write_text(scen.read_text().replace("k = 6.0", "k = 5.0"))
        assert main(["-q", "golden", "scenarios"]) == 1
    finally:
        os.chdir(cwd)


def test_a_robustness_worst_case_fails_with_where_it_was(starter, tmp_path):
    import shutil

    d = tmp_path / "copy"
    shutil.copytree(starter, d)
    scen = d / "scenarios" / "robot_smc_ude.toml"
    scen.write_text(scen.read_text().replace('worst_case = ["rms_sigma < 2e-2"]', 'worst_case = ["rms_sigma < 1e-4"]'))
    res = pytest_in(d, "-k", "robustness")
    assert res.returncode == 1
    assert "the worst case of 8 runs fails" in res.stdout and "'rms_sigma < 1e-4'" in res.stdout
    assert "perturbations.0.scale" in res.stdout


def test_golden_takes_files_and_directories_with_their_own_golden_dir(starter, tmp_path, capsys):
    g = tmp_path / "g"
    scen = str(starter / "scenarios")
    assert main(["-q", "golden", scen, "--golden-dir", str(g)]) == 2  # no record yet: one line says how
    err = capsys.readouterr().err
    assert "no golden record" in err and "--update" in err and len(err.strip().splitlines()) == 1
    assert main(["-q", "golden", "--update", scen, "--golden-dir", str(g), "--workers", "2"]) == 0
    assert (g / "robot_smc_ude.json").exists()
    assert main(["-q", "golden", str(starter / "scenarios" / "robot_smc_ude.toml"), "--golden-dir", str(g)]) == 0
    assert main(["init", str(starter)]) == 2  # not empty
