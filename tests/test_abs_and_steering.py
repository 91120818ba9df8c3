"""Chapters 4-5 in physics: the ABS rig and the single-track vehicle (issue 5)."""

import json
import math

import mujoco  # noqa: E402, I001
import numpy as np
import pytest

import smc_mj  # noqa: F401  (chooses MUJOCO_GL before mujoco is imported)
from smc_mj.errors import ConfigError
from smc_mj.harness.runner import run_closed_loop
from smc_mj.plants import analytic
from smc_mj.plants.abs_rig import ABSOptions, ABSRigPlant
from smc_mj.plants.crosscheck import abs_comparison, abs_open_loop
from smc_mj.plants.friction import Burckhardt, Inteco, MagicFormula, make_friction
from smc_mj.plants.linearize import linearize
from smc_mj.plants.vehicle import Manoeuvre, VehicleOptions, VehiclePlant
from smc_mj.scenario import build, list_scenarios, load_scenario, run_metrics

# ------------------------------------------------------------------ friction models


@pytest.mark.parametrize("lam", [0.0, 0.01, 0.05, 0.1, 0.2, 0.35, 0.6, 1.0])
def test_friction_models_match_their_formulas(lam):
    a, p, w1, w2, w3, w4 = 2.5e-4, 2.099, -0.042, 0.29e-9, 0.035, 0.406
    inteco = w4 * lam**p / (a + lam**p) + w3 * lam**3 + w2 * lam**2 + w1 * lam  # (4.86)
    B, C, D, E = 10.38, 1.65, 0.5, 0.65663
    magic = D * math.sin(C * math.atan(B * lam - E * (B * lam - math.atan(B * lam))))  # (4.87)
    burck = 0.4004 * (1 - math.exp(-33.708 * lam)) - 0.1204 * lam  # (4.88)
    for model, ref in ((Inteco(), inteco), (MagicFormula(), magic), (Burckhardt(), burck)):
        assert float(model(lam)) == pytest.approx(ref, rel=1e-12, abs=1e-15)
        for scale in (0.75, 1.25):  # the +-25 % coefficient scale of case 4
            assert float(type(model)(scale=scale)(lam)) == pytest.approx(scale * ref, rel=1e-12, abs=1e-15)
        assert float(model(-lam)) == pytest.approx(-ref, abs=1e-15)  # odd in the slip


def test_friction_curves_have_their_peaks_where_the_literature_puts_them():
    lam = np.linspace(0, 1, 10001)
    assert lam[np.argmax(MagicFormula()(lam))] == pytest.approx(0.19, abs=0.01)
    assert np.max(MagicFormula()(lam)) == pytest.approx(0.5, rel=1e-6)
    assert lam[np.argmax(Burckhardt()(lam))] == pytest.approx(math.log(0.4004 * 33.708 / 0.1204) / 33.708, abs=1e-3)


def test_unknown_friction_model_lists_the_valid_ones():
    with pytest.raises(ConfigError, match="valid: inteco, magic_formula, burckhardt"):
        make_friction("coulomb")


# ------------------------------------------------------------------ ABS rig physics


def test_abs_rig_matches_the_analytic_wheel_and_slip_dynamics_open_loop():
    mj, traj, slip_mj, slip_ref = abs_comparison(0.8)
    assert np.max(np.abs(mj[:, 2] - traj[:, 2])) < 1e-6  # brake actuator (4.73)
    assert np.max(np.abs(mj[:, :2] - traj[:, :2])) < 0.05  # rad/s, of 90-180
    assert slip_ref.max() > 0.25
    assert np.max(np.abs(slip_mj - slip_ref)) < 5e-4


