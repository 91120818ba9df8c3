"""Chapter 2's SMC with a boundary layer: ``-rho sgn`` outside ``|sigma s b| <= eps``, ``sat``
(corrected (2.14)) or the k-th order UDE ((2.38), (2.40)) inside; ``alpha``: the modified
surface (2.26). Bounded by (2.47)-(2.48) with the first-order UDE."""

from __future__ import annotations

from typing import Literal

import numpy as np

from smc_mj.families._base import Design, Family, register
from smc_mj.families._spec import FamilySpec, PositiveFloat, UDESpec


class BoundaryLayerSpec(FamilySpec):
    s: list[float]
    k: PositiveFloat
    rho: PositiveFloat
    eps: PositiveFloat
    inner: Literal["sat", "ude"] = "ude"
    alpha: PositiveFloat | None = None
    ude: UDESpec | None = None
    literal_start: bool = False


@register
class BoundaryLayer(Family):
    name = "boundary_layer"
    Spec = BoundaryLayerSpec

    def build(self, c: BoundaryLayerSpec, ctx) -> Design:
        from smc_mj.control.controllers import laws

        ude = None if c.ude is None else c.ude.params()
        ctl = laws.boundary_layer_smc(
            c.s,
            ctx.A,
            ctx.B,
            k=c.k,
            rho=c.rho,
            eps=c.eps,
            period=ctx.period,
            inner=c.inner,
            ude=ude,
            alpha=c.alpha,
            batch=ctx.batch,
        )
        return Design(controller=ctl, reset={"literal_ude_start": c.literal_start})

    def label(self, c: BoundaryLayerSpec) -> str:
        return "SMC, boundary layer (sat)" if c.inner == "sat" else f"SMC + UDE (order {c.ude.order})"

    def tunable_fields(self, c: BoundaryLayerSpec) -> list[str]:
        out = ["controller.k", "controller.rho", "controller.eps"]
        if c.s[0] != 0:
            out.append("controller.s.0")
        if c.inner == "ude" and c.ude is not None:
            out.append("controller.ude.tau")
        if c.alpha is not None:
            out.append("controller.alpha")
        return out

    def assumptions(self, c: BoundaryLayerSpec, checks) -> list:
        from smc_mj.control import assumptions as asm

        return asm.matching(checks.labels, assumption="2.1") + asm.switching_gain(c.rho, checks.matched_peak())

    def _first_order(self, c: BoundaryLayerSpec) -> bool:
        return c.inner == "ude" and c.ude is not None and c.ude.order == 1

    def ude_gain(self, built) -> float:
        """The input gain ``s b`` (2.47)-(2.48) see: the surface times the input column."""
        return float(np.asarray(built.spec.controller.s) @ built.view.B[:, 0])

    def theorem_bound(self, built, rec):
        from smc_mj.families._judging import ude_bound

        c = built.spec.controller
        if not self._first_order(c):
            return None
        sb = abs(self.ude_gain(built))
        return ude_bound(built, rec, sb=sb, k=c.k, tau=c.ude.tau, source="(2.47)-(2.48)", needs=("2.1", "3.1"))

    def theory_limit(self, built, field, direction, *, mu=None, rec=None):
        from smc_mj.families._judging import ude_tau_limit

        c = built.spec.controller
        if c.ude is None or c.ude.order != 1:
            return None
        return ude_tau_limit(built, field, direction, sb=self.ude_gain(built), eps_k=(c.eps, c.k), mu=mu)
