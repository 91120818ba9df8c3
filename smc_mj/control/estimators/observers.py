"""State observers augmented with a k-th order disturbance chain.

One structure covers every observer of the thesis. For the nominal model
``x' = A x + B u + B d``, ``y = C x`` (``d`` is the lumped uncertainty ``e`` of
chapter 3 or the EID ``d_e`` of chapters 4-5):

    x_hat'   = A x_hat + B u + B d_hat_1 + L (y - C x_hat)
    d_hat_i' = K_i (y - C x_hat) + d_hat_(i+1),      i = 1..k,  d_hat_(k+1) = 0

``d_hat_i`` estimates the (i-1)-th derivative of ``d``. The composite error
``[x_tilde; d_tilde]`` then obeys ``(H - K G)`` with
``H = [[A, B, 0], [0, 0, I], ..., [0, ..., 0]]``, ``K = [L; K_1; ...; K_k]``,
``G = [C, 0]`` ((3.58), (4.17), (4.24), (4.29), (5.13), (5.22), (6.66)).

* Chapter 3 UDE observer: ``L = J`` and ``K_1 = B^+ J / tau``. The text's (3.45)
  is missing; it is reconstructed from (3.46)-(3.51) as
  ``x_hat' = A x_hat + B u + B e_hat + J (y - C x_hat)``, ``y_hat = C x_hat``. The
  text's (3.51) prints ``e_hat = B^+ J (y - y_hat)/tau``; (3.50) and (3.57) show it
  is the *derivative*: ``e_hat' = B^+ J (y - y_hat)/tau``.
* Chapter 4 EID by low-pass filter: ``K_i = c_i B^+ L`` (:mod:`.eid`). Writing the
  observer with ``B u_eq`` as in (4.6) is the same thing, since ``u = u_eq - d_hat``.
* Chapter 5 disturbance observer: ``K_i = J_i L`` (:mod:`.dob`).
* Chapter 6 delta-domain observer (6.55), (6.64): the same equations with
  ``delta`` in place of ``d/dt`` (``time_base="delta"``).
* ``k = 0`` is the plain Luenberger observer.

Sample ordering: :meth:`estimate` returns the estimates for the current sample
(propagated from the previous one); after the controller has computed ``u`` from
them, :meth:`update` advances the state one period with ``u`` and ``y`` held.
"""

from __future__ import annotations

import numpy as np

from smc_mj.control.sampled import SampledLTI
from smc_mj.errors import ConfigError, check_shape


def as_input_matrix(B) -> np.ndarray:
    """``B`` as an ``(n, m)`` float matrix; a 1-D ``(n,)`` vector is one input column."""
    B = np.asarray(B, dtype=float)
    return B.reshape(-1, 1) if B.ndim == 1 else B


