"""The whole closed loop compiled (smc_mj.harness.compiled_loop) against the reference path: the
same experiment, sample for sample."""

import mujoco
import numpy as np
import pytest

from smc_mj.control.controllers.baseline import baseline_after
from smc_mj.control.controllers.lqr import lqr_law
from smc_mj.errors import PlantDiverged
from smc_mj.harness import compiled, compiled_cover, compiled_loop, kernel_entry
from smc_mj.harness.disturbances import BodyWrench, Matched, build_signal
from smc_mj.harness.runner import run_closed_loop
from smc_mj.kernels import kernel
from smc_mj.scenario import build, load_scenario
from smc_mj.scenario.files import list_scenarios

SHORT = ("duration=0.6", "metrics.window=[0.3,0.6]")


def _runs(monkeypatch, name, *over, edit=None):
    """The reference run and the compiled run of one scenario, and how many runs took
    the compiled loop (to be sure the second one did)."""
    taken = []
    real = compiled_loop.run

    def counted(*a, **k):
        taken.append(1)
        return real(*a, **k)

    monkeypatch.setattr(compiled_loop, "run", counted)
    out = []
    for mode in ("0", "1"):
        monkeypatch.setenv(compiled.ENV, mode)
        b = build(load_scenario(name, overrides=[*SHORT, *over])[0])
        kw = dict(b.run_kwargs)
        if edit is not None:
            edit(b, kw)
        out.append(run_closed_loop(b.plant, b.controller, **kw).arrays())
    assert len(taken) == 1
    return out


def _agree(ref, fast, tol=1e-9):
    assert ref.keys() == fast.keys()
    for k in ref:
        assert ref[k].shape == fast[k].shape, k
        np.testing.assert_array_equal(np.isnan(ref[k]), np.isnan(fast[k]), err_msg=k)
        finite = ref[k][np.isfinite(ref[k])]  # (LQR's e_hat is NaN: it makes no estimate)
        scale = max(1.0, float(np.abs(finite).max())) if finite.size else 1.0
        np.testing.assert_allclose(fast[k], ref[k], rtol=0, atol=tol * scale, err_msg=k)


@pytest.mark.parametrize(
    ("name", "over"),
    [
        ("ch2_ude2_sin", ()),  # second-order UDE inside the layer, the modified surface, the +-100 N range
        ("ch2_ude1_saw_tau10ms", ()),  # first-order UDE, a sawtooth joint force
        ("ch2_sat_sin_eps0p02", ()),  # sat inside the layer, no estimate used
        ("ch2_fig2_3_plain_surface", ('actuators="ideal"',)),  # the plain surface's kick, no range
        ("mm_cartpole_ude", ()),  # another model (slide and hinge), its own channels
        ("ch2_flexible_joint_tau1ms", ("duration=0.2", "metrics.window=[0.1,0.2]")),  # model following, linear
        # the observer-controllers, measured by sensors, scored on the observer's model:
        ("ch3_pendulum_ude2_dist", ()),  # model following (3.9) on x_hat, the UDE observer, order 2
        ("mm_cartpole_eid", ()),  # output tracking, the EID observer, a body wrench at the pole's tip
        ("ch6_ecp220_T10ms_order2", ("duration=1.0", "metrics.window=[0.5,1.0]")),  # the delta domain
        ("ch6_ecp220_T10ms_state_feedback", ("duration=1.0", "metrics.window=[0.5,1.0]")),  # delta UDE
    ],
)
def test_the_compiled_loop_records_the_reference_runs_arrays(monkeypatch, name, over):
    """Every recorded array (t, x, x', y, u, the demand, sigma, e, e_hat, the reference,
    qpos, the channels) within 1e-9 of its scale of the Python loop's."""
    ref, fast = _runs(monkeypatch, name, *over)
    _agree(ref, fast)
    assert np.abs(ref["u"]).max() > 0 and np.isfinite(ref["e_hat"]).all()