def test_abs_lever_balance_differs_from_464_by_exactly_mu_fn_r1():
    """MuJoCo's lever carries the tangential force through the axle: the residual of
    (4.64) is -mu F_n r_1 (the thesis counts it twice)."""
    plant = ABSRigPlant(control_period=1e-3)
    a = plant.analytic
    phi = math.radians(a.phi_deg)
    abs_open_loop(plant, lambda t: 0.7, 0.3)
    d = plant.data
    plant.force_callback()(d)
    mujoco.mj_forward(plant.model, d)
    z1, _ = plant.speeds(d)
    lam = plant.view().state(d)[0]
    mu, fn, tb = float(Inteco()(lam)), plant.contact_normal_force(d), d.act[plant.act_adr]
    residual = fn * a.L * (math.sin(phi) - mu * math.cos(phi)) - (a.Mg + tb + a.M10 + a.q1 * z1)
    assert residual == pytest.approx(-mu * fn * a.r1, rel=2e-3)
    thesis_fn = float(a.normal_force(z1, 1e3, tb, mu))  # (4.64), S = +1 (braking)
    rigid_fn = float(analytic.ABSRig(tangential_arm_offset=a.r1).normal_force(z1, 1e3, tb, mu))
    assert fn == pytest.approx(rigid_fn, rel=2e-3) and thesis_fn > 1.1 * fn
    static = ABSRigPlant(control_period=1e-3)
    static.reset_view([0.0, 0.0])
    assert static.contact_normal_force(static.data) == pytest.approx(
        (a.Mg + a.M10 + a.q1 * static.speeds(static.data)[0]) / (a.L * math.sin(phi)), rel=2e-3
    )


def test_abs_normal_force_is_steady_step_to_step():
    plant = ABSRigPlant(control_period=1e-4)
    fn = abs_open_loop(plant, lambda t: 0.7, 0.3)[:, 3]
    assert np.std(np.diff(fn[1000:])) < 0.01  # N; cylinder-cylinder contact swings ~20 N


def test_abs_brake_map_has_the_dead_zone_of_474():
    plant = ABSRigPlant(control_period=1e-3)
    np.testing.assert_allclose(
        plant.ctrl_of([0.0, 0.41, 0.415, 0.7, 1.0], time=0.0), [0, 0, 15.264 * 0.415 - 6.21, 15.264 * 0.7 - 6.21, 9.054]
    )


def _rig_after(steps: int, **options) -> ABSRigPlant:
    """The rig rolling freely (brake off) for ``steps`` control periods of 1 ms."""
    p = ABSRigPlant(control_period=1e-3, options=ABSOptions(**options))
    p.reset_view(np.zeros(len(p.view(None).names)))
    p.w_road0 = float(p.data.qvel[p.dof_road])
    for _ in range(steps):
        p.set_control([0.0])
        p.step(p.force_callback())
    return p


def test_abs_grade_and_mass_act_on_the_rig_as_on_a_vehicle():
    """Effects, not the mapping's formula: an uphill grade decelerates the vehicle (the
    road wheel's rim) by g sin(theta) on top of the rig's bearing losses (the car
    wheel barely couples in 5 ms at zero slip), and the wheel load - MuJoCo's contact
    normal force - scales with (1 + dm) cos(theta)."""

    def rim_decel(p):
        return (p.w_road0 - float(p.data.qvel[p.dof_road])) / p.data.time * p.r2

    flat, uphill = _rig_after(5), _rig_after(5, grade_deg=30.0)
    assert rim_decel(uphill) - rim_decel(flat) == pytest.approx(9.81 * 0.5, rel=0.01)
    base = _rig_after(20)
    f0 = base.contact_normal_force(base.data)
    p = _rig_after(20, mass_change=0.3, grade_deg=30.0)
    assert p.contact_normal_force(p.data) / f0 == pytest.approx(1.3 * math.cos(math.radians(30)), rel=0.01)
    with pytest.raises(ConfigError, match="mass_change"):
        ABSOptions(mass_change=-0.95)


# ------------------------------------------------------------------ vehicle physics


