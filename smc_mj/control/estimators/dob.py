"""EID estimated by a disturbance observer (DO) of any order n (ch. 5).

First order (5.8)-(5.10): ``d_hat = p + J x_hat``, ``p' = -J (A x_hat + B u + B d_hat)``,
hence ``d_hat' = J L C x_tilde = J L (y - C x_hat)``. Order n (5.15)-(5.18),
(5.24): ``d_hat_i' = J_i L (y - C x_hat) + d_hat_(i+1)``. The auxiliary ``p`` form
and the innovation form are the same linear system; the augmented observer of
:mod:`.observers` realises it with chain gains ``K_i = J_i L`` and the
auxiliary variables are recovered by :func:`auxiliary_p`.

Note the text's (5.36) adds ``+ d_hat_e'`` to ``p'`` of the *first-order* DO,
which would make it the second-order (5.16); (5.9) is used for first order.
"""

from __future__ import annotations

import numpy as np

from smc_mj.control.estimators.observers import AugmentedObserver
from smc_mj.errors import check_shape


def do_chain_gains(L, J) -> np.ndarray:
    """``K_i = J_i L`` from ``L (n, p)`` and ``J (k, m, n)``; shape ``(k, m, p)``."""
    L = np.atleast_2d(np.asarray(L, dtype=float))
    J = np.asarray(J, dtype=float)
    J = check_shape("J", J.reshape(J.shape[0], -1, L.shape[0]), (None, None, L.shape[0]))
    return J @ L


def disturbance_observer(
    A, B, C, L, J, *, period: float, time_base: str = "continuous", batch: int = 1
) -> AugmentedObserver:
    """DO of order ``k = len(J)`` with gains ``J (k, m, n)``."""
    return AugmentedObserver(A, B, C, L, do_chain_gains(L, J), period=period, time_base=time_base, batch=batch)


def auxiliary_p(observer: AugmentedObserver, J) -> np.ndarray:
    """The DO auxiliary variables ``p_i = d_hat_i - J_i x_hat``, ``(batch, k, m)``."""
    J = np.asarray(J, dtype=float).reshape(observer.order, observer.m, observer.n)
    return observer.d_hat - np.einsum("kmn,bn->bkm", J, observer.x_hat)
