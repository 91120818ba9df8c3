"""The examples/ scripts run (shortened) and say what they claim, so they cannot rot."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def load(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_every_example_is_tested():
    tested = {"design_smc_ude_on_mjcf", "mismatched_eid_study", "batched_sweep"}
    assert {p.stem for p in EXAMPLES.glob("*.py")} == tested


def test_design_on_the_mjcf_with_python_control(tmp_path, capsys):
    """The LQR surface's sliding pole is -s_1 (python-control's eigenvalues of the
    equivalent-control loop), and the UDE's peak error sits at the (2.47) bound."""
    import control

    ex = load("design_smc_ude_on_mjcf")
    out = ex.main(["--duration", "2.0", "--out", str(tmp_path)])
    A = np.array([[0.0, 1.0], [-2.0, -3.0]])  # msd.xml: stiffness 2, damping 3, mass 1
    K, _, _ = control.lqr(A, np.array([[0.0], [1.0]]), np.diag([400.0, 1.0]), 1.0)
    assert out["sliding_pole"] == pytest.approx(-K[0, 0] / K[0, 1], rel=1e-6)
    assert 0.8 * out["bound_e_tilde"] < out["ub_e_tilde"] < 1.1 * out["bound_e_tilde"]
    assert out["rms_e_tilde"] < 0.02 * out["rms_e"]
    assert (tmp_path / "sigma_and_e_tilde.png").stat().st_size > 10_000
    assert "sliding pole" in capsys.readouterr().out


def test_the_mismatched_study_shows_the_eid_winning_and_scaling():
    out = load("mismatched_eid_study").main(["--duration", "1.5"])
    c = out["controllers"]
    assert c["mm_flexible_joint_eid"] < 0.2 * c["mm_flexible_joint_smc"]
    assert c["mm_flexible_joint_eid"] < 0.02 * c["mm_flexible_joint_ude"]
    a = out["amplitudes"]
    assert a[0.02] / a[0.01] == pytest.approx(2.0, rel=0.05)  # linear in the disturbance
    assert a[0.01] == c["mm_flexible_joint_eid"]


def test_the_batched_sweep_runs_and_resumes(tmp_path, capsys):
    ex = load("batched_sweep")
    argv = ["--duration", "1.5", "--samples", "4", "--out", str(tmp_path / "s")]
    first = ex.main(argv)
    assert first["runs"] == first["ok"] == 4 and 1.0 <= first["worst_scale"] <= 2.5
    assert ex.main(argv) == first  # a second call finds every run done