def augmented_pair(A, B, C, order: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(H, G, E)`` of the composite error system for a chain of ``order`` k >= 0.

    ``H`` is ``(n + k m)`` square, ``G = [C, 0]`` and ``E`` injects the k-th
    derivative of ``d`` into the last chain block.
    """
    A, C = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, C))
    B = as_input_matrix(B)
    n, m = B.shape
    p = C.shape[0]
    nz = n + order * m
    H = np.zeros((nz, nz))
    H[:n, :n] = A
    if order:
        H[:n, n : n + m] = B
        H[n:, n:] = np.kron(np.eye(order, order, 1), np.eye(m))
    G = np.zeros((p, nz))
    G[:, :n] = C
    E = np.zeros((nz, m))
    if order:
        E[-m:, :] = np.eye(m)
    return H, G, E


def stack_gains(L, K_chain) -> np.ndarray:
    """``K = [L; K_1; ...; K_k]`` from ``L (n, p)`` and ``K_chain (k, m, p)``."""
    L = np.atleast_2d(np.asarray(L, dtype=float))
    K_chain = np.asarray(K_chain, dtype=float)
    if K_chain.size == 0:
        return L
    return np.vstack([L, K_chain.reshape(-1, L.shape[1])])


def error_matrix(A, B, C, L, K_chain) -> np.ndarray:
    """The composite estimation-error matrix ``H - K G``."""
    order = np.asarray(K_chain).shape[0] if np.asarray(K_chain).size else 0
    H, G, _ = augmented_pair(A, B, C, order)
    return H - stack_gains(L, K_chain) @ G


class AugmentedObserver:
    """Observer of ``x`` and of ``d`` with ``k`` derivatives (see module docstring).

    Args:
      A: ``(n, n)`` nominal state matrix.
      B: ``(n, m)`` input matrix.
      C: ``(p, n)`` output matrix.
      L: ``(n, p)`` state-observer gain.
      K_chain: ``(k, m, p)`` chain gains (``k = 0``: pass an empty array).
      period: control period [s].
      time_base: ``"continuous"`` (exact ZOH) or ``"delta"``.
      batch: number of runs advanced together.
    """

    def __init__(self, A, B, C, L, K_chain, *, period: float, time_base: str = "continuous", batch: int = 1):
        A = np.atleast_2d(np.asarray(A, dtype=float))
        n = A.shape[0]
        A = check_shape("A", A, (n, n))
        B = check_shape("B", as_input_matrix(B), (n, None))
        m = B.shape[1]
        C = check_shape("C", np.atleast_2d(np.asarray(C, dtype=float)), (None, n))
        p = C.shape[0]
        L = np.asarray(L, dtype=float)
        L = check_shape("L", L.reshape(-1, 1) if L.ndim == 1 else L, (n, p))
        K_chain = np.asarray(K_chain, dtype=float)
        order = 0 if K_chain.size == 0 else K_chain.shape[0]
        if order:
            K_chain = check_shape("K_chain", K_chain.reshape(order, m, -1), (order, m, p))
        self.A, self.B, self.C, self.L, self.K_chain = A, B, C, L, K_chain
        self.n, self.m, self.p, self.order = n, m, p, order
        H, G, _ = augmented_pair(A, B, C, order)
        K = stack_gains(L, K_chain)
        F = H - K @ G
        Gin = np.zeros((F.shape[0], m + p))
        Gin[:n, :m] = B
        Gin[:, m:] = K
        self.error_matrix = F
        self._block = SampledLTI(F, Gin, period=period, time_base=time_base, batch=batch)
        self._in = np.zeros((batch, m + p))

    @property
    def state(self) -> np.ndarray:
        """Composite state ``[x_hat, d_hat_1, ..., d_hat_k]``, ``(batch, n + k m)``."""
        return self._block.state

    def reset(self, x_hat0=None, d_hat0=None) -> None:
        """Initial ``x_hat`` ``(n,)``/``(batch, n)`` and chain ``(k, m)``/``(batch, k, m)``."""
        z = np.zeros_like(self._block.state)
        if x_hat0 is not None:
            z[:, : self.n] = x_hat0
        if d_hat0 is not None:
            if not self.order:
                raise ConfigError("d_hat0: this observer has no disturbance chain (order 0)")
            z[:, self.n :] = np.asarray(d_hat0, dtype=float).reshape(-1, self.order * self.m)
        self._block.reset(z)

    @property
    def x_hat(self) -> np.ndarray:
        """State estimate ``(batch, n)``."""
        return self._block.state[:, : self.n]

    @property
    def d_hat(self) -> np.ndarray:
        """Disturbance chain ``(batch, k, m)``: ``d_hat[:, i]`` estimates ``d^(i)``."""
        return self._block.state[:, self.n :].reshape(-1, self.order, self.m)

    def output_error(self, y) -> np.ndarray:
        """Innovation ``y - C x_hat``, ``(batch, p)``."""
        return np.asarray(y, dtype=float).reshape(-1, self.p) - self.x_hat @ self.C.T

    def kernel_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """``(state, stacked)`` of a one-run observer's sampled block for a compiled law:
        ``x_hat`` then ``d_hat`` in ``state``, advanced by
        :func:`~smc_mj.control.sampled.block_advance` with ``[u, y]``."""
        return self._block.kernel_arrays()

    def update(self, u, y) -> None:
        """Advance one period with input ``u`` ``(batch, m)`` and output ``y`` ``(batch, p)`` held."""
        self._in[:, : self.m] = np.asarray(u, dtype=float).reshape(-1, self.m)
        self._in[:, self.m :] = np.asarray(y, dtype=float).reshape(-1, self.p)
        self._block.update(self._in)
