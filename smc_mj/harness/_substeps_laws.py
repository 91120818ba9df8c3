"""What the numba kernels do at a physics step besides stepping: the channels' writes, the
vehicle's force law and the ABS rig's wheel law (the same operations in the same order as
the plants' Python laws), and ``mj_step`` on a state whose ``mj_forward`` has just run; and
at a control sample: the linear and the vehicle's state views, and the baselines' laws."""

from __future__ import annotations

import numba
import numpy as np

from smc_mj.harness._substeps_c import (
    mj_applyFT,
    mj_checkAcc,
    mj_checkPos,
    mj_checkVel,
    mj_Euler,
    mj_forward,
    mj_implicit,
    mj_kinematics,
    mj_RungeKutta,
)
from smc_mj.harness._substeps_sources import cache_valid

# the SHA-256 of the kernel modules this one calls into (smc_mj.harness._substeps_sources)
SOURCES_SHA256 = "d4e4514e5a6e6193138b401c727a639853d5f105bf9a0eb471bc2fe63076445e"
CACHE = cache_valid("_substeps_laws")  # False while the record is stale: compiled afresh, correct

# ---------------------------------------------------------------- the channels' writes


@numba.njit(cache=CACHE)
def write_channels(m_ptr, d_ptr, j, clear, kinematics, frc, chan):
    """Physics step ``j``'s channel values written as
    :meth:`smc_mj.harness.disturbances.DisturbanceSet.apply_forces` does: joint torques into
    ``qfrc`` and body wrenches (at their current pose, redone first when ``kinematics``)
    into ``xfrc``, each array cleared first when ``clear`` and its kind is present.
    ``frc``: ``(qfrc_applied, xfrc_applied, xpos, xmat, xipos)`` of the MjData; ``chan``:
    ``(j_dof, j_vals, w_bid, w_force, w_torque, w_point, w_vals)``, the channels."""
    qfrc, xfrc, xpos, xmat, xipos = frc
    j_dof, j_vals, w_bid, w_force, w_torque, w_point, w_vals = chan
    if j_dof.size:
        if clear:
            qfrc[:] = 0.0
        for c in range(j_dof.size):
            qfrc[j_dof[c]] += j_vals[j, c]
    if w_bid.size:
        if kinematics:
            mj_kinematics(m_ptr, d_ptr)
        if clear:
            xfrc[:, :] = 0.0
        for c in range(w_bid.size):
            b = w_bid[c]
            v = w_vals[j, c]
            # r = xpos + R point - xipos (R row-major in xmat), no allocation
            px, py, pz = w_point[c, 0], w_point[c, 1], w_point[c, 2]
            rx = xpos[b, 0] + (xmat[b, 0] * px + xmat[b, 1] * py + xmat[b, 2] * pz) - xipos[b, 0]
            ry = xpos[b, 1] + (xmat[b, 3] * px + xmat[b, 4] * py + xmat[b, 5] * pz) - xipos[b, 1]
            rz = xpos[b, 2] + (xmat[b, 6] * px + xmat[b, 7] * py + xmat[b, 8] * pz) - xipos[b, 2]
            fx, fy, fz = v * w_force[c, 0], v * w_force[c, 1], v * w_force[c, 2]
            xfrc[b, 0] += fx
            xfrc[b, 1] += fy
            xfrc[b, 2] += fz
            xfrc[b, 3] += v * w_torque[c, 0] + (ry * fz - rz * fy)
            xfrc[b, 4] += v * w_torque[c, 1] + (rz * fx - rx * fz)
            xfrc[b, 5] += v * w_torque[c, 2] + (rx * fy - ry * fx)


