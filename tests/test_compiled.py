"""The compiled substeps (smc_mj.compiled) against the reference path: same experiment."""

import numpy as np
import pytest

from smc_mj import compiled
from smc_mj.runner import run_closed_loop
from smc_mj.scenario import build, load_scenario


def _both(monkeypatch, name, *over, integrator=None):
    out = []
    for mode in ("0", "1"):
        monkeypatch.setenv(compiled.ENV, mode)
        b = build(load_scenario(name, overrides=list(over))[0])
        if integrator is not None:
            b.plant.model.opt.integrator = integrator
        rec = run_closed_loop(b.plant, b.controller, **b.run_kwargs)
        out.append(rec.arrays())
    return out


def _agree(ref, fast, tol=1e-9):
    assert ref.keys() == fast.keys()
    for k in ref:
        scale = max(1.0, float(np.nanmax(np.abs(ref[k])))) if ref[k].size else 1.0
        np.testing.assert_allclose(fast[k], ref[k], rtol=0, atol=tol * scale, err_msg=k)


@pytest.mark.parametrize("name", ["mm_cartpole_eid", "ch3_pendulum_ude1_dist", "mm_flexible_joint_eid"])
def test_compiled_substeps_record_the_reference_runs_arrays(monkeypatch, name):
    """A body wrench at the pole's tip (its pose redone at every step), the pendulum's
    hinge torque and the flexible joint's arm torque: every recorded array within 1e-9 (of
    its scale) of the Python path's."""
    ref, fast = _both(monkeypatch, name, "duration=1.0", "metrics.window=[0.5,1.0]")
    _agree(ref, fast)
    assert np.abs(ref["dist_" + next(k[5:] for k in ref if k.startswith("dist_"))]).max() > 0


def test_compiled_substeps_redo_the_poses_where_the_integrator_leaves_them_stale(monkeypatch):
    """Under Euler the kernel calls mj_kinematics before each wrench write, as the
    reference path does: the runs agree."""
    import mujoco

    ref, fast = _both(
        monkeypatch,
        "mm_cartpole_eid",
        "duration=0.5",
        "metrics.window=[0.2,0.5]",
        integrator=mujoco.mjtIntegrator.mjINT_EULER,
    )
    _agree(ref, fast)


def test_when_the_compiled_substeps_are_taken(monkeypatch):
    """auto: a long run with a body wrench (longer while the kernel is not yet compiled on
    disk); not a short one, not joint torques only (the kernel's fixed cost exceeds their
    Python), not a plant with its own force law, not a run without force channels; 0
    never; a bad value is refused in one line. The cache is found where numba writes it."""
    from smc_mj.disturbances import DisturbanceSet
    from smc_mj.errors import ConfigError

    def case(name, samples):
        b = build(load_scenario(name)[0])
        d = DisturbanceSet(b.plant, list(b.run_kwargs["disturbances"]), rng=np.random.default_rng(0))
        return compiled.use_for(b.plant, d, samples)

    monkeypatch.delenv(compiled.ENV, raising=False)
    monkeypatch.setattr(compiled, "cached", lambda: True)
    assert case("mm_cartpole_eid", 6000) is True
    assert case("mm_cartpole_eid", 100) is False
    assert case("ch3_pendulum_ude1_dist", 100000) is False
    assert case("ch5_steering_dlc_case3_varying_speed", 100000) is False  # the tyres' own law
    assert case("ch6_ecp220_T10ms_order1", 100000) is False
    monkeypatch.setattr(compiled, "cached", lambda: False)  # a first run compiles: only long ones
    assert case("mm_cartpole_eid", 4000) is False and case("mm_cartpole_eid", 6000) is True
    monkeypatch.setenv(compiled.ENV, "1")
    assert case("ch3_pendulum_ude1_dist", 10) is True
    monkeypatch.setenv(compiled.ENV, "0")
    assert case("mm_cartpole_eid", 6000) is False
    monkeypatch.setenv(compiled.ENV, "fast")
    with pytest.raises(ConfigError, match="SMC_MJ_COMPILED='fast': valid values are 0, 1 and auto"):
        compiled.mode()


def test_the_kernel_cache_is_found_beside_the_module_or_under_numba_cache_dir(monkeypatch, tmp_path):
    monkeypatch.setattr(compiled, "__file__", str(tmp_path / "pkg" / "compiled.py"))
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    assert compiled.cached() is False
    (tmp_path / "pkg" / "__pycache__").mkdir(parents=True)
    (tmp_path / "pkg" / "__pycache__" / "_substeps.run_substeps-28.py311.nbi").write_bytes(b"")
    assert compiled.cached() is True
    (tmp_path / "pkg" / "__pycache__" / "_substeps.run_substeps-28.py311.nbi").unlink()
    elsewhere = tmp_path / "cache" / "smc_mj"
    elsewhere.mkdir(parents=True)
    (elsewhere / "_substeps.run_substeps-28.py311.nbi").write_bytes(b"")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cache"))
    assert compiled.cached() is True


def test_a_bad_environment_value_is_one_line_naming_the_variable(monkeypatch, capsys):
    from smc_mj.cli import main

    monkeypatch.setenv(compiled.ENV, "fast")
    assert main(["run", "ch2_ude2_sin"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "smc-mj: SMC_MJ_COMPILED='fast': valid values are 0, 1 and auto"
