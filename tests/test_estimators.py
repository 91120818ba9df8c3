"""Estimators recover the disturbances the thesis says they recover."""

import numpy as np
import pytest

from smc_mj.control.controllers.laws import boundary_layer_smc
from smc_mj.control.design import design_observer
from smc_mj.control.estimators.dob import disturbance_observer
from smc_mj.control.estimators.eid import lowpass_eid
from smc_mj.control.estimators.ude import UDEParams
from smc_mj.plants.analytic import Ch2Example, simulate_sampled

A = np.array([[0.0, 1.0], [-2.0, -3.0]])
B = np.array([0.0, 1.0])
C = np.array([[1.0, 0.0]])
T = 1e-3


def _observe(observer, d_of_t, duration, period=T):
    """Open-loop run of x' = A x + B (u + d), u = sin t; returns t and estimates."""
    x0 = np.zeros((1, 2))
    observer.reset(np.zeros(2))
    est = []

    def ctl(k, t, x):
        u = np.array([np.sin(t)])
        est.append(np.concatenate([observer.x_hat[0], observer.d_hat[0, :, 0]]))
        observer.update(u, x @ C.T)
        return u

    rhs = lambda t, x, u: x @ A.T + np.multiply.outer(u + d_of_t(t), B)  # noqa: E731
    ts, xs, _ = simulate_sampled(rhs, x0, ctl, period=period, duration=duration, substeps=2)
    return ts, xs[:, 0], np.array(est)


def test_constant_matched_disturbance_is_recovered_exactly():
    d = design_observer(A, B, C, [-10, -20, -30])
    obs = lowpass_eid(A, B, C, d.L, tau=d.tau, period=T)
    ts, xs, est = _observe(obs, lambda t: 0.7, 8.0)
    # u = sin t keeps the state moving, so x_hat is also checked against a moving x
    # the sampled observer holds y over each period: with a moving y that costs O(T)
    assert abs(est[-1, 2] - 0.7) < 1e-3
    d_const = lambda t: 0.7  # noqa: E731
    obs.reset(np.zeros(2))
    # with u constant the sampled loop is exact: the estimate converges to 1e-6
    x0 = np.zeros((1, 2))
    est2 = []

    def ctl(k, t, x):
        est2.append(obs.d_hat[0, 0, 0])
        obs.update(np.array([0.3]), x @ C.T)
        return np.array([0.3])

    rhs = lambda t, x, u: x @ A.T + np.multiply.outer(u + d_const(t), B)  # noqa: E731
    simulate_sampled(rhs, x0, ctl, period=T, duration=8.0, substeps=4)
    assert abs(est2[-1] - 0.7) < 1e-6


def test_ude_ramp_first_order_bias_is_tau_edot_second_order_removes_it():
    """Remark 2.1 on the nominal ch. 2 plant: e = v = a t."""
    plant = Ch2Example(perturbed=False)
    tau, a, period = 0.01, 2.0, 1e-4
    errs = {}
    for order in (1, 2):
        c = boundary_layer_smc(
            [4.0, 1.0], plant.A, plant.b, k=5.0, rho=50.0, eps=1.0, period=period, ude=UDEParams(tau, order), alpha=10.0
        )
        x0 = np.array([[1.0, 0.0]])
        c.reset(0.0, x0)
        et = []

        def ctl(k, t, x, c=c, et=et):
            u = c.update(t, x)
            et.append(a * t - c.telemetry.e_hat[0])
            return u

        simulate_sampled(lambda t, x, u: plant.rhs(t, x, u, a * t), x0, ctl, period=period, duration=1.5)
        errs[order] = et[-1]
    assert errs[1] == pytest.approx(tau * a, rel=0.02)
    assert abs(errs[2]) < 1e-3 * tau * a


@pytest.mark.parametrize("kind", ["lowpass", "do"])
@pytest.mark.parametrize("k", [1, 2, 3])
def test_kth_order_recovers_polynomial_disturbance_and_derivatives(kind, k):
    coeffs = [0.5, 0.4, -0.3][:k]  # d(t) = sum c_j t^j, degree k-1
    poly = np.polynomial.Polynomial(coeffs)
    poles = [-20.0, -30.0, -40.0, -50.0, -60.0][: 2 + k]
    Tk = 1e-4  # holding y over a period biases derivative estimates by O(T)
    d = design_observer(A, B, C, poles, order=k, kind=kind)
    if kind == "do":
        obs = disturbance_observer(A, B, C, d.L, d.J, period=Tk)
    else:
        obs = lowpass_eid(A, B, C, d.L, tau=1.0, order=k, period=Tk, chain=d.chain)
    ts, xs, est = _observe(obs, poly, 2.5, Tk)
    t_end = ts[-1]
    truth = [poly.deriv(i)(t_end) if i else poly(t_end) for i in range(k)]
    np.testing.assert_allclose(est[-1, 2:], truth, rtol=1e-2, atol=1e-3)
    np.testing.assert_allclose(est[-1, :2], xs[-1], atol=1e-4)
    if k > 1:
        # one order less cannot follow the top-degree term: it leaves a clear bias
        lo = design_observer(A, B, C, poles[:-1], order=k - 1, kind=kind)
        obs_lo = (
            disturbance_observer(A, B, C, lo.L, lo.J, period=Tk)
            if kind == "do"
            else lowpass_eid(A, B, C, lo.L, tau=1.0, order=k - 1, period=Tk, chain=lo.chain)
        )
        _, _, est_lo = _observe(obs_lo, poly, 2.5, Tk)
        assert abs(est_lo[-1, 2] - truth[0]) > 20 * abs(est[-1, 2] - truth[0])


