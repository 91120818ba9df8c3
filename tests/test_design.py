"""Designed gains give the composite error matrices exactly the designed eigenvalues."""

from math import exp

import numpy as np
import pytest

from smc_mj.control.delta import delta_model
from smc_mj.control.design import (
    check_eid_exists,
    design_observer,
    invariant_zeros,
    lyapunov_bound,
    observer_gain,
    ude_bounds,
)
from smc_mj.errors import DesignError
from smc_mj.plants.analytic import ECP220, ABSRig, Bicycle

PINV = np.linalg.pinv


def _eig(M):
    return np.sort_complex(np.linalg.eigvals(M))


def _same(a, b):
    np.testing.assert_allclose(_eig(a), np.sort_complex(np.asarray(b, dtype=complex)), rtol=1e-7, atol=1e-7)


def test_358_ude_observer_first_order():
    A = np.array([[0.0, 1.0], [-36.0, -12.0]])  # a Hurwitz observer model (3.43)
    B = np.array([[0.0], [1.0]])
    C = np.array([[1.0, 0.0]])
    d = design_observer(A, B, C, [-10, -20, -30])
    J, tau = d.L, d.tau
    M = np.block([[A - J @ C, B], [-(PINV(B) @ J @ C) / tau, np.zeros((1, 1))]])  # (3.58)
    _same(M, [-10, -20, -30])
    assert d.poles_placed


def test_417_abs_eid_first_order_and_tau_rule():
    A, b, C = ABSRig().control_model()
    B = b.reshape(-1, 1)
    d = design_observer(A, B, C, [-20, -30, -50])
    L, tau = d.L, d.tau
    H = np.block([[A, B], [np.zeros((1, 2)), np.zeros((1, 1))]])
    K = np.vstack([L, PINV(B) @ L / tau])
    _same(H - K @ np.hstack([C, [[0.0]]]), [-20, -30, -50])  # (4.17)
    # tau = B^+ L / K_1 is a property of the poles: sum of poles = -trace(H - KG) = L_1.
    assert L[0, 0] == pytest.approx(100.0)
    assert tau > 0


@pytest.mark.parametrize("k", [2, 3])
def test_424_429_kth_order_eid_places_realisable_poles_and_recovers_tau(k):
    """(4.24)/(4.29): with K = [L; C(k,i)/tau^i B^+ L], pole sets of that structure are
    placed exactly and L, tau are recovered by the design."""
    A, b, C = ABSRig().control_model()
    B = b.reshape(-1, 1)
    L0 = observer_gain(A, C, [-20, -30])
    tau0 = 0.05
    from math import comb

    K = np.vstack([L0] + [comb(k, i) / tau0**i * (PINV(B) @ L0) for i in range(1, k + 1)])
    H = np.zeros((2 + k, 2 + k))
    H[:2, :2], H[:2, 2:3] = A, B
    H[2:, 2:] = np.eye(k, k, 1)
    G = np.hstack([C, np.zeros((1, k))])
    poles = _eig(H - K @ G)
    d = design_observer(A, B, C, poles, order=k)
    _same(d.error_matrix, poles)
    assert d.poles_placed
    assert d.tau == pytest.approx(tau0, rel=1e-6)
    np.testing.assert_allclose(d.L, L0, rtol=1e-6)


@pytest.mark.parametrize("k", [2, 3])
def test_generalised_kth_order_eid_places_any_poles(k):
    A, b, C = ABSRig().control_model()
    poles = [-20, -30, -50, -60, -70][: 2 + k]
    d = design_observer(A, b, C, poles, order=k)
    _same(d.error_matrix, poles)
    # generalised filter 1 - s^k/q(s): unit DC gain needs q(0) = c_k > 0
    assert d.chain[-1] > 0


def test_first_order_poles_reused_for_higher_order_keep_L_and_tau():
    A, b, C = ABSRig().control_model()
    d1 = design_observer(A, b, C, [-20, -30, -50], order=1)
    d2 = design_observer(A, b, C, [-20, -30, -50], order=2)
    np.testing.assert_allclose(d2.L, d1.L)
    assert d2.tau == pytest.approx(d1.tau)
    assert not d2.poles_placed
    assert np.all(d2.eigenvalues.real < 0)


