"""Nonsingular terminal sliding-mode control (Feng, Yu and Man, Automatica 38 (2002) 2159) with
the UDE in place of its switching term: the higher-order, finite-time surface the thesis'
future work names, on a second-order chain ``x1' = x2``, ``x2' = a x + b (u + e)``. The family
in one module: its table (:class:`TerminalSMCSpec`), its law
(:class:`TerminalSlidingModeController`) and its build (:class:`TerminalSMC`).

With the error ``e_x = x - x_r`` from a set point or a reference model
(:class:`~smc_mj.control.controllers.baseline.ReferenceState`) and ``gamma = p/q`` (``p > q``
odd, ``1 < gamma < 2``), the surface and the law are

    sigma = e1 + |e2|^gamma sgn(e2) / beta
    u     = u_ff - B^+ A e_x - (1/b) [ (beta/gamma) |e2|^(2 - gamma) sgn(e2) + r(sigma) ] - e_hat

(``u_ff = B^+ (x_r' - A x_r)``, ``r(sigma) = k sigma + k_s sat(sigma/eps)`` the reaching law of
:class:`~smc_mj.control.controllers.switching.ReachingLaw`), so that ``sigma' = (gamma/beta)
|e2|^(gamma - 1) (-r(sigma) + b (e - e_hat))``: no negative power of ``e2`` anywhere
(nonsingular). The surface's gain vanishes at ``e2 = 0``: under the linear ``k sigma`` alone
the loop creeps to the surface (``e2`` settles where the terminal term balances ``k sigma``,
and sigma decays at a rate ``~ k^3 sigma^2``); the constant ``k_s`` outside the layer ``eps``
is the paper's ``eta sgn(sigma)``, which reaches it in finite time. On ``sigma = 0``,
``e1' = -(beta |e1|)^(1/gamma) sgn(e1)`` reaches 0 in the finite time ``t_s = gamma |e1|^(1 -
1/gamma) / (beta^(1/gamma) (gamma - 1))``. ``e_hat`` is the k-th order UDE
(:mod:`smc_mj.control.estimators.ude`) on the velocity channel ``w = B^+ x``, ``w' = B^+ A x +
u + e``: it does not see the surface, whose gain vanishes at ``e2 = 0``.
"""

from __future__ import annotations

from collections import namedtuple
from typing import Annotated

import numpy as np
from pydantic import Field, model_validator

from smc_mj.control.controllers.baseline import BaselineController, baseline_after, baseline_errors
from smc_mj.control.controllers.switching import ReachingLaw
from smc_mj.control.estimators.ude import UDE, UDEParams
from smc_mj.control.sampled import block_advance
from smc_mj.errors import ConfigError
from smc_mj.families._base import Design, Family, register
from smc_mj.families._common import harness_model, reference_model
from smc_mj.families._spec import FamilySpec, ModelSpec, NonNegFloat, PositiveFloat, UDESpec
from smc_mj.kernels import CompiledLaw, kernel


def reaching_time(e1: float, *, beta: float, gamma: float) -> float:
    """[s] the finite time from ``e1`` to 0 on ``sigma = 0`` (Feng et al. 2002, (9))."""
    return gamma * abs(e1) ** (1.0 - 1.0 / gamma) / (beta ** (1.0 / gamma) * (gamma - 1.0))


