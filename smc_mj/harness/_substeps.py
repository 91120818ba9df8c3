"""The numba kernels (cached on disk): the substep loops (the force channels written before
every physics step and ``mj_step`` called through MuJoCo's C entry point, with no Python in
between; the vehicle's law among them) and the whole sample loop of
:mod:`smc_mj.harness.compiled_loop`. Their per-step helpers are in
:mod:`smc_mj.harness._substeps_laws`, MuJoCo's C entry points in :mod:`smc_mj.harness._substeps_c`
(which loads the MuJoCo library into LLVM's symbol table, so the kernels link ``mj_step`` by
name and their machine code can be cached). Imported only where a compiled path runs
(:mod:`smc_mj.harness.compiled`, :mod:`smc_mj.harness.compiled_loop`, the bench): it imports
numba."""

from __future__ import annotations

import numba
import numpy as np

from smc_mj.harness._substeps_c import STAGE_NONE, STAGE_VEL, bare, mj_forward, mj_forwardSkip, mj_step
from smc_mj.harness._substeps_laws import (
    baseline_after,
    baseline_law,
    forces_at,
    lateral_view,
    rig_speeds,
    step_after_forward,
    vehicle_law,
    view_row,
    write_channels,
)
from smc_mj.harness._substeps_sources import cache_valid

# the SHA-256 of the kernel modules this one calls into (smc_mj.harness._substeps_sources)
SOURCES_SHA256 = "08216599fc557459c8f16b775136e5dfa8130186696e3468d1b751c69686a641"
CACHE = cache_valid("_substeps")  # False while the record is stale: compiled afresh, correct


@numba.njit(cache=CACHE, nogil=True)  # no Python inside: threads (Dask's) run side by side
def run_substeps(m_ptr, d_ptr, n, written, kinematics, frc, chan):
    """``n`` physics steps with the channels' values (``chan``, ``frc``: see
    :func:`write_channels`) ``j_vals (n, J)`` (joints ``j_dof``)
    and ``w_vals (n, K)`` (wrenches on bodies ``w_bid``: ``force``/``torque`` directions
    ``(K, 3)``, application ``point`` in the body frame ``(K, 3)``) written afresh before
    each (before the first only when not ``written``), exactly as
    :meth:`smc_mj.harness.disturbances.DisturbanceSet.apply_forces` does; ``kinematics``: redo the
    poses first (integrators other than RK4)."""
    frc, chan = bare(frc), bare(chan)
    for j in range(n):
        if j > 0 or not written:
            write_channels(m_ptr, d_ptr, j, True, kinematics, frc, chan)
        mj_step(m_ptr, d_ptr)


@numba.njit(cache=CACHE, nogil=True)  # no Python inside: threads (Dask's) run side by side
def run_vehicle_substeps(m_ptr, d_ptr, n, written, kinematics, t0, h, v_ref, v_rate, mj, frc, ip, fp, st, chan):
    """``n`` physics steps ``h`` [s] of the vehicle (:mod:`smc_mj.plants.vehicle`) from
    ``t0`` [s], the clock advanced as MuJoCo advances it (``t += h``): before each (before
    the first only when not ``written``) the applied forces are
    cleared, the vehicle's law adds its forces (``v_ref``, ``v_rate (n,)``: the speed
    profile and its rate at those times; ``ip``, ``fp``, ``st``: :data:`V_INTS`,
    :data:`V_PARAMS`, :data:`V_STATE`, the state updated in place) and the channels add
    theirs, as :meth:`smc_mj.plants.mujoco_plant.MujocoPlant.force_callback`'s writer does.
    ``mj``: ``(qpos, qvel, ctrl)`` of the MjData; ``frc``, ``chan``: see :func:`write_channels`."""
    qpos, qvel, ctrl = mj
    frc, chan = bare(frc), bare(chan)
    qfrc, xfrc = frc[0], frc[1]
    t = t0
    for j in range(n):
        if j > 0 or not written:
            qfrc[:] = 0.0
            xfrc[:, :] = 0.0
            vehicle_law(t, v_ref[j], v_rate[j], qpos, qvel, ctrl, xfrc, ip, fp, st)
            write_channels(m_ptr, d_ptr, j, False, kinematics, frc, chan)
        mj_step(m_ptr, d_ptr)
        t += h


