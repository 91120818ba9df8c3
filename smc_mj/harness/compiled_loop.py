"""The whole closed loop compiled: every control sample of a run in one numba kernel (the
body :func:`smc_mj.harness._loop.sample_loop`, compiled and cached per controller law and
plant by :mod:`smc_mj.harness.kernel_entry`) that calls ``mj_forward`` and ``mj_step`` through
MuJoCo's C entry points, for the runs it covers (:func:`smc_mj.harness.compiled_cover.parts`):

* a controller whose ``compiled_law()`` gives a :class:`~smc_mj.kernels.CompiledLaw` (one
  run, one input): the sliding-mode controller of :mod:`smc_mj.control.controllers.smc`
  (the linear, output-tracking, model-following and modified surfaces, the reaching law,
  the boundary layer, the UDE of any order or the augmented observer), the baselines (LQR
  with integral action, ADRC, super-twisting), the terminal SMC family, and any family
  that writes one;
* a plant whose ``loop_kernel()`` gives a :class:`~smc_mj.kernels.PlantKernel`: a linear
  state view of hinge and slide joints with plain sensors, the single-track vehicle
  (chapter 5, its force law in :mod:`smc_mj.plants.vehicle`), the ABS rig (chapter 4, in
  :mod:`smc_mj.plants.abs_rig`);
* disturbance channels (matched, joint, body) whose signals are functions of time alone:
  their values at every physics step of the run are evaluated at once beforehand (each as
  it is at that instant, to the bit), and written as the reference path writes them.

Every step is the reference path's (:func:`smc_mj.harness.runner._loop`), which stays: the
tests run the covered scenarios both ways and the recorded arrays agree to 1e-9 of their
scale (matrix products summed in another order differ in the last bits; the super-twisting
law's ``|sigma|^(1/2)`` amplifies those without bound near ``sigma = 0``: its runs agree as
chattering runs are compared, in RMS and ultimate bounds). Each run also checks the compiled
law against the controller's own Python law on its first samples (:func:`check_twin`): a
compiled law that disagrees is an error, never another experiment. ``SMC_MJ_COMPILED``
(:mod:`smc_mj.harness.compiled`) chooses: ``0`` never, ``1`` wherever it applies, ``auto``
for runs of at least ``AUTO_MIN_SAMPLES`` samples (``AUTO_MIN_SAMPLES_COLD`` before the
entry is in the on-disk cache; both in :mod:`smc_mj.harness.compiled_cover`), so that
loading numba and the kernel never makes a short run slower.
"""

from __future__ import annotations

import copy

import numpy as np

from smc_mj.harness.compiled_cover import (  # noqa: F401
    AUTO_MIN_SAMPLES,
    AUTO_MIN_SAMPLES_COLD,
    parts,
    path_for,
    use_for,
    why_not,
)

CHECKED = 2  # the first samples on which the compiled law is checked against the Python law


