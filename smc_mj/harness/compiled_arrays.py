"""The compiled loop's arrays (:mod:`smc_mj.harness.compiled_loop`): the plants' laws,
the controllers and the channels' signals packed into the flat arrays and layouts
:func:`smc_mj.harness._substeps.run_sample_loop` takes (the objects' own state arrays,
advanced in place where the docstrings say so), and the plant law's state put back
after a run."""

from __future__ import annotations

import numpy as np

from smc_mj.harness.compiled_cover import is_compiled_vehicle


def rig_arrays(p, rig: bool):
    """``absl`` of :func:`smc_mj.harness._substeps.run_sample_loop`: the ABS rig's law layout
    (:meth:`~smc_mj.plants.abs_rig.ABSRigPlant.law_layout`), its state (the last normal
    force, the two-contacts flag), a scratch array and the activation arrays; empty
    arrays for any other plant."""
    if not rig:
        e = np.zeros(0)
        return (np.zeros(0, dtype=np.int64), e, e, e, e, e)
    ints, params = p.law_layout()
    d = p.data
    return (ints, params, np.array([p.normal_force, 0.0]), np.zeros(12), d.act, d.act_dot)


def vehicle_arrays(p, controller, times, samples):
    """``veh`` of :func:`smc_mj.harness._substeps.run_sample_loop`: the vehicle's law layout and
    state, its speed profile at every physics step, the driver's angle added to ``ctrl``
    at each sample, the input range there and the feedthrough ``D``;
    for any other plant, empty arrays."""
    lim = controller.limits
    LIM = np.zeros((0, 2))
    if not is_compiled_vehicle(p):  # a moving range is the vehicle's alone (why_not refuses the rest)
        e = np.zeros(0)
        return (np.zeros(0, dtype=np.int64), e, e, e, e, e, LIM, np.zeros(1))
    moving = lim is not None and lim.offset is not None
    OFF = np.zeros(0)
    if moving or p.options.command != "steer":  # the driver's angle, at every sample at once
        driver = np.ascontiguousarray(p.options.manoeuvre(samples), dtype=float)
    if moving:  # the range less the driver's angle
        LIM = np.ascontiguousarray(np.stack([lim.lo[0] - driver, lim.hi[0] - driver], axis=1))
    if p.options.command != "steer":  # ctrl = u + the driver's angle (VehiclePlant.ctrl_of)
        OFF = driver
    ip, fp = p.law_layout()
    total = times.size
    v_ref, v_rate = p.law_profile(float(times[0]), p.timestep, total) if total else (np.zeros(0), np.zeros(0))
    D = float(p.views["lateral"].D[0])
    law = (ip, fp, p.law_state(), np.ascontiguousarray(v_ref), np.ascontiguousarray(v_rate))
    return (*law, OFF, LIM, np.array([D]))


def restore_law(p, veh, absl) -> None:
    """The plant law's state back on the plant, as the kernel left it (run metrics read
    it): the vehicle's steering and tyres, the ABS rig's last normal force. Two wheel
    contacts at once (the sensor reports one) would make the loop's run another
    experiment: that is an error, never a silent difference."""
    from smc_mj.errors import ModelError

    if veh[0].size:
        p.law_restore(veh[2])
    if absl[0].size:
        p.normal_force = float(absl[2][0])
        if absl[2][1]:
            raise ModelError(
                f"{p.where}: the wheels touched at more than one contact; the compiled loop reads one "
                "(wheel_normal_force): rerun with SMC_MJ_COMPILED=0"
            )


def controller_arrays(c):
    """``(floats, ints, ctl, bl)`` of the controller for the kernel (layouts ``C_FLOATS``,
    ``C_INTS``, ``B_FLOATS`` of :mod:`smc_mj.harness._substeps`): a sliding-mode
    controller's (:func:`_smc_arrays`; ``bl`` empty) or a baseline's
    (:func:`_baseline_arrays`)."""
    from smc_mj.control.controllers.baseline import BaselineController
    from smc_mj.harness._substeps import B_FLOATS

    if isinstance(c, BaselineController):
        return _baseline_arrays(c)
    e = np.zeros(0)
    bl = (np.zeros(len(B_FLOATS)), e, e, e, np.zeros((0, 0)), e, np.zeros((0, 0)), e, e, np.zeros((0, 0)), np.zeros(1))
    cf, ci, *ctl = _smc_arrays(c)
    return cf, np.append(ci, 0), tuple(ctl), bl


def _range(lim) -> tuple[float, float]:
    """The constant input range ``(lo, hi)`` (none: unbounded)."""
    return (-np.inf, np.inf) if lim is None else (float(lim.lo[0]), float(lim.hi[0]))