def test_the_compiled_loop_writes_matched_and_body_channels_as_the_reference(monkeypatch):
    """A matched input disturbance (a step), a body wrench following the mass (a pulse at
    an offset point, with a torque), and the estimator fed the demand, not the applied
    input: the arrays agree and the channels' records are the signals' values."""

    def extra(b, kw):
        kw["disturbances"] = [
            *kw["disturbances"],
            Matched("force", build_signal({"type": "step", "time": 0.2, "after": 30.0}), "bias"),
            BodyWrench(
                "mass",
                build_signal({"type": "pulse", "start": 0.1, "width": 0.3, "amplitude": 4.0}),
                force=(1.0, 0.0, 0.0),
                torque=(0.0, 0.5, 0.0),
                point=(0.0, 0.0, 0.05),
                label="push",
            ),
        ]
        b.controller.estimator_input = "demanded"

    ref, fast = _runs(monkeypatch, "ch2_ude2_sin", edit=extra)
    _agree(ref, fast)
    t = ref["t"]
    np.testing.assert_array_equal(fast["dist_bias"], np.where(t >= 0.2, 30.0, 0.0))
    np.testing.assert_array_equal(fast["dist_push"], np.where((t >= 0.1) & (t < 0.4), 4.0, 0.0))


def test_a_diverging_run_fails_at_the_same_time_and_joint_with_the_same_samples(monkeypatch):
    """A joint force of 1e30 N from 0.25 s: both paths raise PlantDiverged at the same
    period's end naming the same joint, with the same message and the samples up to it."""

    def blow_up(b, kw):
        kw["disturbances"] = [
            *kw["disturbances"],
            Matched("force", build_signal({"type": "step", "time": 0.25, "after": 1e30}), "huge"),
        ]
        b.plant.lift_limits()

    errs = []
    for mode in ("0", "1"):
        monkeypatch.setenv(compiled.ENV, mode)
        b = build(load_scenario("ch2_ude2_sin", overrides=list(SHORT))[0])
        kw = dict(b.run_kwargs)
        blow_up(b, kw)
        with pytest.raises(PlantDiverged) as info:
            run_closed_loop(b.plant, b.controller, **kw)
        errs.append(info.value)
    ref, fast = errs
    assert (fast.time, fast.joint, str(fast)) == (ref.time, ref.joint, str(ref))
    assert 0.25 <= ref.time < 0.26 and ref.joint == "x"
    _agree(ref.record.arrays(), fast.record.arrays())
    assert len(fast.record.t) == len(ref.record.t) > 2000


@pytest.mark.parametrize("integrator", ["mjINT_RK4", "mjINT_EULER", "mjINT_IMPLICITFAST"])
def test_a_state_mujoco_resets_in_the_first_step_of_a_period_ends_as_the_reference_does(monkeypatch, integrator):
    """A slide position of 2e10 m (finite, beyond MuJoCo's 1e10): the period's first step,
    which reuses the truth's forward pass, meets mj_checkPos's reset as mj_step does
    (the forward pass then runs again): the same divergence, and the same MjData after
    it (qpos, qvel, qacc, time: the reset state stepped once; the spring's rest length
    moved off qpos0 so that the reset state accelerates)."""
    seen = []
    for mode in ("0", "1"):
        monkeypatch.setenv(compiled.ENV, mode)
        b = build(load_scenario("ch2_ude2_sin", overrides=list(SHORT))[0])
        b.plant.lift_limits()
        b.plant.model.qpos_spring[0] = 0.5
        b.plant.model.opt.integrator = getattr(mujoco.mjtIntegrator, integrator)  # each fused step
        kw = {**b.run_kwargs, "x0": [2e10, 0.0]}
        with pytest.raises(PlantDiverged) as info:
            run_closed_loop(b.plant, b.controller, **kw)
        d = b.plant.data
        seen.append((info.value, d.qpos.copy(), d.qvel.copy(), d.qacc.copy(), d.time))
    (ref, *ref_data), (fast, *fast_data) = seen
    assert (fast.time, fast.joint, str(fast)) == (ref.time, ref.joint, str(ref))
    assert "mjWARN_BADQPOS" in str(ref) and ref.joint == "x"
    for a, c in zip(ref_data, fast_data, strict=True):
        np.testing.assert_array_equal(c, a)
    assert 0.0 < abs(ref_data[0][0]) < 1.0 and abs(ref_data[2][0]) > 1.0  # the reset state, moving


def test_progress_is_reported_as_the_reference_reports_it(monkeypatch):
    calls = {}
    for mode in ("0", "1"):
        monkeypatch.setenv(compiled.ENV, mode)
        b = build(load_scenario("ch2_ude2_sin", overrides=list(SHORT))[0])
        seen = []
        run_closed_loop(b.plant, b.controller, **b.run_kwargs, progress=lambda k, n, seen=seen: seen.append((k, n)))
        calls[mode] = seen
    assert calls["1"] == calls["0"] and calls["0"][-1] == (6000, 6000) and len(calls["0"]) == 101


