"""The compiled loop's body, in numba's subset (:class:`smc_mj.kernels.kernel`; compiled and
cached whole per controller law and plant by :mod:`smc_mj.harness.kernel_entry`).

It knows three things: the plant's step (MuJoCo's C step and the plant's hooks,
:class:`~smc_mj.kernels.PlantKernel`), the disturbance channels (:data:`Channels`), and the
controller's law (:class:`~smc_mj.kernels.CompiledLaw`). Everything travels as named
records; the reference path (:func:`smc_mj.harness.runner._loop`) is the oracle every step
here follows, in the same order."""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from smc_mj.kernels import bare, kernel
from smc_mj.plants.mujoco_c import (
    STAGE_NONE,
    STAGE_VEL,
    mj_checkAcc,
    mj_checkPos,
    mj_checkVel,
    mj_Euler,
    mj_forward,
    mj_forwardSkip,
    mj_implicit,
    mj_kinematics,
    mj_RungeKutta,
    mj_step,
)

#: The disturbance channels: joint torques (dofs ``j_dof``, values ``j_vals (S, J)`` at every
#: physics step), body wrenches (bodies ``w_bid``, ``force``/``torque`` directions ``(K, 3)``,
#: application ``point`` in the body frame ``(K, 3)``, values ``w_vals (S, K)``) and matched
#: inputs (actuators ``m_aid``, values ``m_vals (N, M)`` at every sample)
Channels = namedtuple("Channels", "j_dof j_vals w_bid w_force w_torque w_point w_vals m_aid m_vals")

#: One run of the loop: the model and data pointers, ``n_sub`` physics steps a sample at
#: ``times (N n_sub,)``, ``kinematics`` (redo the poses before a wrench: integrators other
#: than RK4), ``refs (N, 2)`` the reference and its rate, ``lim (N, 2)`` the input range,
#: ``act`` the driven actuator, ``fuse`` (:func:`step_after_forward`), ``dflags`` (the model's
#: ``opt.disableflags``, one ``int32``; empty: left alone), the watched warnings ``watch`` and
#: their counts ``warn0``, ``reads_sensors`` (the plant's law reads sensordata every step),
#: ``measured`` (the controller reads sensors, not the state)
LoopRun = namedtuple(
    "LoopRun", "m_ptr d_ptr n_sub kinematics times refs lim act fuse dflags watch warn0 reads_sensors measured"
)

#: The ground truth's nominal model: ``e = B^+ (x' - A x - B u)``
Truth = namedtuple("Truth", "A B Bpinv")

#: The records written at every sample (``(N, ...)`` each, the run's arrays)
LoopOut = namedtuple("LoopOut", "X XD XH Y U UD SIG EH E QP")

RAN, DIVERGED, STOPPED = 0, 1, 2  # what sample_loop returns beside the samples done


@kernel.inline
def write_channels(m_ptr, d_ptr, j, clear, kinematics, mj, chan):
    """Physics step ``j``'s channel values written as
    :meth:`smc_mj.harness.disturbances.DisturbanceSet.apply_forces` does: joint torques into
    ``qfrc`` and body wrenches (at their current pose, redone first when ``kinematics``)
    into ``xfrc``, each array cleared first when ``clear`` and its kind is present."""
    qfrc, xfrc, xpos, xmat, xipos = mj.qfrc, mj.xfrc, mj.xpos, mj.xmat, mj.xipos
    if chan.j_dof.size:
        if clear:
            qfrc[:] = 0.0
        for c in range(chan.j_dof.size):
            qfrc[chan.j_dof[c]] += chan.j_vals[j, c]
    if chan.w_bid.size:
        if kinematics:
            mj_kinematics(m_ptr, d_ptr)
        if clear:
            xfrc[:, :] = 0.0
        w_force, w_torque, w_point = chan.w_force, chan.w_torque, chan.w_point
        for c in range(chan.w_bid.size):
            b = chan.w_bid[c]
            v = chan.w_vals[j, c]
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


# ---------------------------------------------------------------- the entry points' bodies
# Written once here and copied into each generated entry module with its hooks bound as
# the globals below (smc_mj.harness.kernel_entry): numba then inlines the controller's and
# the plant's laws, and caches each combination whole. Here the hooks are unbound.
LAW = AFTER = STATE = RATE = MEASURE = FORCES = ACTUATE = ENDED = None
BODIES = ("forces_at", "sample_loop", "substeps")  # the functions an entry module copies


