"""Closed-loop runs of the chapter 2 example (2.49) against closed-form answers.

Inside the boundary layer the laws as implemented make sigma a linear filter of
the lumped uncertainty e (any e, recorded in the run):

* sat: ``u_n = -rho sat(sigma sb / eps)``, so ``sigma' = -(k + rho sb^2 / eps) sigma + sb e``
  and ``sigma = sb / (s + k + rho sb^2/eps) e`` (the layer's gain adds to the reaching
  dynamics);
* UDE of order k: ``e_tilde = (1 - G_f(s)) e`` and ``sigma' = -k sigma + sb e_tilde``, so
  ``sigma = sb (1 - G_f(s)) / (s + k) e``.

The steady-state amplitude and phase of sigma and e_tilde relative to e at the
disturbance's frequency are compared with these transfer functions evaluated by
python-control (2 %); the reaching transient's own mode ``e^(-k t)`` is fitted beside
the sinusoid. Each tolerance is shown to
bite by running the code again with rho or tau 10 % off and seeing the comparison fail.
Outside the layer ``sigma' = -k sigma - rho + e`` (sigma > 0),
which brackets the reaching time between the closed forms for the smallest and
largest e seen while reaching, and below ``|sigma(0)| / eta``, eta = rho - max e.
"""

import control
import numpy as np
import pytest

from smc_mj.studies import reproduce as ex

W = np.pi  # the test's disturbance: sin(pi t), two-second period
START = 2.0  # [s] where the fitted stretch of each run begins


@pytest.fixture
def sine(monkeypatch):
    monkeypatch.setattr(ex.Disturbances, "__call__", lambda self, t: np.full(self.out.size, np.sin(W * t)))


def phasor(t, y, w=W):
    """Complex amplitude of the w component of ``y`` (least squares with an offset, the
    reaching mode ``e^(-K t)`` and the modified surface's ``e^(-alpha t)``)."""
    M = np.c_[np.sin(w * t), np.cos(w * t), np.ones_like(t), np.exp(-ex.K * t), np.exp(-ex.ALPHA * t)]
    a, b, *_ = np.linalg.lstsq(M, y, rcond=None)[0]
    return complex(a, b)  # y = Im(z e^{jwt}) with z = a + j b


def one_minus_gf(order: int, tau: float):
    """1 - G_f(s) for the k-th order filter of (2.22)/(2.32)/(4.26):
    G_f = 1 - (tau s)^k / (tau s + 1)^k."""
    den = np.polynomial.polynomial.polypow([1.0, tau], order)[::-1]
    return control.tf(np.r_[tau**order, np.zeros(order)], den)


def _steady(rec, lo=START):
    m = rec["t"] >= lo
    return rec["t"][m], rec["sigma"][m, 0], rec["e"][m, 0], rec["e"][m, 0] - rec["e_hat"][m, 0]


def _compare(z, H, what):
    h = complex(H(1j * W))
    assert abs(z) == pytest.approx(abs(h), rel=0.02), what
    assert abs(np.angle(z / h)) < 0.02, what


def _bites(z, H, what):
    """The comparison fails for a run 10 % off (the tolerance is tight enough to matter)."""
    with pytest.raises(AssertionError):
        _compare(z, H, what)


@pytest.mark.parametrize("eps", [0.02, 0.2])
def test_sat_inside_the_layer_filters_e_by_the_layer_gain(sine, eps):
    rec = ex.run("sat", eps=eps, modified=False, duration=4.0)
    t, sigma, e, _ = _steady(rec)
    assert np.all(np.abs(sigma) <= eps)  # inside the layer, where the law is linear
    sb = float(ex.S @ ex.PLANT.b)
    H = control.tf([sb], [1.0, ex.K + ex.RHO * sb**2 / eps])
    _compare(phasor(t, sigma) / phasor(t, e), H, f"sat eps={eps}")
    if eps == 0.2:  # the code run with rho + 10 %: the same comparison fails
        off = ex.run("sat", eps=eps, modified=False, duration=4.0, settings=ex.Ch2Settings(rho=1.1 * ex.RHO))
        t, sigma, e, _ = _steady(off)
        _bites(phasor(t, sigma) / phasor(t, e), H, "rho + 10 %")


@pytest.mark.parametrize("order, tau", [(1, 1e-3), (2, 5e-2)])
def test_ude_inside_the_layer_filters_e_by_one_minus_gf(sine, monkeypatch, order, tau):
    """At T = 50 us the sampled realisation is within 1 % of the continuous-time law
    where (omega tau)^k is well above omega T; at tau = 1 ms the second-order e_tilde,
    (omega tau)^2 = 1e-5 of e, is near the sampling error omega T (the reason Table
    2.3's UDE2 cell scales with the period), hence tau = 50 ms for order 2 here."""
    monkeypatch.setattr(ex, "PERIOD", 5e-5)
    rec = ex.run("ude", order=order, tau=tau, duration=3.0)
    t, sigma, e, et = _steady(rec)
    sb = float(ex.S @ ex.PLANT.b)
    one_minus = one_minus_gf(order, tau)
    _compare(phasor(t, et) / phasor(t, e), one_minus, f"e_tilde, order {order}")
    _compare(phasor(t, sigma) / phasor(t, e), control.tf([sb], [1.0, ex.K]) * one_minus, f"sigma, order {order}")
    if order == 1:  # the code run with tau + 10 %: the same comparison fails
        t, _, e, et = _steady(ex.run("ude", order=order, tau=1.1 * tau, duration=3.0))
        _bites(phasor(t, et) / phasor(t, e), one_minus, "tau + 10 %")


def test_reaching_time_against_the_closed_forms(sine):
    """Plain surface, sigma(0) = 4 outside the layer eps = 0.02."""
    rec = ex.run("sat", modified=False, duration=1.0)
    inside = np.abs(rec["sigma"][:, 0]) <= ex.EPS
    k = int(np.argmax(inside))
    t_r = rec["t"][k]
    s0 = float(rec["sigma"][0, 0])
    e = rec["e"][:k, 0]
    eta_fast, eta_slow = ex.RHO - e.min(), ex.RHO - e.max()  # sigma' = -k sigma - (rho - e)
    t_of = lambda eta: np.log((s0 + eta / ex.K) / (ex.EPS + eta / ex.K)) / ex.K  # noqa: E731
    assert t_of(eta_fast) - ex.PERIOD <= t_r <= t_of(eta_slow) + ex.PERIOD
    assert t_r <= s0 / eta_slow  # the classical reaching bound |sigma(0)| / eta
    assert t_of(eta_slow) / t_of(eta_fast) < 1.3  # the bracket is tight enough to mean something
