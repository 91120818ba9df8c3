"""The compiled substep loop (numba, cached on disk): the force channels written before
every physics step and ``mj_step`` called through MuJoCo's C entry point, with no Python
in between. Imported only by :mod:`smc_mj.harness.compiled` (it imports numba and loads the
MuJoCo library into LLVM's symbol table, so the kernel links ``mj_step`` by name and its
machine code can be cached)."""

from __future__ import annotations

import llvmlite.binding as llvm
import numba
import numpy as np
from numba.core import types
from numba.extending import intrinsic

from smc_mj.plants.timers import library_path

llvm.load_library_permanently(library_path())
# mj_step(const mjModel*, mjData*) and mj_kinematics(...): pointers passed as integers
mj_step = types.ExternalFunction("mj_step", types.void(types.uintp, types.uintp))
mj_kinematics = types.ExternalFunction("mj_kinematics", types.void(types.uintp, types.uintp))
mj_forward = types.ExternalFunction("mj_forward", types.void(types.uintp, types.uintp))
# mj_forwardSkip(m, d, skipstage, skipsensor): with mjSTAGE_VEL (2) only the actuation,
# acceleration and constraint stages (and the acceleration sensors) run again
mj_forwardSkip = types.ExternalFunction("mj_forwardSkip", types.void(types.uintp, types.uintp, types.intc, types.intc))
_STAGE_VEL = 2  # mujoco.mjtStage.mjSTAGE_VEL
# mj_step's own parts (mujoco/src/engine/engine_forward.c): the checks and the RK4 integrator
mj_checkPos = types.ExternalFunction("mj_checkPos", types.void(types.uintp, types.uintp))
mj_checkVel = types.ExternalFunction("mj_checkVel", types.void(types.uintp, types.uintp))
mj_checkAcc = types.ExternalFunction("mj_checkAcc", types.void(types.uintp, types.uintp))
mj_RungeKutta = types.ExternalFunction("mj_RungeKutta", types.void(types.uintp, types.uintp, types.intc))
mj_Euler = types.ExternalFunction("mj_Euler", types.void(types.uintp, types.uintp))
mj_implicit = types.ExternalFunction("mj_implicit", types.void(types.uintp, types.uintp))
# mj_applyFT(m, d, force[3], torque[3], point[3], body, qfrc_target): the arrays as addresses
mj_applyFT = types.ExternalFunction(
    "mj_applyFT", types.void(types.uintp, types.uintp, types.uintp, types.uintp, types.uintp, types.intc, types.uintp)
)


def _uncounted(context, builder, ty, value):
    """An array value of type ``ty`` with ``value``'s memory, shape and strides and no
    meminfo (what ``NRT_incref``/``NRT_decref`` skip)."""
    ary = context.make_array(ty)(context, builder, value=value)
    out = context.make_array(ty)(context, builder)
    context.populate_array(
        out, data=ary.data, shape=ary.shape, strides=ary.strides, itemsize=ary.itemsize, meminfo=None
    )
    return out._getvalue()


@intrinsic
def _bare(typingctx, tup):
    """The arrays of the tuple ``tup`` without their reference counts (the same memory,
    shapes and strides, no meminfo): the kernels hold the caller's arrays for the whole
    call, and a counted array taken out of a tuple in a helper costs an atomic add and
    subtract at every physics step (measured: 11-13 % of the vehicle's loop, as much as
    its force law)."""
    if not isinstance(tup, types.BaseTuple) or not all(isinstance(t, types.Array) for t in tup):
        return None

    def codegen(context, builder, sig, args):
        items = [
            _uncounted(context, builder, ty, builder.extract_value(args[0], i)) for i, ty in enumerate(sig.args[0])
        ]
        return context.make_tuple(builder, sig.return_type, items)

    return tup(tup), codegen


# ---------------------------------------------------------------- the channels' writes


@numba.njit(cache=True)
def _write_channels(m_ptr, d_ptr, j, clear, kinematics, frc, chan):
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


@numba.njit(cache=True, nogil=True)  # no Python inside: threads (Dask's) run side by side
def run_substeps(m_ptr, d_ptr, n, written, kinematics, frc, chan):
    """``n`` physics steps with the channels' values (``chan``, ``frc``: see
    :func:`_write_channels`) ``j_vals (n, J)`` (joints ``j_dof``)
    and ``w_vals (n, K)`` (wrenches on bodies ``w_bid``: ``force``/``torque`` directions
    ``(K, 3)``, application ``point`` in the body frame ``(K, 3)``) written afresh before
    each (before the first only when not ``written``), exactly as
    :meth:`smc_mj.harness.disturbances.DisturbanceSet.apply_forces` does; ``kinematics``: redo the
    poses first (integrators other than RK4)."""
    frc, chan = _bare(frc), _bare(chan)
    for j in range(n):
        if j > 0 or not written:
            _write_channels(m_ptr, d_ptr, j, True, kinematics, frc, chan)
        mj_step(m_ptr, d_ptr)