def test_the_same_seed_gives_the_same_bits_on_the_compiled_loop(monkeypatch):
    monkeypatch.setenv(compiled.ENV, "1")
    runs = []
    for _ in range(2):
        b = build(load_scenario("ch2_ude1_saw_tau10ms", overrides=list(SHORT))[0])
        runs.append(run_closed_loop(b.plant, b.controller, **b.run_kwargs).arrays())
    for k in runs[0]:
        np.testing.assert_array_equal(runs[0][k], runs[1][k], err_msg=k)


def test_which_runs_the_compiled_loop_takes(monkeypatch):
    """auto: covered runs of at least AUTO_MIN_SAMPLES samples (more before the kernel is
    compiled on disk); never sensor corruptions, another controller, a nonlinear nominal,
    a plant law other than the vehicle's and the ABS rig's, or a state-reading signal;
    1 takes every covered run; 0 none. Each refusal says why."""
    from smc_mj.harness.disturbances import DisturbanceSet
    from smc_mj.harness.runner import _MujocoBackend

    def case(name, samples, *over, **truth):
        b = build(load_scenario(name, overrides=list(over))[0])
        kw = b.run_kwargs
        v = b.plant.view(kw.get("view"))
        d = DisturbanceSet(b.plant, list(kw.get("disturbances", ())), rng=np.random.default_rng(0))
        be = _MujocoBackend(b.plant, v, kw.get("sensors"), d)
        args = dict(corruptions=kw.get("corruptions", ()), truth=truth.get("truth", kw.get("truth")))
        return compiled_loop.use_for(be, v, b.controller, **args, n_samples=samples), compiled_loop.why_not(
            be, v, b.controller, **args
        )

    monkeypatch.delenv(compiled.ENV, raising=False)
    monkeypatch.setattr(kernel_entry, "loop_cached", lambda law, plant: True)
    assert case("ch2_ude2_sin", 60000) == (True, None)
    assert case("ch2_ude2_sin", 9000) == (False, None) and case("ch2_ude2_sin", 10000)[0] is True
    assert case("ch2_ude2_sin", 60000, "controller.ude.tau=0.01")[0] is True
    assert case("ch6_ecp220_T10ms_order1", 60000) == (True, None)
    assert case("ch3_pendulum_ude2_dist", 60000) == (True, None)
    assert case("ch3_pendulum_ude2_dist_encoder", 60000) == (False, "not a MuJoCo run without sensor corruptions")
    assert case("baseline_mm_cartpole_lqr", 60000) == (True, None)  # the baselines are the kernel's too
    assert case("ch2_flexible_joint_tau1ms", 60000) == (True, None)  # model following on the linear nominal
    truth = "the ground truth is a nonlinear model's"
    assert case("ch3_pendulum_ude1_dist_state_feedback", 60000)[1] == truth
    nonlinear = "a model-following surface on a nonlinear nominal f, g"
    assert case("ch3_pendulum_ude1_dist_state_feedback", 60000, truth=None)[1] == nonlinear
    assert case("ch5_steering_slc_case1_mu0p5", 60000) == (True, None)  # the vehicle's law is the kernel's
    assert case("ch4_abs_case1_nominal", 60000) == (True, None)  # the rig's law, view and end are the kernel's
    assert case("baseline_ch4_abs_sta", 60000) == (True, None)
    monkeypatch.setattr(kernel_entry, "loop_cached", lambda law, plant: False)
    assert case("ch2_ude2_sin", 100000)[0] is False and case("ch2_ude2_sin", 130000)[0] is True
    monkeypatch.setenv(compiled.ENV, "1")
    assert case("ch2_ude2_sin", 10)[0] is True
    monkeypatch.setenv(compiled.ENV, "0")
    assert case("ch2_ude2_sin", 60000)[0] is False


