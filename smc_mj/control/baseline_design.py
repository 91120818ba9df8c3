"""Design helpers of the baseline controllers (python-control and scipy; nothing hand-written).

* Super-twisting (Levant's algorithm) on a sliding variable with ``sigma' = w + d(t)``,
  ``w = -k1 |sigma|^(1/2) sgn(sigma) + v``, ``v' = -k2 sgn(sigma)``, ``|d'| <= L``:
  :func:`super_twisting_condition` checks Levant's sufficient condition ``k2 > L``,
  ``k1^2 >= 4 L (k2 + L) / (k2 - L)`` (Levant 1998, "Robust exact differentiation via
  sliding mode technique"; Davila, Fridman and Levant 2005), :func:`super_twisting_gains`
  picks gains that meet it, and :func:`super_twisting_time_bound` gives an upper bound on
  the convergence time from Moreno and Osorio's quadratic Lyapunov function (2012,
  "Strict Lyapunov functions for the super-twisting algorithm"): with
  ``zeta = [|sigma|^(1/2) sgn(sigma), v + d]``, ``zeta' = (A zeta + B rho) / |zeta_1|``,
  ``A = [[-k1/2, 1/2], [-k2, 0]]``, ``B = [0, 1]^T``, ``|rho| <= L |zeta_1|``; a ``P > 0``
  with ``(A + eps/2 I)^T P + P (A + eps/2 I) + P B B^T P + L^2 C^T C = 0`` (``C = [1, 0]``;
  the S-procedure on ``rho``; solved by ``scipy.linalg.solve_continuous_are`` with ``R =
  -1``) gives ``V' <= -eps sqrt(lambda_min(P)) V^(1/2)`` for ``V = zeta^T P zeta``, so
  ``zeta`` reaches 0 before ``2 sqrt(V(0)) / (eps sqrt(lambda_min(P)))``; the bound is
  minimised over ``eps`` (``scipy.optimize.minimize_scalar``).
* Linear ADRC: :func:`eso_gains` places every eigenvalue of the extended-state observer's
  error dynamics at ``-omega_o`` (bandwidth parameterisation, Gao 2003) on the augmented
  pair of the nominal model with one disturbance state in the input channel;
  :func:`bandwidth_gain` places the state feedback's at ``-omega_c`` (``control.acker``).
* LQR with integral action on a regulated output ``z = c x``: :func:`lqr_integral`
  (``control.lqr`` on ``[[A, 0], [c, 0]]``), and :func:`lqr_bandwidth_weights`, the
  weights on the output and its integral that put the slowest closed-loop pole at
  ``-omega_c`` (``scipy.optimize.brentq``), the rule the shipped LQR baselines are tuned by.
"""

from __future__ import annotations

import numpy as np

from smc_mj.control.design import design_observer, place
from smc_mj.control.estimators.observers import as_input_matrix
from smc_mj.control.memo import memo
from smc_mj.errors import DesignError

# ----------------------------------------------------------------------------- super-twisting


def super_twisting_condition(k1: float, k2: float, L: float) -> str | None:
    """``None`` when ``(k1, k2)`` meet Levant's sufficient condition for a perturbation
    with ``|d'| <= L``, else the reason (one line naming the gain to raise)."""
    if L < 0:
        raise DesignError(f"lipschitz: {L:g} < 0; the bound on |d'| is not negative")
    if k2 <= L:
        return f"k2 = {k2:g} must exceed the bound L = {L:g} on |d'|"
    need = (4.0 * L * (k2 + L) / (k2 - L)) ** 0.5
    if k1 < need:
        return f"k1 = {k1:g} is below sqrt(4 L (k2 + L) / (k2 - L)) = {need:.6g} for k2 = {k2:g}, L = {L:g}"
    return None


def super_twisting_gains(L: float, *, ratio: float = 2.0) -> tuple[float, float]:
    """Gains ``(k1, k2)`` that meet the condition with ``k2 = ratio L`` (``ratio > 1``)
    and ``k1`` at the condition's edge: ``k1 = sqrt(4 L (k2 + L) / (k2 - L))``."""
    if not L > 0:
        raise DesignError(f"lipschitz: {L:g}; the bound on |d'| must be positive to design the gains")
    if not ratio > 1:
        raise DesignError(f"ratio: {ratio:g}; k2 = ratio L needs ratio > 1")
    k2 = ratio * L
    return float((4.0 * L * (k2 + L) / (k2 - L)) ** 0.5), float(k2)


