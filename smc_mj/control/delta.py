"""Delta-operator discretisation (chapter 6).

For a sampling period ``T`` and ZOH input, ``delta x[k] = (x[k+1] - x[k]) / T``
obeys ``delta x = A_d x + B_d u`` with (6.4)

    A_d = (e^{A T} - I) / T,     B_d = (1/T) int_0^T e^{A s} ds B.

(6.4) as printed puts ``(e^{A tau} - I)/T`` inside the integral for ``B``; the
standard delta model of Middleton and Goodwin, whose limit is ``B`` as
``T -> 0``, is used. Both matrices are computed from scipy's exact ZOH
discretisation; ``A_d -> A`` and ``B_d -> B`` with error O(T).

:func:`uncertain_delta_model` is the uncertain form (6.3), (6.5)-(6.6): how matched
uncertainties of the continuous plant appear in the delta model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smc_mj.control.estimators.observers import as_input_matrix
from smc_mj.errors import ConfigError


def delta_model(A, B, period: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A_d, B_d)`` of (6.4) for ``A (n, n)``, ``B (n, m)`` and period ``T`` [s]."""
    import scipy.signal

    if not period > 0:
        raise ConfigError(f"period: must be > 0 s, got {period!r}")
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = as_input_matrix(B)
    n, m = B.shape
    phi, gamma, *_ = scipy.signal.cont2discrete((A, B, np.zeros((1, n)), np.zeros((1, m))), period, method="zoh")
    return (phi - np.eye(n)) / period, gamma / period


@dataclass(frozen=True)
class UncertainDelta:
    """The uncertain delta model (6.3)-(6.6) of ``x' = (A_nc + B_nc D_a) x + B_nc (1 + D_b)
    u + B_nc D_f d`` (Assumption 6.1's matched uncertainties): ``delta x = A x + B u +
    B (b u + Delta_A x + w)`` with ``w = w_gain D_f d``; ``A, B`` the nominal (6.4)."""

    A: np.ndarray
    B: np.ndarray
    b: float
    Delta_A: np.ndarray
    w_gain: float


def uncertain_delta_model(A_nc, B_nc, Delta_a, Delta_b: float, period: float) -> UncertainDelta:
    """(6.4)-(6.6) (Tesfaye and Tomizuka): ``b = D_a B_nc (1 + D_b) T/2 + D_b``,
    ``Delta_A = D_a [I + (A_nc + B_nc D_a) T/2]``, ``w = (1 + D_a B_nc T/2) D_f d``. Single
    input: ``B_nc (n, 1)``, ``Delta_a (1, n)``. These are the second-order (in ``T``)
    expansions of the exact delta model of the perturbed plant (their error falls 4x per
    halving of ``T``; taking ``Delta_A = D_a``, ``b = D_b`` errs by O(T))."""
    A_nc = np.atleast_2d(np.asarray(A_nc, dtype=float))
    B_nc = as_input_matrix(B_nc)
    if B_nc.shape[1] != 1:
        raise ConfigError(f"B_nc: (6.5)-(6.6) are single-input; got {B_nc.shape[1]} inputs")
    n = A_nc.shape[0]
    D_a = np.asarray(Delta_a, dtype=float).reshape(1, n)
    A, B = delta_model(A_nc, B_nc, period)
    DaB = float((D_a @ B_nc)[0, 0])
    b = DaB * (1.0 + float(Delta_b)) * period / 2.0 + float(Delta_b)
    Delta_A = D_a @ (np.eye(n) + (A_nc + B_nc @ D_a) * period / 2.0)
    return UncertainDelta(A, B, b, Delta_A, 1.0 + DaB * period / 2.0)


def shift_from_delta(A_d, B_d, period: float) -> tuple[np.ndarray, np.ndarray]:
    """The shift-operator pair ``(Phi, Gamma) = (I + T A_d, T B_d)``."""
    A_d = np.atleast_2d(A_d)
    return np.eye(A_d.shape[0]) + period * A_d, period * as_input_matrix(B_d)


def sliding_condition(s, period: float) -> np.ndarray:
    """Discrete sliding condition (6.18): ``-2 s_k^2 / T < s_k delta s_k < 0``.

    ``s`` is a sampled sliding variable ``(N, ...)``; returns a boolean array
    ``(N-1, ...)`` that is true where the condition holds between samples k and k+1.
    """
    s = np.asarray(s, dtype=float)
    ds = np.diff(s, axis=0) / period
    prod = s[:-1] * ds
    return (prod < 0) & (prod > -2.0 * s[:-1] ** 2 / period)


def quasi_sliding_band(s, *, settle_fraction: float = 0.5) -> float:
    """Width of the quasi-sliding band: ``max |s_k|`` over the last part of a run."""
    s = np.asarray(s, dtype=float)
    return float(np.max(np.abs(s[int(len(s) * settle_fraction) :])))
