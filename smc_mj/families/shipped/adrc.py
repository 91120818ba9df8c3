"""The linear ADRC baseline (:mod:`smc_mj.control.controllers.adrc`): an extended-state
observer on one measured output and a state feedback on its estimate."""

from __future__ import annotations

from smc_mj.families._base import Design, Family, register
from smc_mj.families._common import baseline_design, baseline_parts
from smc_mj.families._spec import BaselineCommon, PositiveFloat


class ADRCSpec(BaselineCommon):
    """Linear ADRC (:mod:`smc_mj.control.controllers.adrc`): the extended-state observer on the
    measured ``output`` (one sensor) with its poles at ``-omega_o``, the state feedback's at
    ``-omega_c``."""

    omega_c: PositiveFloat
    output: list[float]
    omega_o: PositiveFloat


@register
class ADRC(Family):
    name = "adrc"
    Spec = ADRCSpec
    baseline = True
    sliding = False

    def build(self, c: ADRCSpec, ctx) -> Design:
        from smc_mj.control.controllers.adrc import ADRCController
        from smc_mj.errors import ConfigError

        ref_model, common = baseline_parts(c, ctx, own_observer=True)
        if len(ctx.sensors) != 1:
            raise ConfigError(
                f"{ctx.where}: sensors: ADRC's extended-state observer measures one output; "
                f"give its sensor (sensors = [NAME]), got {len(ctx.sensors)}"
            )
        ctl = ADRCController(ctx.A, ctx.B, c.output, omega_c=c.omega_c, omega_o=c.omega_o, **common)
        return baseline_design(ctl, ref_model, c)

    def label(self, c) -> str:
        return "linear ADRC"

    def tunable_fields(self, c) -> list[str]:
        return ["controller.omega_c", "controller.omega_o"]
