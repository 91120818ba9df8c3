"""Disturbance channels reach exactly their channel; errors are one line; reruns are bit-identical."""

import hashlib
import subprocess
import sys
import textwrap

import mujoco
import numpy as np
import pytest

from smc_mj.control.controllers.openloop import OpenLoop
from smc_mj.errors import ConfigError, ModelError, PlantDiverged
from smc_mj.harness.disturbances import (
    BodyWrench,
    Corruptor,
    JointForce,
    Matched,
    SensorCorruption,
    build_signal,
)
from smc_mj.harness.runner import run_closed_loop
from smc_mj.plants.models import MSD, CartPole, FlexibleJoint
from smc_mj.plants.mujoco_plant import MujocoPlant


def _one_sample(plant, channels, u=0.3, x0=None, view=None):
    """Apply u and the channels at t = 0 and return the forward-computed data."""
    from smc_mj.harness.disturbances import DisturbanceSet

    v = plant.view(view)
    plant.reset_view(np.zeros(len(v.names)) if x0 is None else x0, view)
    dist = DisturbanceSet(plant, channels, rng=np.random.default_rng(0))
    dist.set_state(v.state(plant.data).reshape(1, -1))
    dist.write_control(plant.data, 0.0, [u])
    dist.apply_forces(plant.data)
    mujoco.mj_forward(plant.model, plant.data)
    return plant.data


def test_matched_channel_adds_to_the_actuator_input_only():
    p = MSD(control_period=1e-3)
    d = _one_sample(p, [Matched("force", build_signal(0.25))])
    assert d.ctrl[0] == pytest.approx(0.55)
    assert d.actuator_force[0] == pytest.approx(0.55)  # gear 1
    assert not d.qfrc_applied.any() and not d.xfrc_applied.any()


def test_pole_tip_force_is_mismatched_and_leaves_the_actuator_untouched():
    p = CartPole(control_period=1e-3)
    x0 = [0.0, 0.3, 0.0, 0.0]
    base = _one_sample(p, [], x0=x0, view="cartpole")
    qacc0, act0 = base.qacc.copy(), base.actuator_force.copy()
    f = np.array([2.0, 0.0, 0.0])
    d = _one_sample(
        p, [BodyWrench("pole", build_signal(1.0), force=tuple(f), point=(0, 0, 1.0))], x0=x0, view="cartpole"
    )
    np.testing.assert_array_equal(d.actuator_force, act0)
    assert d.ctrl[0] == 0.3
    # the generalised force equals J_tip^T f: the force acts at the tip and nowhere else
    jacp = np.zeros((3, p.model.nv))
    mujoco.mj_jacSite(p.model, d, jacp, None, p.site_id("tip"))
    M = np.zeros((p.model.nv, p.model.nv))
    mujoco.mj_fullM(p.model, d, M)
    np.testing.assert_allclose(d.qacc - qacc0, np.linalg.solve(M, jacp.T @ f), rtol=1e-9, atol=1e-12)