# ---------------------------------------------------------------- the vehicle's force law
# Layouts of the arrays :class:`smc_mj.plants.vehicle.VehiclePlant` packs for the kernel
# (its ``law_*`` methods): integers, parameters and the law's state (read and written).
V_INTS = ("q_yaw", "d_x", "d_y", "d_yaw", "body", "steer_id", "linear")
V_PARAMS = ("l_f", "l_r", "a_f", "a_r", "C_f", "C_r", "mu", "F_zf", "F_zr", "shape", "mass", "speed_gain", "rate_max")
V_STATE = ("steer", "steer_prev", "t_steer", "t_prev", "fresh", "limited", "steps", "hits", "F_f", "F_r", "t_tyre")
V_STATE += ("delta_seen", "cos_delta")  # the kernel's own: cos(delta) while delta holds


@numba.njit(cache=CACHE)
def steady_force(alpha, C, F_z, linear, mu, shape):
    if linear:
        return mu * C * alpha
    B = C / (shape * F_z)
    return mu * F_z * np.sin(shape * np.arctan(B * alpha))


@numba.njit(cache=CACHE)
def vehicle_law(t, v_ref, v_rate, qpos, qvel, ctrl, xfrc, ip, fp, st):
    """:meth:`smc_mj.plants.vehicle.VehiclePlant._forces` at time ``t`` with the speed
    profile's ``v_ref``/``v_rate`` there: the steering rate limit, the tyre lag, the
    lateral tyre forces and the speed loop, added to ``xfrc``; the same operations in the
    same order."""
    l_f, l_r, a_f, a_r, C_f, C_r = fp[0], fp[1], fp[2], fp[3], fp[4], fp[5]
    mu, F_zf, F_zr, shape, mass, gain, rate_max = fp[6], fp[7], fp[8], fp[9], fp[10], fp[11], fp[12]
    yaw = qpos[ip[0]]
    c, s = np.cos(yaw), np.sin(yaw)
    xd, yd = qvel[ip[1]], qvel[ip[2]]
    vx, vy, r = c * xd + s * yd, -s * xd + c * yd, qvel[ip[3]]
    # the road-wheel angle (VehiclePlant.steer_angle)
    demand = ctrl[ip[5]]
    if t < st[2]:  # the clock went back
        st[0] = st[1] = st[2] = st[3] = 0.0
        st[4], st[5], st[6], st[7] = 1.0, 0.0, 0.0, 0.0
    if t > st[2]:
        if st[4] == 0.0:
            st[6] += 1.0
            st[7] += st[5]
        st[1], st[3] = st[0], st[2]
        st[2], st[4] = t, 0.0
    if st[4] != 0.0:
        st[0], st[5] = demand, 0.0
        delta = demand
    else:
        step = rate_max * (t - st[3])
        move = demand - st[1]
        limited = abs(move) > step * (1 + 1e-9)
        st[5] = 1.0 if limited else 0.0
        st[0] = st[1] + (np.copysign(step, move) if limited else move)
        delta = st[0]
    h = t - st[10]
    if h > 0:  # the tyre lag advances once per physics step (the slips are read only here)
        vxa = max(abs(vx), 0.5)
        alpha_f = delta - np.arctan2(vy + l_f * r, vxa)
        alpha_r = -np.arctan2(vy - l_r * r, vxa)
        e_f = np.exp(-h * vxa / a_f)
        e_r = e_f if a_r == a_f else np.exp(-h * vxa / a_r)  # the same number when a_r = a_f
        st[8] += (1.0 - e_f) * (steady_force(alpha_f, C_f, F_zf, ip[6], mu, shape) - st[8])
        st[9] += (1.0 - e_r) * (steady_force(alpha_r, C_r, F_zr, ip[6], mu, shape) - st[9])
        st[10] = t
    Ff, Fr = st[8], st[9]
    fbx = mass * (v_rate + gain * (v_ref - vx) - vy * r)
    if delta != st[11]:  # cos(delta), kept while the road-wheel angle holds (NaN at first)
        st[11], st[12] = delta, np.cos(delta)
    cos_delta = st[12]
    fby = Ff * cos_delta + Fr
    b = ip[4]
    xfrc[b, 0] += c * fbx - s * fby
    xfrc[b, 1] += s * fbx + c * fby
    xfrc[b, 5] += l_f * Ff * cos_delta - l_r * Fr