# ---------------------------------------------------------------- the whole sample loop
# Layouts of the controller's numbers for :func:`run_sample_loop`
# (:mod:`smc_mj.harness.compiled_loop` packs them from a SlidingModeController or a baseline).
C_FLOATS = ("beta", "k_l", "k_s", "eps_reach", "alpha", "sigma0", "t0", "rho", "eps_layer", "lo", "hi", "period", "bbm")
C_INTS = ("estimator", "modified", "layer", "limited", "applied", "surface", "order", "law")
# estimator: 0 none, 1 UDE on sigma, 2 augmented observer (x_hat, d_hat); layer: 0 none,
# 1 sat inside, 2 the estimate inside; surface: 0 s x, 1 S x - y_d, 2 b x + z (model following);
# law: 0 the sliding-mode controller, or a baseline (smc_mj.control.controllers.baseline) on
# the state or the observer's x_hat less the reference state x_r: 1 LQR with integral
# action, 2 ADRC, 3 super-twisting; a baseline's numbers (``bl``):
B_FLOATS = ("K_i", "k1", "k2", "beta", "period", "reference_model")


@numba.njit(cache=CACHE, nogil=True)  # no Python inside: threads (Dask's) run side by side
def run_sample_loop(
    m_ptr,
    d_ptr,
    k0,
    k1,
    n_sub,
    kinematics,
    times,
    mj,
    frc,
    sens,
    warn,
    watch,
    warn0,
    fuse,
    dflags,
    view,
    act,
    cf,
    ci,
    ctl,
    bl,
    REF,
    m_aid,
    m_vals,
    chan,
    veh,
    absl,
    out,
):
    """Control samples ``k0 .. k1 - 1`` of :func:`smc_mj.harness.runner._loop` for a single-input
    sliding-mode controller on a linear state view, every step as the reference path
    takes it. The measurement: the state ``x = Sq qpos + Sv qvel`` or, with sensors
    (``sens = (sidx, mk)``: sensor ``i`` of kind ``mk[i]`` reads ``sensordata[sidx[i]]``,
    see :meth:`smc_mj.plants.mujoco_plant.MujocoPlant.loop_sensors`), the channels written
    at the sample, ``mj_forward`` and the sensors (``Y[0]`` is the reset's). The controller (``cf``/``ci``:
    :data:`C_FLOATS`, :data:`C_INTS`): the surface on the state or the observer's
    ``x_hat`` (``s``, ``sA``; ``S x - y_d`` with ``REF[k] = [y_d, y_d']``; ``b x + z`` with
    ``z_mf`` advanced in place by ``-T (bAm x + bbm u_m)``, ``u_m = REF[k, 0]``), modified
    by ``sigma0 e^(-alpha (t - t0))``; the estimate from the UDE (``est_c``) or the
    observer's ``d_hat_1`` (a sampled block: ``est_state`` advanced in place by
    ``est_stacked``); the reaching law, the boundary layer and the input range. Then
    ``ctrl`` (actuator ``act``, matched channels ``m_aid`` with values ``m_vals (N, M)``),
    the force channels at the sample, ``mj_forward`` (with sensors, whose pass ran on this
    state, ``mj_forwardSkip`` from the velocity stage: the same numbers, tested against the
    reference path), the true ``x' = Sq qvel + Sv qacc``
    and ``e = B_t^+ (x' - A_t x - B_t u)``; the records; the ``n_sub`` physics steps at
    ``times (N n_sub,)`` with the channels written before each but the first
    (:func:`write_channels`); the divergence check: a MuJoCo warning count
    (``warn[watch]``) above ``warn0`` or a non-finite ``qpos``/``qvel``/``qacc`` (hinge and
    slide joints: ``nq = nv``). With ``fuse[0]`` (RK4, Euler or implicit) the period's
    first step reuses the truth's forward pass (:func:`step_after_forward`); with
    ``dflags`` (the model's ``opt.disableflags``, one ``int32``; empty: left alone) the
    sensors are off (``fuse[3]``, mjDSBL_SENSOR) over the physics steps, where nobody
    reads them, but the call's last (the ABS rig's law reads one: on there). Returns
    the samples done (``k1``, or the diverged sample + 1) and a status (below). Tuples:
    ``mj = (qpos, qvel, qacc, ctrl, sensordata)``; ``frc``, ``chan``: see
    :func:`write_channels`; ``view = (Sq, Sv, A_t, B_t, Bpinv_t)``;
    ``ctl = (s, sA, bAm, z_mf, est_c, est_state, est_stacked)``; with ``ci[7]`` a baseline
    (:data:`C_INTS`) instead, :func:`baseline_law` on ``bl = (bf, gain, row, setpoint, A, Bp,
    A_m, b_m, rm_state, rm_stacked, integral)`` (:data:`B_FLOATS`) and the observer as
    above, fed the applied ``u``; ``out = (X, XD, XH, Y, U,
    UD, SIG, EH, E, QP)``. ``veh = (ip, fp, st, v_ref, v_rate, OFF, LIM, Dv)``: with a
    vehicle (``ip.size``; :data:`V_INTS`, :data:`V_PARAMS`, :data:`V_STATE`, the speed
    profile at every physics step) its law writes forces with the channels (before the
    sensors, the truth and every step), the state is its lateral view, ``ctrl = u +
    OFF[k]`` (the driver's angle), sensor kind 1 is ``sensordata[sidx[i]]`` less ``Dv[0]``
    times the road-wheel angle, kind 2 that angle; ``LIM (N, 2)``
    (or no rows: the constant range) is the input range at each sample. ``absl = (aip,
    afp, ast, buf, act, act_dot)``: with the ABS rig (``aip.size``; :data:`A_INTS`,
    :data:`A_PARAMS`, :data:`A_STATE`, a scratch ``(12,)``) its law writes forces the same
    way, the state is the slip view, ``ctrl = b(u)``, sensor kind 3 is the slip, and the
    run ends when the car wheel's rim speed is below ``stop_speed``. Returns the samples
    done and 0, 1 (diverged) or 2 (the rig stopped: the run ends there)."""
    # the tuples the per-step helpers take, of uncounted views (see bare)
    mj, frc, chan, veh, absl, bl = bare(mj), bare(frc), bare(chan), bare(veh), bare(absl), bare(bl)
    qpos, qvel, qacc, ctrl, sensordata = mj
    Sq, Sv, A_t, B_t, Bpinv_t = view
    s, sA, bAm, z_mf, est_c, est_state, est_stacked = ctl
    law = ci[7]
    X, XD, XH, Y, U, UD, SIG, EH, E, QP = out
    n, nq = Sq.shape[0], qpos.size
    xr, xrd, rbuf = np.zeros(n), np.zeros(n), np.zeros(n)  # a baseline's x_r, x_r', scratch
    nz = est_state.size
    kind, order = ci[0], ci[6]
    nin = est_stacked.shape[0] - nz
    buf = np.empty(nz + nin)
    x = np.empty(n)
    xs = np.empty(n)
    beta, k_l, k_s, eps_r, alpha, sigma0, t0 = cf[0], cf[1], cf[2], cf[3], cf[4], cf[5], cf[6]
    rho, eps_b, lo, hi, period, bbm = cf[7], cf[8], cf[9], cf[10], cf[11], cf[12]
    p = Y.shape[1]
    sidx, mk = sens
    vip, vst, OFF, LIM, Dv = veh[0], veh[2], veh[5], veh[6], veh[7]
    vehicle = vip.size > 0
    aip, afp, act_, act_dot = absl[0], absl[1], absl[4], absl[5]
    rig = aip.size > 0
    reads_sensors = rig  # a plant law that reads sensordata at every step: the ABS rig's
    quiet = dflags.size > 0 and not reads_sensors  # the steps' sensors off (below)
    flags0 = dflags[0] if dflags.size else 0
    z1 = z2 = 1.0  # the rig's speeds at the sample (set before use)
    for k in range(k0, k1):
        t = times[k * n_sub]
        if vehicle:
            lateral_view(qpos, qvel, qacc, vip, x, x, False)
        elif rig:
            z1, z2 = rig_speeds(qvel, aip)  # SlipView.state; its rate below, on the same state
            x[0], x[1] = 1.0 - afp[0] * z1 / (afp[1] * z2), act_[aip[6]]
        else:
            for i in range(n):
                x[i] = view_row(Sq, Sv, qpos, qvel, i)
        if LIM.shape[0]:
            lo, hi = LIM[k, 0], LIM[k, 1]
        if sidx.size:
            if k > 0:  # the reset's measurement is sample 0's
                forces_at(m_ptr, d_ptr, t, k * n_sub, kinematics, mj, frc, chan, veh, absl)
                mj_forward(m_ptr, d_ptr)
                for i in range(p):
                    if mk[i] == 0:
                        Y[k, i] = sensordata[sidx[i]]
                    elif mk[i] == 1:
                        Y[k, i] = sensordata[sidx[i]] - Dv[0] * vst[0]
                    elif mk[i] == 2:
                        Y[k, i] = vst[0]
                    else:  # the ABS slip from the wheel-speed sensors
                        sv = sensordata
                        Y[k, i] = 1.0 - afp[7] * (sv[aip[8]] - sv[aip[10]]) / sv[aip[9]]
        else:
            for i in range(n):
                Y[k, i] = x[i]
        # the controller: the state its law sees (the observer's x_hat, or the state)
        for i in range(n):
            xs[i] = est_state[i] if kind == 2 else x[i]
        phi = 0.0
        if law:  # a baseline (BaselineController.update)
            sigma, e_hat, u_d = baseline_law(law, xs, REF[k, 0], xr, xrd, bl, est_state[n] if order else 0.0)
        else:  # SlidingModeController.update
            sigma = 0.0
            for i in range(n):
                sigma += xs[i] * s[i]
                phi += xs[i] * sA[i]
            if ci[5] == 1:
                sigma = sigma - REF[k, 0]
                phi = phi - REF[k, 1]
            elif ci[5] == 2:
                um = REF[k, 0]
                xam = 0.0
                for i in range(n):
                    xam += xs[i] * bAm[i]
                sigma = sigma + z_mf[0]
                phi = phi - xam - bbm * um
            if ci[1]:
                decay = sigma0 * np.exp(-alpha * (t - t0))
                sigma = sigma - decay
                phi = phi + alpha * decay
            e_hat = 0.0
            if kind == 1:
                e_hat = (sigma * est_c[0] + est_state[0]) / beta
            elif kind == 2 and order:
                e_hat = est_state[n]
            reach = k_l * sigma
            if k_s:
                r = sigma / eps_r
                reach = reach + k_s * min(max(r, -1.0), 1.0)
            u_eq = -(phi + reach) / beta
            if ci[2] == 0:
                u_n = -e_hat
            else:
                sb = sigma * beta
                if abs(sb) <= eps_b:
                    u_n = -rho * sb / eps_b if ci[2] == 1 else -e_hat
                else:
                    u_n = -rho * np.sign(sb)
            u_d = u_eq + u_n
        u = u_d  # the input range
        if ci[3]:
            if u < lo:
                u = lo
            if u > hi:
                u = hi
        if law:
            baseline_after(law, sigma, u, u_d, REF[k, 0], bl, rbuf)
        seen = u if ci[4] else u_d
        for i in range(n):
            XH[k, i] = xs[i]
        if ci[5] == 2:  # the surface's own state, before the observer moves x_hat
            xam = 0.0
            for i in range(n):
                xam += xs[i] * bAm[i]
            z_mf[0] = z_mf[0] - period * (xam + bbm * REF[k, 0])
        if kind:
            for i in range(nz):
                buf[i] = est_state[i]
            if kind == 1:
                buf[nz] = sigma
                buf[nz + 1] = phi + beta * seen
            else:
                buf[nz] = seen
                for i in range(p):
                    buf[nz + 1 + i] = Y[k, i]
            for j in range(nz):
                acc = 0.0
                for i in range(nz + nin):
                    acc += buf[i] * est_stacked[i, j]
                est_state[j] = acc
        # inputs and disturbances of this sample, the ground truth
        ctrl[:] = 0.0
        if rig:  # b(u) of (4.74): b1 u + b2 above the dead zone u0
            ctrl[act[0]] = afp[3] * u + afp[4] if u >= afp[5] else 0.0
        else:
            ctrl[act[0]] = u + OFF[k] if OFF.size else u
        for c in range(m_aid.size):
            ctrl[m_aid[c]] += m_vals[k, c]
        forces_at(m_ptr, d_ptr, t, k * n_sub, kinematics, mj, frc, chan, veh, absl)
        # the sensors of this pass: read by nobody (the measurement was taken before it, the
        # next physics step's forward pass computes its own) but the ABS rig's law, which
        # reads the normal-force sensor; skipped, except at the call's last sample, so that
        # the MjData a call leaves is the reference path's
        skip = 0 if reads_sensors or k == k1 - 1 else 1
        if sidx.size and k > 0:
            # the sensors' forward pass ran on this very qpos, qvel: what its position and
            # velocity stages computed holds; only what ctrl and the applied forces reach
            # (actuation, acceleration, constraint forces) runs again
            mj_forwardSkip(m_ptr, d_ptr, STAGE_VEL, skip)
        else:
            mj_forwardSkip(m_ptr, d_ptr, STAGE_NONE, skip)  # mj_forward, without the sensors when skip
        if vehicle:
            lateral_view(qpos, qvel, qacc, vip, x, XD[k], True)
        elif rig:
            a1, a2 = rig_speeds(qacc, aip)
            XD[k, 0] = -afp[0] / afp[1] * (a1 / z2 - z1 * a2 / z2**2.0)
            XD[k, 1] = act_dot[aip[6]]
        for i in range(n):
            if not vehicle and not rig:
                XD[k, i] = view_row(Sq, Sv, qvel, qacc, i)
            X[k, i] = x[i]
        for c in range(E.shape[1]):
            acc = 0.0
            for i in range(n):
                ax = 0.0
                for j in range(n):
                    ax += A_t[i, j] * x[j]
                r = XD[k, i] - ax - B_t[i, 0] * u
                acc += Bpinv_t[c, i] * r
            E[k, c] = acc
        U[k, 0], UD[k, 0], SIG[k], EH[k] = u, u_d, sigma, e_hat  # e_hat: the estimate u used
        for j in range(nq):
            QP[k, j] = qpos[j]
        # the control period; its first step starts from the ground truth's forward pass.
        # MuJoCo's sensors at its steps are read by nobody (the next sample's measurement
        # runs its own forward pass) but the ABS rig's law: off (mjDSBL_SENSOR in
        # ``dflags``, the model's disableflags), except at the call's last step
        if quiet:
            dflags[0] = flags0 | fuse[3]
        for j in range(n_sub):
            if quiet and k == k1 - 1 and j == n_sub - 1:
                dflags[0] = flags0
            if j > 0:
                forces_at(m_ptr, d_ptr, times[k * n_sub + j], k * n_sub + j, kinematics, mj, frc, chan, veh, absl)
                mj_step(m_ptr, d_ptr)
            elif fuse[0]:
                step_after_forward(m_ptr, d_ptr, warn, fuse)
            else:
                mj_step(m_ptr, d_ptr)
        if quiet:
            dflags[0] = flags0
        total = 0.0
        for j in range(nq):
            total += qacc[j] + qvel[j] + qpos[j]
        bad = not np.isfinite(total)
        for w in range(warn0.size):
            if warn[watch[w]] > warn0[w]:
                bad = True
        if bad:
            return k + 1, 1
        if rig and afp[0] * rig_speeds(qvel, aip)[0] < afp[6]:  # the car wheel's rim has stopped
            return k + 1, 2
    return k1, 0
