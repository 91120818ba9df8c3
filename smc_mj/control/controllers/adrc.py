"""Linear active disturbance rejection control (ADRC) with a model-based extended-state
observer, bandwidth-parameterised (Gao 2003).

The extended-state observer (ESO) estimates ``x`` and the total disturbance ``d`` of
``x' = A x + B (u + d)`` from one measured output ``y = c x``, with every eigenvalue of its
error dynamics at ``-omega_o`` (:func:`smc_mj.control.baseline_design.eso_gains`); the law

    u = u_ff - K (x_hat - x_r) - d_hat

places the nominal closed loop's eigenvalues at ``-omega_c``
(:func:`smc_mj.control.baseline_design.bandwidth_gain`). ``d_hat`` is scored against the ground
truth ``e`` like the UDE's; ``sigma`` in the telemetry is the output's tracking error
``c (x_hat - x_r)`` (ADRC has no surface).
"""

from __future__ import annotations

import numpy as np

from smc_mj.control.baseline_design import bandwidth_gain, eso_gains
from smc_mj.control.controllers.baseline import BaselineController, baseline_after, baseline_errors
from smc_mj.control.estimators.observers import AugmentedObserver
from smc_mj.kernels import CompiledLaw, kernel


class ADRCController(BaselineController):
    """Linear ADRC (module docstring).

    Args:
      A, B: nominal model; c: ``(n,)`` the measured output's row.
      omega_c: controller bandwidth [rad/s]; omega_o: observer bandwidth [rad/s].
      period, model, batch, limits, setpoint: as :class:`BaselineController`.
    """

    def __init__(
        self, A, B, c, *, omega_c: float, omega_o: float, period: float, model=None, batch=1, limits=None, setpoint=None
    ):
        c = np.asarray(c, dtype=float).reshape(1, -1)
        L, K_chain = eso_gains(A, B, c, omega_o)
        eso = AugmentedObserver(A, B, c, L, K_chain, period=period, batch=batch)
        super().__init__(A, B, period=period, model=model, observer=eso, batch=batch, limits=limits, setpoint=setpoint)
        self.eso, self.c = eso, c[0]
        self.K = bandwidth_gain(self.A, self.B, omega_c)[0]
        self.omega_c, self.omega_o = float(omega_c), float(omega_o)

    def law(self, t, x, e_x, xr, xr_dot, u_ff):
        d_hat = self.eso.d_hat[:, 0, 0].copy()  # the ESO's update advances its state in place
        return u_ff - e_x @ self.K, -d_hat, e_x @ self.c, d_hat

    def compiled_law(self):
        rec = self.baseline_record(gain=self.K, row=self.c)
        return CompiledLaw(adrc_law, baseline_after, rec) if rec else rec


@kernel.inline
def adrc_law(c, k, t, x, y, ref, xs):
    """:meth:`ADRCController.law`: ``u = u_ff - K e_x - d_hat``, sigma = c e_x."""
    u_ff, sigma, ke = baseline_errors(c, k, x, xs, ref[0])
    d_hat = c.est_state[xs.size] if c.order else 0.0
    return sigma, d_hat, (u_ff - ke) + (-d_hat)