def _sta_lyapunov(k1: float, k2: float, L: float, eps: float) -> np.ndarray | None:
    """``P > 0`` of the Riccati equation of the module docstring, or ``None`` when it has
    no positive definite stabilising solution at this ``eps``."""
    import scipy.linalg

    A = np.array([[-k1 / 2.0, 0.5], [-k2, 0.0]]) + 0.5 * eps * np.eye(2)
    B, C = np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]])
    Q = L * L * C.T @ C
    try:
        P = scipy.linalg.solve_continuous_are(A, B, Q, -np.eye(1))
    except (ValueError, np.linalg.LinAlgError):
        return None
    P = 0.5 * (P + P.T)
    res = A.T @ P + P @ A + P @ B @ B.T @ P + Q
    if not np.all(np.isfinite(P)) or np.abs(res).max() > 1e-8 * max(1.0, np.abs(P).max() ** 2):
        return None
    if np.linalg.eigvalsh(P)[0] <= 0:
        return None
    return P


def super_twisting_time_bound(k1: float, k2: float, L: float, sigma0: float, z0: float) -> float:
    """An upper bound [s] on the time the super-twisting loop takes to reach ``sigma = 0``
    (and ``v = -d``) from ``sigma(0) = sigma0``, ``z(0) = v(0) + d(0) = z0`` when ``|d'| <=
    L`` (module docstring). ``inf`` where no ``eps`` gives a certificate."""
    import scipy.optimize

    zeta = np.array([np.sign(sigma0) * abs(sigma0) ** 0.5, z0])

    def bound(eps: float) -> float:
        P = _sta_lyapunov(k1, k2, L, eps)
        if P is None:
            return float("inf")
        return float(2.0 * np.sqrt(zeta @ P @ zeta) / (eps * np.sqrt(np.linalg.eigvalsh(P)[0])))

    # the certificate exists on an interval (0, eps_max): bracket its end, then minimise
    hi = max(k1, 1.0)
    at_hi = bound(hi)
    while hi > 1e-9 and not np.isfinite(at_hi):
        hi *= 0.5
        at_hi = bound(hi)
    if not np.isfinite(at_hi):
        return float("inf")
    res = scipy.optimize.minimize_scalar(
        lambda e: min(bound(e), 1e300), bounds=(1e-6 * hi, 2.0 * hi), method="bounded"
    )  # an eps without a certificate is inf: capped so the search stays finite
    return float(min(res.fun, at_hi))


# ----------------------------------------------------------------------------- ADRC


@memo(maxsize=256, disk=True)
def eso_gains(A, B, C, omega_o: float) -> tuple[np.ndarray, np.ndarray]:
    """Gains ``(L (n, 1), K (1, 1, 1))`` of the linear extended-state observer of
    ``x' = A x + B (u + d)``, ``y = C x`` (one output) with ``d`` as an extra state
    (``d' = 0``): every eigenvalue of its error matrix at ``-omega_o``. This is the
    first-order composite observer of :func:`smc_mj.control.design.design_observer` (a DO, whose
    chain gain ``K_1 = J_1 L`` is the ESO's) with its ``n + 1`` poles at ``-omega_o``."""
    B = as_input_matrix(B)
    C = np.atleast_2d(np.asarray(C, dtype=float))
    if C.shape[0] != 1 or B.shape[1] != 1:
        raise DesignError("output: the bandwidth-parameterised ESO takes one output and one input")
    if not omega_o > 0:
        raise DesignError(f"omega_o: {omega_o:g}; the observer bandwidth must be positive")
    n = B.shape[0]
    d = design_observer(A, B, C, [-float(omega_o)] * (n + 1), order=1, kind="do")
    return d.L, d.K_chain


@memo(maxsize=256, disk=True)
def bandwidth_gain(A, B, omega_c: float) -> np.ndarray:
    """State feedback ``K (1, n)`` with every eigenvalue of ``A - B K`` at ``-omega_c``."""
    if not omega_c > 0:
        raise DesignError(f"omega_c: {omega_c:g}; the controller bandwidth must be positive")
    A = np.atleast_2d(np.asarray(A, dtype=float))
    return place(A, as_input_matrix(B), [-float(omega_c)] * A.shape[0])


