"""The LQR baseline with integral action on a regulated output
(:mod:`smc_mj.control.controllers.lqr`), the weights given or set from a bandwidth."""

from __future__ import annotations

from pydantic import model_validator

from smc_mj.families._base import Design, Family, register
from smc_mj.families._common import baseline_design, baseline_parts
from smc_mj.families._spec import BaselineCommon, PositiveFloat


class LQRSpec(BaselineCommon):
    """LQR with integral action on the regulated ``output`` ``z = output x``
    (:mod:`smc_mj.control.controllers.lqr`): the weights ``q`` (diagonal, the states then the
    integral) and ``r``, or ``bandwidth`` [rad/s], the slowest closed-loop pole, from which
    :func:`smc_mj.control.baseline_design.lqr_bandwidth_weights` sets the output weight."""

    output: list[float]
    q: list[float] | None = None
    r: PositiveFloat = 1.0
    bandwidth: PositiveFloat | None = None

    @model_validator(mode="after")
    def _weights(self):
        if (self.q is None) == (self.bandwidth is None):
            raise ValueError("give the weights q (and r) or the bandwidth they are set from, not both")
        return self


@register
class LQR(Family):
    name = "lqr"
    Spec = LQRSpec
    baseline = True
    sliding = False

    def build(self, c: LQRSpec, ctx) -> Design:
        import numpy as np

        from smc_mj.control import baseline_design as bd
        from smc_mj.control.controllers.lqr import LQRIntegralController
        from smc_mj.errors import ConfigError

        ref_model, common = baseline_parts(c, ctx)
        n = ctx.A.shape[0]
        if c.q is not None:
            Q = np.asarray(c.q, dtype=float)
            if Q.size != n + 1:
                raise ConfigError(f"{ctx.where}: controller.q: {Q.size} weights for the {n} states and the integral")
        else:
            Q = bd.lqr_bandwidth_weights(ctx.A, ctx.B, c.output, c.bandwidth, R=c.r)
        ctl = LQRIntegralController(ctx.A, ctx.B, c.output, Q=Q, R=c.r, **common)
        return baseline_design(ctl, ref_model, c)

    def label(self, c) -> str:
        return "LQR + integral"

    def tunable_fields(self, c: LQRSpec) -> list[str]:
        out = ["controller.bandwidth" if c.bandwidth is not None else "controller.r"]
        return out + (["controller.omega_o"] if c.omega_o is not None else [])
