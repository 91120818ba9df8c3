"""The equivalent input disturbance (EID) of a sampled run, from its input and output.

The EID ``d_e`` of a plant whose nominal model is ``x' = A x + B u``, ``y = C x`` is the
signal on the input channel that gives the nominal plant the output the real one had
under the same input (She et al., 2008; the thesis' (4.3) and (5.1)):

    x_e' = A x_e + B (u + d_e),    C x_e = y.

It exists for a controllable, observable ``(A, B, C)`` with no invariant zeros on the
imaginary axis (Assumption 4.1); it differs from the real disturbance whenever that acts
off ``range(B)``, and from ``B^+(x' - A x - B u)``, the projection of the real plant's
residual onto it. Inverting ``(A, B, C)`` sample by sample is unstable (a ZOH model of
relative degree three or more has sampling zeros outside the unit circle), so ``d_e`` is
found by **regularised least squares over the whole run**:

    min over x_e(0), w   sum_k ||W (y_k - C x_e,k)||^2 / s^2 + sum_k ||w_k||^2 / q,

with ``d_e`` an ``r``-fold integrated white noise (``d_e^(r) = w``, the smoothness that
Assumption 4.2 states as bounded derivatives) and ``u`` held over each period. The
minimiser is the Rauch-Tung-Striebel smoother of that model (the Kalman filter forward,
its smoother backward), which is two-sided: no lag. ``W`` scales each output to its RMS
over the run; the weight ``q / s^2`` sets the bandwidth ``omega_b`` [rad/s] where the fit
gives way to the prior: ``d_e`` content below it is reproduced (a component at ``omega``
with a relative error of about ``(omega / omega_b)^(2 (rho + r))``, ``rho`` the relative
degree), above it smoothed away. With one output per input the fit is exact up to
``omega_b``; with more outputs than inputs ``d_e`` is the least-squares EID and
:func:`replay_residual` says how far from exact it is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smc_mj.errors import ConfigError

#: ``r``: the integrations from the white prior to ``d_e`` (``d_e''`` white: a cubic spline's smoothness)
PRIOR_ORDER = 2
#: [1/omega_b] the stretch at each end of the run where the smoother has data on one side
#: only and ``d_e`` is left undefined (NaN): measured on the thesis' triple integrator
#: (1.11), the error there falls to 1e-5 of the EID's amplitude within it
EDGE = 25.0
#: the prior covariance of ``x_e(0)`` and ``d_e(0)`` in units of the steady one: wide
PRIOR_SPREAD = 1e4
#: the default bandwidth ``omega_b = BANDWIDTH_PER_PERIOD / T``: a sixth of Nyquist, where
#: the ZOH model's sampling zeros are still far (they sit near Nyquist)
BANDWIDTH_PER_PERIOD = 0.5


@dataclass(frozen=True)
class EquivalentInput:
    """An EID and the nominal plant's state under it, per sample ``(N, .)``.

    ``d_e (N, m)`` the EID, ``x_e (N, n)`` the nominal plant's state driven by ``u + d_e``,
    ``bandwidth`` [rad/s] ``omega_b``."""

    d_e: np.ndarray
    x_e: np.ndarray
    bandwidth: float


def _relative_degree(A, B, C, wb: float) -> tuple[int, float]:
    """``(rho, |C A^(rho-1) B|)``: the first Markov parameter of ``(A, B, C)`` that is not
    zero; zero is below ``1e-9`` of the largest, each compared as ``|C A^(k-1) B| / omega_b^k``
    (what the input moves the output's ``k``-th derivative in time units of ``1/omega_b``)."""
    n = A.shape[0]
    h, M = [], B
    for _ in range(n):
        h.append(float(np.linalg.norm(C @ M)))
        M = A @ M
    scaled = np.array(h) / wb ** np.arange(1, n + 1)
    if not np.any(scaled > 0):
        raise ConfigError("the nominal model (A, B, C): every Markov parameter is zero; its output does not see u")
    rho = int(np.argmax(scaled > 1e-9 * scaled.max())) + 1
    return rho, h[rho - 1]


def _output_coordinates(A, C) -> tuple[np.ndarray, np.ndarray]:
    """``(T, T^-1)``: coordinates ``xi = T x`` made of the outputs and their derivatives
    (rows ``C_i A^k``, the first ``n`` independent ones in order of ``k``): every ``xi`` is
    then on the outputs' scale, which keeps the smoother's Riccati equation conditioned
    (a plant much slower than ``omega_b`` otherwise spreads it over 20 decades)."""
    n = A.shape[0]
    rows: list[np.ndarray] = []
    unit: list[np.ndarray] = []
    row = C
    for _ in range(n):
        for r in row:
            norm = np.linalg.norm(r)
            if norm == 0:
                continue
            trial = np.vstack(unit + [r / norm])
            if np.linalg.matrix_rank(trial, tol=1e-9) == len(trial):
                rows.append(r)
                unit.append(r / norm)
        if len(rows) == n:
            break
        row = row @ A
    if len(rows) < n:
        raise ConfigError("the nominal model (A, C) is not observable: the output does not determine x_e")
    Tm, U = np.array(rows), np.array(unit)
    scale = np.linalg.norm(Tm, axis=1)
    return Tm, np.linalg.inv(U) / scale[None, :]


def equivalent_input(A, B, C, *, period: float, u, y, x0=None, bandwidth: float | None = None) -> EquivalentInput:
    """The EID of a run sampled every ``period`` [s]: ``u (N, m)`` the applied input (held
    over each period), ``y (N, p)`` the true output ``C x`` of the real plant, ``x0 (n,)`` the
    prior mean of ``x_e(0)`` (zero if ``None``; the data decide it), ``bandwidth`` [rad/s]
    ``omega_b`` (default ``BANDWIDTH_PER_PERIOD / period``)."""
    import scipy.linalg

    from smc_mj.control.sampled import discretize

    A, B, C = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C))
    n, m = B.shape
    p = C.shape[0]
    u = np.asarray(u, dtype=float).reshape(-1, m)
    y = np.asarray(y, dtype=float).reshape(-1, p)
    N = len(y)
    if N < 3 or len(u) != N:
        raise ConfigError(f"equivalent_input: u has {len(u)} and y {N} samples; both need the same, at least 3")
    wb = float(bandwidth) if bandwidth is not None else BANDWIDTH_PER_PERIOD / period
    # scaled so the Riccati equation is well conditioned: time in 1/omega_b, each output
    # by its RMS, the state in output coordinates, d_e by what its unit moves the output's
    # rho-th derivative (the Markov parameter)
    scale_y = np.sqrt(np.mean(y**2, axis=0))
    scale_y = np.where(scale_y > 0, scale_y, 1.0)
    Cs = C / scale_y[:, None]
    rho, g = _relative_degree(A, B, Cs, wb)
    Tm, Ti = _output_coordinates(A / wb, Cs)
    As, Bs, Hs = Tm @ A @ Ti / wb, Tm @ B / wb, Cs @ Ti
    scale_d = wb**rho / g  # d_e = scale_d * (the scaled d)
    r = PRIOR_ORDER
    nz = n + r * m
    F = np.zeros((nz, nz))
    F[:n, :n] = As
    F[:n, n : n + m] = Bs * scale_d
    for i in range(r - 1):
        F[n + i * m : n + (i + 1) * m, n + (i + 1) * m : n + (i + 2) * m] = np.eye(m)
    Gu = np.zeros((nz, m))
    Gu[:n] = Bs
    H = np.hstack([Hs, np.zeros((p, r * m))])
    Ts = period * wb
    Phi, Gam = discretize(F, Gu, Ts, "continuous")  # exact ZOH (kept on disk: a rerun computes none)
    # the prior: the last derivative's increments of variance q Ts per sample (q = 1: the
    # output's fit and the prior's smoothness balance at omega_b); the fit's tolerance s = 1
    Q = np.zeros((nz, nz))
    Q[n + (r - 1) * m :, n + (r - 1) * m :] = np.eye(m) * Ts
    R = np.eye(p)
    Pss = scipy.linalg.solve_discrete_are(Phi.T, H.T, Q, R)  # steady prediction covariance

    def gains(P):
        K = np.linalg.solve(H @ P @ H.T + R, H @ P).T
        return K, P - K @ H @ P

    # time-varying gains from a wide prior until they reach the steady ones
    z = np.zeros(nz)
    if x0 is not None:
        z[:n] = Tm @ np.asarray(x0, dtype=float)
    P = PRIOR_SPREAD * Pss  # a wide prior shaped as the steady one (conditioned as it is)
    Kt, Pft, Ppt = [], [], []
    for _ in range(N):
        K, Pf = gains(P)
        Kt.append(K)
        Pft.append(Pf)
        Ppt.append(P)
        P = Phi @ Pf @ Phi.T + Q
        P = (P + P.T) / 2
        if np.allclose(P, Pss, rtol=1e-10, atol=1e-12 * np.abs(Pss).max()):
            break
    Kss, Pfss = gains(Pss)
    zf = np.empty((N, nz))
    zp = np.empty((N, nz))
    v = u @ Gam.T
    ys = y / scale_y
    nt = len(Kt)
    for k in range(N):
        zp[k] = z
        K = Kt[k] if k < nt else Kss
        z = z + K @ (ys[k] - H @ z)
        zf[k] = z
        z = Phi @ z + v[k]
    # backward: z_s,k = z_f,k + G_k (z_s,k+1 - z_p,k+1), G_k = P_f,k Phi^T P_p,k+1^-1
    Gss = np.linalg.solve(Pss, Phi @ Pfss).T
    zs = np.empty((N, nz))
    zs[-1] = zf[-1]
    for k in range(N - 2, -1, -1):
        Gk = np.linalg.solve(Ppt[k + 1], Phi @ Pft[k]).T if k + 1 < nt else Gss
        zs[k] = zf[k] + Gk @ (zs[k + 1] - zp[k + 1])
    edge = int(np.ceil(EDGE / Ts))
    zs[: min(edge, N)] = zs[max(N - edge, 0) :] = np.nan
    return EquivalentInput(
        d_e=zs[:, n : n + m] * scale_d,
        x_e=zs[:, :n] @ Ti.T,
        bandwidth=wb,
    )