class TerminalSlidingModeController(BaselineController):
    """The law of the module docstring.

    Args:
      A, B: ``(2, 2)``, ``(2,)`` nominal model, a chain (``A[0] = [0, 1]``, ``B[0] = 0``).
      beta: surface weight (> 0); gamma: the exponent ``p/q`` in (1, 2).
      reaching: the reaching law ``r(sigma)``; ude: the UDE's parameters; period [s]; model,
      setpoint, batch: as :class:`~smc_mj.control.controllers.baseline.BaselineController`.
    """

    def __init__(
        self, A, B, *, beta, gamma, reaching: ReachingLaw, ude: UDEParams, period, model=None, setpoint=None, batch=1
    ):
        super().__init__(A, B, period=period, model=model, batch=batch, setpoint=setpoint)
        if self.n != 2 or not np.allclose(self.A[0], [0.0, 1.0]) or self.B[0, 0] != 0.0:
            raise ConfigError(
                "controller: the terminal surface needs a second-order chain x1' = x2, x2' = a x + b u "
                f"(A[0] = [0, 1], B[0] = 0); the view has A[0] = {self.A[0].tolist()}, B = {self.B[:, 0].tolist()}"
            )
        if not 1.0 < gamma < 2.0:
            raise ConfigError(f"controller: p/q = {gamma:g} must lie in (1, 2) for a nonsingular terminal surface")
        self.beta, self.gamma, self.reaching = float(beta), float(gamma), reaching
        self.binv = float(self.Bpinv[0, 1])  # 1/b
        self.drift = self.A.T @ self.Bpinv[0]  # B^+ A as a row on x
        self.ude = UDE(ude, period=period, batch=batch)

    def reset(self, t0, measurement0, ref0=None, **kw) -> None:
        super().reset(t0, measurement0, ref0, **kw)
        self.ude.reset(self.state_of(measurement0) @ self.Bpinv.T)

    def law(self, t, x, e_x, xr, xr_dot, u_ff):
        e1, e2 = e_x[:, 0], e_x[:, 1]
        sigma = e1 + np.abs(e2) ** self.gamma * np.sign(e2) / self.beta
        terminal = (self.beta / self.gamma) * np.abs(e2) ** (2.0 - self.gamma) * np.sign(e2)
        u_eq = u_ff - e_x @ self.drift - self.binv * (terminal + self.reaching(sigma))
        e_hat = self.ude.estimate(x @ self.Bpinv.T)[:, 0, 0].copy()  # not a view of the UDE's state
        return u_eq, -e_hat, sigma, e_hat

    def update(self, t, measurement, ref=None) -> np.ndarray:
        """``u`` ``(batch,)``; the UDE advanced with the applied (clipped) input held."""
        x = self.state_of(measurement)
        u = super().update(t, measurement, ref)
        self.ude.update(x @ self.Bpinv.T, (x @ self.drift + u).reshape(-1, 1))
        return u

    def compiled_law(self):
        """:func:`terminal_law` and :func:`terminal_after` on the baseline record and the UDE's."""
        base = self.baseline_record(gain=self.drift, row=self.Bpinv[0])
        if not base:
            return base
        ude_c, ude_state, ude_stacked = self.ude.kernel_arrays()
        record = TerminalLaw(
            base=base,
            beta=self.beta,
            gamma=self.gamma,
            binv=self.binv,
            k_l=float(self.reaching.k_l),
            k_s=float(self.reaching.k_s),
            eps=float(self.reaching.eps),
            ude_c=ude_c,
            ude_state=ude_state,
            ude_stacked=ude_stacked,
            ude_buf=np.zeros(ude_stacked.shape[0]),
        )
        return CompiledLaw(terminal_law, terminal_after, record)


# ---------------------------------------------------------------- the compiled law
# TerminalSlidingModeController.update of one run in numba's subset, the same operations in
# the same order: the baseline record (``gain`` = B^+ A as a row on x, ``row`` = B^+) and the
# UDE on w = B^+ x (``ude_c`` its first chain row, its sampled block).
TerminalLaw = namedtuple("TerminalLaw", "base beta gamma binv k_l k_s eps ude_c ude_state ude_stacked ude_buf")