def test_a_state_reading_signal_keeps_the_run_on_the_reference_path(monkeypatch):
    from smc_mj.harness.disturbances import JointForce

    monkeypatch.setenv(compiled.ENV, "1")
    sig = build_signal({"type": "sum", "terms": [{"type": "sine"}, {"type": "state", "index": 1}]})
    assert sig.reads_state and not build_signal({"type": "sum", "terms": [{"type": "sine"}]}).reads_state
    b = build(load_scenario("ch2_ude2_sin", overrides=list(SHORT))[0])
    kw = {**b.run_kwargs, "disturbances": [JointForce("x", sig, "drag")]}
    taken = []
    monkeypatch.setattr(compiled_loop, "run", lambda *a, **k: taken.append(1))
    rec = run_closed_loop(b.plant, b.controller, **kw)
    assert not taken and np.abs(rec.disturbances["drag"]).max() > 0


@pytest.mark.parametrize(
    ("name", "over"),
    [
        ("ch4_abs_case1_nominal", ()),  # Inteco's curve, the whole stop: the run ends at the same sample
        ("ch4_abs_case3_grade_30deg", ("duration=0.5", "metrics.window=[0.0,0.5]")),  # the gradient torque
        ("ch4_abs_case4_magic_formula", ("duration=0.5", "metrics.window=[0.0,0.5]")),
        ("ch4_abs_case4_burckhardt", ("duration=0.5", "metrics.window=[0.0,0.5]")),
    ],
)
def test_the_compiled_loop_runs_the_abs_rig_as_the_reference(monkeypatch, name, over):
    """The ABS rig in the kernel (the tangential force mu(lambda) F_n by mj_applyFT, the
    gradient torque, the slip view and sensor, b(u), the stop): every recorded array
    within 1e-9 of its scale of the Python loop's (5.6e-12 over the 16 ch. 4 runs), the
    same stopping time, distance and last normal force."""
    out = []
    for mode in ("0", "1"):
        monkeypatch.setenv(compiled.ENV, mode)
        b = build(load_scenario(name, overrides=list(over))[0])
        rec = run_closed_loop(b.plant, b.controller, **b.run_kwargs)
        out.append((rec.arrays(), b.plant.run_metrics(rec), b.plant.normal_force))
    (ref, m_ref, fn_ref), (fast, m_fast, fn_fast) = out
    _agree(ref, fast)
    assert m_fast["stopping_time"] == m_ref["stopping_time"] and m_fast["stopped"] == m_ref["stopped"]
    assert m_fast["stopping_distance"] == pytest.approx(m_ref["stopping_distance"], rel=1e-9)
    assert fn_fast == pytest.approx(fn_ref, rel=1e-9) and fn_ref > 10.0
    if name == "ch4_abs_case1_nominal":
        assert m_ref["stopped"] and len(ref["t"]) < 6000  # ended by the stop, not the 6 s duration


def test_the_wheel_contact_sensor_reads_what_mj_contact_force_gives(monkeypatch):
    """The compiled loop reads F_n from the MJCF's wheel_normal_force contact sensor; the
    reference path sums mj_contactForce over the wheel contacts: at every call of the law
    over a whole stop the two are the same number."""
    from smc_mj.plants.abs_rig import ABSRigPlant

    seen = []
    real = ABSRigPlant.contact_normal_force

    def both(self, data):
        fn = real(self, data)
        sl = self.sensor_slice("wheel_normal_force")
        found, f_normal = data.sensordata[sl.start], data.sensordata[sl.start + 1]
        seen.append((fn, f_normal if found > 0 else 0.0, found))
        return fn

    monkeypatch.setattr(ABSRigPlant, "contact_normal_force", both)
    monkeypatch.setenv(compiled.ENV, "0")
    b = build(load_scenario("ch4_abs_case1_nominal")[0])
    run_closed_loop(b.plant, b.controller, **b.run_kwargs)
    fn, sensed, found = (np.array(c) for c in zip(*seen, strict=True))
    assert fn.size > 10000 and (found == 1).all()
    np.testing.assert_array_equal(sensed, fn)


