"""SMC + EID/DO (4.39), (5.36) and the delta-operator design (ch. 6) in closed loop."""

import numpy as np
import pytest

from smc_mj.control.controllers.laws import delta_model_following, smc_with_eid
from smc_mj.control.delta import delta_model, quasi_sliding_band, sliding_condition
from smc_mj.control.design import design_observer, eid_sigma_bound, lyapunov_bound
from smc_mj.control.estimators.dob import disturbance_observer
from smc_mj.control.estimators.eid import lowpass_eid
from smc_mj.control.estimators.observers import AugmentedObserver, augmented_pair
from smc_mj.control.estimators.ude import UDEParams
from smc_mj.plants.analytic import ECP220, simulate_sampled

# ------------------------------------------------------- chapters 4-5: mismatched input
# The ABS control model (4.81) with b = 1: x1' = x2 + d1 (mismatched), x2' = u, y = x1.
# C B = 0, so the surface is sigma = S x_hat - (5 y_d + y_d') with S = [5, 1].
A = np.array([[0.0, 1.0], [0.0, 0.0]])
B = np.array([0.0, 1.0])
C = np.array([[1.0, 0.0]])
S = np.array([5.0, 1.0])
T5, Y_D = 1e-3, 0.1
POLES = [-10.0, -20.0, -30.0]


def _d1(t):
    return 0.2 + 0.1 * np.sin(t)


def _track(observer, *, duration=6.0):
    ctl = smc_with_eid(observer, S, k_l=10.0, k_s=2.0, eps=0.05, alpha=5.0, period=T5)
    ref = np.array([[5.0 * Y_D, 0.0]])
    x0 = np.zeros((1, 2))
    ctl.reset(0.0, x0 @ C.T, ref, x_hat0=np.zeros(2))
    err = []

    def law(k, t, x):
        err.append(x[0, 0] - Y_D)
        return ctl.update(t, x @ C.T, ref)

    rhs = lambda t, x, u: x @ A.T + np.multiply.outer(u, B) + np.array([_d1(t), 0.0])  # noqa: E731
    ts, _, _ = simulate_sampled(rhs, x0, law, period=T5, duration=duration, substeps=2)
    return np.abs(np.array(err)[ts >= 3.0]).max(), ctl


@pytest.fixture(scope="module")
def tracking():
    L0 = design_observer(A, B, C, POLES).L
    out = {"plain": _track(AugmentedObserver(A, B, C, L0, np.empty((0, 1, 1)), period=T5))[0]}
    for kind in ("lowpass", "do"):
        for k in (1, 2):
            d = design_observer(A, B, C, POLES, order=k, kind=kind)
            obs = (
                lowpass_eid(A, B, C, d.L, tau=d.tau, order=k, period=T5)
                if kind == "lowpass"
                else disturbance_observer(A, B, C, d.L, d.J, period=T5)
            )
            out[kind, k] = _track(obs)[0]
    return out


def test_smc_with_eid_cuts_the_mismatched_output_error(tracking):
    for kind in ("lowpass", "do"):
        assert tracking[kind, 1] < 0.5 * tracking["plain"]
        # same observer poles, second-order chain: a further cut (Tables 5.2-5.3, case 4)
        assert tracking[kind, 2] < 0.5 * tracking[kind, 1]
    # with one input and one output the low-pass EID and the DO are the same observer
    assert tracking["lowpass", 1] == pytest.approx(tracking["do", 1], rel=1e-9)


