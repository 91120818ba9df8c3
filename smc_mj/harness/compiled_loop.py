"""The whole closed loop compiled: every control sample of a run
in one numba kernel (:func:`smc_mj.harness._substeps.run_sample_loop`, cached on disk) that calls
``mj_forward`` and ``mj_step`` through MuJoCo's C entry points, for the runs it covers:

* a :class:`~smc_mj.control.controllers.smc.SlidingModeController` on the measured state (no
  observer, one input, one run): the linear surface (2.6) or the modified one (2.26),
  the reaching law ``k_l sigma + k_s sat(sigma/eps)``, no layer or the boundary layer
  (sat or the estimate inside), a UDE of any order in either time base or none, a
  constant input range applied or demanded to the estimator (the chapter 2 family and
  its baselines on the mass-spring-damper and the flexible joint);
* a plant with a linear state view ``x = Sq qpos + Sv qvel`` of hinge and slide joints,
  the driven actuator's ``ctrl = u``, no force law of its own, plain sensors or none
  (the state is measured) and no sensor corruption; or the single-track vehicle
  (chapter 5) with its own law (steering rate limit, tyre lag and curves, speed loop:
  :func:`smc_mj.harness._substeps_laws.vehicle_law`), its lateral view ``[beta, r]``, its derived
  sensors (``lateral_acc_state = a_y - D delta``, ``yaw_rate``, ``steer_angle``) and the
  driver's angle added to ``ctrl`` and taken off the input range; or the ABS rig
  (chapter 4) with its own law (the tangential force ``mu(lambda) F_n`` of a shipped
  friction curve, ``F_n`` from the MJCF's ``wheel_normal_force`` contact sensor, which is
  ``mj_contactForce``'s number; the gradient torque), its slip view and sensor, the
  command map ``b(u)`` and its end when the wheel stops;
* the baselines (:mod:`smc_mj.control.controllers.baseline`: LQR with integral action,
  ADRC, super-twisting; one input, one run) on any plant above: on the state or the
  augmented observer's ``x_hat``, from a set point or the reference model under ZOH with
  its feedforward, the integral held while the constant range clips ``u``
  (:func:`smc_mj.harness._substeps_laws.baseline_law`);
* disturbance channels (matched, joint, body) whose signals are functions of time alone:
  their values at every physics step of the run are evaluated at once beforehand (each
  as it is at that instant, to the bit), and written as the reference path writes them.

Every step is the reference path's (:func:`smc_mj.harness.runner._loop`), which stays: the test
runs the covered scenarios both ways and the recorded arrays agree to 1e-9 of their scale
(matrix products summed in another order differ in the last bits; the super-twisting
law's ``|sigma|^(1/2)`` amplifies those without bound near ``sigma = 0``: its runs agree
as chattering runs are compared, in RMS and ultimate bounds). Anything else runs
on the reference path. ``SMC_MJ_COMPILED`` (:mod:`smc_mj.harness.compiled`) chooses: ``0`` never,
``1`` wherever it applies, ``auto`` for runs of at least ``AUTO_MIN_SAMPLES``
samples (``AUTO_MIN_SAMPLES_COLD`` before the kernel is in the on-disk cache; both, and
which runs this loop covers, in :mod:`smc_mj.harness.compiled_cover`), so
that loading numba and the kernel (0.3-0.45 s; compiling it, the first run after an
install, ~6 s) never makes a short run slower. The choice depends on the run and the cache alone,
not on what the process ran before.
"""

from __future__ import annotations

import numpy as np

from smc_mj.harness import compiled_arrays
from smc_mj.harness.compiled_cover import (  # noqa: F401
    AUTO_MIN_SAMPLES,
    AUTO_MIN_SAMPLES_COLD,
    KERNEL,
    is_compiled_vehicle,
    path_for,
    rig_refusal,
    use_for,
    why_not,
)