@pytest.mark.parametrize(
    ("model", "names"),
    [
        ("abs_rig", ["slip", "car_speed", "wheel_normal_force"]),  # the slip, a plain and a 4-entry sensor
        ("vehicle", ["lateral_acc_state", "yaw_rate", "steer_angle", "lateral_acc"]),
        ("cartpole", None),  # every MJCF sensor of a plain plant
    ],
)
def test_what_the_loop_reads_for_each_sensor_is_what_the_measurement_reads(model, names):
    """The plant's compiled measure hook (run as Python) against the plant's own measurement
    on one moving state: the ABS slip, the vehicle's a_y - D delta and road-wheel angle, and
    plain sensors of several entries give the measured values."""
    from smc_mj.plants.models import make_plant
    from smc_mj.plants.mujoco_c import mj_arrays

    p = make_plant(model, control_period=1e-2)
    if names is None:
        names = [mujoco.mj_id2name(p.model, mujoco.mjtObj.mjOBJ_SENSOR, i) for i in range(p.model.nsensor)]
    d = p.data
    d.qvel[:] = np.linspace(1.0, 2.0, p.model.nv) * (60.0 if model == "abs_rig" else 1.0)
    d.ctrl[:] = 0.01
    if p.internal_forces is not None:
        p.internal_forces(d)
    mujoco.mj_forward(p.model, d)
    read, _ = p.measurement(names)
    want = read(d)
    e = np.zeros(0)
    pk = p.loop_kernel(p.view(None), names, times=e, samples=e, limits=None)
    got = np.full(want.size, np.nan)
    pk.measure(mj_arrays(d), pk.record, got)
    np.testing.assert_array_equal(got, want)
    assert np.abs(want).max() > 0


@pytest.mark.parametrize("model", ["msd", "cartpole", "flexible_joint", "ecp220", "abs_rig", "vehicle"])
def test_forward_from_the_velocity_stage_is_the_full_forward_pass_for_new_inputs(model):
    """The compiled loop's shortcut: after the sensors' ``mj_forward`` at a sample, new
    ``ctrl`` and applied forces need only the stages from the velocity stage on
    (``mj_forwardSkip(mjSTAGE_VEL)``); every number a step or the loop reads is then the
    full pass's, to the bit, on every shipped model (a MuJoCo upgrade that moved an input
    into an earlier stage fails here). On a moved state (what the kernel never does) the
    shortcut is wrong, and the comparison sees it."""
    from smc_mj.plants.models import make_plant

    m = make_plant(model, control_period=1e-2).model
    rng = np.random.default_rng(3)
    fields = ("qacc", "sensordata", "efc_force", "act_dot", "qfrc_actuator", "qfrc_constraint", "cacc", "cfrc_ext")
    for trial in range(5):
        d = mujoco.MjData(m)
        d.qpos[:] = m.qpos0 + 0.02 * rng.standard_normal(m.nq) * (trial > 0)
        d.qvel[:] = 0.3 * rng.standard_normal(m.nv)
        d.ctrl[:] = rng.uniform(-1, 1, m.nu)
        for _ in range(20):
            mujoco.mj_step(m, d)
        mujoco.mj_forward(m, d)  # the sensors' pass, on the old inputs
        d.ctrl[:] = rng.uniform(-1, 1, m.nu)
        d.xfrc_applied[:] = rng.standard_normal(d.xfrc_applied.shape)
        d.qfrc_applied[:] = rng.standard_normal(m.nv)
        full, stale = mujoco.MjData(m), mujoco.MjData(m)
        mujoco.mj_copyData(full, m, d)
        mujoco.mj_copyData(stale, m, d)
        mujoco.mj_forwardSkip(m, d, mujoco.mjtStage.mjSTAGE_VEL, 0)
        mujoco.mj_forward(m, full)
        stale.qvel[:] += 0.1  # not the state the sensors' pass saw
        moved = mujoco.MjData(m)
        mujoco.mj_copyData(moved, m, stale)
        mujoco.mj_forwardSkip(m, stale, mujoco.mjtStage.mjSTAGE_VEL, 0)
        mujoco.mj_forward(m, moved)
        for f in fields:
            np.testing.assert_array_equal(getattr(d, f), getattr(full, f), err_msg=f"{model}: {f}")
        assert not np.array_equal(stale.qacc, moved.qacc) or not np.array_equal(stale.sensordata, moved.sensordata)
        mujoco.mj_step(m, d)
        mujoco.mj_step(m, full)
        np.testing.assert_array_equal(d.qpos, full.qpos)
        np.testing.assert_array_equal(d.qvel, full.qvel)