def test_eid_composite_error_against_the_tight_bound_and_the_theorem():
    """(4.49): the composite error w = [x_e - x_hat; d_e - d_hat] obeys w' = M w + E d_e'
    with M the designed error matrix. Here the EID of d1 on x1' is d_e = d1' (x_e =
    [x1, x2 + d1], y'' = u + d1'), so d_e' = d1'' = -0.1 sin t, slow against M: w follows
    -M^-1 E d_e' and its peak is 0.1 ||M^-1 E||, below the tight ultimate bound
    mu int ||e^(M t) E|| dt (mu = 0.1). The thesis' Lyapunov bound (4.49) holds too and
    is looser by the factor stated; (4.61) follows from it."""
    from scipy.linalg import expm

    d = design_observer(A, B, C, POLES)
    obs = lowpass_eid(A, B, C, d.L, tau=d.tau, period=T5)
    ctl = smc_with_eid(obs, S, k_l=10.0, k_s=2.0, eps=0.05, alpha=5.0, period=T5)
    ref = np.array([[5.0 * Y_D, 0.0]])
    ctl.reset(0.0, np.zeros((1, 1)), ref, x_hat0=np.zeros(2))
    w, sig = [], []

    def law(k, t, x):
        u = ctl.update(t, x @ C.T, ref)
        x_e = np.array([x[0, 0], x[0, 1] + _d1(t)])
        w.append(np.r_[x_e - obs.x_hat[0], 0.1 * np.cos(t) - obs.d_hat[0, 0, 0]])
        sig.append(float(ctl.telemetry.sigma[0]))
        return u

    rhs = lambda t, x, u: x @ A.T + np.multiply.outer(u, B) + np.array([_d1(t), 0.0])  # noqa: E731
    ts, _, _ = simulate_sampled(rhs, np.zeros((1, 2)), law, period=T5, duration=8.0, substeps=2)
    peak = np.linalg.norm(np.array(w)[ts >= 3.0], axis=1).max()
    M = d.error_matrix
    _, _, E = augmented_pair(A, B, C, 1)
    quasi_static = 0.1 * np.linalg.norm(np.linalg.solve(M, E))
    grid = np.linspace(0.0, 3.0, 3001)
    tight = 0.1 * np.trapezoid([np.linalg.norm(expm(M * s) @ E) for s in grid], grid)
    assert peak == pytest.approx(quasi_static, rel=0.05)  # the run is what the error dynamics say
    assert peak <= tight * 1.01
    lam1 = lyapunov_bound(M, E, 0.1)
    assert lam1 >= tight and 10 < lam1 / tight < 1e4  # (4.49) holds, loose by this factor
    # (4.61) against sigma's peak over the ultimate part of the run (every sample after 3 s)
    sigma_peak = np.abs(np.array(sig)[ts >= 3.0]).max()
    bound = eid_sigma_bound(S, d.L, C, 10.0, 2.0, 0.05, lam1)
    assert sigma_peak > 0 and bound > sigma_peak
    # and the bound from the tight lambda_1 still holds: the run's sigma is what (4.61) says
    assert eid_sigma_bound(S, d.L, C, 10.0, 2.0, 0.05, peak) >= sigma_peak * 0.99
    # the harness' bound: (4.61)'s layer law with zeta the L1 gain of S L C x~ (the drive
    # row); inside, tighter than (4.61) from lambda_1, and left when mu is declared at a
    # tenth of the run's |d_e'| (it is linear in zeta here, inside the layer)
    from smc_mj.control.design import eid_layer_bound, error_system_gains
    from smc_mj.control.estimators.observers import stack_gains

    gains = error_system_gains(
        M, E, 2, drive=S @ d.L @ augmented_pair(A, B, C, 1)[1], K=stack_gains(obs.L, obs.K_chain), drive_y=S @ d.L
    )
    assert gains["e_tilde"]["mu"] * 0.1 >= abs(np.array(w)[ts >= 3.0, 2]).max() * 0.99
    l1 = eid_layer_bound(gains["drive"]["mu"] * 0.1, 10.0, 2.0, 0.05)
    assert sigma_peak <= l1 * 1.01 and l1 < bound
    assert eid_layer_bound(gains["drive"]["mu"] * 0.01, 10.0, 2.0, 0.05) < 0.2 * sigma_peak


# ---------------------------------------------------------------- chapter 6: ECP 220
ECP = ECP220()
AC, BC, CC = ECP.matrices()
AM = np.array([[0.0, 1.0], [-25.0, -10.0]])  # zeta = 1, wn = 5 (6.84)
BM = np.array([0.0, 25.0])


