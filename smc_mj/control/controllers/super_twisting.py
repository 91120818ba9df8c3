"""Super-twisting sliding-mode control (Levant's second-order sliding-mode algorithm).

On the sliding variable ``sigma = s (x - x_r)`` (relative degree one: ``s B != 0``),
``sigma' = phi + beta (u + e)`` with ``phi = s (A x - x_r')`` and ``beta = s B``:

    u = -(phi + k1 |sigma|^(1/2) sgn(sigma) - v) / beta,      v' = -k2 sgn(sigma)

so ``sigma' = -k1 |sigma|^(1/2) sgn(sigma) + v + beta e``: ``sigma`` and ``sigma'`` reach
zero in finite time when ``|d/dt (beta e)| <= L`` and the gains meet Levant's condition
(:func:`smc_mj.control.baseline_design.super_twisting_condition`), with a continuous ``u`` and no
bound on ``e`` itself. ``v`` converges to ``-beta e``, so ``e_hat = -v / beta`` is the
law's estimate of the matched disturbance (scored against the ground truth like the
UDE's); ``u_eq`` is the first part, ``u_n = -e_hat``. ``v`` is the base's
:attr:`~smc_mj.control.controllers.baseline.BaselineController.integral` (forward Euler over the
period, the algorithm's usual sampled realisation; held while the range clips ``u``).
"""

from __future__ import annotations

import numpy as np

from smc_mj.control.controllers.baseline import BaselineController, baseline_after, baseline_errors
from smc_mj.errors import ConfigError
from smc_mj.kernels import CompiledLaw, kernel


class SuperTwistingController(BaselineController):
    """Super-twisting on ``sigma = s (x - x_r)`` (module docstring).

    Args:
      s: ``(n,)`` surface row with ``s B != 0``.
      A, B: nominal model.
      k1: the ``|sigma|^(1/2)`` gain [sigma-unit^(1/2) / s]; k2: the integral gain
        [sigma-unit / s^2].
      period, model, observer, batch, limits, setpoint: as :class:`BaselineController`.
    """

    def __init__(
        self,
        s,
        A,
        B,
        *,
        k1: float,
        k2: float,
        period: float,
        model=None,
        observer=None,
        batch=1,
        limits=None,
        setpoint=None,
    ):
        super().__init__(
            A, B, period=period, model=model, observer=observer, batch=batch, limits=limits, setpoint=setpoint
        )
        self.s = np.asarray(s, dtype=float).reshape(-1)
        if self.s.size != self.n:
            raise ConfigError(f"s: {self.s.size} values for {self.n} states")
        self.beta = float(self.s @ self.B[:, 0])
        if self.beta == 0:
            raise ConfigError("s: s B = 0, so the input cannot act on sigma; choose s with s B != 0")
        if not (k1 > 0 and k2 > 0):
            raise ConfigError(f"k1, k2: {k1:g}, {k2:g}; both gains must be positive")
        self.k1, self.k2 = float(k1), float(k2)
        self.sA = self.s @ self.A

    def law(self, t, x, e_x, xr, xr_dot, u_ff):
        sigma = e_x @ self.s
        phi = x @ self.sA - xr_dot @ self.s
        u_eq = -(phi + self.k1 * np.sqrt(np.abs(sigma)) * np.sign(sigma)) / self.beta
        e_hat = -self.integral / self.beta  # the integral is v
        return u_eq, -e_hat, sigma, e_hat

    def integrand(self, sigma) -> np.ndarray:
        return -self.k2 * np.sign(sigma)  # v' = -k2 sgn(sigma)

    def compiled_law(self):
        rec = self.baseline_record(gain=self.sA, row=self.s, k1=self.k1, k2=self.k2, beta=self.beta, integrates=True)
        return CompiledLaw(super_twisting_law, baseline_after, rec) if rec else rec


@kernel.inline
def super_twisting_law(c, k, t, x, y, ref, xs):
    """:meth:`SuperTwistingController.law`: sigma = s e_x, phi = s A x - s x_r'."""
    u_ff, sigma, _ = baseline_errors(c, k, x, xs, ref[0])
    phi = 0.0
    for i in range(xs.size):
        phi += xs[i] * c.gain[i]
    sr = 0.0
    for i in range(xs.size):
        sr += c.xrd[i] * c.row[i]
    phi = phi - sr
    u_eq = -(phi + c.k1 * np.sqrt(np.abs(sigma)) * np.sign(sigma)) / c.beta
    e_hat = -c.integral[0] / c.beta  # the integral is v
    c.rate[0] = -c.k2 * np.sign(sigma)  # v' = -k2 sgn(sigma)
    return sigma, e_hat, u_eq + (-e_hat)