def test_compiled_runs_in_threads_side_by_side_record_what_one_run_alone_records(monkeypatch):
    """Dask's workers run a sweep's runs in threads: the kernels run without the GIL and
    MuJoCo's timer callback is cleared once for the overlapping runs; each run's arrays
    are those of the same run alone, to the bit."""
    import threading

    from smc_mj.plants import timers

    monkeypatch.setenv(compiled.ENV, "1")

    def one(scale):
        b = build(load_scenario("mm_cartpole_eid", overrides=[*SHORT, f"x0=[0.0,{scale!r},0.0,0.0]"])[0])
        return run_closed_loop(b.plant, b.controller, **b.run_kwargs).arrays()

    alone = [one(s) for s in (0.01, 0.03)]
    before = timers._slot().value
    got: dict = {}
    threads = [threading.Thread(target=lambda i=i, s=s: got.__setitem__(i, one(s))) for i, s in enumerate((0.01, 0.03))]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert sorted(got) == [0, 1] and timers._slot().value == before
    for i in (0, 1):
        for k in alone[i]:
            np.testing.assert_array_equal(got[i][k], alone[i][k], err_msg=k)
    assert not np.array_equal(alone[0]["x"], alone[1]["x"])


def test_every_run_on_the_compiled_loop_has_its_reference_at_all_samples_at_once(monkeypatch):
    """The compiled loop evaluates a run's reference at every sample before it starts; a
    reference without ``.many`` is called per sample in Python (the regulation cases' zero
    reference was: a third of the EID cart-pole's run at every step). Every shipped scenario
    the loop takes has it, equal to the reference sample by sample, to the bit."""

    monkeypatch.setenv(compiled.ENV, "1")
    names = [name for name, _ in list_scenarios()]
    t = np.array([0.0, 0.013, 0.5, 1.7])
    checked = 0
    for name in names:
        b = build(load_scenario(name)[0])
        ref = b.run_kwargs.get("reference")
        if ref is None or compiled_cover.path_for(b)[0] != "loop":
            continue
        assert hasattr(ref, "many"), name
        one = np.vstack([np.asarray(ref(x)).reshape(1, -1) for x in t])
        np.testing.assert_array_equal(ref.many(t), one, err_msg=name)
        checked += 1
    assert checked > 50


@pytest.mark.parametrize("name", ["ch5_steering_slc_case1_mu0p5", "ch3_pendulum_ude2_dist", "ch4_abs_case1_nominal"])
def test_the_mjdata_a_run_leaves_is_the_reference_paths(monkeypatch, name):
    """The compiled loop skips the sensors of the ground truth's forward pass (the
    measurement was read before it; only the ABS rig's law reads a sensor after it) but at
    its last sample: what a run leaves in the MjData - the state, its forward quantities,
    the sensors, the applied forces - is the reference path's, at a control period of one
    physics step (where the truth's pass is the last forward pass of the run) and of ten,
    and the model's flags are as they were (the kernel turns the sensors off over the
    physics steps, where nobody reads them). Fails with the truth's sensors skipped at
    the last sample too (the vehicle's a_y differs by 5e-8 of its scale) or the last
    physics step's (the pendulum's)."""
    for every in (1, 10):
        left = []
        for mode in ("0", "1"):
            monkeypatch.setenv(compiled.ENV, mode)
            spec = load_scenario(name)[0]
            dt = build(spec).plant.timestep
            over = [f"control_period={every * dt!r}", "duration=1.5", "metrics.window=[0.0,1.5]"]  # steering from 1 s
            b = build(load_scenario(name, overrides=over)[0])
            if mode == "1":
                assert compiled_cover.path_for(b)[0] == "loop", name  # the kernel runs it
            flags = b.plant.model.opt.disableflags
            run_closed_loop(b.plant, b.controller, **b.run_kwargs)
            assert b.plant.model.opt.disableflags == flags  # the kernel turned the sensors back on
            d = b.plant.data
            left.append({k: getattr(d, k).copy() for k in ("qpos", "qvel", "qacc", "sensordata", "xfrc_applied")})
        for k, ref in left[0].items():
            np.testing.assert_allclose(left[1][k], ref, rtol=0, atol=1e-9 * max(1.0, np.abs(ref).max()), err_msg=k)


BASELINES = sorted(name for name, _ in list_scenarios() if name.startswith("baseline_"))