def _ecp_run(T, order, *, observer):
    Ad, Bd = delta_model(AC, BC, T)
    Amd, bmd = delta_model(AM, BM, T)
    if observer:
        des = design_observer(Ad, Bd, CC, [-10.0, -20.0, -30.0], order=1, period=T, time_base="delta")
        obs = lowpass_eid(Ad, Bd, CC, des.L, tau=des.tau, order=order, period=T, time_base="delta")
        ctl = delta_model_following(Ad, Bd, Amd, bmd[:, 0], k=2.0, period=T, observer=obs)
    else:
        ctl = delta_model_following(Ad, Bd, Amd, bmd[:, 0], k=2.0, period=T, ude=UDEParams(0.05, order))
    x0 = np.array([[0.0, 1.0]])
    um = lambda t: np.array([1.0 if np.sin(0.3 * t) >= 0 else -1.0])  # noqa: E731
    ctl.reset(0.0, x0 @ CC.T if observer else x0, um(0.0), x_hat0=np.zeros(2) if observer else None)
    s = []

    def law(k, t, x):
        u = ctl.update(t, x @ CC.T if observer else x, um(t))
        s.append(ctl.telemetry.sigma[0] / (Bd[:, 0] @ Bd[:, 0]))  # in units of u
        return u

    # a matched load torque, 30 % of the drive's scale: 0.02 V equivalent
    rhs = lambda t, x, u: ECP.rhs(t, x, u + 0.02 * np.sin(1.5 * t))  # noqa: E731
    simulate_sampled(rhs, x0, law, period=T, duration=12.0, substeps=10)
    return np.array(s)


@pytest.mark.parametrize("observer", [False, True])
def test_delta_smc_sigma_bounded_at_20ms_and_second_order_narrows_the_band(observer):
    bands = {}
    for order in (1, 2):
        s = _ecp_run(0.02, order, observer=observer)
        assert np.all(np.isfinite(s))
        bands[order] = quasi_sliding_band(s)
    assert bands[2] < 0.5 * bands[1]


def test_delta_sliding_condition_and_gain_limit():
    s = 0.5 ** np.arange(10)  # s_{k+1} = s_k / 2 with T = 1: -2 s^2 < s ds = -s^2/2 < 0
    assert sliding_condition(s, 1.0).all()
    s_over = (-0.9) ** np.arange(10) * 1.0  # overshoots the surface by less than |s|: holds
    assert sliding_condition(s_over, 1.0).all()
    s_bad = (-1.1) ** np.arange(10)  # |s| grows: violated
    assert not sliding_condition(s_bad, 1.0).any()
    Ad, Bd = delta_model(AC, BC, 0.02)
    with pytest.raises(Exception, match="k < 2/T"):
        delta_model_following(Ad, Bd, Ad, Bd[:, 0], k=100.0, period=0.02, ude=UDEParams(0.05))


def test_the_uncertain_delta_model_is_the_perturbed_plants_to_second_order():
    """(6.3), (6.5)-(6.6) against the exact delta model of the perturbed plant
    (A_nc + B_nc D_a, B_nc (1 + D_b), disturbance input B_nc D_f): the errors fall 4x per
    halving of T (second order), where taking Delta_A = D_a, b = D_b falls only 2x."""
    from smc_mj.control.delta import uncertain_delta_model

    A_nc = np.array([[0.0, 1.0], [0.0, -2.0]])
    B_nc = np.array([[0.0], [30.0]])
    D_a, D_b, D_f = np.array([[-0.05, 0.02]]), 0.1, 0.7
    err, err0 = [], []
    for T in (0.02, 0.01, 0.005):
        u = uncertain_delta_model(A_nc, B_nc, D_a, D_b, T)
        A_t, B_t = delta_model(A_nc + B_nc @ D_a, B_nc * (1 + D_b), T)
        _, F_t = delta_model(A_nc + B_nc @ D_a, B_nc * D_f, T)
        err.append(
            [
                np.linalg.norm(A_t - (u.A + u.B @ u.Delta_A)),
                np.linalg.norm(B_t - u.B * (1 + u.b)),
                np.linalg.norm(F_t - u.B * u.w_gain * D_f),
            ]
        )
        err0.append([np.linalg.norm(A_t - (u.A + u.B @ D_a)), np.linalg.norm(B_t - u.B * (1 + D_b))])
    err, err0 = np.array(err), np.array(err0)
    np.testing.assert_allclose(err[:-1] / err[1:], 4.0, rtol=0.05)
    np.testing.assert_allclose(err0[:-1] / err0[1:], 2.0, rtol=0.05)
    assert np.all(err[0, :2] < 0.03 * err0[0])  # at T = 20 ms: 1 % and 2 % of the O(T) error
