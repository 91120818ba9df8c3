"""Tables the scenario schema shares across its sections: a signal (:class:`SignalSpec`) and
the metric checks (:func:`valid_checks`); the controller tables' field types are
:mod:`smc_mj.families._spec`'s."""

from __future__ import annotations

from pydantic import ConfigDict, model_validator

from smc_mj.errors import ConfigError
from smc_mj.families._spec import Strict


class SignalSpec(Strict):
    """A signal table, checked by :func:`smc_mj.harness.disturbances.build_signal`."""

    model_config = ConfigDict(extra="allow", frozen=True, allow_inf_nan=False)
    type: str

    @model_validator(mode="after")
    def _check(self):
        from smc_mj.harness.disturbances import build_signal

        try:
            build_signal(self.as_dict(), where="signal")
        except ConfigError as err:
            raise ValueError(str(err).removeprefix("signal").lstrip(".: ")) from None
        return self

    def as_dict(self) -> dict:
        return {"type": self.type, **(self.model_extra or {})}

    def build(self):
        from smc_mj.harness.disturbances import build_signal

        return build_signal(self.as_dict())


def valid_checks(checks: list[str], *, also: tuple[str, ...] = ()) -> list[str]:
    """``checks`` when each is a valid check (:func:`smc_mj.harness.metrics.check_error`) or one of
    ``also``; else a ValueError naming the first bad one (a validator's one line)."""
    from smc_mj.harness.metrics import check_error

    for c in checks:
        err = None if c.strip() in also else check_error(c)
        if err:
            raise ValueError(err)
    return checks
