"""A tuning problem checked before any run: the tuned parameters (``FIELD=LO,HI``: :class:`Param`,
:func:`parse_param`), the samplers, and :func:`plan`, which validates the scenario, the
parameters, the robust sample and the objective into a :class:`Plan`."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from smc_mj.errors import ConfigError

SAMPLERS = ("tpe", "cmaes")


@dataclass(frozen=True)
class Param:
    """One tuned field: the range ``lo..hi`` (a factor on ``base`` when ``scale``)."""

    field: str
    lo: float
    hi: float
    log: bool
    scale: bool
    base: object

    def distribution(self):
        import optuna

        return optuna.distributions.FloatDistribution(self.lo, self.hi, log=self.log)

    def value(self, x: float):
        """The field's value for the sampled ``x``."""
        return [float(b) * x for b in self.base] if self.scale else float(x)

    def start(self) -> float | None:
        """The scenario's own value as a sample of this parameter (``None``: outside)."""
        x = 1.0 if self.scale else float(self.base)
        return x if self.lo <= x <= self.hi else None


def parse_param(text: str, spec) -> Param:
    """``FIELD=LO,HI`` of ``spec``; a bad one is a one-line :class:`ConfigError`."""
    from smc_mj.scenario.vary import field_value

    name, _, rng = (s.strip() for s in text.partition("="))
    if not name or not rng:
        raise ConfigError(f"--param {text!r}: write FIELD=LO,HI, e.g. controller.k=1,20")
    if any(part.isdigit() for part in name.split(".")):
        raise ConfigError(
            f"--param {name}: a list entry cannot be tuned (the best scenario "
            "extends the original); tune a controller field"
        )
    try:
        base = field_value(spec.model_dump(), name)
    except (KeyError, IndexError, ValueError, TypeError):
        raise ConfigError(f"--param {name}: the scenario has no such field") from None
    scale = isinstance(base, list)
    if (
        scale
        and not all(isinstance(b, (int, float)) and not isinstance(b, bool) for b in base)
        or not scale
        and (isinstance(base, bool) or not isinstance(base, (int, float)))
    ):
        raise ConfigError(f"--param {name}: tuning needs a number (or a list of numbers), the scenario has {base!r}")
    try:
        lo, hi = (float(p) for p in rng.split(","))
    except ValueError:
        raise ConfigError(f"--param {name}={rng}: write the range as LO,HI (two numbers)") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ConfigError(f"--param {name}={rng}: needs finite LO < HI")
    return Param(name, lo, hi, lo > 0 and hi / lo >= 10, scale, base)


@dataclass(frozen=True)
class Plan:
    """A validated tuning problem: everything a trial needs, checked before any run."""

    scenario: str
    path: Path
    base: tuple
    params: tuple
    sample: tuple
    metric: str
    percentile: float | None
    definition: dict


def plan(
    scenario: str,
    params,
    *,
    objective: str,
    robust=(),
    samples: int = 1,
    percentile: float | None = None,
    seed: int = 0,
    sampler: str = "tpe",
    base=(),
) -> Plan:
    """Check every input and build the problem (module docstring): the parameters,
    the robust sample, the objective; both ends of every range and every sample point
    must be valid scenarios."""
    from smc_mj.errors import did_you_mean
    from smc_mj.harness.metrics import METRIC_NAMES
    from smc_mj.scenario import load_scenario
    from smc_mj.studies import sweep

    base = list(base)
    spec, path = load_scenario(scenario, overrides=base)
    if objective not in METRIC_NAMES:
        raise ConfigError(
            f"--objective: unknown metric {objective!r}"
            f"{did_you_mean(objective, METRIC_NAMES)}; valid: {', '.join(METRIC_NAMES)}"
        )
    if sampler not in SAMPLERS:
        raise ConfigError(f"--sampler: unknown {sampler!r}; valid: {', '.join(SAMPLERS)}")
    if percentile is not None and not 0 <= percentile <= 100:
        raise ConfigError(f"--percentile: must be in 0..100, got {percentile:g}")
    if samples < 1:
        raise ConfigError(f"--samples: must be >= 1, got {samples}")
    ps = [parse_param(p, spec) for p in params]
    if not ps:
        raise ConfigError("--param: give at least one FIELD=LO,HI to tune")
    if len({p.field for p in ps}) < len(ps):
        raise ConfigError("--param: a field is given twice")
    varies = [sweep.parse_vary(v) for v in robust]
    if {v.field for v in varies} & {p.field for p in ps}:
        raise ConfigError("--robust: a tuned field cannot also be in the robust sample")
    sample = sweep.expand(varies, samples=samples, seed=seed) if varies else [{}]
    checks = [{p.field: p.value(x)} for p in ps for x in (p.lo, p.hi)]
    for pt in [*checks, *sample]:
        try:
            load_scenario(scenario, overrides=[*base, *sweep.overrides_of(pt)])
        except ConfigError as err:
            what = ", ".join(f"{k}={v!r}" for k, v in pt.items())
            raise ConfigError(f"tune {what}: not a valid scenario: {err}") from None
    definition = {
        "scenario": str(scenario),
        "base": base,
        "params": [[p.field, p.lo, p.hi] for p in ps],
        "robust": list(robust),
        "samples": samples,
        "seed": seed,
        "objective": objective,
        "percentile": percentile,
        "sampler": sampler,
    }
    return Plan(str(scenario), path, tuple(base), tuple(ps), tuple(sample), objective, percentile, definition)
