"""State feedback with a first-order UDE, as an smc_mj controller family.

The law on the nominal model ``x' = A x + B (u + e)`` (one input):

    u = u_ff - K (x - x_r) - e_hat

with ``K`` placing the eigenvalues of ``A - B K`` at ``poles`` (scipy's ``place_poles``),
``u_ff = B^+ (x_r' - A x_r)`` the reference's feedforward and ``e_hat`` the UDE's estimate of
the lumped uncertainty ``e = B^+ (x' - A x - B u)`` through the low-pass ``1 / (1 + tau s)``,
realised without differentiating ``x``:

    e_hat = B^+ x / tau - q,    q' = (B^+ x / tau + B^+ A x + u - q) / tau,

``q`` advanced exactly over each period with ``x`` and ``u`` held. Then ``e_x' = (A - B K)
e_x + B (e - e_hat)``, and ``e - e_hat`` obeys ``e~' = -e~ / tau + e'``: ``|e~| <= tau
max|e'|`` once the start has decayed.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from smc_mj.control.controllers.baseline import BaselineController
from smc_mj.errors import ConfigError
from smc_mj.families import BaselineCommon, Design, Family


class StateFeedbackUDESpec(BaselineCommon):
    """``controller.type = "state_feedback_ude"``: ``poles`` the closed-loop eigenvalues
    [1/s] (one per state, in the left half-plane), ``tau`` [s] the UDE's filter time
    constant; ``model`` or ``setpoint`` the reference (from :class:`BaselineCommon`)."""

    poles: list[float] = Field(min_length=1)
    tau: float = Field(gt=0)


class StateFeedbackUDEController(BaselineController):
    """The law of the module docstring, on :class:`BaselineController`'s loop (reference
    state, actuator range, telemetry)."""

    def __init__(self, A, B, *, K, tau: float, period: float, model=None, setpoint=None, batch: int = 1):
        super().__init__(A, B, period=period, model=model, batch=batch, setpoint=setpoint)
        self.K = np.asarray(K, dtype=float).reshape(-1)
        self.tau = float(tau)
        self.decay = np.exp(-self.period / self.tau)  # q's exact step under a held input
        self.q = np.zeros(self.batch)

    def reset(self, t0, measurement0, ref0=None, **kw):
        super().reset(t0, measurement0, ref0, **kw)
        self.q = self.state_of(measurement0) @ self.Bpinv[0] / self.tau  # e_hat(0) = 0

    def law(self, t, x, e_x, xr, xr_dot, u_ff):
        e_hat = x @ self.Bpinv[0] / self.tau - self.q
        sigma = e_x @ self.K  # the feedback's error, recorded as sigma
        return u_ff - sigma, -e_hat, sigma, e_hat

    def update(self, t, measurement, ref=None):
        x = self.state_of(measurement)
        u = np.asarray(super().update(t, measurement, ref), dtype=float).reshape(-1)
        drive = x @ self.Bpinv[0] / self.tau + x @ self.A.T @ self.Bpinv[0] + u
        self.q = self.decay * self.q + (1.0 - self.decay) * drive
        return u


class StateFeedbackUDE(Family):
    """The family: its table, build, label and tunable fields."""

    name = "state_feedback_ude"
    Spec = StateFeedbackUDESpec
    sliding = False  # no sliding variable: compare shows no reaching time

    def build(self, spec: StateFeedbackUDESpec, ctx) -> Design:
        from scipy.signal import place_poles

        n = ctx.A.shape[0]
        if len(spec.poles) != n:
            raise ConfigError(f"{ctx.where}: controller.poles: {len(spec.poles)} poles for the {n} states")
        if ctx.sensors:
            raise ConfigError(f"{ctx.where}: sensors: state feedback measures the whole state; remove sensors")
        K = place_poles(ctx.A, ctx.B.reshape(-1, 1), spec.poles).gain_matrix[0]
        ref_model = None
        if spec.model is not None:
            A_m, b_m = spec.model.matrices()
            ref_model = (A_m, b_m, spec.model.x0)
        ctl = StateFeedbackUDEController(
            ctx.A,
            ctx.B,
            K=K,
            tau=spec.tau,
            period=ctx.period,
            model=ref_model,
            setpoint=spec.setpoint,
            batch=ctx.batch,
        )
        model = None if ref_model is None else (*ref_model[:2], spec.model.x0, "continuous")
        return Design(controller=ctl, reference="model_input" if model else None, model=model)

    def label(self, spec: StateFeedbackUDESpec) -> str:
        return "state feedback + UDE"

    def tunable_fields(self, spec: StateFeedbackUDESpec) -> list[str]:
        return ["controller.poles", "controller.tau"]
