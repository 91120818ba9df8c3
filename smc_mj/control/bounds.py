"""The thesis' ultimate bounds and what they are built from: the UDE's (2.47)-(2.48) and its
limits, the surface from poles, Lyapunov bounds, the observers' sigma bounds, peak and L1 gains
of the composite observers' error systems, the model-following and EID bounds (3.67)-(4.61)."""

from __future__ import annotations

from math import log

import numpy as np

from smc_mj.control.estimators.observers import (
    as_input_matrix,
)
from smc_mj.control.memo import memo
from smc_mj.errors import DesignError, NotStable

# --------------------------------------------------------------------------- ultimate bounds


def ude_bounds(sb: float, k: float, tau: float, mu: float) -> tuple[float, float]:
    """``(|e_tilde|, |sigma|)`` ultimate bounds of (2.47)-(2.48) for ``|e'| <= mu``."""
    gap = 1.0 / tau - abs(sb) / 2.0
    if gap <= 0 or k - abs(sb) / 2 <= 0:
        raise NotStable("tau, k: (2.47)-(2.48) need 1/tau > |sb|/2 and k > |sb|/2")
    return mu / gap, abs(sb) * mu / (k * gap)


def sliding_surface(A, B, poles) -> np.ndarray:
    """The surface row ``S`` of a single-input ``(A, B)`` (``n`` states) whose sliding
    dynamics on ``S x = 0`` have the ``n - 1`` eigenvalues ``poles``: Ackermann's formula
    for sliding surfaces, ``S = e_n^T ctrb(A, B)^-1 prod_i (A - p_i I)``, scaled to ``S B =
    1``. ``S x`` is then the flat output's ``(n-1)``-th derivative combination, so the
    surface has relative degree 1 whatever the plant's outputs (the mismatched cart-pole's
    ``S = C_f (A + 4 I)^3``)."""
    import control

    A = np.asarray(A, dtype=float)
    b = np.asarray(B, dtype=float).reshape(-1, 1)
    n = A.shape[0]
    p = np.asarray(poles, dtype=complex).ravel()
    if p.size != n - 1:
        raise DesignError(f"sliding_poles: {p.size} poles given; a {n}-state sliding surface needs {n - 1}")
    if (p.real >= 0).any():
        raise DesignError("sliding_poles: every pole must have a negative real part")
    ctrb = np.asarray(control.ctrb(A, b), dtype=float)
    if np.linalg.matrix_rank(ctrb) < n:
        raise DesignError("sliding_poles: (A, B) is not controllable; no surface places the sliding dynamics")
    coeffs = np.real(np.poly(p))  # the sliding dynamics' characteristic polynomial
    poly = sum(c * np.linalg.matrix_power(A, len(coeffs) - 1 - i) for i, c in enumerate(coeffs))
    S = np.linalg.solve(ctrb.T, np.eye(n)[-1]) @ poly
    return S / float(S @ b[:, 0])


def ude_tau_limit(sb: float) -> float:
    """The largest UDE filter time constant [s] for which the Lyapunov argument of
    (2.47)-(2.48) holds: ``1/tau > s b / 2``, i.e. ``tau < 2 / |s b|`` (``inf`` for ``s b = 0``)."""
    return 2.0 / abs(sb) if sb else float("inf")


def delta_period_limit(poles, *, k: float | None = None) -> float:
    """The longest sample period [s] at which delta-domain eigenvalues ``poles`` stay in
    the stability circle of centre ``-1/T`` and radius ``1/T`` (section 6.6): ``|1 + T
    gamma| < 1``, i.e. ``T < -2 Re(gamma) / |gamma|^2`` for each; with ``k``, also the
    discrete sliding condition (6.29) ``k < 2/T``. ``0`` when a pole is not in the open
    left half-plane (no period works)."""
    g = np.asarray(poles, dtype=complex).ravel()
    if (g.real >= 0).any():
        return 0.0
    limits = list(-2.0 * g.real / np.abs(g) ** 2)
    if k is not None:
        limits.append(2.0 / k)
    return float(min(limits, default=float("inf")))


