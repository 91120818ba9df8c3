"""The thesis' assumptions that have a checkable form, evaluated on a design.

Each check returns the :class:`Violation` s it finds (an empty list: the assumption
holds); :func:`smc_mj.scenario.build` runs the ones that apply to a scenario and refuses
to build on a violation unless the scenario says ``assumptions = "warn"`` (then the
violations travel into ``metrics.json`` and the report).

* :func:`matching` - Assumptions 2.1 and 3.1: every disturbance enters through the
  input's range (the directions come from the plant; a mismatched one violates them).
* :func:`switching_gain` - Assumption 2.2, ``|e(x, t)| <= rho``: at ``x = 0`` the
  parameter part of ``e`` vanishes and ``e`` is the matched disturbance alone, so
  ``rho`` must be at least that disturbance's peak (a necessary condition).
* :func:`model_matching` - Assumptions 3.3 and 6.3, ``A - A_m = B L`` and
  ``b_m = B M``: both in the range of ``B`` (for the nonlinear nominal of (3.5),
  ``f(x) - A_m x`` and ``b_m`` in the range of ``g(x)`` at sample states).
* :func:`eid_existence` - Assumptions 4.1 and 6.4: ``(A, B)`` controllable, ``(A, C)``
  observable, ``(A, C, B)`` without invariant zeros.

numpy and python-control only (control maths).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smc_mj.control.estimators.observers import as_input_matrix
from smc_mj.control.memo import memo

#: relative residual above which a vector is outside a range: rounding of the MJCF-
#: derived matrices (~1e-12) and the O(T^2) by which the delta-domain models of a matched
#: continuous pair miss (6.3) (5.6e-5 for the ECP 220 at T = 20 ms) pass; a real
#: mismatch is O(1)
RANGE_RTOL = 1e-3


@dataclass(frozen=True)
class Violation:
    """One assumption that does not hold: its number in the thesis, the numbers that
    show it, and the fix."""

    assumption: str
    what: str
    fix: str

    def line(self) -> str:
        return f"Assumption {self.assumption} does not hold: {self.what}; {self.fix}"

    def as_dict(self) -> dict:
        return {"assumption": self.assumption, "what": self.what, "fix": self.fix}


def range_residual(B, v) -> float:
    """Relative residual of ``v`` off the range of ``B`` (0: inside; 1: orthogonal to it)."""
    B = np.atleast_2d(np.asarray(B, dtype=float))
    B = B.reshape(B.shape[0], -1) if B.shape[0] > 1 else B.T
    v = np.asarray(v, dtype=float).reshape(B.shape[0], -1)
    coef = np.linalg.lstsq(B, v, rcond=None)[0]
    scale = max(float(np.linalg.norm(v)), 1e-300)
    return float(np.linalg.norm(v - B @ coef)) / scale


def matching(labels: dict[str, str], *, assumption: str) -> list[Violation]:
    """Assumption 2.1 / 3.1 from the disturbances' classification (``{label:
    "matched" | "mismatched"}``, :func:`smc_mj.scenario.classify_disturbances`)."""
    bad = sorted(k for k, v in labels.items() if v == "mismatched")
    if not bad:
        return []
    many = len(bad) > 1
    return [
        Violation(
            assumption,
            f"disturbance{'s' if many else ''} {', '.join(bad)} "
            f"enter{'' if many else 's'} outside the input's range (mismatched)",
            'move them to the actuated joint or use a controller for mismatched uncertainty (type = "smc_eid")',
        )
    ]


def switching_gain(rho: float, peak: float, *, assumption: str = "2.2") -> list[Violation]:
    """Assumption 2.2's necessary condition ``rho >= max_t |e(0, t)|`` (``peak``: the
    matched disturbance's peak in the input's unit)."""
    if not np.isfinite(peak) or rho >= peak:
        return []
    return [
        Violation(
            assumption,
            f"rho = {rho:.6g} is below the matched disturbance's peak "
            f"|e(0, t)| = {peak:.6g} (in the input's unit), so |e| <= rho fails at x = 0",
            f"set controller.rho >= {peak:.6g}",
        )
    ]


def model_matching(B, A_diff, b_m, *, assumption: str, B_name: str = "B") -> list[Violation]:
    """Assumption 3.3 / 6.3: the columns of ``A_diff = A - A_m`` and ``b_m`` in the range
    of ``B`` (each ``(n, .)``)."""
    out = []
    r_a = range_residual(B, A_diff)
    if r_a > RANGE_RTOL:
        out.append(
            Violation(
                assumption,
                f"A - A_m is not {B_name} L for any L (relative residual {r_a:.3g})",
                "choose A_m with the plant's rows wherever the input "
                "does not act (A_m differs from A only in the actuated rows)",
            )
        )
    r_b = range_residual(B, b_m)
    if r_b > RANGE_RTOL:
        out.append(
            Violation(
                assumption,
                f"b_m is not {B_name} M for any M (relative residual {r_b:.3g})",
                "choose b_m parallel to the input's column",
            )
        )
    return out


def model_matching_nonlinear(f, g, A_m, b_m, points, *, assumption: str = "3.3") -> list[Violation]:
    """Assumption 3.3 for the nonlinear nominal ``x' = f(x) + g(x) u`` of (3.5), at the
    sample states ``points (N, n)`` (``f``, ``g`` take ``(N, n)`` batches)."""
    X = np.atleast_2d(np.asarray(points, dtype=float))
    F, G = np.asarray(f(X), dtype=float), np.asarray(g(X), dtype=float)
    A_m = np.asarray(A_m, dtype=float)
    worst, at = (0.0, 0.0), X[0]
    for x, fx, gx in zip(X, F, G, strict=True):
        r = (range_residual(gx, fx - A_m @ x), range_residual(gx, b_m))
        if max(r) > max(worst):
            worst, at = r, x
    out = []
    if worst[0] > RANGE_RTOL:
        out.append(
            Violation(
                assumption,
                f"f(x) - A_m x is not g(x) L at x = "
                f"{np.array2string(at, precision=4)} (relative residual "
                f"{worst[0]:.3g})",
                "choose A_m with the plant's rows wherever the input does not act",
            )
        )
    if worst[1] > RANGE_RTOL:
        out.append(
            Violation(
                assumption,
                f"b_m is not g(x) M at x = {np.array2string(at, precision=4)} (relative residual {worst[1]:.3g})",
                "choose b_m parallel to g(x)",
            )
        )
    return out


@memo(maxsize=256, disk=True)
def eid_existence(A, B, C, *, assumption: str = "4.1") -> list[Violation]:
    """Assumption 4.1 / 6.4 for ``(A, B, C)``: its three conditions, each violated one
    with the numbers."""
    import control

    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = as_input_matrix(B)
    C = np.atleast_2d(np.asarray(C, dtype=float))
    n = A.shape[0]
    out = []
    rc = int(np.linalg.matrix_rank(control.ctrb(A, B)))
    if rc < n:
        out.append(
            Violation(
                f"{assumption}.1",
                f"(A, B) is not controllable (controllability matrix rank {rc} of {n}), so no EID exists",
                "actuate the uncontrollable mode or leave it out of the model",
            )
        )
    ro = int(np.linalg.matrix_rank(control.obsv(A, C)))
    if ro < n:
        out.append(
            Violation(
                f"{assumption}.2",
                f"(A, C) is not observable (observability matrix rank {ro} of {n}), so no EID exists",
                "measure another output (controller.observer.C and sensors)",
            )
        )
    z = invariant_zeros(A, B, C)
    if z.size:
        zs = ", ".join(f"{v.real:.4g}{v.imag:+.4g}j" if abs(v.imag) > 1e-12 else f"{v.real:.4g}" for v in z)
        out.append(
            Violation(
                f"{assumption}.3",
                f"(A, C, B) has invariant zeros at {zs}, so no EID exists",
                "measure another output (controller.observer.C and sensors)",
            )
        )
    return out


# --------------------------------------------------------------------------- invariant zeros


def invariant_zeros(A, B, C, D=None, *, tol: float = 1e-8) -> np.ndarray:
    """Invariant zeros of ``(A, B, C, D)``: the finite ``lambda`` where the Rosenbrock
    matrix ``[[lambda I - A, -B], [C, D]]`` loses rank.

    Square systems: finite generalised eigenvalues of the pencil (``scipy.linalg.eig``).
    Non-square: candidates from a random square projection, kept only where the
    full Rosenbrock matrix is rank deficient.
    """
    import scipy.linalg

    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = as_input_matrix(B)
    C = np.atleast_2d(np.asarray(C, dtype=float))
    n, m = B.shape
    p = C.shape[0]
    D = np.zeros((p, m)) if D is None else np.atleast_2d(np.asarray(D, dtype=float))

    def pencil_zeros(Bs, Cs, Ds):
        M = np.block([[A, Bs], [Cs, Ds]])
        N = np.zeros_like(M)
        N[:n, :n] = np.eye(n)
        w = scipy.linalg.eigvals(M, N)
        return w[np.isfinite(w) & (np.abs(w) < 1e12)]

    if p == m:
        return np.sort_complex(pencil_zeros(B, C, D))
    rng = np.random.default_rng(0)
    if p > m:
        W = rng.standard_normal((m, p))
        cand = pencil_zeros(B, W @ C, W @ D)
    else:
        V = rng.standard_normal((m, p))
        cand = pencil_zeros(B @ V, C, D @ V)
    rank_full = min(n + p, n + m)
    keep = []
    for lam in cand:
        R = np.block([[lam * np.eye(n) - A, -B], [C, D]])
        s = np.linalg.svd(R, compute_uv=False)
        if np.sum(s > tol * max(s[0], 1.0)) < rank_full:
            keep.append(lam)
    return np.sort_complex(np.array(keep, dtype=complex))