@pytest.mark.parametrize("mu", [1.0, 0.5, 0.3])
def test_vehicle_linearisation_is_576_at_40_m_s(mu):
    p = VehiclePlant(control_period=2e-3, options=VehicleOptions(mu=mu))
    A, B = linearize(p, p.view())
    At, Bt, _, _ = analytic.Bicycle().matrices(40.0, mu)
    np.testing.assert_allclose(A, At, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(B[:, 0], Bt, rtol=1e-8)


def test_vehicle_speed_loop_follows_the_profile_and_tyres_lag():
    from smc_mj.harness.disturbances import Sine

    prof = Sine(bias=50.0, amplitude=40.0, frequency=2 * np.pi * 0.05)
    p = VehiclePlant(control_period=2e-3, options=VehicleOptions(speed=prof, manoeuvre=Manoeuvre("slc")))
    p.reset_view([0.0, 0.0])
    write = p.force_callback()
    errs = []
    for _ in range(2500):
        p.set_control([0.0])
        p.step(write)
        vx = p.view().body_velocity(p.data)[0]
        errs.append(vx - prof(p.time))
    assert np.max(np.abs(errs)) < 0.05  # m/s, of 10-90
    # the tyre force lags its steady value with time constant a/v_x
    q = VehiclePlant(control_period=5e-4, options=VehicleOptions(manoeuvre=Manoeuvre("none")))
    q.reset_view([0.0, 0.0])
    q.data.ctrl[q.steer_id] = 0.01
    w = q.force_callback()
    tau = 0.75 / 40.0
    for _ in range(int(round(tau / 5e-4))):
        w(q.data)
        mujoco.mj_step(q.model, q.data)
    assert q.tyre_forces[0] / (40000 * 0.01) == pytest.approx(1 - math.exp(-1), abs=0.03)


def test_manoeuvres_are_the_documented_sines():
    slc, dlc = Manoeuvre("slc"), Manoeuvre("dlc")
    assert float(slc(1.75)) == pytest.approx(0.02)  # quarter period after the 1 s start
    assert float(slc(5.0)) == 0.0 and float(slc(0.5)) == 0.0
    assert float(dlc(5.0 + 0.75)) == pytest.approx(-0.02)  # the return sine after the 1 s hold
    with pytest.raises(ConfigError, match="valid: slc, dlc, none"):
        Manoeuvre("moose")


def test_the_smooth_manoeuvre_has_the_same_peak_and_eases_in_and_out():
    """``shape = "smooth"``: sin(2 pi s) sin^2(pi s) scaled to the peak A (at s = 1/3), its
    angle, rate and acceleration zero at both ends of each sine (the plain sine's rate
    jumps there by 2 pi A / T)."""
    smooth, plain = Manoeuvre("slc", shape="smooth"), Manoeuvre("slc")
    t = np.linspace(0.0, 5.0, 500_001)
    assert np.max(np.abs(smooth(t))) == pytest.approx(0.02, rel=1e-6)
    assert float(smooth(1.0 + 3.0 / 3)) == pytest.approx(0.02, rel=1e-9)
    h = 1e-4
    for t0 in (1.0, 4.0):  # the ends of the sine
        for m, rate in ((smooth, 0.0), (plain, 2 * np.pi * 0.02 / 3.0)):
            right = (float(m(t0 + h)) - float(m(t0))) / h if t0 == 1.0 else (float(m(t0)) - float(m(t0 - h))) / h
            assert abs(right) == pytest.approx(rate, abs=1e-5)
        acc = (float(smooth(t0 + h)) - 2 * float(smooth(t0)) + float(smooth(t0 - h))) / h**2
        assert abs(acc) < 1e-3
    with pytest.raises(ConfigError, match="shape: unknown 'square'; valid: sine, smooth"):
        Manoeuvre("slc", shape="square")


# ------------------------------------------------------------------ closed loop (scenarios)

_RUNS = {}


def _run(name):
    if name not in _RUNS:
        spec, path = load_scenario(name)
        built = build(spec, where=str(path))
        rec = run_closed_loop(built.plant, built.controller, **built.run_kwargs)
        _RUNS[name] = (built, rec, run_metrics(built, rec))
    return _RUNS[name]


ABS_CASES = [n for n, _ in list_scenarios() if n.startswith("ch4_abs_case") and "grade" not in n]
STEERING = [n for n, _ in list_scenarios() if n.startswith("ch5_steering_")]


def test_every_abs_and_steering_case_has_a_scenario():
    assert len(ABS_CASES) == 1 + 6 + 4 and len(STEERING) == 14 + 4  # and +-25 % (Fig. 5.5)
    assert sum("grade" in n for n, _ in list_scenarios()) == 5


@pytest.mark.parametrize("name", ABS_CASES)
def test_abs_holds_the_slip_near_its_set_point_after_the_transient(name):
    built, rec, m = _run(name)
    after = rec.t >= 0.8
    assert after.sum() > 300  # the run lasts beyond the transient
    assert np.max(np.abs(rec.x[after, 0] - 0.2)) < 0.025  # the stated bound
    assert m["stopping_time"] < 2.5 and 10.0 < m["stopping_distance"] < 22.0
    assert rec.t[-1] < built.spec.duration - 1.0  # ended at the stop speed, not the clock
    z1 = built.plant.speeds(built.plant.data)[0]
    assert built.plant.r1 * z1 < 0.5


@pytest.mark.parametrize("name", STEERING)
def test_steering_keeps_the_yaw_rate_error_bounded(name):
    """Fig. 5.4a: the yaw-rate tracking error "to the scale of 0.01" rad/s (ours peaks at
    0.0144, RMS at most 0.0062 over the cases); the side slip stays below 0.16 rad."""
    built, rec, m = _run(name)
    assert m["ub_tracking"] < 0.02  # rad/s, whole run: within twice the figure's scale
    assert m["rms_tracking"] < 0.007
    assert abs(rec.x[:, 0]).max() < 0.16


@pytest.mark.parametrize("man", ["dlc", "slc"])
def test_second_order_do_lowers_the_yaw_rate_error_in_case_3(man):
    first = _run(f"ch5_steering_{man}_case3_varying_speed")[2]
    second = _run(f"ch5_steering_{man}_case4_do2")[2]
    assert second["rms_tracking"] < 0.75 * first["rms_tracking"]
    assert second["ub_tracking"] < first["ub_tracking"]


def test_plant_options_are_checked():
    with pytest.raises(ConfigError, match="abs: only for model 'abs_rig'"):
        build(load_scenario("ch5_steering_dlc_case1_mu0p5", overrides=["abs.grade_deg=10.0"])[0])
    with pytest.raises(ConfigError, match="friction"):
        load_scenario("ch4_abs_case1_nominal", overrides=["abs.friction=coulomb"])


def test_report_puts_tables_43_and_52_beside_the_thesis(tmp_path):
    from smc_mj.cli import main

    for name in ("ch4_abs_case2_mass_p20", "ch5_steering_dlc_case1_mu0p5"):
        assert main(["run", name, "--out", str(tmp_path / name)]) == 0
    m = json.loads((tmp_path / "ch4_abs_case2_mass_p20" / "metrics.json").read_text())
    assert m["thesis"]["columns"]["slip_error"] == "rms_x1_error"
    out = tmp_path / "report.html"
    assert (
        main(
            [
                "report",
                str(tmp_path / "ch4_abs_case2_mass_p20"),
                str(tmp_path / "ch5_steering_dlc_case1_mu0p5"),
                "--out",
                str(out),
            ]
        )
        == 0
    )
    html = out.read_text()
    for thesis_number in (
        "0.7296",
        "0.1115",
        "0.0016",
        "0.0455",  # Table 4.3, +20 %
        "0.00937",
        "0.00066",
        "0.3821",
    ):  # Table 5.2, mu = 0.5 (x 1e-3 cols)
        assert thesis_number in html


def _frame(path, index: int) -> np.ndarray:
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    w, h = next(reader)["size"]
    for i, raw in enumerate(reader):
        if i == index:
            return np.frombuffer(raw, dtype=np.uint8).reshape(h, w, 3)
    raise AssertionError(f"{path} has fewer than {index + 1} frames")


def test_videos_of_the_rig_and_the_car_render(tmp_path):
    from smc_mj.cli import main
    from smc_mj.outputs.render import read_video_info

    assert main(["run", "ch4_abs_case1_nominal", "--render", "--out", str(tmp_path / "abs")]) == 0
    m = json.loads((tmp_path / "abs" / "metrics.json").read_text())
    info = read_video_info(tmp_path / "abs" / "video.mp4")
    assert info["frames"] == pytest.approx(30 * m["metrics"]["stopping_time"], abs=2)
    # the slip gauge: an orange bar (230, 160, 30) in the bottom-left box, about 0.2 of its
    # 240 px width once the slip has settled
    gauge = _frame(tmp_path / "abs" / "video.mp4", 40)[-40:-24, 10:250].astype(int)
    orange = (abs(gauge[..., 0] - 230) < 40) & (abs(gauge[..., 1] - 160) < 40) & (gauge[..., 2] < 90)
    filled = orange.any(axis=0).sum()
    assert 35 < filled < 65
    assert (
        main(
            ["run", "ch5_steering_slc_case1_mu0p5", "--render", "--set", "duration=1.0", "--out", str(tmp_path / "car")]
        )
        == 0
    )
    assert read_video_info(tmp_path / "car" / "video.mp4")["frames"] == 30


def test_render_options_name_the_cameras_gauge_and_trail():
    rig = ABSRigPlant(control_period=1e-3)
    opts = rig.render_options({"x": np.array([[0.1, 0.0], [0.2, 1.0]])})
    assert opts["camera"] == "front" and opts["gauge"][0] == "slip" and opts["gauge"][4] == 0.2
    np.testing.assert_allclose(opts["gauge"][1], [0.1, 0.2])
    car = VehiclePlant(control_period=2e-3)
    assert car.render_options({}) == {"camera": "top", "trail_body": car.body_id("chassis")}


def test_importing_mujoco_first_is_named_as_the_render_failure(tmp_path):
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    code = (
        "import mujoco\nfrom smc_mj.cli import main\n"
        f"main(['run', 'ch4_abs_case1_nominal', '--render', '--out', {str(tmp_path)!r}])"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    skipped = [ln for ln in res.stderr.splitlines() if "render skipped" in ln]
    assert len(skipped) == 1 and "import smc_mj first or export MUJOCO_GL=egl" in skipped[0]
    assert (tmp_path / "metrics.json").exists()  # the numbers are still written


def test_magic_formula_tyre_has_the_cornering_stiffness_and_saturates_at_mu_fz():
    lin = VehiclePlant(control_period=2e-3, options=VehicleOptions(mu=0.5))
    mf = VehiclePlant(control_period=2e-3, options=VehicleOptions(mu=0.5, tyre="magic_formula"))
    A_lin, B_lin = linearize(lin, lin.view())
    A_mf, B_mf = linearize(mf, mf.view())
    np.testing.assert_allclose(A_mf, A_lin, rtol=1e-6)
    np.testing.assert_allclose(B_mf, B_lin, rtol=1e-6)
    peak = max(abs(mf.steady_force(a, 0)) for a in np.linspace(0, 1.5, 6001))
    assert peak == pytest.approx(0.5 * mf.F_z[0], rel=1e-4)  # mu F_z of the front axle
    assert mf.F_z[0] + mf.F_z[1] == pytest.approx(1430 * 9.81)


def test_dm_env_of_the_rig_and_the_car_steps_the_same_physics():
    from smc_mj.harness.env import make_env

    rig = ABSRigPlant(control_period=1e-3)
    ref = abs_open_loop(ABSRigPlant(control_period=1e-3), lambda t: 0.7, 0.3)
    env = make_env(rig, time_limit=0.3, x0=[0.0, 0.0], view="slip")
    ts = env.reset()
    while not ts.last():
        ts = env.step(np.array([0.7]))
    z1, z2 = ts.observation["car_speed"][0] - ts.observation["lever_rate"][0], ts.observation["road_speed"][0]
    np.testing.assert_allclose([z1, z2], ref[-1, :2], rtol=1e-6)
    car = VehiclePlant(control_period=2e-3, options=VehicleOptions(manoeuvre=Manoeuvre("slc")))
    env = make_env(car, time_limit=2.0, x0=[0.0, 0.0], view="lateral")
    ts = env.reset()
    while not ts.last():
        ts = env.step(np.array([0.0]))
    assert abs(ts.observation["imu_gyro"][2]) > 0.03  # the driver's sine steers the car


def _contact_force_swing(tmp_path, collider: str, speed_ratio: float) -> float:
    """Step-to-step std [N] of the wheel-wheel normal force with the wheel speeds held
    (car wheel at ``speed_ratio`` of rolling) and no tangential force applied."""
    import shutil

    from smc_mj.plants.mujoco_plant import MODELS_DIR

    xml = (MODELS_DIR / "abs_rig.xml").read_text()
    if collider == "cylinder":
        xml = xml.replace(
            'name="wheel_contact" class="contact" type="sphere" size="0.0995"',
            'name="wheel_contact" class="contact" type="cylinder" size="0.0995 0.02" euler="1.5707963 0 0"',
        )
    shutil.copy(MODELS_DIR / "common.xml", tmp_path / "common.xml")
    (tmp_path / f"rig_{collider}.xml").write_text(xml)
    plant = ABSRigPlant(control_period=1e-3, source=tmp_path / f"rig_{collider}.xml")
    plant.reset_view([1.0 - speed_ratio, 0.0])
    d, qv = plant.data, plant.data.qvel.copy()
    forces = []
    for k in range(3000):
        d.qvel[plant.dof_road], d.qvel[plant.dof_wheel] = qv[plant.dof_road], qv[plant.dof_wheel]
        mujoco.mj_step(plant.model, d)
        if k >= 1000:
            forces.append(plant.contact_normal_force(d))
    return float(np.std(np.diff(forces)))


def test_cause_of_the_noisy_wheel_contact_is_the_cylinder_normal_under_slip(tmp_path):
    """Cylinder-cylinder: the convex collider's normal tilts +-3e-3 rad step to step; the
    slip velocity between the surfaces projected on it is a spurious normal velocity the
    contact damping turns into force. No slip, no swing; the sphere has neither."""
    rolling = _contact_force_swing(tmp_path, "cylinder", 1.0)
    slipping = _contact_force_swing(tmp_path, "cylinder", 0.8)
    assert rolling < 0.1 and slipping > 3.0  # N: 0.04 vs 8 here
    assert _contact_force_swing(tmp_path, "sphere", 0.8) < 0.01


def test_batched_runner_refuses_plants_with_their_own_force_law():
    from smc_mj.harness.runner import run_batched

    spec, path = load_scenario("ch4_abs_case1_nominal")
    built = build(spec, where=str(path), batch=2)
    with pytest.raises(ConfigError, match="--batch 0"):
        run_batched([built.plant, built.plant], built.controller, duration=0.1, x0s=[[0, 0], [0, 0]])


@pytest.mark.parametrize("name", ["ch4_abs_case4_magic_formula", "ch5_steering_dlc_case3_varying_speed"])
def test_same_scenario_same_seed_is_bit_identical(name):
    recs = []
    for _ in range(2):
        spec, path = load_scenario(name, overrides=["duration=0.6"])
        built = build(spec, where=str(path))
        recs.append(run_closed_loop(built.plant, built.controller, **built.run_kwargs))
    for k, v in recs[0].arrays().items():
        np.testing.assert_array_equal(v, recs[1].arrays()[k], err_msg=k)


def test_the_slip_rise_dominates_the_table_4_4_slip_error_and_uphill_shortens_the_stop():
    """The ledger's reason why Table 4.4's falling slip error cannot hold here: the rise
    0 -> 0.2 is nearly all of the slip error's sum of squares, the brake is not
    saturated during it (the modified surface paces it), and uphill grades shorten the
    stop, so the RMS over the run is not monotone in the grade."""
    from smc_mj.harness.runner import run_closed_loop
    from smc_mj.scenario import build, load_scenario

    out = {}
    for g in (10, 30, 50):
        b = build(load_scenario(f"ch4_abs_case3_grade_{g}deg")[0])
        rec = run_closed_loop(b.plant, b.controller, **b.run_kwargs)
        err = rec.x[:, 0] - 0.2
        k = int(np.argmax(rec.x[:, 0] >= 0.19))
        out[g] = (
            rec.t[-1],
            float(np.sum(err[:k] ** 2) / np.sum(err**2)),
            float(np.sqrt(np.mean(err**2))),
            float(np.median(rec.u[:k, 0])),
            float(np.mean(rec.u[:k, 0] >= 0.999)),
        )
    for g, (_stop, share, _, u_rise, at_limit) in out.items():
        # the rise, with the brake mostly unsaturated (at full PWM for < 5 % of it)
        assert share > 0.99 and u_rise < 0.75 and at_limit < 0.05, (g, share, u_rise, at_limit)
    assert out[10][0] > out[30][0] > out[50][0] - 0.01  # uphill stops sooner
    assert out[30][2] > out[10][2] and out[30][2] > out[50][2]  # rises, then falls


def test_the_steering_output_error_is_the_lateral_acceleration_channel():
    """The ledger's reason for Tables 5.2-5.3's y - y_hat: ours is the norm over both
    outputs and a_y [m/s^2] is nearly all of it; the yaw-rate output alone is within a
    few times the thesis' (Table 5.2, mu = 0.5: 1.62e-3 against 0.66e-3)."""
    from smc_mj.harness.runner import run_closed_loop
    from smc_mj.scenario import build, load_scenario

    b = build(load_scenario("ch5_steering_dlc_case1_mu0p5")[0])
    rec = run_closed_loop(b.plant, b.controller, **b.run_kwargs)
    yt = rec.y - rec.x_hat @ np.asarray(b.controller.observer.C).T
    ch = np.sqrt(np.mean(yt**2, axis=0))
    assert ch[0] ** 2 / np.sum(ch**2) > 0.998  # a_y
    assert ch[1] / 0.66e-3 == pytest.approx(2.574, rel=0.02)  # the ledger's rms_y_tilde_last


def test_the_thesis_steering_u_column_is_not_one_quantity():
    """The ledger's reason for the u cells: in the thesis a +20 % mass raises u 10.8x and
    the second-order DO lowers it 25x; ours moves 1.05x and 1.00x."""
    from smc_mj.studies.reproduce import thesis_tables

    rows = {r[1]: r[-1] for r in thesis_tables()["table_5_2"]["rows"]}
    assert rows["dm,dJ=+20%"] / rows["mu=0.5"] == pytest.approx(10.79, rel=1e-3)
    assert rows["varying vx"] / rows["2nd order filter"] == pytest.approx(25.14, rel=1e-3)
    u = {
        n: golden_values(f"ch5_steering_dlc_{n}")["rms_u"]
        for n in ("case1_mu0p5", "case2_mass_p20", "case3_varying_speed", "case4_do2")
    }
    assert u["case2_mass_p20"] / u["case1_mu0p5"] == pytest.approx(1.055, abs=0.02)
    assert u["case3_varying_speed"] / u["case4_do2"] == pytest.approx(1.00, abs=0.02)


def test_the_mu_orderings_follow_the_distance_from_the_design_adhesion():
    """The ledger's finding for Tables 5.2-5.3's mu orderings: shipped (the nominal model
    at mu = 0.3174, the reference yaw rate (5.77) on the road's adhesion) the side-slip,
    yaw-rate and output errors rise with mu as the thesis'; with the nominal model and the
    reference at mu = 1 the side slip falls (0.139, 0.114, 0.089) and the yaw-rate error
    falls from mu = 0.3."""
    from smc_mj.plants.analytic import Bicycle
    from smc_mj.studies.golden import metrics_of

    C = Bicycle().matrices(40.0, 1.0)[2]
    at_one = [
        "vehicle.design_mu=1.0",
        'vehicle.reference_adhesion="design"',
        f"controller.observer.C={[[float(v) for v in r] for r in C]!r}",
    ]
    shipped, dry = [], []
    for mu in ("0p3", "0p5", "0p8"):
        shipped.append(golden_values(f"ch5_steering_dlc_case1_mu{mu}"))
        dry.append(metrics_of(f"ch5_steering_dlc_case1_mu{mu}", at_one))
    for k in ("rms_x1_error", "rms_tracking", "rms_y_tilde_last"):
        assert shipped[0][k] < shipped[1][k] < shipped[2][k], k
    beta = [m["rms_x1_error"] for m in dry]
    assert beta[0] > beta[1] > beta[2] and beta[0] == pytest.approx(0.139, rel=0.02)
    assert dry[0]["rms_tracking"] > dry[1]["rms_tracking"]


def golden_values(name):
    """The metrics of a fresh run of the shipped ``name`` (tests/resim.py)."""
    from resim import metrics

    return metrics(name)


def test_the_whole_front_wheel_angle_as_the_command_moves_the_output_and_yaw_errors_down():
    """The ledger's evidence for the ch. 5 output and yaw-rate cells: with ``command =
    "steer"`` the controller's u is the front-wheel angle ((5.74)'s u = delta), applied as
    it is and limited by the steering range alone; the driver's angle leaves the lumped
    uncertainty, so on the DLC at mu = 0.5 the yaw output's observer error falls 4.1x and
    the yaw-rate error 5.6x from the shipped (correction) reading."""
    from smc_mj.scenario import build, load_scenario
    from smc_mj.studies.golden import metrics_of

    b = build(load_scenario("ch5_steering_dlc_case1_mu0p5", overrides=['vehicle.command="steer"'])[0])
    view = b.plant
    assert view.options.manoeuvre(3.0) != 0.0
    assert view.ctrl_of(np.array([0.01]), time=3.0)[0] == 0.01
    assert view.command_limits().offset is None
    shipped = golden_values("ch5_steering_dlc_case1_mu0p5")
    steer = metrics_of("ch5_steering_dlc_case1_mu0p5", ['vehicle.command="steer"'])
    assert shipped["rms_y_tilde_last"] / steer["rms_y_tilde_last"] == pytest.approx(4.13, rel=0.03)
    assert shipped["rms_tracking"] / steer["rms_tracking"] == pytest.approx(5.65, rel=0.03)


def test_the_reference_adhesion_is_validated():
    from smc_mj.errors import ConfigError
    from smc_mj.plants.vehicle import VehicleOptions

    with pytest.raises(ConfigError, match="command: unknown 'motor'; valid: correction, steer"):
        VehicleOptions(command="motor")

    with pytest.raises(ConfigError, match="reference_adhesion: unknown 'wet'; valid: design, road"):
        VehicleOptions(reference_adhesion="wet")
