"""Delta-operator discretisation (chapter 6).

For a sampling period ``T`` and ZOH input, ``delta x[k] = (x[k+1] - x[k]) / T``
obeys ``delta x = A_d x + B_d u`` with (6.4)

    A_d = (e^{A T} - I) / T,     B_d = (1/T) int_0^T e^{A s} ds B.

(6.4) as printed puts ``(e^{A tau} - I)/T`` inside the integral for ``B``; the
standard delta model of Middleton and Goodwin, whose limit is ``B`` as
``T -> 0``, is used. Both matrices are computed from scipy's exact ZOH
discretisation; ``A_d -> A`` and ``B_d -> B`` with error O(T).
"""

from __future__ import annotations

import numpy as np
import scipy.signal

from smc_mj.errors import ConfigError
from smc_mj.estimators.observers import as_input_matrix


def delta_model(A, B, period: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A_d, B_d)`` of (6.4) for ``A (n, n)``, ``B (n, m)`` and period ``T`` [s]."""
    if not period > 0:
        raise ConfigError(f"period: must be > 0 s, got {period!r}")
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = as_input_matrix(B)
    n, m = B.shape
    phi, gamma, *_ = scipy.signal.cont2discrete((A, B, np.zeros((1, n)), np.zeros((1, m))),
                                                period, method="zoh")
    return (phi - np.eye(n)) / period, gamma / period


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
    return float(np.max(np.abs(s[int(len(s) * settle_fraction):])))
