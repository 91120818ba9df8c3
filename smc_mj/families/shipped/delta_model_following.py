"""Chapter 6's discrete model following in the delta domain (6.20)-(6.25), ``T`` the control
period: the state-feedback law with the k-th order delta-UDE ((6.35), (6.52)) or the
observer-controller (6.55), (6.64). The discrete sliding condition (6.29) needs ``k < 2/T``;
bounded by (6.66) with (6.55) with the observer."""

from __future__ import annotations

from smc_mj.families._base import Design, Family, register
from smc_mj.families._spec import FamilySpec, ModelSpec, ObserverSpec, PositiveFloat, UDESpec
from smc_mj.families.shipped.model_following import following_label, model_matching, observer_law_bound


class DeltaSpec(FamilySpec):
    """Discrete model following in the delta domain (6.20)-(6.25), T = control period."""

    model: ModelSpec
    k: PositiveFloat
    ude: UDESpec | None = None
    observer: ObserverSpec | None = None


@register
class DeltaModelFollowing(Family):
    name = "delta_model_following"
    Spec = DeltaSpec
    time_base = "delta"

    def build(self, c: DeltaSpec, ctx) -> Design:
        from smc_mj.control.controllers import laws
        from smc_mj.control.delta import delta_model
        from smc_mj.families._common import build_observer

        T = ctx.period
        A_m, b_m = c.model.matrices()
        Ad, Bd = delta_model(ctx.A, ctx.B, T)
        Amd, bmd = delta_model(A_m, b_m, T)
        obs = design = None
        if c.observer is not None:
            obs, design = build_observer(c.observer, Ad, Bd[:, 0], ctx, time_base="delta")
        ude = None if c.ude is None else c.ude.params()
        ctl = laws.delta_model_following(
            Ad, Bd[:, 0], Amd, bmd[:, 0], k=c.k, period=T, ude=ude, observer=obs, batch=ctx.batch
        )
        return Design(
            controller=ctl,
            reference="model_input",
            model=(Amd, bmd[:, 0], c.model.x0, "delta"),
            design=design,
            control_model=(Ad, Bd),
            observer_start=c.observer,
        )

    def label(self, c: DeltaSpec) -> str:
        return following_label("delta-domain SMC", c)

    def tunable_fields(self, c: DeltaSpec) -> list[str]:
        return ["controller.k", "control_period"] + (["controller.ude.tau"] if c.ude is not None else [])

    def assumptions(self, c: DeltaSpec, checks) -> list:
        return model_matching(c, checks, delta=True)

    def discrete_gain(self, c: DeltaSpec) -> float:
        return c.k

    def theorem_bound(self, built, rec):
        return observer_law_bound(built, rec, k=built.spec.controller.k)

    def theory_limit(self, built, field, direction, *, mu=None, rec=None):
        """The period up: every designed eigenvalue in the circle of centre ``-1/T``, radius
        ``1/T`` (section 6.6) and ``k < 2/T`` (6.29)."""
        from smc_mj.control.design import delta_period_limit

        c = built.spec.controller
        if field != "control_period" or direction != "up":
            return None
        return {
            "field": field,
            "direction": direction,
            "limit": delta_period_limit(list(c.observer.poles) if c.observer is not None else [], k=c.k),
            "source": "section 6.6: observer eigenvalues in the circle (-1/T, 1/T); (6.29): k < 2/T",
        }