# The ABS rig's law (:mod:`smc_mj.plants.abs_rig`, :mod:`smc_mj.plants.friction`): layouts
A_INTS = ("dof_road", "dof_lever", "dof_wheel", "b_road", "b_wheel", "fn_adr", "act_adr", "friction")
A_INTS += ("car_speed", "road_speed", "lever_rate")  # sensordata indices of the slip sensor
A_PARAMS = ("r1", "r2", "grade_torque", "b1", "b2", "u0", "stop_speed", "r12", "scale", "c0", "c1", "c2", "c3")
A_PARAMS += ("c4", "c5")  # the friction curve's coefficients (friction: 0 Inteco, 1 magic formula, 2 Burckhardt)
A_STATE = ("normal_force", "contacts_over_one")


@numba.njit(cache=CACHE)
def friction(lam, kind, fp):
    """``mu(lambda)`` of the friction curves (:mod:`smc_mj.plants.friction`), the same
    operations in the same order; coefficients from ``fp[9]``."""
    c = fp[9:]
    if kind == 1:  # magic formula: scale D sin(C atan(B l - E (B l - atan(B l))))
        bl = c[2] * lam
        return fp[8] * c[0] * np.sin(c[1] * np.arctan(bl - c[3] * (bl - np.arctan(bl))))
    x = abs(lam)
    if kind == 0:  # Inteco: w4 x^p / (a + x^p) + w3 x^3 + w2 x^2 + w1 x; c = a, p, w1, w2, w3, w4
        curve = c[5] * x ** c[1] / (c[0] + x ** c[1]) + c[4] * x**3.0 + c[3] * x**2 + c[2] * x
    else:  # Burckhardt: c1 (1 - exp(-c2 x)) - c3 x
        curve = c[0] * (1.0 - np.exp(-c[1] * x)) - c[2] * x
    return fp[8] * (np.sign(lam) * curve)


@numba.njit(cache=CACHE)
def rig_speeds(qvel, ip):
    """:meth:`smc_mj.plants.abs_rig.ABSRigPlant.speeds`: the car wheel's angular speed
    relative to the lever ``z1`` and the road wheel's ``z2`` [rad/s]."""
    return qvel[ip[2]] - qvel[ip[1]], qvel[ip[0]]


@numba.njit(cache=CACHE)
def abs_law(m_ptr, d_ptr, qvel, sensordata, xpos, qfrc, ip, fp, st, buf):
    """:meth:`smc_mj.plants.abs_rig.ABSRigPlant._forces`: the tangential force ``mu(lambda)
    F_n`` at the contact point (+x on the car wheel, -x on the road wheel, by
    ``mj_applyFT``) and the road-gradient torque, added to ``qfrc``; ``F_n`` from the
    ``wheel_normal_force`` contact sensor of the last forward pass (what
    ``mj_contactForce`` gives there; more than one contact is flagged in ``st[1]``)."""
    z1, z2 = rig_speeds(qvel, ip)
    found = sensordata[ip[5]]
    fn = sensordata[ip[5] + 1] if found > 0 else 0.0
    if found > 1:
        st[1] = 1.0
    st[0] = fn
    lam = 1.0 - fp[0] * z1 / (fp[1] * z2) if z2 > 1e-9 else 0.0
    ft = friction(lam, ip[7], fp) * fn
    b = ip[3]
    buf[0], buf[1], buf[2] = ft, 0.0, 0.0  # the force on the car wheel
    buf[3], buf[4], buf[5] = 0.0, 0.0, 0.0  # no torque
    buf[6], buf[7], buf[8] = xpos[b, 0] + 0.0, xpos[b, 1] + 0.0, xpos[b, 2] + fp[1]  # the contact point
    buf[9], buf[10], buf[11] = -ft, -0.0, -0.0  # the reaction on the road wheel
    a = buf.ctypes.data
    q = qfrc.ctypes.data
    mj_applyFT(m_ptr, d_ptr, a, a + 24, a + 48, ip[4], q)
    mj_applyFT(m_ptr, d_ptr, a + 72, a + 24, a + 48, ip[3], q)
    qfrc[ip[0]] -= fp[2]


