"""The super-twisting SMC baseline (:mod:`smc_mj.control.controllers.super_twisting`) on
``sigma = s (x - x_r)``: a second-order sliding mode, continuous in ``u``."""

from __future__ import annotations

from pydantic import model_validator

from smc_mj.families._base import Design, Family, register
from smc_mj.families._common import baseline_design, baseline_parts
from smc_mj.families._spec import BaselineCommon, PositiveFloat


class SuperTwistingSpec(BaselineCommon):
    """Super-twisting SMC on ``sigma = s (x - x_r)`` (:mod:`smc_mj.control.controllers.super_twisting`):
    the gains ``k1``, ``k2``, or ``lipschitz`` = L, the bound on ``|d/dt (s B e)|``, from
    which :func:`smc_mj.control.baseline_design.super_twisting_gains` designs them."""

    s: list[float]
    k1: PositiveFloat | None = None
    k2: PositiveFloat | None = None
    lipschitz: PositiveFloat | None = None

    @model_validator(mode="after")
    def _gains(self):
        if (self.lipschitz is None) == (self.k1 is None or self.k2 is None) or (
            self.lipschitz is not None and (self.k1 is not None or self.k2 is not None)
        ):
            raise ValueError("give the gains k1 and k2, or lipschitz (the bound L they are designed from), not both")
        return self


@register
class SuperTwisting(Family):
    name = "super_twisting"
    Spec = SuperTwistingSpec
    baseline = True

    def build(self, c: SuperTwistingSpec, ctx) -> Design:
        from smc_mj.control import baseline_design as bd
        from smc_mj.control.controllers.super_twisting import SuperTwistingController

        ref_model, common = baseline_parts(c, ctx)
        k1, k2 = (c.k1, c.k2) if c.lipschitz is None else bd.super_twisting_gains(c.lipschitz)
        ctl = SuperTwistingController(c.s, ctx.A, ctx.B, k1=k1, k2=k2, **common)
        return baseline_design(ctl, ref_model, c)

    def label(self, c) -> str:
        return "super-twisting SMC"

    def tunable_fields(self, c: SuperTwistingSpec) -> list[str]:
        out = ["controller.lipschitz"] if c.lipschitz is not None else ["controller.k1", "controller.k2"]
        if c.s[0] != 0:
            out.append("controller.s.0")
        return out + (["controller.omega_o"] if c.omega_o is not None else [])