def forces_at(m_ptr, d_ptr, t, j, kinematics, mj, chan, pk):
    """The applied forces of physics step ``j`` at ``t`` [s]: the plant's own (its ``forces``
    hook clears the arrays first) with the channels added, or the channels alone (cleared
    first), as :meth:`~smc_mj.plants.mujoco_plant.MujocoPlant.force_callback`."""
    own = FORCES(m_ptr, d_ptr, t, j, mj, pk)
    write_channels(m_ptr, d_ptr, j, not own, kinematics, mj, chan)


@kernel.inline
def step_after_forward(m_ptr, d_ptr, warn, fuse):
    """``mj_step`` of a model whose ``mj_forward`` has just run on this very state, ``ctrl``
    and applied forces: mj_step's own sequence (``mj_checkPos``, ``mj_checkVel``,
    ``mj_forward``, ``mj_checkAcc``, then the integrator: ``fuse[0]`` 1 ``mj_RungeKutta(m, d,
    4)``, 2 ``mj_Euler``, 3 ``mj_implicit``) without repeating the forward pass, which would
    compute the same ``qacc`` from the same inputs (it reads ``qacc_warmstart``, which only
    the integrator writes). If a check reset the state (its warning count
    ``warn[fuse[1]]``/``warn[fuse[2]]`` went up) the forward pass runs again, as in ``mj_step``."""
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


def substeps(run, t0, h, written, mj, chan, pk):
    """``run.n_sub`` physics steps ``h`` [s] from ``t0`` [s] with the plant's forces and the
    channels written afresh before each (before the first only when not ``written``), the
    clock advanced as MuJoCo advances it (``t += h``), exactly as
    :meth:`~smc_mj.plants.mujoco_plant.MujocoPlant.step` with the plant's force callback.
    The compiled substeps of :mod:`smc_mj.harness.compiled`."""
    mj, chan, pk = bare(mj), bare(chan), bare(pk)
    t = t0
    for j in range(run.n_sub):
        if j > 0 or not written:
            forces_at(run.m_ptr, run.d_ptr, t, j, run.kinematics, mj, chan, pk)
        mj_step(run.m_ptr, run.d_ptr)
        t += h