def test_a_body_wrench_follows_the_body_at_its_current_pose_after_a_step():
    """The wrench written for the next physics step uses the new state's pose: its torque
    about the pole's centre of mass is r x f with r from a fresh mj_kinematics at the same
    qpos (1e-12). With the Euler integrator MjData's poses after mj_step are the step's
    start (stale by the pole's rotation over the step, 4e-4 m at the tip here); MuJoCo
    4.0's RK4 leaves them current to 1e-11, so this is checked under Euler."""
    from smc_mj.harness.disturbances import DisturbanceSet

    p = CartPole(control_period=1e-3)
    p.model.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    p.reset_view([0.0, 0.3, 0.0, 4.0], "cartpole")  # the pole turning at 4 rad/s
    f = np.array([2.0, 0.0, 0.0])
    dist = DisturbanceSet(
        p, [BodyWrench("pole", build_signal(1.0), force=tuple(f), point=(0, 0, 1.0))], rng=np.random.default_rng(0)
    )
    mujoco.mj_forward(p.model, p.data)
    mujoco.mj_step(p.model, p.data)
    bid = p.body_id("pole")
    tip = lambda d: d.xpos[bid] + d.xmat[bid].reshape(3, 3) @ [0, 0, 1.0]  # noqa: E731
    stale = tip(p.data).copy()
    dist.apply_forces(p.data)
    fresh = mujoco.MjData(p.model)
    fresh.qpos[:], fresh.qvel[:] = p.data.qpos, p.data.qvel
    mujoco.mj_kinematics(p.model, fresh)
    r = tip(fresh) - fresh.xipos[bid]
    np.testing.assert_allclose(p.data.xfrc_applied[bid, 3:], np.cross(r, f), rtol=0, atol=1e-12)
    np.testing.assert_allclose(p.data.xfrc_applied[bid, :3], f, rtol=0, atol=0)
    assert np.abs(stale - tip(fresh)).max() > 1e-4  # what the fix changes
    # RK4 (the shipped models' integrator) leaves the new state's poses, so nothing is
    # redone there: the channel relies on this
    p2 = CartPole(control_period=1e-3)
    assert p2.model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    p2.reset_view([0.0, 0.3, 0.0, 4.0], "cartpole")
    mujoco.mj_forward(p2.model, p2.data)
    mujoco.mj_step(p2.model, p2.data)
    fresh = mujoco.MjData(p2.model)
    fresh.qpos[:] = p2.data.qpos
    mujoco.mj_kinematics(p2.model, fresh)
    np.testing.assert_allclose(tip(p2.data), tip(fresh), rtol=0, atol=1e-10)
    assert not DisturbanceSet(p2, [BodyWrench("pole", build_signal(1.0))], rng=np.random.default_rng(0)).stale_poses


def test_joint_torque_on_the_flexible_arm_reaches_only_that_dof():
    p = FlexibleJoint(control_period=1e-3)
    d = _one_sample(p, [JointForce("alpha", build_signal(0.05))])
    dof = p.dof_of("alpha")
    expected = np.zeros(p.model.nv)
    expected[dof] = 0.05
    np.testing.assert_array_equal(d.qfrc_applied, expected)
    assert d.ctrl[0] == 0.3 and not d.xfrc_applied.any()


def test_sensor_bias_leaves_the_true_state_untouched():
    u = OpenLoop(lambda t: np.sin(t))
    clean = run_closed_loop(MSD(control_period=1e-3), u, duration=0.5, x0=[1.0, 0.0], sensors=["x_pos", "x_vel"])
    biased = run_closed_loop(
        MSD(control_period=1e-3),
        u,
        duration=0.5,
        x0=[1.0, 0.0],
        sensors=["x_pos", "x_vel"],
        corruptions=[SensorCorruption(("x_pos",), bias=0.1)],
    )
    np.testing.assert_array_equal(clean.x, biased.x)
    np.testing.assert_allclose(biased.y[:, 0] - clean.y[:, 0], 0.1, atol=1e-12)
    np.testing.assert_array_equal(biased.y[:, 1], clean.y[:, 1])


def test_measurement_delay_noise_and_quantisation():
    idx = {"a": np.array([0]), "b": np.array([1])}
    c = Corruptor(
        idx.__getitem__,
        [SensorCorruption(("a",), delay=2), SensorCorruption(("b",), quantum=0.5)],
        rng=np.random.default_rng(0),
    )
    out = [c(np.array([float(k), 0.26 + k])) for k in range(5)]
    np.testing.assert_array_equal([o[0] for o in out], [0, 0, 0, 1, 2])
    np.testing.assert_array_equal([o[1] for o in out], [0.5, 1.5, 2.5, 3.5, 4.5])
    n = Corruptor(idx.__getitem__, [SensorCorruption(("a",), noise_std=0.1)], rng=np.random.default_rng(1))
    samples = np.array([n(np.zeros(2))[0] for _ in range(4000)])
    assert samples.std() == pytest.approx(0.1, rel=0.05)


