"""LQR with integral action on a regulated output.

On the error ``e_x = x - x_r`` and the integral ``q`` of ``z = c e_x``:

    u = u_ff - K_x e_x - K_i q,        q' = z

with ``[K_x, K_i]`` from ``control.lqr`` on the plant with the integral appended
(:func:`smc_mj.control.baseline_design.lqr_integral`). The integral removes a constant
disturbance's offset from ``z`` whether it is matched or not; ``q`` is the base's
:attr:`~smc_mj.control.controllers.baseline.BaselineController.integral` (forward Euler, held
while the actuator range clips ``u``). ``sigma`` in the
telemetry is ``z``; LQR makes no disturbance estimate (``e_hat`` is NaN).
"""

from __future__ import annotations

import numpy as np

from smc_mj.control.baseline_design import lqr_integral
from smc_mj.control.controllers.baseline import BaselineController, baseline_after, baseline_errors
from smc_mj.kernels import CompiledLaw, kernel


class LQRIntegralController(BaselineController):
    """LQR with integral action (module docstring).

    Args:
      A, B: nominal model; c: ``(n,)`` the regulated output's row.
      Q: ``(n+1, n+1)`` weights (or their diagonal) on ``[e_x, q]``; R: the input's weight.
      period, model, observer, batch, limits, setpoint: as :class:`BaselineController`.
    """

    def __init__(
        self, A, B, c, *, Q, R: float, period: float, model=None, observer=None, batch=1, limits=None, setpoint=None
    ):
        super().__init__(
            A, B, period=period, model=model, observer=observer, batch=batch, limits=limits, setpoint=setpoint
        )
        self.c = np.asarray(c, dtype=float).reshape(-1)
        K = lqr_integral(self.A, self.B, self.c, Q, R)[0]
        self.K_x, self.K_i = K[: self.n], float(K[self.n])

    def law(self, t, x, e_x, xr, xr_dot, u_ff):
        z = e_x @ self.c
        return u_ff - e_x @ self.K_x, -self.K_i * self.integral, z, np.full(z.shape, np.nan)

    def integrand(self, sigma) -> np.ndarray:
        return sigma  # q' = z

    def compiled_law(self):
        rec = self.baseline_record(gain=self.K_x, row=self.c, K_i=self.K_i, integrates=True)
        return CompiledLaw(lqr_law, baseline_after, rec) if rec else rec


@kernel.inline
def lqr_law(c, k, t, x, y, ref, xs):
    """:meth:`LQRIntegralController.law`: ``u = u_ff - K_x e_x - K_i q``, sigma = z = c e_x."""
    u_ff, z, kx = baseline_errors(c, k, x, xs, ref[0])
    c.rate[0] = z  # q' = z
    return z, np.nan, (u_ff - kx) + (-c.K_i * c.integral[0])