# ---------------------------------------------------------------- the vehicle's force law
# Layouts of the arrays :class:`smc_mj.plants.vehicle.VehiclePlant` packs for the kernel
# (its ``law_*`` methods): integers, parameters and the law's state (read and written).
V_INTS = ("q_yaw", "d_x", "d_y", "d_yaw", "body", "steer_id", "linear")
V_PARAMS = ("l_f", "l_r", "a_f", "a_r", "C_f", "C_r", "mu", "F_zf", "F_zr", "shape", "mass", "speed_gain", "rate_max")
V_STATE = ("steer", "steer_prev", "t_steer", "t_prev", "fresh", "limited", "steps", "hits", "F_f", "F_r", "t_tyre")


@numba.njit(cache=True)
def _steady_force(alpha, C, F_z, linear, mu, shape):
    if linear:
        return mu * C * alpha
    B = C / (shape * F_z)
    return mu * F_z * np.sin(shape * np.arctan(B * alpha))


@numba.njit(cache=True)
def _vehicle_law(t, v_ref, v_rate, qpos, qvel, ctrl, xfrc, ip, fp, st):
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
    vxa = max(abs(vx), 0.5)
    alpha_f = delta - np.arctan2(vy + l_f * r, vxa)
    alpha_r = -np.arctan2(vy - l_r * r, vxa)
    h = t - st[10]
    if h > 0:
        k = 1.0 - np.exp(-h * vxa / a_f)
        st[8] += k * (_steady_force(alpha_f, C_f, F_zf, ip[6], mu, shape) - st[8])
        k = 1.0 - np.exp(-h * vxa / a_r)
        st[9] += k * (_steady_force(alpha_r, C_r, F_zr, ip[6], mu, shape) - st[9])
        st[10] = t
    Ff, Fr = st[8], st[9]
    fbx = mass * (v_rate + gain * (v_ref - vx) - vy * r)
    cos_delta = np.cos(delta)
    fby = Ff * cos_delta + Fr
    b = ip[4]
    xfrc[b, 0] += c * fbx - s * fby
    xfrc[b, 1] += s * fbx + c * fby
    xfrc[b, 5] += l_f * Ff * cos_delta - l_r * Fr


@numba.njit(cache=True, nogil=True)  # no Python inside: threads (Dask's) run side by side
def run_vehicle_substeps(m_ptr, d_ptr, n, written, kinematics, t0, h, v_ref, v_rate, mj, frc, ip, fp, st, chan):
    """``n`` physics steps ``h`` [s] of the vehicle (:mod:`smc_mj.plants.vehicle`) from
    ``t0`` [s], the clock advanced as MuJoCo advances it (``t += h``): before each (before
    the first only when not ``written``) the applied forces are
    cleared, the vehicle's law adds its forces (``v_ref``, ``v_rate (n,)``: the speed
    profile and its rate at those times; ``ip``, ``fp``, ``st``: :data:`V_INTS`,
    :data:`V_PARAMS`, :data:`V_STATE`, the state updated in place) and the channels add
    theirs, as :meth:`smc_mj.plants.mujoco_plant.MujocoPlant.force_callback`'s writer does.
    ``mj``: ``(qpos, qvel, ctrl)`` of the MjData; ``frc``, ``chan``: see :func:`_write_channels`."""
    qpos, qvel, ctrl = mj
    frc, chan = _bare(frc), _bare(chan)
    qfrc, xfrc = frc[0], frc[1]
    t = t0
    for j in range(n):
        if j > 0 or not written:
            qfrc[:] = 0.0
            xfrc[:, :] = 0.0
            _vehicle_law(t, v_ref[j], v_rate[j], qpos, qvel, ctrl, xfrc, ip, fp, st)
            _write_channels(m_ptr, d_ptr, j, False, kinematics, frc, chan)
        mj_step(m_ptr, d_ptr)
        t += h