def replay_residual(A, B, C, *, period: float, u, y, d_e, x_e, mask=None) -> float:
    """How far the nominal plant driven by ``u + d_e`` is from the run's output: the
    largest over the outputs of ``rms(C x_replay - y) / rms(y)`` over ``mask``'s samples
    (``d_e (N, m)``, ``x_e (N, n)``: an :class:`EquivalentInput`'s, NaN where undefined).

    ``x_replay`` is the exact solution of ``(A, B, C)`` with ``u`` held and ``d_e`` linear
    between samples (what ``scipy.signal.lsim`` gives with ``interp=False`` and ``True``:
    the ZOH of ``x' = A x + B (u + d) , d' = s, s' = 0``, with ``s`` the sample's slope of
    ``d_e``, by :func:`~smc_mj.control.sampled.discretize`, kept on disk), restarted from
    ``x_e`` at the start of each stretch of ``1 / max Re eig(A)`` [s] (the whole run for a
    stable model), so an unstable model's growth cannot amplify the comparison by more than
    ``e``; a model or input error shows in every stretch."""
    from smc_mj.control.sampled import discretize

    A, B, C = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C))
    d_e, x_e = np.asarray(d_e, dtype=float), np.asarray(x_e, dtype=float)
    u = np.asarray(u, dtype=float).reshape(len(y), -1)
    y = np.asarray(y, dtype=float).reshape(len(u), -1)
    N = len(y)
    n, m = B.shape
    defined = np.isfinite(d_e).all(axis=1)
    mask = defined & (np.ones(N, bool) if mask is None else np.asarray(mask, bool))
    if not mask.any():
        return float("nan")
    lo, hi = int(np.argmax(defined)), N - int(np.argmax(defined[::-1]))
    growth = float(np.max(np.linalg.eigvals(A).real))
    span = N if growth <= 0 else max(int(1.0 / (growth * period)), 2)
    # [x; d; s]' = [[A, B, 0], [0, 0, I], [0, 0, 0]] [x; d; s] + [B; 0; 0] u
    F = np.zeros((n + 2 * m, n + 2 * m))
    F[:n, :n], F[:n, n : n + m], F[n : n + m, n + m :] = A, B, np.eye(m)
    G = np.vstack([B, np.zeros((2 * m, m))])
    Phi, Gam = discretize(F, G, period, "continuous")
    Pxx, Pxd, Pxs, Gx = Phi[:n, :n], Phi[:n, n : n + m], Phi[:n, n + m :], Gam[:n]
    out = np.full_like(y, np.nan)
    for s in range(lo, hi - 1, span):
        e = min(s + span + 1, hi)
        x = x_e[s].copy()
        for k in range(s, e):
            out[k] = C @ x
            if k + 1 < e:
                x = Pxx @ x + Pxd @ d_e[k] + Pxs @ ((d_e[k + 1] - d_e[k]) / period) + Gx @ u[k]
    mask &= np.isfinite(out).all(axis=1)
    err = np.sqrt(np.mean((out[mask] - y[mask]) ** 2, axis=0))
    ref = np.sqrt(np.mean(y[mask] ** 2, axis=0))
    return float(np.max(err / np.where(ref > 0, ref, 1.0)))