def lyapunov_bound(M, E, mu: float, *, Q=None) -> float:
    """``2 ||P E|| mu / lambda_min(Q)`` with ``P M + M^T P = -Q`` ((3.67), (4.49), (5.46), (6.71)).

    ``M`` is the composite error matrix and ``E`` the input of the k-th derivative
    of the uncertainty (bounded by ``mu``). In the delta domain (6.68)-(6.70) the
    thesis uses the same continuous-type Lyapunov equation, neglecting the
    ``T (delta w)^T P (delta w)`` term.
    """
    norm, lam = _lyapunov_parts(M, E, Q)
    return 2.0 * norm * mu / lam


@memo(maxsize=256, disk=True)  # one design's, asked for by every run of a sweep (each with its own mu)
def _lyapunov_parts(M, E, Q) -> tuple[float, float]:
    """``(||P E||, lambda_min(Q))`` of :func:`lyapunov_bound` (``Q=None``: the identity)."""
    import control

    M = np.atleast_2d(np.asarray(M, dtype=float))
    if np.max(np.linalg.eigvals(M).real) >= 0:
        raise NotStable("poles: the error matrix is not Hurwitz, no ultimate bound exists")
    Q = np.eye(M.shape[0]) if Q is None else np.asarray(Q, dtype=float)
    P = control.lyap(M.T, Q)
    lam = float(np.min(np.linalg.eigvalsh(Q)))
    return float(np.linalg.norm(P @ np.asarray(E, dtype=float), 2)), lam


def observer_sigma_bound(B, J, C, k: float, lambda1: float) -> float:
    """``|B^T J C| lambda_1 / k`` of (3.74)."""
    gain = np.linalg.norm(as_input_matrix(B).T @ np.atleast_2d(J) @ np.atleast_2d(C), 2)
    return float(gain) * lambda1 / k


