"""Filter realisations against python-control / scipy transfer functions."""

import control
import numpy as np
import pytest

from smc_mj.control.delta import delta_model
from smc_mj.control.estimators.lowpass import binomial_gains, chain_matrices, delta_rate, lowpass_tf
from smc_mj.control.estimators.ude import UDE, UDEParams, ude_realisation

FREQS = np.logspace(-1, 5, 25)  # rad/s, >= 20 frequencies
TAU = 1e-3


def _rel_err(a, b):
    return np.max(np.abs(a - b) / np.abs(b))


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_chain_realises_lowpass_tf(k):
    F, c = chain_matrices(binomial_gains(k, 1 / TAU))
    C1 = np.eye(k)[:1]
    resp = control.ss(F, c, C1, 0).frequency_response(FREQS)
    num, den = lowpass_tf(k, TAU)
    ref = control.tf(num, den).frequency_response(FREQS)
    assert _rel_err(resp.complex.ravel(), ref.complex.ravel()) < 1e-9
    assert control.tf(num, den).dcgain() == pytest.approx(1.0, abs=1e-12)
    assert control.ss(F, c, C1, 0).dcgain() == pytest.approx(1.0, abs=1e-9)


def test_thesis_first_and_second_order_filters():
    num, den = lowpass_tf(1, TAU)  # (2.22)
    np.testing.assert_allclose(num, [1.0])
    np.testing.assert_allclose(den, [TAU, 1.0])
    num, den = lowpass_tf(2, TAU)  # (2.32)
    np.testing.assert_allclose(num, [2 * TAU, 1.0])
    np.testing.assert_allclose(den, [TAU**2, 2 * TAU, 1.0])


def test_binomial_gains_differ_from_printed_427_for_k4():
    # (4.27) prints k/tau^i; the filter (4.26) needs C(k,i)/tau^i.
    np.testing.assert_allclose(binomial_gains(4, 10.0), [40.0, 600.0, 4000.0, 1e4])


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_ude_realisation_transfer_functions(k):
    F, G, C, D = ude_realisation(binomial_gains(k, 1 / TAU))
    sys = control.ss(F, G, C[:1], D[:1])
    resp = sys.frequency_response(FREQS).complex  # (1, 2, N)
    s = 1j * FREQS
    num, den = lowpass_tf(k, TAU)
    gf = np.polyval(num, s) / np.polyval(den, s)
    assert _rel_err(resp[0, 0], s * gf) < 1e-9  # w -> q_hat is s G_f(s)
    assert _rel_err(resp[0, 1], -gf) < 1e-9  # v -> q_hat is -G_f(s)
    # w -> q_hat has no pure derivative: the realisation is proper (finite at high frequency)
    assert np.isfinite(D).all()