def _baseline_runs(monkeypatch, name, over):
    """Both paths' records and what each left in the controller (the integral, the
    reference model's and the observer's states)."""
    out = []
    for mode in ("0", "1"):
        monkeypatch.setenv(compiled.ENV, mode)
        b = build(load_scenario(name, overrides=list(over))[0])
        assert (compiled_cover.path_for(b)[0] == "loop") == (mode == "1"), name
        rec = run_closed_loop(b.plant, b.controller, **b.run_kwargs).arrays()
        c = b.controller
        state = {"integral": np.array(c.integral)}
        if c.reference.block is not None:
            state["x_r"] = c.reference.block.state.copy()
        if c.observer is not None:
            state["observer"] = c.observer.state.copy()
        out.append((rec, state))
    return out


@pytest.mark.parametrize("name", [n for n in BASELINES if not n.endswith("_sta")])
def test_the_compiled_loop_runs_the_lqr_and_adrc_baselines_as_the_reference(monkeypatch, name):
    """LQR with integral action and ADRC on every shipped plant (set point or reference
    model, state feedback or the observer, the input range): every recorded array within
    1e-9 of its scale of the Python loop's, and the controller's states where it left
    them (the ABS rig's whole stop; 0.6 s of the others). At the rig's last two samples,
    where the car wheel locks, the LQR's activation rate parts by 1.7e-9: there, 1e-8."""
    (ref, st_ref), (fast, st_fast) = _baseline_runs(monkeypatch, name, () if "abs" in name else SHORT)
    _agree({k: v[:-2] for k, v in ref.items()}, {k: v[:-2] for k, v in fast.items()})
    _agree(ref, fast, tol=1e-8 if "abs" in name else 1e-9)
    assert st_ref.keys() == st_fast.keys()
    for k in st_ref:
        scale = max(1.0, float(np.abs(st_ref[k]).max()))
        np.testing.assert_allclose(st_fast[k], st_ref[k], rtol=0, atol=1e-9 * scale, err_msg=k)
    assert np.abs(ref["u"]).max() > 0


@pytest.mark.parametrize("name", [n for n in BASELINES if n.endswith("_sta")])
def test_the_compiled_loop_runs_the_super_twisting_baselines_as_the_reference(monkeypatch, name):
    """The super-twisting law's ``|sigma|^(1/2)`` amplifies a last-bit difference near
    ``sigma = 0`` without bound (``d|sigma|^(1/2) = d sigma / (2 |sigma|^(1/2))``) and
    ``sgn(sigma)`` then switches at other samples, so two correct paths part in the
    quasi-sliding mode (measured: the ch. 2 flexible joint's ``u`` leaves 1e-9 at sample
    235, the cart-pole's at 2360; the other six agree to 1e-9 throughout). As chattering
    runs are compared: the first 200 samples to 1e-8 (the pendulum's x' parts by 4.5e-9 at
    its third sample, u by 7e-10), and every RMS and ultimate bound of
    the whole run within 2 % (measured: 0.83 % at most; a Lipschitz bound 10 % higher moves
    the flexible joint's ub_sigma 13 %)."""
    from smc_mj.studies.runs import _sweep_row

    rows, arrays = [], []
    for mode in ("0", "1"):
        monkeypatch.setenv(compiled.ENV, mode)
        spec = load_scenario(name)[0]
        b = build(spec)
        assert (compiled_cover.path_for(b)[0] == "loop") == (mode == "1"), name
        rec = run_closed_loop(b.plant, b.controller, **b.run_kwargs)
        arrays.append({k: v[:200] for k, v in rec.arrays().items()})
        rows.append(_sweep_row(b, spec, rec, None))  # the metrics a sweep reports
    _agree(*arrays, tol=1e-8)
    keys = [k for k, v in rows[0].items() if k.startswith(("rms_", "ub_")) and isinstance(v, float) and np.isfinite(v)]
    assert len(keys) >= 10
    for k in keys:
        assert rows[1][k] == pytest.approx(rows[0][k], rel=2e-2, abs=1e-12), k


@pytest.mark.parametrize("model", ["msd", "cartpole", "flexible_joint", "ecp220", "abs_rig", "vehicle"])
def test_the_kernel_finds_the_models_disable_flags_in_its_memory(model):
    """``opt.disableflags`` is given by value by the bindings; the array the kernel writes
    is the field itself: what it writes the model reads, and what the model holds it reads."""
    import mujoco

    from smc_mj.plants.models import make_plant

    m = make_plant(model, control_period=1e-2).model
    flags = compiled_loop._disable_flags(m)
    assert flags.shape == (1,) and flags.dtype == np.int32 and flags[0] == m.opt.disableflags
    bit = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    flags[0] = m.opt.disableflags | bit
    assert m.opt.disableflags & bit
    m.opt.disableflags = 0
    assert flags[0] == 0


