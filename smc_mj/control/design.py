"""Design helpers built on python-control and scipy (nothing hand-written).

* :func:`place` / :func:`observer_gain`: pole placement (``control.place``,
  ``control.acker`` for repeated poles of single-input pairs).
* :func:`design_observer`: gains of the composite observers of chapters 3-6 from
  a pole set such as the thesis' ``[-10, -20, -30]`` or ``[-20, -30, -50]``.
* :func:`check_eid_exists`: Assumption 4.1 (controllable, observable, no
  invariant zeros), raising a :class:`DesignError` that names what fails.
* Ultimate bounds (2.47)-(2.48), (3.67)-(3.74), (4.49)-(4.61), (5.46)-(5.58),
  (6.71) from the Lyapunov solution ``P`` (``control.lyap``).

The rule for "tau derived from the observer poles" (chapters 4 and 5). Given
``n + m`` poles for an ``n``-state, ``m``-input plant, the first-order composite
matrix ``[[A - L C, B], [-B^+ L C / tau, 0]]`` (4.16) is placed exactly by
pole placement on the augmented pair ``(H, G)``: this yields ``K = [L; K_1]`` and
``tau = (B^+ L) / K_1`` (a scalar for a single input; for several outputs ``K_1``
must be parallel to ``B^+ L``, else a DesignError advises the DO). A k-th order
filter then keeps the *same* ``L`` and ``tau`` (the thesis' "without changing
the pole locations of observer or gains"): ``K_i = C(k, i) tau^(1-i) K_1``, which
is (4.26)'s binomial chain; for a DO, ``tau`` is the least-squares ratio of
``B^+ L`` to ``K_1`` and ``J_i = K_i L^+``. Its composite eigenvalues are
reported in :attr:`ObserverDesign.eigenvalues`. Given ``n + k m`` poles instead,
all of them are placed exactly: a DO gets ``J_i = K_i L^+`` and a low-pass EID
gets the generalised filter ``1 - s^k / q(s)`` with ``q``'s coefficients
``c_i = K_i / (B^+ L)``. In the delta domain (chapter 6) the same holds with
``alpha = (1 - e^(-T/tau))/T`` in place of ``1/tau``.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from math import log

import numpy as np

from smc_mj.control.assumptions import invariant_zeros  # noqa: F401  (importable from here too)
from smc_mj.control.bounds import (  # noqa: F401
    delta_period_limit,
    eid_layer_bound,
    eid_sigma_bound,
    error_system_gains,
    l1_gains,
    lyapunov_bound,
    model_following_bound,
    observer_sigma_bound,
    peak_gain,
    sliding_surface,
    ude_bounds,
    ude_tau_limit,
)
from smc_mj.control.estimators.lowpass import binomial_gains
from smc_mj.control.estimators.observers import (
    as_input_matrix,
    augmented_pair,
    error_matrix,
)
from smc_mj.control.memo import memo
from smc_mj.control.sampled import TIME_BASES
from smc_mj.errors import DesignError


@memo(maxsize=256, disk=True)
def place(A, B, poles) -> np.ndarray:
    """State-feedback ``K`` with ``eig(A - B K) = poles``."""
    import control

    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = as_input_matrix(B)
    poles = np.asarray(poles, dtype=complex if np.iscomplexobj(poles) else float)
    if poles.size != A.shape[0]:
        raise DesignError(f"poles: need {A.shape[0]} poles for this pair, got {poles.size}")
    if np.linalg.matrix_rank(control.ctrb(A, B)) < A.shape[0]:
        raise DesignError("poles: the pair is not controllable/observable, the poles cannot be placed")
    most = max(Counter(np.round(poles, 9).tolist()).values())
    if most > np.linalg.matrix_rank(B) and B.shape[1] != 1:
        raise DesignError("poles: repeated poles beyond rank(B) need a single-input pair")
    try:
        if most > np.linalg.matrix_rank(B):
            return np.atleast_2d(control.acker(A, B, poles))
        return np.atleast_2d(control.place(A, B, poles))
    except (ValueError, np.linalg.LinAlgError) as exc:  # numerically uncontrollable pair
        raise DesignError(f"poles: cannot be placed for this pair ({exc})") from None


def observer_gain(A, C, poles) -> np.ndarray:
    """Observer gain ``L`` ``(n, p)`` with ``eig(A - L C) = poles``."""
    return place(np.asarray(A, dtype=float).T, np.atleast_2d(C).T, poles).T


@dataclass(frozen=True)
class ObserverDesign:
    """Gains of a composite observer and the resulting error matrix.

    Attributes:
      L: ``(n, p)`` state-observer gain.
      K_chain: ``(k, m, p)`` chain gains.
      chain: ``(k,)`` filter coefficients ``c_i`` (low-pass) or ``None`` (DO).
      J: ``(k, m, n)`` DO gains or ``None``.
      tau: filter time constant [s] when the filter is (4.26), else ``None``.
      error_matrix: ``H - K G``.
      eigenvalues: eigenvalues of ``error_matrix`` (sorted).
      poles_placed: ``True`` when ``eigenvalues`` are the requested poles.
    """

    L: np.ndarray
    K_chain: np.ndarray
    chain: np.ndarray | None
    J: np.ndarray | None
    tau: float | None
    error_matrix: np.ndarray
    eigenvalues: np.ndarray
    poles_placed: bool


def _tau_from_rate(rate: float, period: float | None, time_base: str) -> float:
    if rate <= 0:
        raise DesignError(f"poles: the derived filter rate {rate:g} is not positive; choose other poles")
    if time_base == "continuous":
        return 1.0 / rate
    if period is None:
        raise DesignError("period: the delta-domain design needs the sampling period")
    if rate * period >= 1:
        raise DesignError(f"poles: alpha*T = {rate * period:g} >= 1 has no tau; choose slower poles")
    return -period / log(1.0 - rate * period)


def _chain_ratio(BpL, K_i) -> float:
    """``c`` with ``K_i = c B^+ L``; a DesignError if the two are not parallel."""
    BpL, K_i = BpL.reshape(-1), K_i.reshape(-1)
    scale = float(BpL @ BpL)
    if scale == 0:
        raise DesignError("poles: B^+ L = 0, the low-pass EID cannot be built; use the DO")
    c = float(BpL @ K_i) / scale
    if np.linalg.norm(K_i - c * BpL) > 1e-8 * max(float(np.linalg.norm(K_i)), 1.0):
        raise DesignError("poles: the placed chain gain is not parallel to B^+ L (several outputs); use kind='do'")
    return c


@memo(maxsize=256, disk=True)
def design_observer(
    A, B, C, poles, *, order: int = 1, kind: str = "lowpass", period: float | None = None, time_base: str = "continuous"
) -> ObserverDesign:
    """Gains of a k-th order composite observer (see module docstring for the rule).

    Args:
      A, B, C: nominal model, ``(n, n)``, ``(n, m)``, ``(p, n)`` (delta-domain
        matrices when ``time_base="delta"``).
      poles: ``n + m`` poles (first-order design, tau derived) or ``n + k m``.
      order: chain order k >= 1.
      kind: ``"lowpass"`` (EID by filter, ch. 3/4/6 UDE observer) or ``"do"`` (ch. 5).
      period: sampling period [s], needed in the delta domain.
      time_base: ``"continuous"`` or ``"delta"``.
    """
    if kind not in ("lowpass", "do"):
        raise DesignError(f"kind: unknown {kind!r}; valid: lowpass, do")
    if time_base not in TIME_BASES:
        raise DesignError(f"time_base: unknown {time_base!r}; valid: {', '.join(TIME_BASES)}")
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = as_input_matrix(B)
    C = np.atleast_2d(np.asarray(C, dtype=float))
    n, m = B.shape
    p = C.shape[0]
    poles = np.sort_complex(np.asarray(poles).reshape(-1))
    BpL_of = lambda L: np.linalg.pinv(B) @ L  # noqa: E731  (m, p)
    if poles.size == n + order * m:
        H, G, _ = augmented_pair(A, B, C, order)
        K = place(H.T, G.T, poles).T
        L, K_chain = K[:n], K[n:].reshape(order, m, p)
        if kind == "do":
            if np.linalg.matrix_rank(L) < p:
                raise DesignError("poles: L is rank deficient, J_i L = K_i has no solution")
            J = K_chain @ np.linalg.pinv(L)
            chain, tau = None, None
        else:
            if m != 1:
                raise DesignError("kind: the low-pass EID design needs a single input; use kind='do'")
            chain = np.array([_chain_ratio(BpL_of(L), K_chain[i]) for i in range(order)])
            J = None
            binom = binomial_gains(order, chain[0] / order)
            tau = _tau_from_rate(chain[0] / order, period, time_base) if np.allclose(chain, binom) else None
    elif poles.size == n + m:
        # first order placed exactly, then the chain extended with the same rate:
        # K_i = C(k, i) r^(i-1) K_1, which for the low-pass EID is c_i B^+ L with the
        # binomial c_i of (4.26) and r = 1/tau (alpha in the delta domain).
        first = design_observer(A, B, C, poles, order=1, kind=kind, period=period, time_base=time_base)
        L, K1 = first.L, first.K_chain[0]
        if kind == "lowpass":
            if first.chain is None:  # the first-order low-pass design always has its chain
                raise DesignError("poles: the first-order low-pass design has no chain gain")
            rate = float(first.chain[0])
        else:
            BpL = BpL_of(L).reshape(-1)
            rate = float(BpL @ K1.reshape(-1)) / float(BpL @ BpL)
        tau = _tau_from_rate(rate, period, time_base)
        scale = binomial_gains(order, rate) / rate  # C(k, i) r^(i-1)
        K_chain = scale.reshape(-1, 1, 1) * K1[None]
        chain = binomial_gains(order, rate) if kind == "lowpass" else None
        J = K_chain @ np.linalg.pinv(L) if kind == "do" else None
    else:
        raise DesignError(
            f"poles: need n + m = {n + m} poles (first order, tau derived) or "
            f"n + k m = {n + order * m}, got {poles.size}"
        )
    M = error_matrix(A, B, C, L, K_chain)
    eig = np.sort_complex(np.linalg.eigvals(M))
    placed = eig.size == poles.size and np.allclose(eig, poles, rtol=1e-6, atol=1e-8)
    return ObserverDesign(
        L=L, K_chain=K_chain, chain=chain, J=J, tau=tau, error_matrix=M, eigenvalues=eig, poles_placed=bool(placed)
    )


# --------------------------------------------------------------------------- EID existence


def check_eid_exists(A, B, C, *, name: str = "plant") -> None:
    """Raise :class:`DesignError` unless Assumption 4.1 holds for ``(A, B, C)``
    (:func:`smc_mj.control.assumptions.eid_existence`; the first violation)."""
    from smc_mj.control.assumptions import eid_existence

    bad = eid_existence(A, B, C)
    if bad:
        raise DesignError(f"{name}: {bad[0].line()}")
