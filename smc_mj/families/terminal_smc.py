"""Nonsingular terminal SMC with the UDE (:mod:`smc_mj.control.controllers.terminal`): the
finite-time surface ``sigma = e1 + |e2|^(p/q) sgn(e2) / beta`` on a second-order chain, the
k-th order UDE in place of the switching term; regulation to a set point or tracking of a
reference model."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, model_validator

from smc_mj.families._base import Design, Family, register
from smc_mj.families._spec import FamilySpec, ModelSpec, NonNegFloat, PositiveFloat, UDESpec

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
        from smc_mj.control.controllers.switching import ReachingLaw
        from smc_mj.control.controllers.terminal import TerminalSlidingModeController
        from smc_mj.control.estimators.ude import UDEParams
        from smc_mj.errors import ConfigError

        if ctx.sensors:
            raise ConfigError(f"{ctx.where}: sensors: the terminal SMC feeds back the whole state; remove sensors")
        ref_model = None
        if c.model is not None:
            A_m, b_m = c.model.matrices()
            ref_model = (A_m, b_m, c.model.x0)
        try:
            ctl = TerminalSlidingModeController(
                ctx.A,
                ctx.B,
                beta=c.beta,
                gamma=c.p / c.q,
                reaching=ReachingLaw(c.k, c.k_s, c.eps),
                ude=UDEParams(c.ude.tau, c.ude.order),
                period=ctx.period,
                model=ref_model,
                setpoint=c.setpoint,
                batch=ctx.batch,
            )
        except ConfigError as err:
            raise ConfigError(f"{ctx.where}: {err}") from None
        model = None if ref_model is None else (*ref_model[:2], c.model.x0, "continuous")
        return Design(controller=ctl, reference="model_input" if model is not None else None, model=model)

    def label(self, c: TerminalSMCSpec) -> str:
        return f"terminal SMC + UDE (order {c.ude.order})"

    def tunable_fields(self, c: TerminalSMCSpec) -> list[str]:
        out = ["controller.k", "controller.beta", "controller.ude.tau"]
        return out + (["controller.k_s", "controller.eps"] if c.k_s > 0 else [])

    def assumptions(self, c: TerminalSMCSpec, checks) -> list:
        from smc_mj.control import assumptions as asm

        return asm.matching(checks.labels, assumption="2.1")  # the UDE cancels matched uncertainty only