def test_state_dependent_signal_384():
    sig = build_signal(
        {
            "type": "sum",
            "terms": [
                {
                    "type": "product",
                    "terms": [{"type": "state", "index": 0, "power": 2}, {"type": "sine", "frequency": 1.0}],
                },
                {
                    "type": "product",
                    "terms": [{"type": "state", "index": 1}, {"type": "sine", "frequency": 1.0, "phase": np.pi / 2}],
                },
                {"type": "constant", "value": 1.0},
            ],
        }
    )
    x = np.array([[0.5, -2.0]])
    t = 0.7
    assert sig(t, x)[0] == pytest.approx(0.25 * np.sin(t) - 2.0 * np.cos(t) + 1.0)


@pytest.mark.parametrize(
    "spec, match",
    [
        ({"type": "sinus"}, "unknown signal 'sinus'; valid: constant, step"),
        ({"type": "sine", "amplitud": 1.0}, "sig.amplitud: unknown field of signal 'sine'; valid: amplitude"),
        ({"type": "sine", "amplitude": "1"}, "sig.amplitude: must be a number"),
        ({"type": "sum", "terms": []}, "sig.terms: a non-empty list"),
    ],
)
def test_signal_specs_are_strict(spec, match):
    with pytest.raises(ConfigError, match=match):
        build_signal(spec, where="sig")


def test_noise_is_band_limited_and_seeded():
    spec = {"type": "noise", "rms": 0.5, "f_low": 1.0, "f_high": 20.0}
    a = build_signal(spec).bind(np.random.default_rng(3))
    b = build_signal(spec).bind(np.random.default_rng(3))
    ts = np.linspace(0, 50, 20001)
    va = np.array([a(t) for t in ts])
    assert np.array_equal(va, [b(t) for t in ts])
    assert va.std() == pytest.approx(0.5, rel=0.15)
    spectrum = np.abs(np.fft.rfft(va))
    w = 2 * np.pi * np.fft.rfftfreq(ts.size, ts[1] - ts[0])
    assert spectrum[w > 25.0].max() < 0.05 * spectrum.max()


# ------------------------------------------------------------------ errors


def test_unstable_gain_raises_plant_diverged_with_time_and_joint():
    class PositiveFeedback:
        telemetry = None

        def reset(self, *a, **k):
            pass

        def update(self, t, y, ref=None):
            return np.array([1e6 * y[0, 0]])

    plant = MSD(control_period=1e-3)
    plant.lift_limits()  # ideal actuator: within msd.xml's +-100 N it would only run away
    with pytest.raises(PlantDiverged) as info:
        run_closed_loop(plant, PositiveFeedback(), duration=5.0, x0=[1.0, 0.0])
    err = info.value
    assert err.joint == "x" and 0 < err.time < 5.0
    assert "diverged at t = " in str(err) and "'x'" in str(err) and "\n" not in str(err)


def test_control_period_must_be_a_multiple_of_the_timestep():
    with pytest.raises(ConfigError, match=r"not a whole multiple of the MJCF timestep 0.0001 s") as e:
        MSD(control_period=2.5e-4)
    assert "\n" not in str(e.value)


