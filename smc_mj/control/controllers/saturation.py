"""Actuator input limits as the controller sees them.

A real amplifier, DAC or valve passes at most its range; the controller that knows
the range computes its demand ``u_d`` and applies ``u = clip(u_d, lo(t), hi(t))``.
Every internal state (UDE, observer, the surface's integrator) is then advanced
with the *applied* ``u`` (see :mod:`smc_mj.control.controllers.smc`), so an estimator
whose realisation contains the applied input does not wind up while the limit
binds: the part of the demand that was not applied never enters its integrators.

The limits are in the controller's command space. Where the plant maps the command
to the actuator's ``ctrl`` (the vehicle adds the driver's steering angle), the
command range moves with time: ``offset(t)`` is subtracted from the actuator range.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from smc_mj.control.controllers.switching import clip
from smc_mj.errors import ConfigError


@dataclass(frozen=True)
class InputLimits:
    """Range of the applied command ``lo <= u <= hi`` ``(m,)`` (``-inf``/``inf`` where
    a side is free).

    Attributes:
      lo, hi: the range [command units].
      offset: ``t -> (m,)`` subtracted from both sides at time ``t`` [s], or ``None``.
      names: the actuators (for messages and reports).
    """

    lo: np.ndarray
    hi: np.ndarray
    offset: Callable[[float], np.ndarray] | None = field(default=None, compare=False)
    names: tuple[str, ...] = ()

    def __post_init__(self):
        lo = np.atleast_1d(np.asarray(self.lo, dtype=float))
        hi = np.atleast_1d(np.asarray(self.hi, dtype=float))
        if lo.shape != hi.shape or lo.ndim != 1:
            raise ConfigError(f"limits: lo {lo.shape} and hi {hi.shape} must be vectors of one length")
        if np.isnan(lo).any() or np.isnan(hi).any() or (lo > hi).any():
            raise ConfigError(f"limits: need lo <= hi, got lo {lo.tolist()}, hi {hi.tolist()}")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    @property
    def bounded(self) -> bool:
        """Whether any side is finite."""
        return bool(np.isfinite(self.lo).any() or np.isfinite(self.hi).any())

    def bounds(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)`` ``(m,)`` in command space at time ``t`` [s]."""
        if self.offset is None:
            return self.lo, self.hi
        off = np.asarray(self.offset(t), dtype=float).reshape(-1)
        return self.lo - off, self.hi - off

    def clip(self, t: float, u) -> np.ndarray:
        """The applied command for the demand ``u`` ``(batch,)`` or ``(batch, m)``."""
        lo, hi = self.bounds(t)
        u = np.asarray(u, dtype=float)
        if u.ndim == 1:  # single-input controllers carry (batch,)
            lo, hi = lo[0], hi[0]
        return clip(u, lo, hi)