def _gf_from_formula(k: int, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """G_f(s) = 1 - (tau s)^k / (tau s + 1)^k of (2.22)/(2.32)/(4.26), from tau and k
    alone: the denominator's k roots at -1/tau (numpy's poly), the numerator that
    denominator less its leading s^k term."""
    den = np.poly(np.full(k, -1.0 / tau))  # (s + 1/tau)^k, monic
    num = den.copy()
    num[0] = 0.0  # q(s) - s^k
    return num, den


def _run_ude(ude, w, v):
    ude.reset(0.0, literal=True)  # filter state zero, as the transfer functions assume
    out = []
    for wk, vk in zip(w, v, strict=True):
        out.append(ude.estimate([[wk]])[0, 0, 0])
        ude.update([wk], [vk])
    return np.array(out)


def _lsim_z(num, den, u):
    import scipy.signal

    return scipy.signal.lfilter(num, den, u)


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_sampled_ude_is_the_zoh_of_its_transfer_functions_written_from_tau(k):
    """q_hat = G_f(s) (w' - v): w -> q_hat is s G_f(s), v -> q_hat is -G_f(s), both
    built from tau and k alone and discretised by scipy (ZOH of w and v); the UDE's
    samples follow them. A 1.1x filter rate moves q_hat by ~10 %: far outside 1e-9."""
    import scipy.signal

    T = 1e-4
    num, den = _gf_from_formula(k, TAU)
    sgf = np.convolve([1.0, 0.0], num)[1:]  # s (q - s^k): degree k, the s^(k+1) term is 0
    bw, aw = scipy.signal.cont2discrete((sgf, den), T, method="zoh")[:2]
    bv, av = scipy.signal.cont2discrete((-num[1:], den), T, method="zoh")[:2]
    rng = np.random.default_rng(k)
    w, v = rng.standard_normal(400), rng.standard_normal(400)
    ours = _run_ude(UDE(UDEParams(TAU, k), period=T), w, v)
    ref = _lsim_z(np.ravel(bw), aw, w) + _lsim_z(np.ravel(bv), av, v)
    scale = np.abs(ref).max()
    assert np.abs(ours - ref).max() <= 1e-9 * scale


@pytest.mark.parametrize("T", [1e-3, 1e-2])
@pytest.mark.parametrize("k", [1, 2, 3])
def test_delta_ude_is_its_delta_transfer_function_written_from_tau(k, T):
    """Chapter 6's delta-domain UDE: G(gamma) = 1 - gamma^k / (gamma + alpha)^k with
    alpha = (1 - e^(-T/tau)) / T ((6.32); k = 2 the filter of (6.47)-(6.52)) and the
    forward difference gamma = (z - 1)/T of (6.8): w -> q_hat is gamma G, v -> q_hat is
    -G, as z-domain polynomials built here from tau, T and k alone."""
    tau = 5 * T  # a filter the period resolves
    alpha = (1.0 - np.exp(-T / tau)) / T
    zm1 = np.array([1.0, -1.0])  # z - 1
    den = np.polynomial.polynomial.polypow([alpha * T - 1.0, 1.0], k)[::-1]  # (z - 1 + alpha T)^k
    gnum = den - np.polynomial.polynomial.polypow([-1.0, 1.0], k)[::-1]  # ... - (z - 1)^k
    bw = np.convolve(zm1, gnum)[1:] / T  # degree k: the leading coefficient of gnum is 0
    rng = np.random.default_rng(10 * k)
    w, v = rng.standard_normal(300), rng.standard_normal(300)
    ours = _run_ude(UDE(UDEParams(tau, k), period=T, time_base="delta"), w, v)
    ref = _lsim_z(bw, den, w) + _lsim_z(-gnum, den, v)
    assert np.abs(ours - ref).max() <= 1e-9 * np.abs(ref).max()
    # and the delta rate itself, against (6.32) as printed
    assert delta_rate(tau, T) == pytest.approx(alpha, rel=1e-15)


@pytest.mark.parametrize("k", [1, 2])
def test_delta_ude_converges_to_continuous_as_T_to_0(k):
    """The delta-domain filter 1 - gamma^k/(gamma + alpha)^k tends to G_f(s)."""
    num, den = lowpass_tf(k, TAU)
    s = 1j * FREQS[:12]
    gf = np.polyval(num, s) / np.polyval(den, s)
    errs = []
    for T in [1e-4, 1e-5, 1e-6]:
        # evaluate the delta transfer function at gamma = (e^{sT} - 1)/T
        gamma = (np.exp(s * T) - 1) / T
        alpha = delta_rate(TAU, T)
        gd = 1 - gamma**k / (gamma + alpha) ** k
        errs.append(np.max(np.abs(gd - gf)))
    assert errs[0] < 0.1 and errs[1] < errs[0] / 5 and errs[2] < errs[1] / 5
    assert delta_rate(TAU, 1e-7) == pytest.approx(1 / TAU, rel=1e-3)


def test_delta_ude_time_response_converges():
    """The sampled delta-UDE response to a chirp approaches the continuous UDE's."""
    t_end = 0.05

    def run(T, time_base):
        ude = UDE(UDEParams(TAU, 2), period=T, time_base=time_base)
        ts = np.arange(0, t_end, T)
        w = np.sin(200 * ts + 3000 * ts**2)
        ude.reset(w[0])
        out = []
        for wk in w:
            out.append(ude.estimate([[wk]])[0, 0, 0])
            ude.update([wk], [0.0])
        return ts, np.array(out)

    ts_ref, ref = run(1e-6, "continuous")
    errs = []
    for T in [1e-4, 1e-5]:
        ts, out = run(T, "delta")
        errs.append(np.max(np.abs(out - np.interp(ts, ts_ref, ref))))
    assert errs[1] < errs[0] / 4


@pytest.mark.parametrize("T", [1e-2, 1e-3, 1e-4])
def test_delta_model_converges_with_order_T(T):
    A = np.array([[0.0, 1.0], [-2.0, -3.0]])
    B = np.array([[0.0], [1.0]])
    Ad, Bd = delta_model(A, B, T)
    # first-order term: A_d = A + A^2 T/2 + O(T^2), B_d = B + A B T/2 + O(T^2)
    np.testing.assert_allclose(Ad, A + A @ A * T / 2, atol=2 * T**2 * 10)
    np.testing.assert_allclose(Bd, B + A @ B * T / 2, atol=2 * T**2 * 10)
    assert np.linalg.norm(Ad - A) == pytest.approx(np.linalg.norm(A @ A) * T / 2, rel=0.05)


@pytest.mark.parametrize("time_base", ["continuous", "delta"])
@pytest.mark.parametrize("nz, nv, n", [(2, 1, 4001), (3, 2, 129), (1, 1, 64), (2, 1, 65), (2, 1, 1)])
def test_block_responses_are_the_sample_by_sample_recursion(time_base, nz, nv, n):
    """A whole input sequence at once (the reference model of a run's metrics) is the
    block advanced sample by sample, and scipy's dlsim of the same (Phi, Gamma)."""
    import scipy.signal

    from smc_mj.control.sampled import SampledLTI

    rng = np.random.default_rng(nz * 100 + n)
    F = rng.normal(size=(nz, nz)) - 2.0 * np.eye(nz)
    G = rng.normal(size=(nz, nv))
    blk = SampledLTI(F, G, period=0.01, time_base=time_base)
    z0 = rng.normal(size=nz)
    blk.reset(z0)
    v = rng.normal(size=(n, nv))
    got = blk.responses(v, chunk=64)
    np.testing.assert_array_equal(blk.state[0], z0)  # the block's own state is left alone
    want = np.empty((n, nz))
    for k in range(n):
        want[k] = blk.state[0]
        blk.update(v[k].reshape(1, -1))
    scale = np.abs(want).max()
    assert np.abs(got - want).max() <= 1e-13 * scale
    _, _, xs = scipy.signal.dlsim((blk.phi, blk.gamma, np.eye(nz), np.zeros((nz, nv)), 0.01), v, x0=z0)
    assert np.abs(got - xs).max() <= 1e-13 * scale


@pytest.mark.parametrize("T", [1e-3, 1e-2, 1e-1])
def test_delta_model_64_is_the_series_and_scipys_zoh(T):
    """(6.4): A_d = (e^{AT} - I)/T = sum_k A^(k+1) T^k/(k+1)!, B_d = sum_k A^k T^k/(k+1)! B
    (the series written here), and scipy's cont2discrete(method="zoh") mapped to the delta
    domain; on a 3-state plant with a complex pair and a zero eigenvalue."""
    import math

    import scipy.signal

    A = np.array([[0.0, 1.0, 0.0], [-4.0, -0.4, 2.0], [0.0, 0.0, 0.0]])
    B = np.array([[0.0], [1.0], [0.5]])
    Ad, Bd = delta_model(A, B, T)
    sA, sB = np.zeros_like(A), np.zeros_like(B)
    term = np.eye(3)  # A^k T^k
    for k in range(40):
        sA += term @ A / math.factorial(k + 1)
        sB += term @ B / math.factorial(k + 1)
        term = term @ A * T
    np.testing.assert_allclose(Ad, sA, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(Bd, sB, rtol=1e-12, atol=1e-12)
    phi, gam, *_ = scipy.signal.cont2discrete((A, B, np.eye(3), np.zeros((3, 1))), T, method="zoh")
    np.testing.assert_allclose(Ad, (phi - np.eye(3)) / T, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(Bd, gam / T, rtol=1e-12, atol=1e-12)
    # and not the bilinear (Tustin) map: the method matters at these periods
    tus, *_ = scipy.signal.cont2discrete((A, B, np.eye(3), np.zeros((3, 1))), T, method="bilinear")
    assert np.abs(Ad - (tus - np.eye(3)) / T).max() > 1e-6