# ---------------------------------------------------------------- the whole sample loop
# Layouts of the sliding-mode controller's numbers for :func:`run_sample_loop`
# (:mod:`smc_mj.harness.compiled_loop` packs them from a SlidingModeController).
C_FLOATS = ("beta", "k_l", "k_s", "eps_reach", "alpha", "sigma0", "t0", "rho", "eps_layer", "lo", "hi", "period", "bbm")
C_INTS = ("estimator", "modified", "layer", "limited", "applied", "surface", "order")
# estimator: 0 none, 1 UDE on sigma, 2 augmented observer (x_hat, d_hat); layer: 0 none,
# 1 sat inside, 2 the estimate inside; surface: 0 s x, 1 S x - y_d, 2 b x + z (model following)


@numba.njit(cache=True)
def _view_row(Sq, Sv, a, b, i):
    """Row ``i`` of a linear state view: ``(Sq a + Sv b)_i`` (``x`` from ``qpos, qvel``,
    ``x'`` from ``qvel, qacc``), each product summed in order."""
    acc = 0.0
    for j in range(a.size):
        acc += Sq[i, j] * a[j]
    acc2 = 0.0
    for j in range(b.size):
        acc2 += Sv[i, j] * b[j]
    return acc + acc2


# The ABS rig's law (:mod:`smc_mj.plants.abs_rig`, :mod:`smc_mj.plants.friction`): layouts
A_INTS = ("dof_road", "dof_lever", "dof_wheel", "b_road", "b_wheel", "fn_adr", "act_adr", "friction")
A_INTS += ("car_speed", "road_speed", "lever_rate")  # sensordata indices of the slip sensor
A_PARAMS = ("r1", "r2", "grade_torque", "b1", "b2", "u0", "stop_speed", "r12", "scale", "c0", "c1", "c2", "c3")
A_PARAMS += ("c4", "c5")  # the friction curve's coefficients (friction: 0 Inteco, 1 magic formula, 2 Burckhardt)
A_STATE = ("normal_force", "contacts_over_one")


@numba.njit(cache=True)
def _friction(lam, kind, fp):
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


@numba.njit(cache=True)
def _rig_speeds(qvel, ip):
    """:meth:`smc_mj.plants.abs_rig.ABSRigPlant.speeds`: the car wheel's angular speed
    relative to the lever ``z1`` and the road wheel's ``z2`` [rad/s]."""
    return qvel[ip[2]] - qvel[ip[1]], qvel[ip[0]]


@numba.njit(cache=True)
def _abs_law(m_ptr, d_ptr, qvel, sensordata, xpos, qfrc, ip, fp, st, buf):
    """:meth:`smc_mj.plants.abs_rig.ABSRigPlant._forces`: the tangential force ``mu(lambda)
    F_n`` at the contact point (+x on the car wheel, -x on the road wheel, by
    ``mj_applyFT``) and the road-gradient torque, added to ``qfrc``; ``F_n`` from the
    ``wheel_normal_force`` contact sensor of the last forward pass (what
    ``mj_contactForce`` gives there; more than one contact is flagged in ``st[1]``)."""
    z1, z2 = _rig_speeds(qvel, ip)
    found = sensordata[ip[5]]
    fn = sensordata[ip[5] + 1] if found > 0 else 0.0
    if found > 1:
        st[1] = 1.0
    st[0] = fn
    lam = 1.0 - fp[0] * z1 / (fp[1] * z2) if z2 > 1e-9 else 0.0
    ft = _friction(lam, ip[7], fp) * fn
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


@numba.njit(cache=True)
def _forces_at(m_ptr, d_ptr, t, j, kinematics, mj, frc, chan, veh, absl):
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
            _vehicle_law(t, v_ref[j], v_rate[j], mj[0], mj[1], mj[3], frc[1], ip, fp, st)
        else:
            _abs_law(m_ptr, d_ptr, mj[1], mj[4], frc[2], frc[0], aip, absl[1], absl[2], absl[3])
        _write_channels(m_ptr, d_ptr, j, False, kinematics, frc, chan)
    else:
        _write_channels(m_ptr, d_ptr, j, True, kinematics, frc, chan)


@numba.njit(cache=True)
def _lateral(qpos, qvel, qacc, ip, x, xd, rate):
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


@numba.njit(cache=True)
def _step_after_forward(m_ptr, d_ptr, warn, fuse):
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


