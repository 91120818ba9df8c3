"""The k-th order low-pass estimation chain shared by every estimator.

The thesis' general filter (4.26) is

    G_f(s) = ((1 + tau s)^k - (tau s)^k) / (1 + tau s)^k = 1 - s^k / q(s),
    q(s) = (s + 1/tau)^k = s^k + c_1 s^(k-1) + ... + c_k,  c_i = C(k, i) / tau^i.

k = 1 is (2.22)/(3.27)/(4.11), k = 2 is (2.32)/(3.31)/(4.19). ``G_f`` is strictly
proper with unit DC gain, and ``1 - G_f = s^k / q(s)`` has k zeros at s = 0, so
a polynomial input of degree k-1 is recovered without steady-state error.

Realisation. ``G_f`` is the chain

    xi_i' = c_i (d - xi_1) + xi_(i+1),   i = 1..k   (xi_(k+1) = 0),

whose state ``xi_i`` estimates the (i-1)-th derivative of the input ``d``
(this is (4.27)/(5.24) with the innovation ``d - xi_1``). Note that (4.27) as
printed uses gains ``k / tau^i``; those equal ``C(k, i)/tau^i`` only for
k <= 3, and for k >= 4 they do not realise (4.26). The binomial gains are used.

The chapter 6 delta-domain filter is the same chain with ``1/tau`` replaced by
``alpha = (1 - e^(-T/tau)) / T`` and ``s`` by the delta-transform variable
``gamma``: k = 1 is (6.32), and k = 2 is the filter
``(2 alpha gamma + alpha^2) / (gamma + alpha)^2`` that (6.47)-(6.52) actually use
((6.36) as printed does not have unit derivative action and is not used).

A generalised filter ``G_f = 1 - s^k / q(s)`` with any Hurwitz monic ``q`` of
degree k (coefficients ``c``) uses the same chain; :func:`smc_mj.control.design` places
the poles of the composite observer with it.
"""

from __future__ import annotations

from math import comb, exp

import numpy as np

from smc_mj.errors import ConfigError


def check_order(order: int) -> int:
    """Validate a filter order (integer >= 1)."""
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 1:
        raise ConfigError(f"order: must be an integer >= 1, got {order!r}")
    return int(order)


def check_tau(tau: float) -> float:
    """Validate a filter time constant [s] (> 0)."""
    if not (isinstance(tau, (int, float, np.floating)) and tau > 0 and np.isfinite(tau)):
        raise ConfigError(f"tau: must be a finite time constant > 0 s, got {tau!r}")
    return float(tau)


def binomial_gains(order: int, rate: float) -> np.ndarray:
    """Chain gains ``c_i = C(k, i) rate^i``, shape ``(k,)``.

    ``rate`` is ``1/tau`` [1/s] in continuous time or ``alpha`` in the delta domain.
    """
    k = check_order(order)
    return np.array([comb(k, i) * rate**i for i in range(1, k + 1)], dtype=float)


def delta_rate(tau: float, period: float) -> float:
    """``alpha = (1 - exp(-T/tau)) / T`` of (6.32)/(6.36) [1/s]."""
    tau = check_tau(tau)
    return (1.0 - exp(-period / tau)) / period


def rate_for(tau: float, *, period: float, time_base: str) -> float:
    """The chain rate for ``tau``: ``1/tau`` (continuous) or ``alpha`` (delta)."""
    return 1.0 / check_tau(tau) if time_base == "continuous" else delta_rate(tau, period)


def lowpass_tf(order: int, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator coefficients (highest power first) of (4.26)."""
    k, tau = check_order(order), check_tau(tau)
    den = np.polynomial.polynomial.polypow([1.0, tau], k)[::-1]  # (1 + tau s)^k
    num = den.copy()
    num[0] -= tau**k  # minus (tau s)^k
    return np.trim_zeros(num, "f"), den


def chain_matrices(gains, m: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """``(F, c)`` of the chain ``xi' = F xi + c d`` for an ``m``-vector signal.

    ``F = S - c e_1^T`` with ``S`` the upper shift, Kronecker-expanded over ``m``
    channels: ``F`` is ``(k m, k m)`` and ``c`` is ``(k m, m)``. The state is
    ordered ``[xi_1 (m), xi_2 (m), ..., xi_k (m)]``.
    """
    gains = np.asarray(gains, dtype=float).reshape(-1)
    k = gains.size
    if k < 1:
        raise ConfigError("gains: need at least one chain gain")
    shift = np.eye(k, k, 1)
    f1 = shift - np.outer(gains, np.eye(k)[0])
    eye = np.eye(m)
    return np.kron(f1, eye), np.kron(gains.reshape(k, 1), eye)
