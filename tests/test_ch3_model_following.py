"""Chapter 3: model following with UDE on the nonlinear example (3.79)-(3.84).

Chosen here (the thesis leaves them open): b_m = [0, +wn^2] ((3.82) prints
-wn^2, which would make the model invert its reference), control period 0.2 ms,
4 s runs, bounds taken over t in [2, 4] s. Fixed by the thesis: zeta = 1, wn = 6,
k = 2, tau = 1 ms, x(0) = [1, 0], x_m(0) = [0, 1], square u_m of amplitude 1 at
0.9 rad/s.
"""

import numpy as np
import pytest

from smc_mj.control.controllers.laws import model_following_ude, observer_model_following
from smc_mj.control.design import design_observer
from smc_mj.control.estimators.eid import lowpass_eid
from smc_mj.control.estimators.ude import UDEParams
from smc_mj.plants.analytic import Ch3Example, simulate_sampled

WN, ZETA, K, TAU, T, DURATION = 6.0, 1.0, 2.0, 1e-3, 2e-4, 4.0
A_M = np.array([[0.0, 1.0], [-(WN**2), -2 * ZETA * WN]])
B_M = np.array([0.0, WN**2])
X0, XM0 = np.array([[1.0, 0.0]]), np.array([0.0, 1.0])


def u_m(t):
    return 1.0 if np.sin(0.9 * t) >= 0 else -1.0


def _true_e(plant, t, x, u, observer):
    """The lumped uncertainty each estimator targets: g e = x' - f - g u for the UDE
    (3.5), and B e = x' - A x - B u for the observer's linear model (3.43), A = A_m."""
    dx = plant.rhs(t, x, u)
    if observer:
        return (dx - x @ A_M.T)[0, 1] - u[0]
    return (dx - Ch3Example.f(x))[0, 1] / Ch3Example.g(x)[0, 1] - u[0]


def _run(ctl, plant, *, observer=False):
    ctl.reset(0.0, X0 @ np.array([[1.0], [0.0]]) if observer else X0, u_m(0.0), x_hat0=X0[0] if observer else None)
    xm = XM0.copy()
    rec = []

    def law(k, t, x):
        nonlocal xm
        meas = x[:, :1] if observer else x
        u = ctl.update(t, meas, np.array([u_m(t)]))
        tel = ctl.telemetry
        rec.append(
            [tel.sigma[0], _true_e(plant, t, x, u, observer) - tel.e_hat[0], *(x[0] - xm), *(x[0] - tel.x_hat[0])]
        )
        xm = xm + T * (A_M @ xm + B_M * u_m(t))  # model, Euler at 0.2 ms (reference only)
        return u

    ts, _, us = simulate_sampled(plant.rhs, X0, law, period=T, duration=DURATION)
    rec = np.array(rec)
    w = ts >= 2.0
    switch = np.pi / 0.9  # u_m's switch inside the window, 3.4907 s
    away = w & ~((ts >= switch) & (ts < switch + 0.05))
    _BOUNDS_AWAY[id(ctl)] = np.abs(rec[away]).max(axis=0)
    return np.abs(rec[w]).max(axis=0), np.abs(us).max()


_BOUNDS_AWAY = {}


@pytest.fixture(scope="module")
def ude_runs():
    plant = Ch3Example()
    out = {}
    for order in (1, 2):
        ctl = model_following_ude(
            [0.0, 1.0], A_M, B_M, f=Ch3Example.f, g=Ch3Example.g, k=K, ude=UDEParams(TAU, order), period=T
        )
        out[order] = (*_run(ctl, plant), _BOUNDS_AWAY[id(ctl)])
    return out


def test_model_following_with_first_order_ude(ude_runs):
    bounds, u_peak, _ = ude_runs[1]
    sigma, e_tilde, ex1, ex2 = bounds[:4]
    assert ex1 < 1e-3 and ex2 < 1e-2  # the plant follows the model
    assert sigma < 1e-2
    assert u_peak < 200.0  # control within limits (Fig. 3.2c)


