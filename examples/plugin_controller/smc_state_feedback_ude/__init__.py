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

from collections import namedtuple

import numpy as np
from pydantic import Field

from smc_mj.control.controllers.baseline import BaselineController, baseline_after, baseline_errors
from smc_mj.errors import ConfigError
from smc_mj.families import BaselineCommon, Design, Family
from smc_mj.kernels import CompiledLaw, kernel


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

    def compiled_law(self):
        """Optional: the same law for the compiled loop (:func:`compiled_law_of`, below);
        without it the family runs on the reference path. The record holds this object's
        own ``q``, advanced in place."""
        base = self.baseline_record(gain=self.K, row=self.Bpinv[0])
        if not base:  # e.g. a batch of runs: the reference path, and why
            return base
        self.q = np.ascontiguousarray(self.q, dtype=float).reshape(1)
        return CompiledLaw(compiled_law_of, compiled_after, StateFeedbackUDELaw(base, self.tau, self.decay, self.q))


# The compiled law: update() above in numba's subset, on the baseline's record (the reference
# state, the feedforward, the range; ``gain`` = K, ``row`` = B^+) and q.
StateFeedbackUDELaw = namedtuple("StateFeedbackUDELaw", "base tau decay q")


@kernel
def compiled_law_of(c, k, t, x, y, ref, xs):
    u_ff, _, sigma = baseline_errors(c.base, k, x, xs, ref[0])  # sigma = K (x - x_r)
    w = 0.0
    for i in range(xs.size):
        w += xs[i] * c.base.row[i]
    e_hat = w / c.tau - c.q[0]
    return sigma, e_hat, (u_ff - sigma) + (-e_hat)


@kernel
def compiled_after(c, k, sigma, u, u_d, xs, y, ref):
    baseline_after(c.base, k, sigma, u, u_d, xs, y, ref)
    b = c.base
    w = 0.0
    drift = 0.0
    for i in range(xs.size):
        w += xs[i] * b.row[i]
        ax = 0.0
        for j in range(xs.size):
            ax += xs[j] * b.A[i, j]  # (x A^T)_i
        drift += ax * b.row[i]
    c.q[0] = c.decay * c.q[0] + (1.0 - c.decay) * (w / c.tau + drift + u)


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