@numba.njit(cache=CACHE)
def forces_at(m_ptr, d_ptr, t, j, kinematics, mj, frc, chan, veh, absl):
    """The applied forces of physics step ``j`` at ``t`` [s]: the channels alone (cleared
    first), or, with a plant law (the vehicle's ``veh``, the ABS rig's ``absl``), the
    arrays cleared, the law's forces, then the channels added, as
    :meth:`~smc_mj.plants.mujoco_plant.MujocoPlant.force_callback`."""
    ip, fp, st, v_ref, v_rate = veh[0], veh[1], veh[2], veh[3], veh[4]
    aip = absl[0]
    if ip.size or aip.size:
        frc[0][:] = 0.0
        frc[1][:, :] = 0.0
        if ip.size:
            vehicle_law(t, v_ref[j], v_rate[j], mj[0], mj[1], mj[3], frc[1], ip, fp, st)
        else:
            abs_law(m_ptr, d_ptr, mj[1], mj[4], frc[2], frc[0], aip, absl[1], absl[2], absl[3])
        write_channels(m_ptr, d_ptr, j, False, kinematics, frc, chan)
    else:
        write_channels(m_ptr, d_ptr, j, True, kinematics, frc, chan)


@numba.njit(cache=CACHE)
def step_after_forward(m_ptr, d_ptr, warn, fuse):
    """``mj_step`` of a model whose ``mj_forward`` has just run on this very state,
    ``ctrl`` and applied forces: mj_step's own sequence (``mj_checkPos``, ``mj_checkVel``,
    ``mj_forward``, ``mj_checkAcc``, then the integrator: ``fuse[0]`` 1 ``mj_RungeKutta(m,
    d, 4)``, 2 ``mj_Euler``, 3 ``mj_implicit``) without repeating the forward pass, which
    would compute the same ``qacc`` from the same inputs (it reads ``qacc_warmstart``,
    which only the integrator writes). If a check reset the state (its warning count
    ``warn[fuse[1]]``/``warn[fuse[2]]`` went up) the forward pass runs again, as in
    ``mj_step``."""
    before = warn[fuse[1]] + warn[fuse[2]]
    mj_checkPos(m_ptr, d_ptr)
    mj_checkVel(m_ptr, d_ptr)
    if warn[fuse[1]] + warn[fuse[2]] != before:
        mj_forward(m_ptr, d_ptr)
    mj_checkAcc(m_ptr, d_ptr)
    if fuse[0] == 1:
        mj_RungeKutta(m_ptr, d_ptr, 4)
    elif fuse[0] == 2:
        mj_Euler(m_ptr, d_ptr)
    else:
        mj_implicit(m_ptr, d_ptr)


# ---------------------------------------------------------------- at a control sample


@numba.njit(cache=CACHE)
def view_row(Sq, Sv, a, b, i):
    """Row ``i`` of a linear state view: ``(Sq a + Sv b)_i`` (``x`` from ``qpos, qvel``,
    ``x'`` from ``qvel, qacc``), each product summed in order."""
    acc = 0.0
    for j in range(a.size):
        acc += Sq[i, j] * a[j]
    acc2 = 0.0
    for j in range(b.size):
        acc2 += Sv[i, j] * b[j]
    return acc + acc2


@numba.njit(cache=CACHE)
def lateral_view(qpos, qvel, qacc, ip, x, xd, rate):
    """The vehicle's ``x = [beta, r]`` (:class:`~smc_mj.plants.vehicle.LateralView`) into
    ``x``, or with ``rate`` its ``x'`` into ``xd``; the same operations in the same order."""
    c, s = np.cos(qpos[ip[0]]), np.sin(qpos[ip[0]])
    xdot, ydot = qvel[ip[1]], qvel[ip[2]]
    vx, vy, r = c * xdot + s * ydot, -s * xdot + c * ydot, qvel[ip[3]]
    if not rate:
        x[0], x[1] = np.arctan2(vy, vx), r
        return
    ax, ay = qacc[ip[1]], qacc[ip[2]]
    vxd = c * ax + s * ay + r * vy
    vyd = -s * ax + c * ay - r * vx
    xd[0], xd[1] = (vx * vyd - vy * vxd) / (vx * vx + vy * vy), qacc[ip[3]]


