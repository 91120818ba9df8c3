"""The compiled substeps (smc_mj.harness.compiled) against the reference path: same experiment."""

import numpy as np
import pytest

from smc_mj.harness import compiled, kernel_entry
from smc_mj.harness.runner import run_closed_loop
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


def _vehicle_both(monkeypatch, name, *over, edit=None, path="substeps"):
    """The reference run and the compiled one (``path``: the substeps kernel between
    samples, the compiled loop kept off; or the whole loop), each plant's law state after."""
    from smc_mj.harness import compiled_cover, compiled_loop

    out, periods = [], []
    if path == "substeps":
        step = compiled.CompiledSubsteps.step

        def counted(self, t0):
            periods.append(t0)
            step(self, t0)

        monkeypatch.setattr(compiled.CompiledSubsteps, "step", counted)
        monkeypatch.setattr(compiled_cover, "use_for", lambda *a, **k: False)
    else:
        run = compiled_loop.run

        def counted_run(*a, **k):
            periods.append(0.0)
            return run(*a, **k)

        monkeypatch.setattr(compiled_loop, "run", counted_run)
    for mode in ("0", "1"):
        monkeypatch.setenv(compiled.ENV, mode)
        b = build(load_scenario(name, overrides=["duration=3.0", "metrics.window=[0.0,3.0]", *over])[0])
        if edit is not None:
            edit(b.plant)
        rec = run_closed_loop(b.plant, b.controller, **b.run_kwargs)
        taken = len(rec.t) if path == "substeps" else 1
        assert len(periods) == (0 if mode == "0" else taken)  # the path asked for
        out.append((rec.arrays(), b.plant.steer_steps, b.plant.steer_rate_hits, b.plant.tyre_forces.copy()))
    return out


PATHS = pytest.mark.parametrize("path", ["substeps", "loop"])


@pytest.mark.parametrize(
    ("name", "over"),
    [
        ("ch5_steering_slc_case1_mu0p5", ()),  # linear tyres, a constant speed
        (
            "ch5_steering_dlc_case3_varying_speed",
            (),
        ),  # the speed profile (a signal) and a wind wrench (Euler: poses redone)
        ("ch5_steering_dlc_case4_do2", ("vehicle.tyre='magic_formula'",)),  # the saturating tyre curve
        ("ch5_steering_slc_case1_mu0p5", ("vehicle.command='steer'",)),  # u is the road-wheel angle itself
    ],
)
@PATHS
def test_the_vehicles_compiled_law_records_the_reference_runs_arrays(monkeypatch, name, over, path):
    """The vehicle's force law in the kernels (steering rate limit, tyre lag and curves,
    speed loop, then the channels), between samples or with the whole loop (its lateral
    state, derived sensors, the driver's angle in ctrl and in the input range): every
    recorded array within 1e-9 of its scale of the Python path's (the substeps agree to
    the bit here, the loop within 4.2e-11), and the law's own state after the run."""
    (ref, steps_r, hits_r, tyres_r), (fast, steps_f, hits_f, tyres_f) = _vehicle_both(
        monkeypatch, name, *over, path=path
    )
    _agree(ref, fast)
    assert steps_f == steps_r > 0 and hits_f == hits_r
    np.testing.assert_allclose(tyres_f, tyres_r, rtol=1e-9)
    assert np.abs(tyres_r).max() > 10.0  # the tyres carry the manoeuvre's side force


@PATHS
def test_the_vehicles_compiled_law_limits_the_steering_rate_as_the_reference(monkeypatch, path):
    """A road wheel held to 0.05 rad/s: the rate limit acts at most physics steps, in the
    kernel as in Python (same count of limited steps, same arrays)."""

    def slow(plant):
        plant.steer_rate_max = 0.05

    (ref, steps_r, hits_r, _), (fast, steps_f, hits_f, _) = _vehicle_both(
        monkeypatch, "ch5_steering_slc_case1_mu0p5", "vehicle.manoeuvre.start=0.2", edit=slow, path=path
    )
    _agree(ref, fast)
    assert hits_f == hits_r and hits_r > 0.3 * steps_r