def run(backend, v, controller, *, duration, control_period, reference, controller_reset, progress, truth=None):
    """The run of :func:`smc_mj.harness.runner._loop` on the compiled loop: the same
    :class:`~smc_mj.harness.runner.Record`, and the same :class:`~smc_mj.errors.PlantDiverged`
    (with ``err.record``, the samples up to it) if the plant diverges."""
    from smc_mj.control.controllers.smc import ControlTelemetry
    from smc_mj.errors import PlantDiverged
    from smc_mj.harness._substeps import run_sample_loop
    from smc_mj.harness.compiled import first_call
    from smc_mj.harness.record import _Recording

    p, dist, d = backend.plant, backend.dist, backend.plant.data
    n_steps = int(round(duration / control_period))
    n, n_sub = len(v.names), p.substeps
    y0 = np.array(backend.measure(), dtype=float)  # the reset's measurement is sample 0's
    ref_of = reference if reference is not None else (lambda t: None)
    controller.reset(0.0, y0, ref_of(0.0), **(controller_reset or {}))
    ref0 = ref_of(0.0)
    q = 0 if ref0 is None else np.asarray(ref0).size
    rec = _Recording(n_steps, 1, n, y0.shape[1], 1, q, p.model.nq, [dist.labels])
    # the physics steps' clock as MuJoCo advances it (time += timestep), the channels and
    # the reference there
    total = n_steps * n_sub
    times = np.cumsum(np.concatenate(([d.time], np.full(total - 1, p.timestep)))) if total else np.zeros(0)
    samples = times[::n_sub]
    rec.T[:] = samples
    refs = np.zeros((n_steps, 2))
    if q:
        if hasattr(ref_of, "many"):  # the reference at every sample at once
            rec.REF[:] = ref_of.many(samples)
        else:
            for k, t in enumerate(samples.tolist()):
                rec.REF[k] = np.asarray(ref_of(t)).reshape(-1)
        refs[:, : min(q, 2)] = rec.REF[:, :2]
    if n_steps:
        rec.Y[0] = y0
    m_vals = compiled_arrays.columns([sig for _, sig, _ in dist.matched], samples, n_steps)
    j_vals = compiled_arrays.columns([sig for _, sig, _ in dist.joint], times, total)
    w_vals = compiled_arrays.columns([sig for _, sig, *_ in dist.wrench], times, total)
    j_dof, w_bid, w_force, w_torque, w_point = dist.kernel_layout()
    m_aid = np.array([aid for aid, _, _ in dist.matched], dtype=np.int64)
    chan = (j_dof, j_vals, w_bid, w_force, w_torque, w_point, w_vals)
    veh = compiled_arrays.vehicle_arrays(p, controller, times, samples)
    absl = compiled_arrays.rig_arrays(p, rig_refusal(p, v) == "")
    sidx, mk = p.loop_sensors(backend.sensors or [])
    A_t, B_t = (v.A, v.B) if truth is None else (truth.A, truth.B)
    B_t = np.ascontiguousarray(np.asarray(B_t, dtype=float).reshape(n, 1))
    view = (
        np.ascontiguousarray(getattr(v, "Sq", np.zeros((n, 0))), dtype=float),  # none: the vehicle's view
        np.ascontiguousarray(getattr(v, "Sv", np.zeros((n, 0))), dtype=float),
        np.ascontiguousarray(A_t, dtype=float),
        B_t,
        np.ascontiguousarray(np.linalg.pinv(B_t)),
    )
    out = tuple(a[:, 0] for a in (rec.X, rec.XD, rec.XH, rec.Y, rec.U, rec.UD, rec.SIG, rec.EH, rec.E, rec.QP))
    SIG, EH, U, UD, XH = out[6], out[7], out[4], out[5], out[2]
    cf, ci, ctl, bl = compiled_arrays.controller_arrays(controller)
    head = (p.model._address, d._address)
    flags = _disable_flags(p.model)
    flags0 = flags.copy()
    fixed = (
        n_sub,
        dist.stale_poses,
        times,
        (d.qpos, d.qvel, d.qacc, d.ctrl, d.sensordata),
        (d.qfrc_applied, d.xfrc_applied, d.xpos, d.xmat, d.xipos),
        (sidx, mk),
        d.warning.number,
        p._watch_idx.astype(np.int64),
        p._warn0.astype(np.int64),
        _fuse(p.model),
        flags,
        view,
        np.asarray(p.act_ids, dtype=np.int64),
        cf,
        ci,
        ctl,
        bl,
        refs,
        m_aid,
        m_vals,
        chan,
        veh,
        absl,
        out,
    )
    # progress as the reference path reports it (after sample 1 and every 1 %); without a
    # progress callback the whole run is one kernel call (each call unboxes ~40 arrays)
    every = max(n_steps // 100, 1) if progress is not None else n_steps
    k, n_done = 0, n_steps
    try:
        while k < n_steps:
            k1 = min(n_steps, 1 if k == 0 and progress is not None else k + every)
            with first_call("run_sample_loop"):  # Ctrl-C held while the kernel loads
                done, status = run_sample_loop(*head, k, k1, *fixed)
            if status == 2:  # the plant ended the run (the ABS wheel stopped) after sample done - 1
                if progress is not None and done == k1:
                    progress(done, n_steps)  # the reference reports it before it sees the end
                n_done = done
                break
            if status == 1:
                compiled_arrays.restore_law(p, veh, absl)
                p._t_start = float(samples[done - 1])
                _channel_records(rec, dist, m_vals, j_vals, w_vals, n_sub, done)
                try:
                    p.check()
                except PlantDiverged as err:
                    err.record = rec.records(done, path="loop")[0]
                    raise
                t_fail = p._t_start + control_period
                raise PlantDiverged(f"{p.where}: plant diverged at t = {t_fail:.6g} s", time=t_fail, joint=None)
            k = done
            if progress is not None:
                progress(k, n_steps)
    finally:
        flags[:] = flags0  # the model's flags as they were, whatever happened on the way
    compiled_arrays.restore_law(p, veh, absl)
    _channel_records(rec, dist, m_vals, j_vals, w_vals, n_sub, n_done)
    if n_done:
        last = n_done - 1
        controller.telemetry = ControlTelemetry(
            sigma=SIG[last : last + 1].copy(),
            e_hat=EH[last : last + 1].copy(),
            u_eq=np.full(1, np.nan),
            u_n=np.full(1, np.nan),
            u=U[last].copy(),
            inside=np.ones(1, dtype=bool),
            x_hat=XH[last : last + 1].copy(),
            u_demand=UD[last].copy(),
        )
    return rec.records(n_done, path="loop")[0]


def _fuse(model) -> np.ndarray:
    """``[integrator, mjWARN_BADQPOS, mjWARN_BADQVEL, mjDSBL_SENSOR]``: the integrator (1 RK4, 2 Euler, 3
    implicit or implicitfast) where a period's first ``mj_step`` may reuse the ground
    truth's ``mj_forward`` of the same state and inputs (no forward-inverse comparison),
    else 0 (the discrete integrator: plain ``mj_step``); see
    :func:`smc_mj.harness._substeps_laws.step_after_forward`."""
    import mujoco

    kinds = mujoco.mjtIntegrator
    codes = {kinds.mjINT_RK4: 1, kinds.mjINT_EULER: 2, kinds.mjINT_IMPLICIT: 3, kinds.mjINT_IMPLICITFAST: 3}
    on = codes.get(int(model.opt.integrator), 0)
    if model.opt.enableflags & mujoco.mjtEnableBit.mjENBL_FWDINV:
        on = 0
    w = mujoco.mjtWarning
    sensor = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    return np.array([on, int(w.mjWARN_BADQPOS), int(w.mjWARN_BADQVEL), sensor], dtype=np.int64)


def _disable_flags(model) -> np.ndarray:
    """``model.opt.disableflags`` as a writable ``int32`` array of one, in the model's
    memory: the kernel turns MuJoCo's sensors off over the physics steps whose sensors
    nobody reads (measured: the vehicle's accelerometer, through ``mj_rnePostConstraint``,
    is 5.6 % of its step). The bindings give the field by value, so it is found next to
    ``opt.gravity`` (an array into the struct) as the one word that follows two marks
    written through them; an empty array where none is (the sensors then stay on)."""
    import ctypes

    opt, start, words = model.opt, model.opt.gravity.ctypes.data, 256  # the mjOption ints follow its floats
    view = np.ctypeslib.as_array((ctypes.c_int32 * words).from_address(start))
    was = opt.disableflags
    seen = []
    for mark in (0x5A5A5A, 0x1B2B3B):
        opt.disableflags = mark
        seen.append(view == mark)
    opt.disableflags = was
    (at,) = np.nonzero(seen[0] & seen[1])
    if at.size != 1 or view[at[0]] != was:
        return np.zeros(0, dtype=np.int32)
    return np.ctypeslib.as_array((ctypes.c_int32 * 1).from_address(start + 4 * int(at[0])))


def _channel_records(rec, dist, m_vals, j_vals, w_vals, n_sub, upto) -> None:
    """The channels' values at the first ``upto`` samples, as the reference records them."""
    cols = {}
    for i, (_, _, label) in enumerate(dist.matched):
        cols[label] = m_vals[:upto, i]
    for i, (_, _, label) in enumerate(dist.joint):
        cols[label] = j_vals[: upto * n_sub : n_sub, i]
    for i, (*_, label) in enumerate(dist.wrench):
        cols[label] = w_vals[: upto * n_sub : n_sub, i]
    for label in dist.labels:
        rec.DIST[0][label][:upto] = cols[label]
