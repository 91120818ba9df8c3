"""Uncertainty and disturbance estimator (UDE) of any order, no derivative of sigma.

Every UDE law of the thesis has the same shape. A measured signal ``w`` (the
sliding variable) obeys

    w' = v + q,

where ``v`` is known (drift terms plus ``beta u`` with the input *actually
applied*) and ``q = beta e`` is the lumped uncertainty scaled by the input gain
``beta`` of the surface ((2.18), (2.33), (3.20), (6.26)). The UDE is
``q_hat = G_f(s) q = G_f(s) (w' - v)`` with the k-th order filter of
:mod:`smc_mj.control.estimators.lowpass`.

Realisation (chosen here, documented as required). With the chain
``xi' = F xi + c (w' - v)`` and the change of variable ``eta = xi - c w``:

    eta' = F eta + F c w - c v,     xi = eta + c w,     q_hat = xi_1.

No derivative of ``w`` is needed, and ``xi_i`` estimates the (i-1)-th
derivative of ``q``. Because ``v`` contains the applied input, the estimator
state runs continuously in every mode of a boundary-layer controller: it keeps
tracking ``q`` while the discontinuous law acts outside the layer, so the
switch to ``-e_hat`` inside is bumpless. In closed loop with ``u_n = -e_hat``
always, this realisation reduces exactly to the thesis' closed forms (2.23),
(2.36), (3.29), (3.41), (6.35), (6.52); those ``int sigma`` forms are not
implemented literally because they assume ``u_n = -e_hat`` at all times and wind
up during the reaching phase.

``time_base="continuous"`` advances ``eta`` exactly under ZOH of ``w`` and ``v``;
``time_base="delta"`` gives the delta-operator UDE of chapter 6 (rate
``alpha = (1 - e^(-T/tau))/T`` in place of ``1/tau``), where ``xi[k]`` then
contains ``q`` up to sample k-1: ``w' `` is the forward difference
``(w[k] - w[k-1]) / T`` of (6.8).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smc_mj.control.estimators.lowpass import (
    binomial_gains,
    chain_matrices,
    check_order,
    check_tau,
    rate_for,
)
from smc_mj.control.sampled import SampledLTI


@dataclass(frozen=True)
class UDEParams:
    """UDE filter parameters.

    Attributes:
      tau: filter time constant [s].
      order: filter order k >= 1 (1: (2.22), 2: (2.32), k: (4.26)).
    """

    tau: float
    order: int = 1

    def __post_init__(self):
        check_tau(self.tau)
        check_order(self.order)


def ude_realisation(gains, m: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """State-space ``(F, G, C, D)`` of the UDE: inputs ``[w, v]``, outputs ``xi``.

    Shapes: ``F (km, km)``, ``G (km, 2m)``, ``C (km, km)``, ``D (km, 2m)``.
    The transfer from ``w`` to ``xi_1`` is ``s G_f(s)`` and from ``v`` it is
    ``-G_f(s)``.
    """
    F, c = chain_matrices(gains, m)
    G = np.hstack([F @ c, -c])
    D = np.hstack([c, np.zeros_like(c)])
    return F, G, np.eye(F.shape[0]), D


class UDE:
    """Sampled UDE ``q_hat = G_f (w' - v)`` for an ``m``-vector signal.

    Args:
      params: :class:`UDEParams`.
      period: control period [s].
      time_base: ``"continuous"`` or ``"delta"``.
      m: signal dimension.
      batch: number of runs advanced together.
    """

    def __init__(self, params: UDEParams, *, period: float, time_base: str = "continuous", m: int = 1, batch: int = 1):
        self.params = params
        self.m = int(m)
        self.gains = binomial_gains(params.order, rate_for(params.tau, period=period, time_base=time_base))
        F, G, _, D = ude_realisation(self.gains, self.m)
        self._c = D[:, : self.m]  # (km, m)
        self._block = SampledLTI(F, G, period=period, time_base=time_base, batch=batch)
        self._v = np.zeros((batch, 2 * self.m))
        self._xi = np.zeros((batch, F.shape[0]))

    def reset(self, w0, xi0=None, *, literal: bool = False) -> None:
        """Start given the initial ``w0`` ``(batch, m)``.

        By default the estimate starts at ``xi0`` (zeros if ``None``): no kick at
        ``t = 0``. ``literal=True`` starts the filter state ``eta`` at zero instead,
        which is the initial condition of the thesis' closed forms (all integrals
        of sigma zero): ``e_hat(0) = c_1 sigma(0) / beta`` (``sigma(0)/tau`` for k = 1),
        the large initial control that the modified surface (2.26) removes.
        """
        w0 = np.broadcast_to(np.asarray(w0, dtype=float).reshape(-1, self.m), (self._block.batch, self.m))
        if literal:
            self._block.reset(None)
            return
        xi0 = np.zeros_like(self._xi) if xi0 is None else np.asarray(xi0, dtype=float)
        self._block.reset(xi0 - w0 @ self._c.T)

    def estimate(self, w) -> np.ndarray:
        """All chain estimates ``(batch, k, m)`` at the current sample, given ``w``."""
        w = np.asarray(w, dtype=float).reshape(-1, self.m)
        np.matmul(w, self._c.T, out=self._xi)
        self._xi += self._block.state
        return self._xi.reshape(-1, self.params.order, self.m)

    def kernel_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(c (k,), state (nz,), stacked)`` of a one-run, one-channel UDE for a compiled law:
        the estimates are ``w c + state`` (:meth:`estimate`), the block advanced by
        :func:`~smc_mj.control.sampled.block_advance` with ``[w, v]``."""
        return (np.ascontiguousarray(self._c[:, 0]), *self._block.kernel_arrays())

    def update(self, w, v) -> None:
        """Advance one period with ``w`` and ``v`` (each ``(batch, m)``) held."""
        self._v[:, : self.m] = np.asarray(w).reshape(-1, self.m)
        self._v[:, self.m :] = np.asarray(v).reshape(-1, self.m)
        self._block.update(self._v)