@PATHS
def test_a_plain_speed_callable_is_evaluated_one_time_at_a_time(monkeypatch, path):
    """A user's ``t -> v_x`` that takes no arrays (not a Signal): the kernel's profile is
    built from the plant's own scalar speed and rate, and the runs agree."""
    import dataclasses

    def ramp(plant):
        plant.options = dataclasses.replace(plant.options, speed=lambda t: 40.0 + (2.0 * t if t > 1.0 else 0.0))

    (ref, *_), (fast, *_) = _vehicle_both(monkeypatch, "ch5_steering_slc_case1_mu0p5", edit=ramp, path=path)
    _agree(ref, fast)


def test_every_signal_gives_each_time_of_an_array_its_scalar_value():
    """The compiled substeps evaluate a control period's times at once: each signal's value
    at an array of times is its value at each time, to the bit (edges included)."""
    from smc_mj.harness.disturbances import SIGNALS, build_signal

    t = np.concatenate([np.linspace(0.0, 3.0, 301), [1.0, 1.5, 2.5]])
    specs = {
        "constant": {"value": 2.0},
        "step": {"time": 1.0, "after": 3.0, "before": -1.0},
        "pulse": {"start": 1.0, "width": 1.5, "amplitude": 4.0},
        "sine": {"amplitude": 2.0, "frequency": 3.0, "phase": 0.5, "bias": 1.0},
        "square": {"amplitude": 2.0, "frequency": 3.0, "bias": 0.5},
        "sawtooth": {"amplitude": 2.0, "period": 0.7},
        "chirp": {"f0": 0.5, "f1": 5.0, "duration": 2.0},
        "noise": {"rms": 0.3, "components": 16},
        "state": {"index": 1, "power": 2.0},
        "sum": {"terms": [{"type": "sine"}, {"type": "pulse", "start": 1.0}]},
        "product": {"terms": [{"type": "sine"}, {"type": "step", "time": 1.5}]},
    }
    assert set(specs) == set(SIGNALS)
    x = np.array([0.3, -0.7])
    for kind, fields in specs.items():
        sig = build_signal({"type": kind, **fields}).bind(np.random.default_rng(1))
        whole = np.broadcast_to(np.asarray(sig(t, x), dtype=float), t.shape)
        each = np.array([float(sig(float(ti), x)) for ti in t])
        np.testing.assert_array_equal(whole, each, err_msg=kind)
        assert kind in ("constant", "state") or np.ptp(each) > 0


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
    from smc_mj.errors import ConfigError
    from smc_mj.harness.disturbances import DisturbanceSet

    def case(name, samples, *over):
        b = build(load_scenario(name, overrides=list(over))[0])
        d = DisturbanceSet(b.plant, list(b.run_kwargs["disturbances"]), rng=np.random.default_rng(0))
        return compiled.use_for(b.plant, d, samples)

    monkeypatch.delenv(compiled.ENV, raising=False)
    monkeypatch.setattr(kernel_entry, "substeps_cached", lambda plant: True)
    assert case("mm_cartpole_eid", 6000) is True
    assert case("mm_cartpole_eid", 100) is False
    assert case("ch3_pendulum_ude1_dist", 100000) is False
    assert case("ch5_steering_dlc_case3_varying_speed", 6000) is True  # the tyres' compiled law
    assert case("ch5_steering_dlc_case3_varying_speed", 1000) is False
    assert case("ch5_steering_dlc_case3_varying_speed", 100000) is True
    assert case("ch4_abs_case1_nominal", 100000) is False  # the wheel law stays in Python
    assert case("ch5_steering_slc_case1_mu0p5", 100000) is True  # the law alone, no channels
    assert case("ch5_steering_slc_case1_mu0p5", 100000, "control_period=1e-3") is False  # 2 steps a period
    assert case("ch6_ecp220_T10ms_order1", 100000) is False
    monkeypatch.setattr(kernel_entry, "substeps_cached", lambda plant: False)  # a first run compiles: only long ones
    assert case("mm_cartpole_eid", 4000) is False and case("mm_cartpole_eid", 6000) is True
    monkeypatch.setenv(compiled.ENV, "1")
    assert case("ch3_pendulum_ude1_dist", 10) is True
    monkeypatch.setenv(compiled.ENV, "0")
    assert case("mm_cartpole_eid", 6000) is False
    monkeypatch.setenv(compiled.ENV, "fast")
    with pytest.raises(ConfigError, match="SMC_MJ_COMPILED='fast': valid values are 0, 1 and auto"):
        compiled.mode()


