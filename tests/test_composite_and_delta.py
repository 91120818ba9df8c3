"""SMC + EID/DO (4.39), (5.36) and the delta-operator design (ch. 6) in closed loop."""

import numpy as np
import pytest

from smc_mj.controllers.laws import delta_model_following, smc_with_eid
from smc_mj.delta import delta_model, quasi_sliding_band, sliding_condition
from smc_mj.design import design_observer, eid_sigma_bound, lyapunov_bound
from smc_mj.estimators.dob import disturbance_observer
from smc_mj.estimators.eid import lowpass_eid
from smc_mj.estimators.observers import AugmentedObserver, augmented_pair
from smc_mj.estimators.ude import UDEParams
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
            obs = (lowpass_eid(A, B, C, d.L, tau=d.tau, order=k, period=T5) if kind == "lowpass"
                   else disturbance_observer(A, B, C, d.L, d.J, period=T5))
            out[kind, k] = _track(obs)[0]
    return out


def test_smc_with_eid_cuts_the_mismatched_output_error(tracking):
    for kind in ("lowpass", "do"):
        assert tracking[kind, 1] < 0.5 * tracking["plain"]
        # same observer poles, second-order chain: a further cut (Tables 5.2-5.3, case 4)
        assert tracking[kind, 2] < 0.5 * tracking[kind, 1]
    # with one input and one output the low-pass EID and the DO are the same observer
    assert tracking["lowpass", 1] == pytest.approx(tracking["do", 1], rel=1e-9)


def test_eid_sigma_stays_within_the_theoretical_bound():
    """(4.49)-(4.61) from the designed gains. The EID of d1 on x1' is d_e = d1'
    (y'' = u + d1'), so |d_e'| = |d1''| <= 0.1 = mu."""
    d = design_observer(A, B, C, POLES)
    _, ctl = _track(lowpass_eid(A, B, C, d.L, tau=d.tau, period=T5))
    _, _, E = augmented_pair(A, B, C, 1)
    lam1 = lyapunov_bound(d.error_matrix, E, 0.1)
    bound = eid_sigma_bound(S, d.L, C, 10.0, 2.0, 0.05, lam1)
    assert abs(ctl.telemetry.sigma[0]) <= bound


# ---------------------------------------------------------------- chapter 6: ECP 220
ECP = ECP220()
AC, BC, CC = ECP.matrices()
AM = np.array([[0.0, 1.0], [-25.0, -10.0]])  # zeta = 1, wn = 5 (6.84)
BM = np.array([0.0, 25.0])


def _ecp_run(T, order, *, observer):
    Ad, Bd = delta_model(AC, BC, T)
    Amd, bmd = delta_model(AM, BM, T)
    if observer:
        des = design_observer(Ad, Bd, CC, [-10.0, -20.0, -30.0], order=1, period=T,
                              time_base="delta")
        obs = lowpass_eid(Ad, Bd, CC, des.L, tau=des.tau, order=order, period=T,
                          time_base="delta")
        ctl = delta_model_following(Ad, Bd, Amd, bmd[:, 0], k=2.0, period=T, observer=obs)
    else:
        ctl = delta_model_following(Ad, Bd, Amd, bmd[:, 0], k=2.0, period=T,
                                    ude=UDEParams(0.05, order))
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