def test_second_order_ude_lowers_the_bounds_tenfold_away_from_the_switch(ude_runs):
    """Case 3 / Fig. 3.5: "the bounds are reduced by a factor of more than 10". True of
    sigma and e~ away from u_m's switch (the window less 50 ms = 50 tau after it): 15.0x
    and 66.5x. Not over the whole window: the switch makes e jump (Delta g(x) u jumps with
    u), e - e_hat starts at that jump for either order, and the whole-window bounds fall
    only 8.9x and 2.5x (the ledger's Fig. 3.5 claims use the bounds away from the switch)."""
    (whole1, _, away1), (whole2, _, away2) = ude_runs[1], ude_runs[2]
    assert away1[0] / away2[0] == pytest.approx(15.0, rel=0.05)  # sigma
    assert away1[1] / away2[1] == pytest.approx(66.5, rel=0.05)  # e_tilde
    assert whole1[0] / whole2[0] == pytest.approx(8.95, rel=0.05)
    assert whole1[1] / whole2[1] == pytest.approx(2.5, rel=0.05)


@pytest.mark.parametrize("order", [1, 2])
def test_observer_controller_with_estimated_states(order):
    """(3.45)-(3.55): only y = x1 is measured; x_hat and e_hat from the UDE observer
    (observer model A = A_m, poles [-200, -300, -400], tau derived)."""
    B = np.array([0.0, 1.0])
    C = np.array([[1.0, 0.0]])
    des = design_observer(A_M, B, C, [-200.0, -300.0, -400.0], order=order)
    obs = lowpass_eid(A_M, B, C, des.L, tau=des.tau, order=order, period=T)
    ctl = observer_model_following(obs, A_M, B_M, k=K, period=T)
    bounds, u_peak = _run(ctl, Ch3Example(), observer=True)
    sigma, e_tilde, ex1, ex2, xt1, xt2 = bounds
    assert xt1 < 1e-3 and xt2 < 0.06  # x_tilde ultimately bounded and small
    assert ex1 < (0.06 if order == 1 else 0.01)  # second order: a 5x tighter following
    assert u_peak < 120.0


# ------------------------------------------------------------------ section 3.8 in physics


def test_ch3_disturbance_is_20_rad_s2_on_the_perturbed_pole():
    """d(t) = 20 sin(2 pi t) of (3.85) is an angular acceleration: the hinge torque of the
    scenario gives 20 rad/s^2 on the +50 % pole (upright), not on the nominal one."""
    import mujoco

    from smc_mj.scenario import build, load_scenario

    b = build(load_scenario("ch3_pendulum_ude1_dist")[0])
    amp = b.spec.disturbances[0].signal.model_extra["amplitude"]
    m, d = b.plant.model, mujoco.MjData(b.plant.model)
    dof = b.plant.dof_of("hinge")
    mujoco.mj_forward(m, d)
    a0 = d.qacc[dof]
    d.qfrc_applied[dof] = amp
    mujoco.mj_forward(m, d)
    assert d.qacc[dof] - a0 == pytest.approx(20.0, rel=1e-9)


def test_pendulum_observer_controller_in_physics_matches_its_analytic_twin(tmp_path):
    """The README's main job: the observer-controller with only the angle sensed on the
    MuJoCo cart-pole against the same design on (3.85) (+50 % m, d = 20 sin 2 pi t).
    Measured: RMS model-following error 2.039e-3 on both (to 4 digits)."""
    from smc_mj.harness.runner import run_analytic, run_closed_loop
    from smc_mj.scenario import build, load_scenario, run_metrics

    mj = build(load_scenario("ch3_pendulum_ude2_dist")[0])
    assert mj.run_kwargs["sensors"] == ["pole_angle"] and mj.controller.observer is not None
    an = build(load_scenario("ch3_pendulum_ude2_dist_analytic")[0])
    m1 = run_metrics(mj, run_closed_loop(mj.plant, mj.controller, **mj.run_kwargs))
    m2 = run_metrics(an, run_analytic(an.plant, an.controller, **an.run_kwargs))
    assert m1["rms_tracking"] == pytest.approx(2.039e-3, rel=0.01)
    for k in ("rms_tracking", "ub_tracking", "rms_e_tilde", "rms_u"):
        assert m1[k] == pytest.approx(m2[k], rel=0.01), k
    assert m1["within_limits"]