def _toy_law(tmp_path, monkeypatch, factor="2.0"):
    """A controller law in two user modules (the law calls a helper of the other)."""
    (tmp_path / "toy_helper.py").write_text(
        f"from smc_mj.kernels import kernel\n\n\n@kernel\ndef gain(x):\n    return {factor} * x\n"
    )
    (tmp_path / "toy_law.py").write_text(
        "from smc_mj.kernels import kernel\nfrom toy_helper import gain\n\n\n"
        "@kernel\ndef law(c, k, t, x, y, ref, xs):\n    return gain(1.0), 0.0, 0.0\n\n\n"
        "@kernel\ndef after(c, k, sigma, u, u_d, xs, y, ref):\n    pass\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    import importlib
    import sys

    for mod in ("toy_helper", "toy_law"):
        sys.modules.pop(mod, None)
    law = importlib.import_module("toy_law")
    from smc_mj.kernels import CompiledLaw

    return CompiledLaw(law.law, law.after, ())


def test_an_entry_point_is_keyed_by_every_source_its_kernels_reach(monkeypatch, tmp_path):
    """numba checks a cached function against its own file only: the compiled loop's entry
    module is named by the SHA-256 of every file its kernels reach, so an edit to a helper
    that a user's law calls (planted, in a module of its own) names another entry; the same
    sources name the same one; the generated text binds the hooks by name."""
    from smc_mj.plants.models import make_plant

    e = np.zeros(0)
    p = make_plant("cartpole", control_period=1e-2)
    pk = p.loop_kernel(p.view(None), None, times=e, samples=e, limits=None)
    law = _toy_law(tmp_path, monkeypatch)
    key, text = kernel_entry._loop_module(law, pk)
    assert key == kernel_entry._loop_module(law, pk)[0]
    assert (
        "from toy_law import law as LAW" in text
        and "from smc_mj.plants.mujoco_plant import never_ends as ENDED" in text
    )
    law2 = _toy_law(tmp_path, monkeypatch, factor="3.0")  # the helper edited, the law's file not
    assert kernel_entry._loop_module(law2, pk)[0] != key
    law3 = _toy_law(tmp_path, monkeypatch)  # back as it was: the first entry again
    assert kernel_entry._loop_module(law3, pk)[0] == key


def test_the_entry_cache_is_found_under_smc_mj_cache_or_numba_cache_dir(monkeypatch, tmp_path):
    from smc_mj.plants.models import make_plant

    monkeypatch.setenv("SMC_MJ_CACHE", str(tmp_path / "smc"))
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setattr(kernel_entry, "_loaded", {})  # none loaded in this process
    p = make_plant("vehicle", control_period=1e-2)
    pk = p.step_kernel(np.zeros(0))
    key = kernel_entry._substeps_module(pk)[0]
    assert kernel_entry.substeps_cached(pk) is False
    here = tmp_path / "smc" / "kernels" / "__pycache__"
    here.mkdir(parents=True)
    (here / f"{key}.substeps-30.py311.nbi").write_bytes(b"")
    assert kernel_entry.substeps_cached(pk) is True
    (here / f"{key}.substeps-30.py311.nbi").unlink()
    elsewhere = tmp_path / "numba" / "kernels"
    elsewhere.mkdir(parents=True)
    (elsewhere / f"{key}.substeps-30.py311.nbi").write_bytes(b"")
    assert kernel_entry.substeps_cached(pk) is False
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "numba"))
    assert kernel_entry.substeps_cached(pk) is True