def peak_gain(A, B, C=None, *, discrete: bool = False) -> float:
    """The L1 norm of the impulse response of ``x' = A x + B v, y = C x``:
    ``int_0^inf ||C e^{A t} B|| dt`` (``discrete=True``: ``sum_k ||C A^k B||`` of
    ``x_(k+1) = A x_k + B v_k``). ``C`` defaults to the identity.

    It bounds the peak-to-peak gain (``sup ||y|| <= gain sup ||v||`` from rest; ultimately,
    whatever the start) and, for one input and one output, it *is* that gain: the input
    ``v = sgn`` of the time-reversed impulse response reaches it. See :func:`l1_gains`.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = as_input_matrix(B)
    C = np.eye(A.shape[0]) if C is None else np.atleast_2d(np.asarray(C, dtype=float))
    return float(l1_gains(A, B, C, discrete=discrete, matrix_norm=True)[0, 0])


# a sweep's runs ask for the same design's gains again and again: computed once per process
# (the key is the exact bits of every argument) and handed out as copies
@memo(maxsize=256, disk=True)
def l1_gains(A, B, C, *, groups=None, discrete: bool = False, matrix_norm: bool = False) -> np.ndarray:
    """``int_0^inf ||c_i e^{A t} B_g|| dt`` for every row ``c_i`` of ``C (p, n)`` and every
    column group ``B_g`` of ``B (n, m)`` (``groups``: a list of column-index lists; default
    one group of all), as a ``(p, len(groups))`` array; ``matrix_norm``: one entry, the
    spectral norm of ``C e^{A t} B`` integrated. ``discrete``: sums of ``c_i A^k B_g``.

    One impulse response serves all entries. Sampled on a grid of ``0.01 / max|eig(A)|``
    (Simpson: relative error ~1e-10 for a smooth response; where ``c_i e^{At} B`` changes
    sign, ``|.|`` has a kink and the error there is O(dt^2), ~1e-7 relative) to where the
    slowest mode has decayed by ``e^-36``, in blocks (``Phi^K`` applied to ``K`` samples
    at once), so a stiff composite observer (poles -2 ... -600) costs a fraction of a
    second.
    """
    import scipy.linalg

    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.atleast_2d(np.asarray(B, dtype=float)).reshape(A.shape[0], -1)
    C = np.atleast_2d(np.asarray(C, dtype=float))
    groups = [list(range(B.shape[1]))] if groups is None else [list(g) for g in groups]
    eig = np.linalg.eigvals(A)
    if discrete:
        radius = float(np.max(np.abs(eig)))
        if radius >= 1.0:
            raise NotStable("not Schur (an eigenvalue on or outside the unit circle): no finite peak gain")
        Phi, dt = A, 1.0
        steps = int(np.ceil(36.0 / max(-log(radius), 1e-12))) if radius > 0 else 1
    else:
        if np.max(eig.real) >= 0:
            raise NotStable("not Hurwitz (an eigenvalue with real part >= 0): no finite peak gain")
        fast, slow = float(np.max(np.abs(eig))), float(-np.max(eig.real))
        steps = 2 * min(int(np.ceil(36.0 / slow * fast / 0.02)), 1_000_000)  # even: Simpson
        dt = 36.0 / slow / steps
        Phi = scipy.linalg.expm(A * dt)
    K = int(min(steps + 1, 2048))
    block = np.empty((K, *B.shape))
    block[0] = B
    for i in range(1, K):
        block[i] = Phi @ block[i - 1]
    jump = np.linalg.matrix_power(Phi, K)
    parts = []
    for _ in range(int(np.ceil((steps + 1) / K))):
        Y = C @ block  # (K, p, m)
        if matrix_norm:
            parts.append(np.linalg.norm(Y, ord=2, axis=(1, 2))[:, None, None])
        else:
            parts.append(np.stack([np.linalg.norm(Y[:, :, g], axis=2) for g in groups], axis=2))
        block = jump @ block
    h = np.concatenate(parts)[: steps + 1]  # (steps + 1, p, groups)
    if discrete:
        return h.sum(axis=0)
    return dt / 3.0 * (h[0] + h[-1] + 4.0 * h[1:-1:2].sum(axis=0) + 2.0 * h[2:-1:2].sum(axis=0))


def model_following_bound(A_m, B, L, *, k: float, beta: float, lambda1: float, lambda3: float) -> float:
    """Ultimate bound on ``||x - x_m||`` of the observer-controller from (3.78).

    With the law (3.54)-(3.55) and Assumption 3.3 (``A - A_m = B L``, ``b_m = B M``) the
    model-following error obeys ``x~_m' = A_m x~_m + B (L x~ + e~ - (k / beta) sigma^)``
    (``beta = b^T B``): (3.78) as printed has ``A x~_m``, but ``A x = A_m x + B L x``
    moves the plant's own ``A`` into the ``B L x~`` term, so the error dynamics are the
    model's. With ``||[x~; e~]|| <= lambda1`` (3.67)-(3.69) and ``|sigma^| <= lambda3``
    (3.74) the input is at most ``||[L, 1]|| lambda1 + (k/|beta|) lambda3``, and the bound
    is that times :func:`peak_gain` of ``(A_m, B)``."""
    L = np.atleast_2d(np.asarray(L, dtype=float)).reshape(1, -1)
    drive = float(np.linalg.norm(np.append(L, 1.0))) * lambda1 + k / abs(beta) * lambda3
    return peak_gain(A_m, B) * drive


def error_system_gains(
    M, E, n: int, *, drive=None, k: float | None = None, model=None, period: float | None = None, K=None, drive_y=None
) -> dict[str, dict[str, float]]:
    """The least ultimate bounds of a composite observer's closed-loop error system, per
    unit of each input's peak: each is :func:`peak_gain` of one output from one input
    channel, the L1 norm of its impulse response (for one input and one output the least
    bound there is). The theorems bound the same systems through ``V = w^T P w`` with
    ``Q = I`` ((3.67), (4.49), (6.71)) and then ``|row| ||w||`` ((3.74), (4.61)); both
    steps can only add, so these are at most theirs (``design.lyapunov_bound`` keeps the
    theorems' values beside them).

    Args:
      M, E: the composite error matrix ``(n_w, n_w)`` and the input of ``v = d^j e/dt^j``
        ``(n_w, 1)`` ((3.58), (4.16)); ``w = [x~; e~; e~'; ...]``, so ``e~ = w[n]``.
      n: the plant's states.
      drive: the row ``r`` ``(n_w,)`` through which ``w`` drives the surface: ``b^T J [C, 0]``
        of (3.70), ``S L [C, 0]`` of (4.61)'s ``zeta``. Gives output ``"drive"``, ``r w``.
      k: with ``drive``, ``sigma^' = -k sigma^ + r w`` (3.70): gives output ``"sigma"``.
      model: ``(A_m, B, L, g)`` of (3.78), ``x~_m' = A_m x~_m + B (L x~ + e~ - g sigma^)``
        (``L`` of Assumption 3.3, ``g = k / b^T B``): gives ``"tracking"``, the first
        state's model-following error. Needs ``k``.
      period: a delta-domain system ``delta w = M w + E v`` at ``T`` ((6.66)): the gains are
        the sums of ``x_(k+1) = (I + T F) x_k + T G v_k``; ``r`` is then the delta
        model's residual and ``"hold_y"`` the sensor's error alone (the observer is exact
        at the samples: nothing is held between them).
      K, drive_y: the observer's stacked gain ``(n_w, p)`` and the row ``(p,)`` through
        which the measurement enters the surface (``b^T J``, ``S L``): give the channel
        ``"hold_y"``.

    Channels (the theorems assume all but ``"mu"`` zero):
      ``"mu"``: ``v``, ``|v| <= mu`` (Assumption 2.3).
      ``"residual"``: ``r (n,)``. With ``e := B^+ (x' - A x - B u)`` the plant is exactly
        ``x' = A x + B (u + e) + r``, ``r = (I - B B^+)(x' - A x - B u)``; it enters ``x~'``
        and ``x~_m'`` (the matching conditions make it zero).
      ``"hold_y"``: ``delta = y(t) - y_k (p,)``, the measurement held over a period: the
        sampled observer integrates ``K (y_k - C x^)``, so ``w' = F w + E v + K delta`` and
        ``sigma^'`` (or ``r w``) gets ``- drive_y delta``.
      ``"hold_u"``: ``u_k - u(t)`` (scalar), the input held against the law evaluated
        continuously; enters ``x~_m'`` and ``x^'`` through ``B`` (so ``sigma^'`` through
        ``b^T B``; ``w`` not at all: plant and observer get the same input). Model
        following only.

    Returns ``{output: {channel: gain}}`` for the outputs ``"e_tilde"``, ``"drive"``,
    ``"sigma"``, ``"tracking"`` that apply.
    """
    M = np.atleast_2d(np.asarray(M, dtype=float))
    nw = M.shape[0]
    if nw <= n:
        raise DesignError("observer.order: a composite observer of order 0 estimates no e, no e~ bound")
    has_sigma = k is not None and drive is not None
    gain = 0.0 if k is None else float(k)
    if model is not None and not has_sigma:
        raise DesignError("model: the model-following error needs sigma^'s dynamics (drive and k)")
    size = nw + has_sigma + (0 if model is None else np.shape(model[0])[0])
    F = np.zeros((size, size))
    F[:nw, :nw] = M
    eye = np.eye(size)
    # (row, feedthrough of hold_y)
    rows: dict[str, tuple[np.ndarray, np.ndarray | None]] = {"e_tilde": (eye[n], None)}
    ins = {"mu": np.zeros((size, 1))}
    ins["mu"][:nw] = np.asarray(E, dtype=float).reshape(nw, 1)
    ins["residual"] = np.zeros((size, n))
    ins["residual"][:n] = np.eye(n)
    if drive is not None:
        r = np.append(np.asarray(drive, dtype=float).reshape(-1), np.zeros(size - nw))
        rows["drive"] = (r, None if drive_y is None else -np.asarray(drive_y, float).reshape(1, -1))
        if has_sigma:
            F[nw, :nw], F[nw, nw] = r[:nw], -gain
            rows["sigma"] = (eye[nw], None)
    if K is not None:
        K = np.atleast_2d(np.asarray(K, dtype=float))
        ins["hold_y"] = np.zeros((size, K.shape[1]))
        ins["hold_y"][:nw] = K
        if has_sigma and drive_y is not None:
            ins["hold_y"][nw] = -np.asarray(drive_y, dtype=float).reshape(-1)
    if model is not None:
        A_m, B, L, g = model
        B = np.asarray(B, dtype=float).reshape(-1)
        i = nw + 1
        F[i:, i:] = np.asarray(A_m, dtype=float)
        F[i:, :n] = np.outer(B, np.asarray(L, dtype=float).reshape(-1))
        F[i:, n] += B
        F[i:, nw] = -float(g) * B
        rows["tracking"] = (eye[i], None)
        if period is None:
            ins["residual"][i:] = np.eye(n)
            ins["hold_u"] = np.zeros((size, 1))
            ins["hold_u"][i:, 0] = B  # the plant gets B (u_k - u(t)), and so does x^, which
            ins["hold_u"][nw, 0] = gain / float(g)  # moves sigma^ = B^T x^ + z^ by b^T B
    if period is not None:
        F = np.eye(size) + period * F
        ins = {c: period * G for c, G in ins.items()}
    names, chans = list(rows), list(ins)
    Gall = np.hstack([ins[c] for c in chans])
    edges = np.cumsum([0] + [ins[c].shape[1] for c in chans])
    table = l1_gains(
        F,
        Gall,
        np.vstack([rows[r][0] for r in names]),
        groups=[range(a, b) for a, b in zip(edges[:-1], edges[1:], strict=True)],
        discrete=period is not None,
    )
    out = {}
    for i, name in enumerate(names):
        out[name] = {c: float(table[i, j]) for j, c in enumerate(chans)}
        through = rows[name][1]
        if "hold_y" in out[name] and through is not None:
            out[name]["hold_y"] += float(np.linalg.norm(through))  # y(t) - y_k reaches r w directly
    return out


def eid_sigma_bound(S, L, C, k_l: float, k_s: float, eps: float, lambda1: float) -> float:
    """``lambda_3`` of (4.61)/(5.58) (:func:`eid_layer_bound`) with ``zeta = |S L C|
    lambda_1``: the thesis' ``|C L C|`` with the surface row ``S`` (``= C`` there) and the
    measured output matrix ``C`` kept apart.
    """
    zeta = float(np.linalg.norm(np.atleast_2d(S) @ np.atleast_2d(L) @ np.atleast_2d(C), 2)) * lambda1
    return eid_layer_bound(zeta, k_l, k_s, eps)


def eid_layer_bound(zeta: float, k_l: float, k_s: float, eps: float) -> float:
    """``max((zeta - k_s)/k_l, zeta/(k_l + k_s/eps))`` of (4.61)/(5.58): the ultimate
    bound on ``|sigma|`` of ``sigma' = -k_l sigma - k_s sat(sigma/eps) + d`` for ``|d| <=
    zeta`` (outside the layer the first term, inside it the second)."""
    return max((zeta - k_s) / k_l, zeta / (k_l + k_s / eps), 0.0)