def test_the_terminal_smc_family_runs_its_own_compiled_law_as_its_python_law(monkeypatch):
    """The terminal SMC family's compiled law (in its own module) on the compiled loop: the
    surface's fractional powers, the reaching law, the UDE on B^+ x and the reference model
    agree with its Python law to 1e-9 of each array's scale on the chapter 2 plant."""
    ref, fast = _runs(monkeypatch, "tsmc_ch2_sin_tau1ms")
    _agree(ref, fast)
    assert np.abs(ref["u"]).max() > 0 and np.abs(ref["e_hat"]).max() > 0


def test_the_terminal_smc_on_the_pendulum_agrees_as_a_chattering_run(monkeypatch):
    """On the pendulum the terminal term ``|e2|^(2 - gamma)`` (here ``|e2|^(1/3)``) has an
    unbounded slope at ``e2 = 0``, as the super-twisting's ``|sigma|^(1/2)``: a last-bit
    difference there grows, and two correct paths part (measured: u leaves 1e-9 of its
    scale at sample 140 of 12 000). Compared as chattering runs are: the first 120 samples
    to 1e-9, every RMS and ultimate bound of the whole run within 1 % (measured 2.7e-4)."""
    from smc_mj.studies.runs import _sweep_row

    rows, arrays = [], []
    for mode in ("0", "1"):
        monkeypatch.setenv(compiled.ENV, mode)
        spec = load_scenario("tsmc_ch3_pendulum_dist")[0]
        b = build(spec)
        assert (compiled_cover.path_for(b)[0] == "loop") == (mode == "1")
        rec = run_closed_loop(b.plant, b.controller, **b.run_kwargs)
        arrays.append({k: v[:120] for k, v in rec.arrays().items()})
        rows.append(_sweep_row(b, spec, rec, None))
    _agree(*arrays)
    keys = [k for k, v in rows[0].items() if k.startswith(("rms_", "ub_")) and isinstance(v, float) and v > 0]
    assert len(keys) >= 8
    for k in keys:
        assert rows[1][k] == pytest.approx(rows[0][k], rel=1e-2), k


@kernel
def _law_off_by_a_micro(c, k, t, x, y, ref, xs):
    sigma, e_hat, u = lqr_law(c, k, t, x, y, ref, xs)
    return sigma, e_hat, u + 1e-6


@kernel
def _after_twice(c, k, sigma, u, u_d, xs, y, ref):
    baseline_after(c, k, sigma, u, u_d, xs, y, ref)
    baseline_after(c, k, sigma, u, u_d, xs, y, ref)  # the integral and the model advanced twice


@pytest.mark.parametrize(("law", "after", "sample"), [("off", "right", 0), ("right", "twice", 1)])
def test_a_compiled_law_that_disagrees_with_its_python_law_is_a_clear_error(monkeypatch, law, after, sample):
    """Planted: an LQR whose compiled law adds 1e-6 to u (caught at sample 0), or advances
    its states twice (caught at sample 1, where the first update shows): one line naming the
    controller, the sample and both numbers; the run does not go on as another experiment."""
    from smc_mj.control.controllers.lqr import LQRIntegralController
    from smc_mj.errors import ConfigError
    from smc_mj.kernels import CompiledLaw

    class Planted(LQRIntegralController):
        def compiled_law(self):
            rec = self.baseline_record(gain=self.K_x, row=self.c, K_i=self.K_i, integrates=True)
            return CompiledLaw(
                _law_off_by_a_micro if law == "off" else lqr_law,
                _after_twice if after == "twice" else baseline_after,
                rec,
            )

    monkeypatch.setenv(compiled.ENV, "1")
    b = build(load_scenario("baseline_mm_cartpole_lqr", overrides=list(SHORT))[0])
    b.controller.__class__ = Planted
    with pytest.raises(ConfigError) as err:
        run_closed_loop(b.plant, b.controller, **b.run_kwargs)
    msg = str(err.value)
    assert f"Planted's compiled law disagrees with its Python law at sample {sample} (t = " in msg
    assert "\n" not in msg and "compiled," in msg and "Python" in msg