def test_malformed_mjcf_is_one_line(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body><joint type='slide'/></body></worldbdy></mujoco>")
    with pytest.raises(ModelError, match="bad.xml: malformed MJCF") as e:
        MujocoPlant(bad, control_period=2e-3)
    assert "\n" not in str(e.value)


def test_unknown_names_list_the_valid_ones():
    p = CartPole(control_period=1e-3)
    with pytest.raises(ModelError, match="unknown joint 'hinj'; valid joints: slider, hinge"):
        p.joint_id("hinj")
    with pytest.raises(ModelError, match="unknown sensor 'angle'; valid sensors: cart_pos"):
        p.sensor_slice("angle")
    with pytest.raises(ModelError, match="valid models: abs_rig, cartpole, ecp220, flexible_joint, msd, vehicle"):
        MujocoPlant("segway", control_period=1e-3)


# ------------------------------------------------------------------ determinism

RUN = textwrap.dedent("""
    import hashlib, numpy as np
    from smc_mj.control.controllers.laws import boundary_layer_smc
    from smc_mj.harness.disturbances import JointForce, SensorCorruption, build_signal
    from smc_mj.control.estimators.ude import UDEParams
    from smc_mj.plants.models import MSD
    from smc_mj.harness.runner import run_closed_loop
    p = MSD(control_period=1e-3)
    v = p.view()
    c = boundary_layer_smc([4.0, 1.0], v.A, v.B[:, 0], k=5.0, rho=20.0, eps=0.02,
                           period=1e-3, ude=UDEParams(1e-2, 2), alpha=10.0)
    rec = run_closed_loop(p, c, duration=1.0, x0=[1.0, 0.0], seed=7,
        disturbances=[JointForce("x", build_signal({"type": "noise", "rms": 0.5}), label="n")],
        corruptions=[SensorCorruption(("x1",), noise_std=1e-3)])
    h = hashlib.sha256()
    for k, a in sorted(rec.arrays().items()):
        h.update(k.encode()); h.update(np.ascontiguousarray(a).tobytes())
    print(h.hexdigest())
""")


def test_same_scenario_and_seed_is_bit_identical_in_process_and_in_a_fresh_process():
    ns = {}
    outs = []
    for _ in range(2):
        import contextlib
        import io

        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            exec(RUN, ns)
        outs.append(buf.getvalue().strip())
    fresh = subprocess.run([sys.executable, "-c", RUN], capture_output=True, text=True, check=True)
    assert outs[0] == outs[1] == fresh.stdout.strip()
    # and another seed gives another trajectory
    other = subprocess.run(
        [sys.executable, "-c", RUN.replace("seed=7", "seed=8")], capture_output=True, text=True, check=True
    )
    assert other.stdout.strip() != outs[0]
    assert len(outs[0]) == len(hashlib.sha256().hexdigest())


def test_gravity_tilt_and_actuator_gain_perturbations():
    from smc_mj.plants.perturb import Perturbation, apply_perturbations

    p = MSD(control_period=1e-3)
    apply_perturbations(
        p.model, [Perturbation("gravity_angle", "y", value=0.2), Perturbation("joint_stiffness", "x", value=0.0)]
    )
    p.reset()
    # a 0.2 rad road gradient: the slide axis now carries g sin(0.2)
    assert abs(p.data.qacc[0]) == pytest.approx(9.81 * np.sin(0.2), rel=1e-9)
    q = CartPole(control_period=1e-3)
    apply_perturbations(q.model, [Perturbation("actuator_gear", "force", scale=2.0)])
    q.reset()
    q.data.ctrl[0] = 1.0
    mujoco.mj_forward(q.model, q.data)
    assert q.data.qfrc_actuator[q.dof_of("slider")] == pytest.approx(2.0)  # gear x ctrl
    with pytest.raises(ConfigError, match="target: unknown 'mass'; valid: body_mass"):
        Perturbation("mass", "pole", scale=1.5)
    with pytest.raises(ModelError, match="unknown body 'rod'; valid bodies: world, cart, pole"):
        apply_perturbations(q.model, [Perturbation("body_mass", "rod", scale=1.5)])


def test_cli_check_models_passes():
    from smc_mj.cli import main

    assert main(["check-models"]) == 0


def test_sensor_measurements_are_current_not_one_physics_step_old():
    """MuJoCo's sensordata after mj_step describes the state at the step's start; the
    runner recomputes it, so with no corruption the measurement is the true state."""
    rec = run_closed_loop(
        MSD(control_period=1e-4),
        OpenLoop(lambda t: np.sin(20 * t)),
        duration=0.05,
        x0=[1.0, 0.0],
        sensors=["x_pos", "x_vel"],
    )
    np.testing.assert_array_equal(rec.y, rec.x)