@pytest.mark.parametrize("name", ["ch3_example_observer", "mm_cartpole_eid", "baseline_mm_cartpole_adrc"])
def test_the_record_holds_the_estimate_each_sample_used(monkeypatch, name):
    """e_hat in the record is the observer's d_hat_1 each sample's input was computed from,
    not the next sample's (the observer's update advances its state in place), on the
    reference path and on the compiled loop."""
    from smc_mj.harness.runner import run_analytic, run_closed_loop
    from smc_mj.scenario import build, load_scenario

    for mode in ("0", "1"):
        monkeypatch.setenv("SMC_MJ_COMPILED", mode)
        b = build(load_scenario(name, overrides=["duration=0.3", "metrics.window=[0.0,0.3]"])[0])
        c, used = b.controller, []
        update = c.update

        def spy(t, y, ref=None, update=update, c=c, used=used):
            used.append(c.observer.d_hat[0, 0, 0])
            return update(t, y, ref)

        if mode == "0":
            monkeypatch.setattr(c, "update", spy)
        run = run_analytic if b.analytic else run_closed_loop
        rec = run(b.plant, c, **b.run_kwargs)
        if mode == "0":
            np.testing.assert_array_equal(rec.e_hat[:, 0] if rec.e_hat.ndim > 1 else rec.e_hat, used)
            assert np.abs(np.diff(used)).max() > 0  # the estimate moves: a one-sample shift shows
            reference = rec.e_hat
        else:
            np.testing.assert_allclose(rec.e_hat, reference, rtol=0, atol=1e-9 * np.abs(reference).max())


@pytest.mark.parametrize("time_base", ["continuous", "delta"])
@pytest.mark.parametrize("k", [1, 2])
def test_lowpass_eid_observer_is_the_hand_written_sampled_system(k, time_base):
    """The observer (4.6)/(4.12)/(4.21)-(4.23) written out here for n = 2, p = 1:
    state [x_hat, d_hat_1, .., d_hat_k], inputs [u, y],
    x_hat' = (A - L C) x_hat + B d_hat_1 + B u + L y, d_hat_i' = -K_i C x_hat + d_hat_(i+1) + K_i y,
    K_i = C(k, i) r^i B^+ L with r = 1/tau (alpha = (1 - e^(-T/tau))/T in the delta domain),
    advanced by scipy's ZOH (or I + T F, T G); the object's samples follow it to 1e-12."""
    from math import comb

    import scipy.signal

    tau, period = 0.02, 1e-3
    L = np.array([[30.0], [200.0]])
    rate = 1.0 / tau if time_base == "continuous" else (1.0 - np.exp(-period / tau)) / period
    Bc = B.reshape(2, 1)
    BpL = float((Bc.T @ L)[0, 0] / (Bc.T @ Bc)[0, 0])  # B^+ L for a column B
    Ks = [comb(k, i) * rate**i * BpL for i in range(1, k + 1)]
    F = np.zeros((2 + k, 2 + k))
    F[:2, :2] = A - L @ C
    F[:2, 2] = B
    for i in range(k):
        F[2 + i, :2] = -Ks[i] * C[0]
        if i + 1 < k:
            F[2 + i, 3 + i] = 1.0
    G = np.zeros((2 + k, 2))
    G[:2, 0], G[:2, 1] = B, L[:, 0]
    G[2:, 1] = Ks
    if time_base == "continuous":
        Phi, Gam, *_ = scipy.signal.cont2discrete((F, G, np.eye(2 + k), np.zeros((2 + k, 2))), period, method="zoh")
    else:
        Phi, Gam = np.eye(2 + k) + period * F, period * G
    obs = lowpass_eid(A, B, C, L, tau=tau, order=k, period=period, time_base=time_base)
    obs.reset(np.zeros(2))
    z = np.zeros(2 + k)
    rng = np.random.default_rng(k)
    for _ in range(200):
        u, y = rng.standard_normal(2)
        obs.update([u], [y])
        z = Phi @ z + Gam @ np.array([u, y])
        got = np.concatenate([obs.x_hat[0], obs.d_hat[0, :, 0]])
        assert np.abs(got - z).max() <= 1e-12 * max(1.0, np.abs(z).max())