def run(backend, v, controller, *, duration, control_period, reference, controller_reset, progress, truth=None):
    """The run of :func:`smc_mj.harness.runner._loop` on the compiled loop: the same
    :class:`~smc_mj.harness.runner.Record`, and the same :class:`~smc_mj.errors.PlantDiverged`
    (with ``err.record``, the samples up to it) if the plant diverges."""
    from smc_mj.control.controllers.smc import ControlTelemetry
    from smc_mj.errors import ConfigError, PlantDiverged
    from smc_mj.harness import kernel_entry
    from smc_mj.harness._loop import DIVERGED, STOPPED, Channels, LoopOut, LoopRun, Truth
    from smc_mj.harness.compiled import first_call
    from smc_mj.harness.record import _Recording
    from smc_mj.plants.mujoco_c import mj_arrays

    p, dist, d = backend.plant, backend.dist, backend.plant.data
    n_steps = int(round(duration / control_period))
    n, n_sub = len(v.names), p.substeps
    y0 = np.array(backend.measure(), dtype=float)  # the reset's measurement is sample 0's
    ref_of = reference if reference is not None else (lambda t: None)
    controller.reset(0.0, y0, ref_of(0.0), **(controller_reset or {}))
    twin = copy.deepcopy(controller)  # the Python law, checked against the compiled one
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
    got = parts(backend, v, controller, corruptions=(), truth=truth, times=times, samples=samples)
    if isinstance(got, str):
        raise ConfigError(f"the compiled loop does not cover this run ({got}): run it with SMC_MJ_COMPILED=0")
    law, pk = got
    m_vals = columns([sig for _, sig, _ in dist.matched], samples, n_steps)
    j_vals = columns([sig for _, sig, _ in dist.joint], times, total)
    w_vals = columns([sig for _, sig, *_ in dist.wrench], times, total)
    j_dof, w_bid, w_force, w_torque, w_point = dist.kernel_layout()
    m_aid = np.array([aid for aid, _, _ in dist.matched], dtype=np.int64)
    chan = Channels(j_dof, j_vals, w_bid, w_force, w_torque, w_point, w_vals, m_aid, m_vals)
    A_t, B_t = (v.A, v.B) if truth is None else (truth.A, truth.B)
    B_t = np.ascontiguousarray(np.asarray(B_t, dtype=float).reshape(n, 1))
    truth_rec = Truth(np.ascontiguousarray(A_t, dtype=float), B_t, np.ascontiguousarray(np.linalg.pinv(B_t)))
    out = LoopOut(*(a[:, 0] for a in (rec.X, rec.XD, rec.XH, rec.Y, rec.U, rec.UD, rec.SIG, rec.EH, rec.E, rec.QP)))
    flags = _disable_flags(p.model)
    flags0 = flags.copy()
    watch, warn0 = p.watched_warnings()
    lim = controller.limits
    if pk.limits is not None:
        LIM = pk.limits
    else:
        LIM = np.empty((n_steps, 2))
        LIM[:, 0], LIM[:, 1] = (-np.inf, np.inf) if lim is None else (float(lim.lo[0]), float(lim.hi[0]))
    run_rec = LoopRun(
        m_ptr=p.model._address,
        d_ptr=d._address,
        n_sub=n_sub,
        kinematics=dist.stale_poses,
        times=times,
        refs=refs,
        lim=LIM,
        act=int(p.act_ids[0]),
        fuse=_fuse(p.model),
        dflags=flags,
        watch=watch,
        warn0=warn0,
        reads_sensors=pk.reads_sensors,
        measured=backend.sensors is not None,
    )
    mj = mj_arrays(d)
    entry = kernel_entry.loop_for(law, pk)
    # progress as the reference path reports it (after sample 1, every 1 % and the last);
    # the first CHECKED samples in calls of their own, then checked against the Python law
    every = max(n_steps // 100, 1) if progress is not None else n_steps
    ends = sorted({min(e, n_steps) for e in (1, CHECKED, *range(1, n_steps + 1, every), n_steps)})
    k, n_done, checked = 0, n_steps, n_steps == 0
    try:
        for k1 in ends:
            with first_call(f"compiled loop {id(entry)}"):  # Ctrl-C held while this entry loads
                done, status = kernel_call(entry, run_rec, k, k1, mj, chan, truth_rec, law.record, pk.record, out)
            if not checked and (done >= min(CHECKED, n_steps) or status):
                check_twin(twin, rec, samples, ref_of, min(done, CHECKED))
                checked = True
            if status == STOPPED:  # the plant ended the run after sample done - 1
                if progress is not None and _reports(done, n_steps, every):
                    progress(done, n_steps)  # the reference reports it before it sees the end
                n_done = done
                break
            if status == DIVERGED:
                _restore(pk)
                _channel_records(rec, dist, m_vals, j_vals, w_vals, n_sub, done)
                t_start = float(samples[done - 1])
                try:
                    p.check(period_start=t_start)
                except PlantDiverged as err:
                    err.record = rec.records(done, path="loop")[0]
                    raise
                t_fail = t_start + control_period
                raise PlantDiverged(f"{p.where}: plant diverged at t = {t_fail:.6g} s", time=t_fail, joint=None)
            k = done
            if progress is not None and _reports(k, n_steps, every):
                progress(k, n_steps)
    finally:
        flags[:] = flags0  # the model's flags as they were, whatever happened on the way
    _restore(pk)
    _channel_records(rec, dist, m_vals, j_vals, w_vals, n_sub, n_done)
    if n_done:
        last = n_done - 1
        SIG, EH, U, UD, XH = out.SIG, out.EH, out.U, out.UD, out.XH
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


def kernel_call(entry, *args):
    """``entry(*args)``: one call of the compiled loop (a function of its own, so that the
    bench's breakdown can time the kernel apart from the packing around it)."""
    return entry(*args)


def _reports(k: int, n_steps: int, every: int) -> bool:
    """Whether the reference path reports progress after ``k`` samples (after sample 1, every
    ``every`` samples from there, and the last)."""
    return (k - 1) % every == 0 or k == n_steps


def _restore(pk) -> None:
    if pk.restore is not None:
        pk.restore()


def check_twin(twin, rec, samples, ref_of, upto: int) -> None:
    """The controller's Python law (``twin``, a copy taken at the reset) on the measurements
    the compiled loop recorded at its first ``upto`` samples: its ``u`` and ``sigma`` must be
    the compiled law's (to 1e-9 of their scale), else a :class:`~smc_mj.errors.ConfigError`
    naming the sample and both numbers."""
    from smc_mj.errors import ConfigError

    for k in range(upto):
        t = float(samples[k])
        u = float(np.asarray(twin.update(t, rec.Y[k], ref_of(t)), dtype=float).reshape(-1)[0])
        tel = getattr(twin, "telemetry", None)
        pairs = [("u", u, float(rec.U[k, 0, 0]))]
        if tel is not None:
            pairs.append(("sigma", float(np.asarray(tel.sigma).reshape(-1)[0]), float(rec.SIG[k, 0])))
        for name, py, fast in pairs:
            if not (abs(py - fast) <= 1e-9 * max(1.0, abs(py)) or (np.isnan(py) and np.isnan(fast))):
                raise ConfigError(
                    f"controller: {type(twin).__name__}'s compiled law disagrees with its Python law at sample {k} "
                    f"(t = {t:.6g} s): {name} = {fast!r} compiled, {py!r} Python; fix compiled_law() or return "
                    "NotCompiled from it"
                )


def columns(sigs, t, n: int) -> np.ndarray:
    """The signals' values at the times ``t`` as columns ``(n, len(sigs))``."""
    if not sigs:
        return np.zeros((n, 0))
    return np.ascontiguousarray(
        np.stack([np.broadcast_to(np.asarray(sig(t, None), dtype=float), (n,)) for sig in sigs], axis=1)
    )


def _fuse(model) -> np.ndarray:
    """``[integrator, mjWARN_BADQPOS, mjWARN_BADQVEL, mjDSBL_SENSOR]``: the integrator (1 RK4, 2 Euler, 3
    implicit or implicitfast) where a period's first ``mj_step`` may reuse the ground
    truth's ``mj_forward`` of the same state and inputs (no forward-inverse comparison),
    else 0 (the discrete integrator: plain ``mj_step``); see
    :func:`smc_mj.harness._loop.step_after_forward`."""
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