# ----------------------------------------------------------------------------- LQR


def integral_pair(A, B, c) -> tuple[np.ndarray, np.ndarray]:
    """``([[A, 0], [c, 0]], [B; 0])``: the plant with the integral of ``z = c x`` appended."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = as_input_matrix(B)
    c = np.asarray(c, dtype=float).reshape(1, -1)
    n = A.shape[0]
    if c.shape[1] != n:
        raise DesignError(f"output: {c.shape[1]} values for the {n} states")
    Aa = np.block([[A, np.zeros((n, 1))], [c, np.zeros((1, 1))]])
    return Aa, np.vstack([B, np.zeros((1, B.shape[1]))])


@memo(maxsize=256, disk=True)
def lqr_integral(A, B, c, Q, R) -> np.ndarray:
    """``K = [K_x, K_i]`` ``(1, n + 1)`` minimising ``int x_a^T Q x_a + R u^2`` on the
    integral pair (:func:`integral_pair`); ``Q`` ``(n+1, n+1)`` or its diagonal."""
    import control

    Aa, Ba = integral_pair(A, B, c)
    Q = np.asarray(Q, dtype=float)
    Q = np.diag(Q) if Q.ndim == 1 else Q
    if Q.shape != Aa.shape:
        raise DesignError(f"q: {Q.shape} weights for the {Aa.shape[0]} states and the integral")
    if np.linalg.matrix_rank(np.asarray(control.ctrb(Aa, Ba))) < Aa.shape[0]:
        raise DesignError("output: the plant with the output's integral is not controllable (a zero at s = 0)")
    try:
        K, _, _ = control.lqr(Aa, Ba, Q, np.atleast_2d(float(R)))
    except Exception as exc:  # python-control raises its own types for a failed Riccati solve
        raise DesignError(f"q, r: the Riccati equation has no stabilising solution ({exc})") from None
    return np.asarray(K, dtype=float)


def lqr_output_weights(A, c, weight: float, *, integral_rate: float) -> np.ndarray:
    """The rule's ``Q``: ``weight (z^2 + integral_rate^2 q^2)`` on the output ``z = c x`` and
    its integral ``q`` and nothing on the other states (``Q`` is positive semidefinite; the
    pair is detectable when ``z`` observes the plant). As the weight grows the slowest pole
    tends to ``-integral_rate`` (the stable zero of the spectral factor ``integral_rate^2 -
    s^2``), so it must exceed the bandwidth sought."""
    n = np.atleast_2d(A).shape[0]
    ca = np.append(np.asarray(c, dtype=float).reshape(-1), 0.0)
    ia = np.append(np.zeros(n), 1.0)
    return weight * (np.outer(ca, ca) + integral_rate**2 * np.outer(ia, ia))


INTEGRAL_RATIO = 2.0  # the rule's integral_rate is this many bandwidths


@memo(maxsize=256, disk=True)
def lqr_bandwidth_weights(A, B, c, omega_c: float, *, R: float = 1.0) -> np.ndarray:
    """The ``Q`` of :func:`lqr_output_weights` (``integral_rate = INTEGRAL_RATIO omega_c``)
    whose LQR puts the slowest closed-loop pole at ``-omega_c`` (matched bandwidth); a
    DesignError when no weight in ``[1e-9, 1e15]`` reaches it."""
    import scipy.optimize

    Aa, Ba = integral_pair(A, B, c)
    rate = INTEGRAL_RATIO * float(omega_c)

    def slowest(log_w: float) -> float:
        K = lqr_integral(A, B, c, lqr_output_weights(A, c, 10.0**log_w, integral_rate=rate), R)
        return float(-np.max(np.linalg.eigvals(Aa - Ba @ K).real))

    lo, hi = -9.0, 15.0
    f_lo, f_hi = slowest(lo) - omega_c, slowest(hi) - omega_c
    if f_lo * f_hi > 0:
        raise DesignError(
            f"omega_c: {omega_c:g} rad/s is not reachable by an output weight (slowest pole "
            f"{slowest(lo):.4g} to {slowest(hi):.4g} rad/s); choose a bandwidth in that range"
        )
    w = 10.0 ** scipy.optimize.brentq(lambda w: slowest(w) - omega_c, lo, hi, xtol=1e-12)
    return lqr_output_weights(A, c, w, integral_rate=rate)