@numba.njit(cache=True, nogil=True)  # no Python inside: threads (Dask's) run side by side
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
    view,
    act,
    cf,
    ci,
    ctl,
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
    (:func:`_write_channels`); the divergence check: a MuJoCo warning count
    (``warn[watch]``) above ``warn0`` or a non-finite ``qpos``/``qvel``/``qacc`` (hinge and
    slide joints: ``nq = nv``). With ``fuse[0]`` (RK4, Euler or implicit) the period's
    first step reuses the truth's forward pass (:func:`_step_after_forward`). Returns
    the samples done (``k1``, or the diverged sample + 1) and a status (below). Tuples:
    ``mj = (qpos, qvel, qacc, ctrl, sensordata)``; ``frc``, ``chan``: see
    :func:`_write_channels`; ``view = (Sq, Sv, A_t, B_t, Bpinv_t)``;
    ``ctl = (s, sA, bAm, z_mf, est_c, est_state, est_stacked)``; ``out = (X, XD, XH, Y, U,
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
    # the tuples the per-step helpers take, of uncounted views (see _bare)
    mj, frc, chan, veh, absl = _bare(mj), _bare(frc), _bare(chan), _bare(veh), _bare(absl)
    qpos, qvel, qacc, ctrl, sensordata = mj
    Sq, Sv, A_t, B_t, Bpinv_t = view
    s, sA, bAm, z_mf, est_c, est_state, est_stacked = ctl
    X, XD, XH, Y, U, UD, SIG, EH, E, QP = out
    n, nq = Sq.shape[0], qpos.size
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
    z1 = z2 = 1.0  # the rig's speeds at the sample (set before use)
    for k in range(k0, k1):
        t = times[k * n_sub]
        if vehicle:
            _lateral(qpos, qvel, qacc, vip, x, x, False)
        elif rig:
            z1, z2 = _rig_speeds(qvel, aip)  # SlipView.state; its rate below, on the same state
            x[0], x[1] = 1.0 - afp[0] * z1 / (afp[1] * z2), act_[aip[6]]
        else:
            for i in range(n):
                x[i] = _view_row(Sq, Sv, qpos, qvel, i)
        if LIM.shape[0]:
            lo, hi = LIM[k, 0], LIM[k, 1]
        if sidx.size:
            if k > 0:  # the reset's measurement is sample 0's
                _forces_at(m_ptr, d_ptr, t, k * n_sub, kinematics, mj, frc, chan, veh, absl)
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
        # the controller (SlidingModeController.update): the state its surface sees
        for i in range(n):
            xs[i] = est_state[i] if kind == 2 else x[i]
        sigma = 0.0
        phi = 0.0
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
        u = u_d
        if ci[3]:
            if u < lo:
                u = lo
            if u > hi:
                u = hi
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
        _forces_at(m_ptr, d_ptr, t, k * n_sub, kinematics, mj, frc, chan, veh, absl)
        if sidx.size and k > 0:
            # the sensors' forward pass ran on this very qpos, qvel: what its position and
            # velocity stages computed holds; only what ctrl and the applied forces reach
            # (actuation, acceleration, constraint forces, acceleration sensors) runs again
            mj_forwardSkip(m_ptr, d_ptr, _STAGE_VEL, 0)
        else:
            mj_forward(m_ptr, d_ptr)
        if vehicle:
            _lateral(qpos, qvel, qacc, vip, x, XD[k], True)
        elif rig:
            a1, a2 = _rig_speeds(qacc, aip)
            XD[k, 0] = -afp[0] / afp[1] * (a1 / z2 - z1 * a2 / z2**2.0)
            XD[k, 1] = act_dot[aip[6]]
        for i in range(n):
            if not vehicle and not rig:
                XD[k, i] = _view_row(Sq, Sv, qvel, qacc, i)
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
        U[k, 0], UD[k, 0], SIG[k], EH[k] = u, u_d, sigma, e_hat
        if kind == 2 and order:
            # as the reference records it: its telemetry's e_hat is a view of the observer's
            # state, which the update has moved on to the next sample's d_hat_1
            EH[k] = est_state[n]
        for j in range(nq):
            QP[k, j] = qpos[j]
        # the control period; its first step starts from the ground truth's forward pass
        for j in range(n_sub):
            if j > 0:
                _forces_at(m_ptr, d_ptr, times[k * n_sub + j], k * n_sub + j, kinematics, mj, frc, chan, veh, absl)
                mj_step(m_ptr, d_ptr)
            elif fuse[0]:
                _step_after_forward(m_ptr, d_ptr, warn, fuse)
            else:
                mj_step(m_ptr, d_ptr)
        total = 0.0
        for j in range(nq):
            total += qacc[j] + qvel[j] + qpos[j]
        bad = not np.isfinite(total)
        for w in range(warn0.size):
            if warn[watch[w]] > warn0[w]:
                bad = True
        if bad:
            return k + 1, 1
        if rig and afp[0] * _rig_speeds(qvel, aip)[0] < afp[6]:  # the car wheel's rim has stopped
            return k + 1, 2
    return k1, 0
