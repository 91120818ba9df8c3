"""Sliding surfaces.

Every surface evaluates, at a sample with state (or estimate) ``x`` ``(batch, n)``
and reference ``ref`` ``(batch, q)``, the triple

    sigma  (batch,)   the sliding variable,
    phi    (batch,)   the known drift of sigma' (everything but the input term),
    beta   (batch,)   the input gain, so that  sigma' = phi + beta (u + e).

A controller then uses ``u_eq = -(phi + reaching(sigma)) / beta``, and the UDE
estimates ``beta e`` from ``sigma`` and ``phi + beta u`` (see
:mod:`smc_mj.control.estimators.ude`).

* :class:`LinearSurface` ``sigma = s x`` (2.6) for the nominal ``x' = A x + b u``.
* :class:`ModifiedSurface` ``sigma* = sigma - sigma(0) e^(-alpha t)`` (2.26), (4.35),
  which adds ``alpha sigma(0) e^(-alpha t)`` to ``phi`` (the feed-forward term of
  (2.30), (4.37)).
* :class:`ModelFollowingSurface` Ackermann's full-order surface
  ``sigma = b^T x + z``, ``z' = -b^T A_m x - b^T b_m u_m``, ``z(0) = -b^T x(0)``
  (3.9)-(3.10), for ``x' = f(x) + g(x) u``; with the delta-domain matrices it is
  (6.20)-(6.21), since ``delta z`` held over a period integrates exactly the same.
  ``ref`` is the model input ``u_m`` ``(batch, 1)``.
* :class:`OutputTrackingSurface` ``sigma = S x - y_d`` (4.32)-(4.34), ``S = C`` for
  a relative-degree-one output; ``ref = [y_d, y_d']`` ``(batch, 2)``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from smc_mj.control.estimators.observers import as_input_matrix
from smc_mj.errors import ConfigError, check_shape


def _nonzero_gain(beta, name: str):
    if np.any(np.abs(beta) < 1e-12):
        raise ConfigError(f"{name}: the input gain of sigma' is zero; choose a surface with relative degree one")


class LinearSurface:
    """``sigma = s x`` for the nominal ``x' = A x + b u``.

    Args:
      s: ``(n,)`` surface row.
      A: ``(n, n)`` nominal state matrix.
      b: ``(n,)`` nominal input vector.
    """

    def __init__(self, s, A, b):
        self.s = np.asarray(s, dtype=float).reshape(-1)
        n = self.s.size
        self.sA = self.s @ check_shape("A", A, (n, n))
        self.beta = float(self.s @ check_shape("b", np.asarray(b, dtype=float).reshape(-1), (n,)))
        _nonzero_gain(self.beta, "s")

    def reset(self, t0: float, x0, ref0=None) -> None:  # noqa: D102 - stateless
        pass

    def evaluate(self, t: float, x, ref=None):
        return x @ self.s, x @ self.sA, self.beta

    def advance(self, x, ref=None) -> None:  # noqa: D102 - stateless
        pass


class OutputTrackingSurface(LinearSurface):
    """``sigma = S x - y_d`` with ``ref = [y_d, y_d']``; ``phi = S A x - y_d'``."""

    def evaluate(self, t: float, x, ref=None):
        ref = np.asarray(ref, dtype=float).reshape(-1, 2)
        return x @ self.s - ref[:, 0], x @ self.sA - ref[:, 1], self.beta


class ModifiedSurface:
    """``sigma* = sigma - sigma(t0) e^(-alpha (t - t0))`` wrapping any surface.

    Args:
      base: the surface to modify.
      alpha: decay rate [1/s], > 0; a scalar or one per run ``(batch,)``.
    """

    def __init__(self, base, alpha):
        if np.ndim(alpha) == 0:
            if not (isinstance(alpha, (int, float, np.floating)) and alpha > 0):
                raise ConfigError(f"alpha: must be > 0 [1/s], got {alpha!r}")
            alpha = float(alpha)
        else:
            alpha = np.asarray(alpha, dtype=float)
            if alpha.ndim != 1 or not (np.isfinite(alpha).all() and (alpha > 0).all()):
                raise ConfigError(f"alpha: must be > 0 [1/s], one per run (batch,), got {alpha!r}")
        self.base, self.alpha = base, alpha
        self.t0 = 0.0
        self.sigma0 = np.zeros(1)

    def reset(self, t0: float, x0, ref0=None) -> None:
        self.base.reset(t0, x0, ref0)
        self.t0 = float(t0)
        self.sigma0 = np.array(self.base.evaluate(t0, np.atleast_2d(x0), ref0)[0], dtype=float)

    def evaluate(self, t: float, x, ref=None):
        sigma, phi, beta = self.base.evaluate(t, x, ref)
        decay = self.sigma0 * np.exp(-self.alpha * (t - self.t0))
        return sigma - decay, phi + self.alpha * decay, beta

    def advance(self, x, ref=None) -> None:
        self.base.advance(x, ref)


class ModelFollowingSurface:
    """Ackermann's model-following surface ``sigma = b^T x + z`` (3.9)-(3.10), (6.20)-(6.21).

    Args:
      b: ``(n,)`` surface direction (the input direction of the nominal model).
      A_m: ``(n, n)`` model state matrix; b_m: ``(n,)`` model input vector.
      f: ``x (batch, n) -> (batch, n)`` known drift (default ``A x`` if ``A`` given).
      g: ``x (batch, n) -> (batch, n)`` known input vector field (default ``B``).
      A, B: linear nominal model, used when ``f``/``g`` are not given.
      period: control period [s] over which ``x`` and ``u_m`` are held.
    """

    def __init__(
        self, b, A_m, b_m, *, period: float, f: Callable | None = None, g: Callable | None = None, A=None, B=None
    ):
        self.b = np.asarray(b, dtype=float).reshape(-1)
        n = self.b.size
        self.bAm = self.b @ check_shape("A_m", A_m, (n, n))
        self.bbm = float(self.b @ np.asarray(b_m, dtype=float).reshape(n))
        # the linear nominal's b^T A and b^T B (None for a nonlinear f or g), as the
        # compiled loop (smc_mj.harness.compiled_loop) reads them
        self.bA: np.ndarray | None = None
        self.beta: float | None = None
        if f is None:
            if A is None:
                raise ConfigError("f: give the drift f(x) or the linear A")
            bA = self.bA = self.b @ check_shape("A", A, (n, n))
            f_b = lambda x: x @ bA  # noqa: E731
        else:
            f_b = lambda x: f(x) @ self.b  # noqa: E731
        if g is None:
            if B is None:
                raise ConfigError("g: give the input field g(x) or the linear B")
            beta = self.beta = float(self.b @ as_input_matrix(B).reshape(n))
            _nonzero_gain(beta, "b")
            g_b = lambda x: beta  # noqa: E731
        else:
            g_b = lambda x: g(x) @ self.b  # noqa: E731
        self._f_b, self._g_b = f_b, g_b
        self.period = float(period)
        self.z = np.zeros(1)

    def reset(self, t0: float, x0, ref0=None) -> None:
        self.z = -(np.atleast_2d(x0) @ self.b)

    def evaluate(self, t: float, x, ref=None):
        um = np.asarray(ref, dtype=float).reshape(-1)
        sigma = x @ self.b + self.z
        phi = self._f_b(x) - x @ self.bAm - self.bbm * um
        return sigma, phi, self._g_b(x)

    def advance(self, x, ref=None) -> None:
        """``z += T (-b^T A_m x - b^T b_m u_m)``.

        ``z`` has no dynamics of its own, so this is its exact ZOH discretisation
        with the sampled ``x`` and ``u_m`` held over the period, and it is (6.21)
        itself in the delta domain.
        """
        um = np.asarray(ref, dtype=float).reshape(-1)
        self.z = self.z - self.period * (x @ self.bAm + self.bbm * um)
