"""Switching and smoothing laws.

* :func:`sign` - the discontinuous law ``sgn`` of (2.13).
* :func:`sat` - ``sat(sigma / eps)``: ``sgn(sigma)`` outside the boundary layer,
  ``sigma / eps`` inside. Note (2.14) as printed drops sigma inside the layer
  (``-rho/eps``); the intended law is ``-rho sigma s b / eps``, which is continuous
  at ``|sigma s b| = eps``.
* :class:`ReachingLaw` - linear plus saturation ``k_l sigma + k_s sat(sigma/eps)`` (4.37).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smc_mj.errors import ConfigError


def sign(x) -> np.ndarray:
    """``sgn(x)`` with ``sgn(0) = 0``."""
    return np.sign(x)


def clip(x, lo, hi) -> np.ndarray:
    """``np.clip``'s values (NaN kept) at a third of its cost on the loop's small arrays."""
    return np.minimum(np.maximum(x, lo), hi)


def sat(x, eps: float) -> np.ndarray:
    """``sat(x/eps) = clip(x/eps, -1, 1)`` for a boundary-layer width ``eps > 0``."""
    return clip(np.asarray(x) / eps, -1.0, 1.0)


def _positive(name: str, value: float, *, allow_zero: bool = False) -> float:
    ok = value >= 0 if allow_zero else value > 0
    if not (isinstance(value, (int, float, np.floating)) and np.isfinite(value) and ok):
        bound = ">= 0" if allow_zero else "> 0"
        raise ConfigError(f"{name}: must be a finite number {bound}, got {value!r}")
    return float(value)


def _positive_per_run(name: str, value):
    """A positive scalar, or one positive value per run of a batch (``(batch,)``)."""
    if np.ndim(value) == 0:
        return _positive(name, value)
    v = np.asarray(value, dtype=float)
    if v.ndim != 1 or not (np.isfinite(v).all() and (v > 0).all()):
        raise ConfigError(f"{name}: must be finite numbers > 0, one per run (batch,), got {value!r}")
    return v


@dataclass(frozen=True)
class ReachingLaw:
    """``k_l sigma + k_s sat(sigma/eps)``; ``k_s = 0`` is the linear law ``k sigma`` of (2.10).

    Attributes:
      k_l: linear gain [1/s], > 0.
      k_s: switching gain [units of sigma'], >= 0.
      eps: boundary-layer width of the saturation [units of sigma], > 0.
    """

    k_l: float
    k_s: float = 0.0
    eps: float = 1.0

    def __post_init__(self):
        _positive("k_l", self.k_l)
        _positive("k_s", self.k_s, allow_zero=True)
        _positive("eps", self.eps)

    def __call__(self, sigma) -> np.ndarray:
        out = self.k_l * np.asarray(sigma)
        if self.k_s:
            out = out + self.k_s * sat(sigma, self.eps)
        return out


@dataclass(frozen=True)
class BoundaryLayer:
    """Discontinuous ``-rho sgn(sigma beta)`` outside ``|sigma beta| <= eps``; inside
    either ``-rho sigma beta / eps`` (``inner="sat"``, corrected (2.14)) or the
    estimate ``-e_hat`` (``inner="estimate"``, (2.38)/(2.40)).

    Attributes:
      rho: switching magnitude, bound on ``|e|`` (2.5) [units of u]; a scalar or one per
        run ``(batch,)`` (a batch of designs, e.g. :mod:`smc_mj.studies.fit`).
      eps: layer half-width on ``sigma beta``; scalar or ``(batch,)`` likewise.
      inner: ``"sat"`` or ``"estimate"``.
    """

    rho: float | np.ndarray
    eps: float | np.ndarray
    inner: str = "estimate"

    def __post_init__(self):
        object.__setattr__(self, "rho", _positive_per_run("rho", self.rho))
        object.__setattr__(self, "eps", _positive_per_run("eps", self.eps))
        if self.inner not in ("sat", "estimate"):
            raise ConfigError(f"inner: unknown {self.inner!r}; valid: sat, estimate")

    def __call__(self, sigma_beta, e_hat) -> tuple[np.ndarray, np.ndarray]:
        """``(u_n, inside)`` for ``sigma beta`` and ``e_hat`` (both ``(batch,)``)."""
        inside = np.abs(sigma_beta) <= self.eps
        inner = -self.rho * sigma_beta / self.eps if self.inner == "sat" else -e_hat
        return np.where(inside, inner, -self.rho * sign(sigma_beta)), inside
