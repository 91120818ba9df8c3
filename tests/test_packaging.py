"""A normal (non-editable) install works: the wheel carries models/ and scenarios/ as
package data, and the installed command runs a shipped scenario, a user's scenario that
extends a shipped base by name, and check-models, from a directory outside the
repository, importing the installed copy (not this checkout)."""

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow  # builds a wheel and a venv (about a minute here)
def test_the_wheel_installs_and_runs_outside_the_repository(tmp_path):
    wheels = tmp_path / "wheels"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(wheels), str(ROOT)],
        check=True,
        capture_output=True,
    )
    (whl,) = wheels.glob("smc_mj-*.whl")
    names = zipfile.ZipFile(whl).namelist()
    for f in (
        "smc_mj/models/cartpole.xml",
        "smc_mj/models/common.xml",
        "smc_mj/scenarios/_ch2_base.toml",
        "smc_mj/scenarios/ch3_pendulum_ude2_dist.toml",
        "smc_mj/data/ledger.toml",
        "smc_mj/data/thesis_tables.json",
        "smc_mj/outputs/templates/report.html.j2",
    ):
        assert f in names, f
    # every package and module of the role folders, and nothing from before them
    modules = {p.relative_to(ROOT).as_posix() for p in (ROOT / "smc_mj").rglob("*.py")}
    assert modules <= set(names), sorted(modules - set(names))
    assert not [n for n in names if n.startswith(("smc_mj/controllers/", "smc_mj/estimators/", "smc_mj/templates/"))]
    assert len([n for n in names if n.startswith("smc_mj/scenarios/")]) == len(
        list((ROOT / "scenarios").glob("*.toml"))
    )
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    py, cli = venv / "bin" / "python", venv / "bin" / "smc-mj"
    subprocess.run([str(py), "-m", "pip", "install", "-q", str(whl)], check=True, capture_output=True)
    away = tmp_path / "elsewhere"
    away.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)}
    env["MUJOCO_GL"] = "egl"

    def run(*args):
        return subprocess.run([str(cli), *args], cwd=away, env=env, capture_output=True, text=True, timeout=600)

    where = subprocess.run(
        [
            str(py),
            "-c",
            "import smc_mj.shipped as s, smc_mj; print(smc_mj.__file__);"
            "print(s.models_dir()); print(s.scenarios_dir())",
        ],
        cwd=away,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    assert all(str(venv) in w for w in where), where  # the installed copy, not this checkout
    listed = run("list")
    assert listed.returncode == 0 and "ch3_pendulum_ude2_dist" in listed.stdout
    short = ["--set", "duration=0.05", "--set", "metrics.window=[0.0,0.05]", "--set", "metrics.checks=[]"]
    res = run("run", "ch2_ude2_sin", *short, "--out", str(away / "a"))
    assert res.returncode == 0, res.stderr
    assert (away / "a" / "metrics.json").exists()
    (away / "mine.toml").write_text(
        'extends = "_ch2_base.toml"\ndescription = "mine"\nduration = 0.05\n[metrics]\nwindow = [0.0, 0.05]\n'
    )
    res = run("run", "./mine.toml", "--out", str(away / "b"))
    assert res.returncode == 0, res.stderr
    res = run("check-models")
    assert res.returncode == 0 and " 0 failed" in res.stdout, res.stdout + res.stderr
    res = run("report", str(away / "a"), "--out", str(away / "report.html"))  # the template from the wheel
    assert res.returncode == 0 and "ch2_ude2_sin" in (away / "report.html").read_text(), res.stderr
    # a user's own suite with only the wheel (and pytest) installed: smc-mj init, then
    # pytest inside it passes (the plugin comes with the wheel), and fails after a 20 % gain change
    subprocess.run([str(py), "-m", "pip", "install", "-q", "pytest", "pytest-xdist"], check=True, capture_output=True)
    res = run("init", "suite")
    assert res.returncode == 0, res.stderr
    suite = away / "suite"

    def pytest_suite(*args):
        return subprocess.run(
            [str(py), "-m", "pytest", "-q", "-p", "no:cacheprovider", *args],
            cwd=suite,
            env=env,
            capture_output=True,
            text=True,
            timeout=600,
        )

    res = pytest_suite("-n", "2", "--junitxml", "j.xml")
    assert res.returncode == 0 and "2 passed" in res.stdout, res.stdout[-3000:] + res.stderr[-2000:]
    assert 'name="robot_smc_ude[robustness]"' in (suite / "j.xml").read_text()
    scen = suite / "scenarios" / "robot_smc_ude.toml"
    scen.write_text(scen.read_text().replace("k = 5.0", "k = 6.0"))
    res = pytest_suite()
    assert res.returncode == 1 and "out of their golden bands" in res.stdout, res.stdout[-3000:]