@kernel.inline
def terminal_law(c, k, t, x, y, ref, xs):
    b = c.base
    u_ff, w_err, drift_err = baseline_errors(b, k, x, xs, ref[0])
    e1, e2 = xs[0] - b.xr[0], xs[1] - b.xr[1]
    sigma = e1 + np.abs(e2) ** c.gamma * np.sign(e2) / c.beta
    terminal = (c.beta / c.gamma) * np.abs(e2) ** (2.0 - c.gamma) * np.sign(e2)
    reach = c.k_l * sigma
    if c.k_s:
        reach = reach + c.k_s * min(max(sigma / c.eps, -1.0), 1.0)
    u_eq = u_ff - drift_err - c.binv * (terminal + reach)
    w = 0.0
    for i in range(xs.size):
        w += xs[i] * b.row[i]
    e_hat = w * c.ude_c[0] + c.ude_state[0]
    return sigma, e_hat, u_eq + (-e_hat)


@kernel.inline
def terminal_after(c, k, sigma, u, u_d, xs, y, ref):
    baseline_after(c.base, k, sigma, u, u_d, xs, y, ref)
    w = 0.0
    v = 0.0
    for i in range(xs.size):
        w += xs[i] * c.base.row[i]
        v += xs[i] * c.base.gain[i]
    nz = c.ude_state.size
    c.ude_buf[nz] = w
    c.ude_buf[nz + 1] = v + u
    block_advance(c.ude_state, c.ude_stacked, c.ude_buf)


OddInt = Annotated[int, Field(ge=1, le=99)]


class TerminalSMCSpec(FamilySpec):
    """``beta`` the surface weight, ``p``/``q`` the exponent (odd, ``1 < p/q < 2``), the
    reaching law ``k sigma + k_s sat(sigma/eps)`` (``k`` [1/s]), ``ude`` the estimator;
    ``model`` a reference model to follow or ``setpoint`` a constant state (neither:
    regulate to 0)."""

    beta: PositiveFloat
    p: OddInt = 5
    q: OddInt = 3
    k: PositiveFloat
    k_s: NonNegFloat = 0.0
    eps: PositiveFloat = 1.0
    ude: UDESpec
    model: ModelSpec | None = None
    setpoint: list[float] | None = None

    @model_validator(mode="after")
    def _exponent(self):
        if self.p % 2 == 0 or self.q % 2 == 0 or not 1 < self.p / self.q < 2:
            raise ValueError(f"p, q: odd with 1 < p/q < 2 (a nonsingular terminal surface), got {self.p}/{self.q}")
        if self.model is not None and self.setpoint is not None:
            raise ValueError("model, setpoint: follow a reference model or hold a set point, not both")
        return self


@register
class TerminalSMC(Family):
    name = "terminal_smc"
    Spec = TerminalSMCSpec

    def build(self, c: TerminalSMCSpec, ctx) -> Design:
        if ctx.sensors:
            raise ConfigError(f"{ctx.where}: sensors: the terminal SMC feeds back the whole state; remove sensors")
        ref_model = reference_model(c.model)
        try:
            ctl = TerminalSlidingModeController(
                ctx.A,
                ctx.B,
                beta=c.beta,
                gamma=c.p / c.q,
                reaching=ReachingLaw(c.k, c.k_s, c.eps),
                ude=c.ude.params(),
                period=ctx.period,
                model=ref_model,
                setpoint=c.setpoint,
                batch=ctx.batch,
            )
        except ConfigError as err:
            raise ConfigError(f"{ctx.where}: {err}") from None
        model = harness_model(ref_model)
        return Design(controller=ctl, reference="model_input" if model is not None else None, model=model)

    def label(self, c: TerminalSMCSpec) -> str:
        return f"terminal SMC + UDE (order {c.ude.order})"

    def tunable_fields(self, c: TerminalSMCSpec) -> list[str]:
        out = ["controller.k", "controller.beta", "controller.ude.tau"]
        return out + (["controller.k_s", "controller.eps"] if c.k_s > 0 else [])

    def assumptions(self, c: TerminalSMCSpec, checks) -> list:
        from smc_mj.control import assumptions as asm

        return asm.matching(checks.labels, assumption="2.1")  # the UDE cancels matched uncertainty only
