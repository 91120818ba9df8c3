"""Equivalent input disturbance (EID) estimated by a k-th order low-pass filter (ch. 4).

The observer (4.6) gives ``d* = B^+ (x_hat' - A x_hat - B u) = B^+ L C x_tilde + d_hat``
(4.9), and ``d_hat = G_f(s) d*`` (4.10). With the chain of
:mod:`smc_mj.control.estimators.lowpass` (innovation ``d* - d_hat_1 = B^+ L (y - C x_hat)``)
this is the augmented observer of :mod:`.observers` with chain gains

    K_i = c_i B^+ L,    c_i = C(k, i) / tau^i       ((4.12), (4.21)-(4.23), (4.27)).

The chapter 3 UDE state-and-uncertainty observer (3.45)-(3.51) and its
second-order version are the same object with ``L = J``; the chapter 6
delta-domain observer (6.55), (6.64) is it with ``time_base="delta"``
(``1/tau`` becomes ``alpha``).
"""

from __future__ import annotations

import numpy as np

from smc_mj.control.estimators.lowpass import binomial_gains, rate_for
from smc_mj.control.estimators.observers import AugmentedObserver, as_input_matrix


def lowpass_chain_gains(B, L, chain) -> np.ndarray:
    """``K_i = c_i B^+ L`` for chain coefficients ``chain`` ``(k,)``; shape ``(k, m, p)``."""
    B = as_input_matrix(B)
    BpL = np.linalg.pinv(B) @ np.asarray(L, dtype=float).reshape(B.shape[0], -1)
    return np.asarray(chain, dtype=float).reshape(-1, 1, 1) * BpL[None]


def lowpass_eid(
    A, B, C, L, *, tau: float, order: int = 1, period: float, time_base: str = "continuous", chain=None, batch: int = 1
) -> AugmentedObserver:
    """EID observer of order ``k`` with the (4.26) filter of time constant ``tau`` [s].

    ``chain`` overrides the binomial coefficients with those of a generalised
    filter ``1 - s^k/q(s)`` (as returned by :func:`smc_mj.control.design.design_observer`).
    """
    if chain is None:
        chain = binomial_gains(order, rate_for(tau, period=period, time_base=time_base))
    return AugmentedObserver(
        A, B, C, L, lowpass_chain_gains(B, L, chain), period=period, time_base=time_base, batch=batch
    )