def test_a_bad_environment_value_is_one_line_naming_the_variable(monkeypatch, capsys):
    from smc_mj.cli import main

    monkeypatch.setenv(compiled.ENV, "fast")
    assert main(["run", "ch2_ude2_sin"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "smc-mj: SMC_MJ_COMPILED='fast': valid values are 0, 1 and auto"


def test_a_compiled_run_pays_only_for_what_it_uses():
    """Whether the compiled loop covers a run asks whether its controller is one of the
    baselines without importing them: a sliding-mode run whose design needs no
    python-control (ch. 2's UDE) runs on the loop in a fresh process without importing
    python-control or matplotlib (0.8 s of its first run); a baseline's run, whose module
    is loaded, is still recognised (the loop takes it)."""
    import subprocess
    import sys

    code = (
        "import os, sys\n"
        "os.environ['SMC_MJ_COMPILED'] = '1'\n"
        "from smc_mj.harness import compiled_cover\n"
        "from smc_mj.harness.runner import run_closed_loop\n"
        "from smc_mj.scenario import build, load_scenario\n"
        "short = ['duration=1e-2', 'metrics.window=[0.0,1e-2]']\n"
        "b = build(load_scenario('ch2_ude2_sin', overrides=short)[0])\n"
        "assert compiled_cover.path_for(b)[0] == 'loop'\n"
        "rec = run_closed_loop(b.plant, b.controller, **b.run_kwargs)\n"
        "assert len(rec.t) >= 5 and rec.t[-1] > 0\n"
        "print(sorted(m for m in ('control', 'matplotlib', 'smc_mj.control.controllers.adrc') if m in sys.modules))\n"
        "b = build(load_scenario('baseline_mm_cartpole_lqr', overrides=short)[0])\n"
        "print(compiled_cover.path_for(b))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    lines = out.stdout.strip().splitlines()
    assert lines[-2] == "[]" and lines[-1] == "('loop', None)", out.stdout


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # ctypes' "Exception ignored"
def test_a_ctrl_c_while_a_kernel_loads_is_raised_once_it_has_loaded(monkeypatch):
    """numba loads a cached kernel at its first call through llvmlite's ctypes callbacks,
    and ctypes swallows an exception raised in a callback: a Ctrl-C landing there was
    lost and the run went on. ``first_call`` holds SIGINT over that first call and raises
    it afterwards; later calls are not held."""
    import ctypes
    import os
    import signal

    from smc_mj.harness import compiled

    reached = []

    @ctypes.CFUNCTYPE(None)
    def callback():  # as llvmlite's object-cache notification while a kernel loads
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(10_000):  # the Python-level handler runs in here
            pass
        reached.append(1)

    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        monkeypatch.setattr(compiled, "_LOADED", set())
        callback()  # unheld: the KeyboardInterrupt is raised inside and swallowed by ctypes
        assert reached == []
        with pytest.raises(KeyboardInterrupt):
            with compiled.first_call("kernel"):
                callback()
                assert reached == [1]  # the body ran to its end
        assert "kernel" in compiled._LOADED
        with compiled.first_call("kernel"):  # loaded: not held, lost again inside ctypes
            callback()
        assert reached == [1]
    finally:
        signal.signal(signal.SIGINT, previous)


def test_a_cache_that_cannot_be_written_compiles_in_memory_with_the_same_numbers(monkeypatch, tmp_path):
    """Where smc_mj's cache cannot hold the entry modules (here its place is under a file),
    the entry is compiled in memory each process, nothing is written, and the compiled run
    still records the reference run's arrays."""
    blocker = tmp_path / "not_a_dir"
    blocker.write_text("")
    monkeypatch.setattr(kernel_entry, "directory", lambda: blocker / "kernels")
    monkeypatch.setattr(kernel_entry, "_loaded", {})
    ref, fast = _both(monkeypatch, "ch3_pendulum_ude1_dist_state_feedback", "duration=0.3", "metrics.window=[0.1,0.3]")
    _agree(ref, fast)
    assert kernel_entry._loaded and blocker.read_text() == ""  # compiled, and nothing written