def _observer_block(observer):
    """``(estimator, order, state, stacked)``: the augmented observer's sampled block (its
    own arrays, advanced in place), or none."""
    if observer is None:
        return 0, 0, np.zeros(0), np.zeros((2, 0))
    return 2, observer.order, observer._block.state[0], observer._block._stacked


def _baseline_arrays(c):
    """A baseline's numbers (:mod:`smc_mj.control.controllers.baseline`): the law
    (1 LQR with integral action, 2 ADRC, 3 super-twisting), its gain and row, the
    reference state (a set point, or the reference model's block, advanced in place), the
    nominal ``A`` and ``B^+`` of the feedforward, and the integral (the controller's own
    array, advanced in place)."""
    from smc_mj.control.controllers.adrc import ADRCController
    from smc_mj.control.controllers.lqr import LQRIntegralController

    law = {LQRIntegralController: 1, ADRCController: 2}.get(type(c), 3)
    if law == 1:
        gain, row, K_i, k1, k2, beta = c.K_x, c.c, c.K_i, 0.0, 0.0, 1.0
    elif law == 2:
        gain, row, K_i, k1, k2, beta = c.K, c.c, 0.0, 0.0, 0.0, 1.0
    else:
        gain, row, K_i, k1, k2, beta = c.sA, c.s, 0.0, c.k1, c.k2, c.beta
    lim = c.limits
    lo, hi = _range(lim)
    cf = np.array([1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, lo, hi, c.period, 0.0])
    est, order, state, stacked = _observer_block(c.observer)
    ci = np.array([est, 0, 0, lim is not None, 1, 0, order, law], dtype=np.int64)
    e = np.zeros(0)
    ctl = (e, e, e, np.zeros(1), np.zeros(1), state, stacked)
    ref = c.reference
    model = ref.block is not None
    A_m, b_m = (ref.A_m, ref.b_m) if model else (np.zeros((0, 0)), e)
    rm_state, rm_stacked = (ref.block.state[0], ref.block._stacked) if model else (e, np.zeros((0, 0)))
    bf = np.array([K_i, k1, k2, beta, c.period, float(model)])
    vec = [np.ascontiguousarray(a, dtype=float) for a in (gain, row, ref.setpoint, c.A, c.Bpinv[0], A_m, b_m)]
    bl = (bf, *vec, rm_state, rm_stacked, c.integral)
    return cf, ci, ctl, bl


def _smc_arrays(c):
    """``(floats, ints, s, sA, bAm, z, est_c, est_state, est_stacked)`` of a sliding-mode
    controller; the states (the model-following surface's ``z``, the UDE's or observer's
    sampled block) are the objects' own arrays, advanced in place."""
    from smc_mj.control.surfaces import ModelFollowingSurface, ModifiedSurface, OutputTrackingSurface

    modified = type(c.surface) is ModifiedSurface
    base = c.surface.base if modified else c.surface
    r, b, lim = c.reaching, c.boundary, c.limits
    layer = 0 if b is None else (1 if b.inner == "sat" else 2)
    lo, hi = _range(lim)
    if type(base) is ModelFollowingSurface:
        kind, s, sA, bAm, z = 2, base.b, base.bA, base.bAm, base.z
        if z.shape != (1,):
            base.z = z = np.array(z, dtype=float).reshape(1)
        period, bbm = base.period, base.bbm
    else:
        kind = 1 if type(base) is OutputTrackingSurface else 0
        s, sA, bAm, z, period, bbm = base.s, base.sA, np.zeros(0), np.zeros(1), 0.0, 0.0
    floats = [base.beta, r.k_l, r.k_s, r.eps]
    floats += [c.surface.alpha, float(c.surface.sigma0.reshape(-1)[0]), c.surface.t0] if modified else [0.0, 0.0, 0.0]
    floats += [0.0, 1.0] if b is None else [float(b.rho), float(b.eps)]
    floats += [lo, hi, period, bbm]
    if c.ude is not None:
        est, order = 1, c.ude.params.order
        c_est = np.ascontiguousarray(c.ude._c[:, 0])
        state, stacked = c.ude._block.state[0], c.ude._block._stacked
    else:
        c_est = np.zeros(1)
        est, order, state, stacked = _observer_block(c.observer)
    ints = [est, modified, layer, lim is not None, c.estimator_input == "applied", kind, order]
    arrays = (np.asarray(s, dtype=float), np.asarray(sA, dtype=float), np.asarray(bAm, dtype=float), z)
    return (np.array(floats, dtype=float), np.array(ints, dtype=np.int64), *arrays, c_est, state, stacked)


def columns(sigs, t, n: int) -> np.ndarray:
    """The signals' values at the times ``t`` as columns ``(n, len(sigs))``."""
    if not sigs:
        return np.zeros((n, 0))
    return np.ascontiguousarray(
        np.stack([np.broadcast_to(np.asarray(sig(t, None), dtype=float), (n,)) for sig in sigs], axis=1)
    )