def test_513_522_disturbance_observer():
    veh = Bicycle()
    A, B, C, _ = veh.matrices(40.0)
    B = B.reshape(-1, 1)
    d1 = design_observer(A, B, C, [-10, -20, -30], kind="do")
    L, J1 = d1.L, d1.J[0]
    M = np.block([[A - L @ C, B], [-(J1 @ L @ C), np.zeros((1, 1))]])  # (5.12)/(5.13)
    _same(M, [-10, -20, -30])
    d2 = design_observer(A, B, C, [-10, -20, -30, -40], order=2, kind="do")
    L, J1, J2 = d2.L, d2.J[0], d2.J[1]
    H = np.zeros((4, 4))
    H[:2, :2], H[:2, 2:3], H[2, 3] = A, B, 1.0
    K = np.vstack([L, J1 @ L, J2 @ L])  # (5.22)
    _same(H - K @ np.hstack([C, np.zeros((2, 2))]), [-10, -20, -30, -40])


def test_lowpass_design_with_two_outputs_points_to_the_do():
    A, B, C, _ = Bicycle().matrices(40.0)
    with pytest.raises(DesignError, match="do"):
        design_observer(A, B, C, [-10, -20, -30], kind="lowpass")


@pytest.mark.parametrize("T", [0.01, 0.02])
def test_666_delta_observer(T):
    A, B, C = ECP220().matrices()
    Ad, Bd = delta_model(A, B, T)
    d = design_observer(Ad, Bd, C, [-10, -20, -30], period=T, time_base="delta")
    J, tau = d.L, d.tau
    gain = (1 - exp(-T / tau)) / T
    M = np.block([[Ad - J @ C, Bd], [-gain * (PINV(Bd) @ J @ C), np.zeros((1, 1))]])  # (6.66)
    _same(M, [-10, -20, -30])
    # delta-domain poles inside the stability circle centred -1/T, radius 1/T
    assert np.all(np.abs(_eig(M) + 1 / T) < 1 / T)


def test_pole_count_error_names_the_need():
    A, b, C = ABSRig().control_model()
    with pytest.raises(DesignError, match="need n \\+ m = 3"):
        design_observer(A, b, C, [-1, -2])


def test_eid_existence_check():
    # ABS and steering models of ch. 4-5 satisfy Assumption 4.1
    check_eid_exists(*ABSRig().control_model(), name="abs")
    A, B, C, _ = Bicycle().matrices(40.0)
    check_eid_exists(A, B, C, name="steering")
    # the yaw rate alone has the zero of the beta dynamics (Assumption 4.1.3 is strict)
    with pytest.raises(DesignError, match="steering yaw rate: .* invariant zeros at -1.689"):
        check_eid_exists(A, B, C[1:], name="steering yaw rate")
    # (s + 1) / ((s + 2)(s + 3)) has an invariant zero at -1
    A = np.array([[0.0, 1.0], [-6.0, -5.0]])
    with pytest.raises(DesignError, match="invariant zeros at -1"):
        check_eid_exists(A, [0.0, 1.0], [[1.0, 1.0]], name="zero plant")
    with pytest.raises(DesignError, match="not observable"):
        check_eid_exists(np.diag([-1.0, -2.0]), [1.0, 1.0], [[1.0, 0.0]])
    with pytest.raises(DesignError, match="not controllable"):
        check_eid_exists(np.diag([-1.0, -2.0]), [1.0, 0.0], [[1.0, 1.0]])


def test_invariant_zeros_against_transfer_function_zeros():
    import control

    A = np.array([[0, 1, 0], [0, 0, 1], [-6.0, -11.0, -6.0]])
    B = np.array([0.0, 0.0, 1.0])
    C = np.array([[2.0, 3.0, 1.0]])  # numerator s^2 + 3 s + 2
    z = invariant_zeros(A, B, C)
    np.testing.assert_allclose(np.sort(z.real), np.sort(control.ss(A, B.reshape(-1, 1), C, 0).zeros().real))
    np.testing.assert_allclose(np.sort(z.real), [-2.0, -1.0], atol=1e-9)
    # tall system: a zero shared by both outputs is kept, others dropped
    C2 = np.array([[1.0, 1.0, 0.0], [0.0, 1.0, 1.0]])  # (s+1) and s(s+1): common zero -1
    np.testing.assert_allclose(invariant_zeros(A, B, C2).real, [-1.0], atol=1e-7)


def test_bounds_are_consistent():
    et, sig = ude_bounds(sb=1.0, k=5.0, tau=1e-3, mu=2.0)
    assert et == pytest.approx(2.0 / (1000 - 0.5))
    assert sig == pytest.approx(et / 5.0)
    M = np.array([[-1.0, 0.0], [0.0, -2.0]])
    # P = diag(1/2, 1/4); ||P E|| with E = e_2 is 1/4
    assert lyapunov_bound(M, np.array([[0.0], [1.0]]), 4.0) == pytest.approx(2 * 0.25 * 4.0)
    with pytest.raises(DesignError):
        lyapunov_bound(np.eye(2), np.ones((2, 1)), 1.0)