def sample_loop(run, k0, k1, mj, chan, truth, c, pk, out):
    """Control samples ``k0 .. k1 - 1`` of :func:`smc_mj.harness.runner._loop`, every step as
    the reference path takes it: ``LAW``, ``AFTER`` of the controller's
    :class:`~smc_mj.kernels.CompiledLaw` (record ``c``), ``STATE`` ... ``ENDED`` the hooks of
    the plant's :class:`~smc_mj.kernels.PlantKernel` (record ``pk``). At each sample: the
    state, the measurement (the state, or with sensors the channels written at the sample,
    ``mj_forward`` and the sensors; ``Y[0]`` is the reset's),
    the law, the input range, the law's states advanced, the inputs and channels, the ground
    truth's ``mj_forward`` (with sensors, whose pass ran on this state, ``mj_forwardSkip``
    from the velocity stage: the same numbers), ``x'`` and ``e``, the records, the
    ``n_sub`` physics steps (the first reusing the truth's forward pass where ``fuse[0]``;
    MuJoCo's sensors off over them where nobody reads them) and the divergence check (a
    watched warning count up, or a non-finite ``qpos``/``qvel``/``qacc``). Returns the
    samples done and :data:`RAN`, :data:`DIVERGED` or :data:`STOPPED` (the plant ended it)."""
    mj, chan, pk, c, out, truth, run = bare(mj), bare(chan), bare(pk), bare(c), bare(out), bare(truth), bare(run)
    m_ptr, d_ptr, n_sub, kinematics, times = run.m_ptr, run.d_ptr, run.n_sub, run.kinematics, run.times
    fuse, dflags, act, REF, LIM = run.fuse, run.dflags, run.act, run.refs, run.lim
    X, XD, XH, Y, U, UD, SIG, EH, E, QP = out
    n, nq = X.shape[1], mj.qpos.size
    x = np.empty(n)
    xs = np.empty(n)
    quiet = dflags.size > 0 and not run.reads_sensors  # the steps' sensors off (below)
    flags0 = dflags[0] if dflags.size else 0
    for k in range(k0, k1):
        t = times[k * n_sub]
        STATE(mj, pk, x)
        if run.measured:
            if k > 0:  # the reset's measurement is sample 0's
                forces_at(m_ptr, d_ptr, t, k * n_sub, kinematics, mj, chan, pk)
                mj_forward(m_ptr, d_ptr)
                MEASURE(mj, pk, Y[k])
        else:
            for i in range(n):
                Y[k, i] = x[i]
        sigma, e_hat, u_d = LAW(c, k, t, x, Y[k], REF[k], xs)
        u = u_d  # the input range
        if u < LIM[k, 0]:
            u = LIM[k, 0]
        if u > LIM[k, 1]:
            u = LIM[k, 1]
        for i in range(n):
            XH[k, i] = xs[i]
        AFTER(c, k, sigma, u, u_d, xs, Y[k], REF[k])
        # inputs and disturbances of this sample, the ground truth
        mj.ctrl[:] = 0.0
        ACTUATE(pk, k, u, mj.ctrl, act)
        for i in range(chan.m_aid.size):
            mj.ctrl[chan.m_aid[i]] += chan.m_vals[k, i]
        forces_at(m_ptr, d_ptr, t, k * n_sub, kinematics, mj, chan, pk)
        # the sensors of this pass: read by nobody (the measurement was taken before it, the
        # next physics step's forward pass computes its own) but a plant law that reads
        # them; skipped, except at the call's last sample, so that the MjData a call leaves
        # is the reference path's
        skip = 0 if run.reads_sensors or k == k1 - 1 else 1
        if run.measured and k > 0:
            # the sensors' forward pass ran on this very qpos, qvel: what its position and
            # velocity stages computed holds; only what ctrl and the applied forces reach
            # (actuation, acceleration, constraint forces) runs again
            mj_forwardSkip(m_ptr, d_ptr, STAGE_VEL, skip)
        else:
            mj_forwardSkip(m_ptr, d_ptr, STAGE_NONE, skip)  # mj_forward, without the sensors when skip
        RATE(mj, pk, x, XD[k])
        for i in range(n):
            X[k, i] = x[i]
        for ch in range(E.shape[1]):
            acc = 0.0
            for i in range(n):
                ax = 0.0
                for j in range(n):
                    ax += truth.A[i, j] * x[j]
                r = XD[k, i] - ax - truth.B[i, 0] * u
                acc += truth.Bpinv[ch, i] * r
            E[k, ch] = acc
        U[k, 0], UD[k, 0], SIG[k], EH[k] = u, u_d, sigma, e_hat  # e_hat: the estimate u used
        for j in range(nq):
            QP[k, j] = mj.qpos[j]
        # the control period; its first step starts from the ground truth's forward pass.
        # MuJoCo's sensors at its steps are read by nobody (the next sample's measurement
        # runs its own forward pass) but a plant law that reads them: off (mjDSBL_SENSOR in
        # ``dflags``, the model's disableflags), except at the call's last step
        if quiet:
            dflags[0] = flags0 | fuse[3]
        for j in range(n_sub):
            if quiet and k == k1 - 1 and j == n_sub - 1:
                dflags[0] = flags0
            if j > 0:
                forces_at(m_ptr, d_ptr, times[k * n_sub + j], k * n_sub + j, kinematics, mj, chan, pk)
                mj_step(m_ptr, d_ptr)
            elif fuse[0]:
                step_after_forward(m_ptr, d_ptr, mj.warn, fuse)
            else:
                mj_step(m_ptr, d_ptr)
        if quiet:
            dflags[0] = flags0
        total = 0.0
        for j in range(nq):
            total += mj.qacc[j] + mj.qvel[j] + mj.qpos[j]
        bad = not np.isfinite(total)
        for w in range(run.warn0.size):
            if mj.warn[run.watch[w]] > run.warn0[w]:
                bad = True
        if bad:
            return k + 1, DIVERGED
        if ENDED(mj, pk):
            return k + 1, STOPPED
    return k1, RAN