@numba.njit(cache=CACHE)
def baseline_law(law, xs, um, xr, xrd, bl, d_hat):
    """:meth:`~smc_mj.control.controllers.baseline.BaselineController.update`'s law ``law``
    (:data:`smc_mj.harness._substeps.C_INTS`) on the state ``xs (n,)`` with the reference input ``um``: the
    reference state and its rate into ``xr``, ``xrd`` (the model's state, or the set
    point and zero), the feedforward ``u_ff = B^+ (x_r' - A x_r)`` and the law's
    ``(sigma, e_hat, u_demand)``; ``d_hat``: the observer's ``d_hat_1`` (ADRC's)."""
    bf, gain, row, setpoint, A, Bp, A_m, b_m, rm_state = bl[0], bl[1], bl[2], bl[3], bl[4], bl[5], bl[6], bl[7], bl[8]
    integral = bl[10]
    n = xs.size
    for i in range(n):
        xr[i] = rm_state[i] if bf[5] else setpoint[i]
    for i in range(n):
        acc = 0.0
        if bf[5]:
            for j in range(n):
                acc += xr[j] * A_m[i, j]
            acc = acc + um * b_m[i]
        xrd[i] = acc
    u_ff = 0.0
    for i in range(n):
        ax = 0.0
        for j in range(n):
            ax += xr[j] * A[i, j]
        u_ff += (xrd[i] - ax) * Bp[i]
    on_row = 0.0
    on_gain = 0.0
    for i in range(n):
        e = xs[i] - xr[i]
        on_row += e * row[i]
        on_gain += e * gain[i]
    if law == 1:  # LQR: u = u_ff - K_x e_x - K_i q; sigma = z = c e_x, no estimate
        return on_row, np.nan, (u_ff - on_gain) + (-bf[0] * integral[0])
    if law == 2:  # ADRC: u = u_ff - K e_x - d_hat; sigma = c e_x
        return on_row, d_hat, (u_ff - on_gain) + (-d_hat)
    # super-twisting: sigma = s e_x, phi = s A x - s x_r' (gain = s A, row = s)
    phi = 0.0
    for i in range(n):
        phi += xs[i] * gain[i]
    sr = 0.0
    for i in range(n):
        sr += xrd[i] * row[i]
    phi = phi - sr
    u_eq = -(phi + bf[1] * np.sqrt(np.abs(on_row)) * np.sign(on_row)) / bf[3]
    e_hat = -integral[0] / bf[3]  # the integral is v
    return on_row, e_hat, u_eq + (-e_hat)


@numba.njit(cache=CACHE)
def baseline_after(law, sigma, u, u_d, um, bl, scratch):
    """What a baseline's update advances after its law: the integral (LQR's ``q' = z``,
    the super-twisting's ``v' = -k2 sgn(sigma)``; forward Euler over the period, held
    where the range clipped ``u``) and the reference model's state under ZOH with the
    input ``um`` (``[x_r, u_m]`` times its stacked block, as ``SampledLTI.update``);
    ``scratch (n,)``: room for the new state."""
    bf, rm_state, rm_stacked, integral = bl[0], bl[8], bl[9], bl[10]
    if law != 2 and u == u_d:
        rate = sigma if law == 1 else -bf[2] * np.sign(sigma)
        integral[0] = integral[0] + bf[4] * rate
    if bf[5]:
        n = rm_state.size
        for j in range(n):
            acc = 0.0
            for i in range(n):
                acc += rm_state[i] * rm_stacked[i, j]
            scratch[j] = acc + um * rm_stacked[n, j]
        for j in range(n):
            rm_state[j] = scratch[j]
