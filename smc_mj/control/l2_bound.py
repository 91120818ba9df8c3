"""The L2 (RMS) bound of the observer-based SMC + EID loop (chapters 4-5).

With the estimated state in the surface, ``sigma_hat = S x_hat - y_d``, and the observer
``x_hat' = A x_hat + B (u + d_hat) + L (y - C x_hat)`` that the law (4.37)/(5.34) is
designed on, the law ``u = u_eq - d_hat`` gives, whatever the plant, the disturbance or
the manoeuvre (as long as the input is not clipped)::

    sigma_hat' = -k_l sigma_hat - k_s sat(sigma_hat / eps) + S L (y - y_hat)

(with a modified surface (4.35) the same holds for ``sigma*``). The sat term has the sign
of ``sigma_hat``, so ``d/dt sigma_hat^2 / 2 <= -k_l sigma_hat^2 + sigma_hat w`` with
``w = S L (y - y_hat)``, and over a window ``[t0, t1]`` of length ``T_w``::

    RMS(sigma_hat) <= sqrt(RMS(w)^2 / k_l^2 + sigma_hat(t0)^2 / (k_l T_w))

for every ``k_s >= 0`` and ``eps > 0``. The tracking error is
``S x - y_d = sigma_hat + S (x - x_hat)`` (plus the modified surface's decaying
``sigma(0) e^(-alpha t)``), so its RMS is bounded by the innovation ``y - y_hat``, the
state estimation error along ``S`` and the design's ``S L / k_l`` alone: no setting of
the plant or the manoeuvre can make the tracking error large while the observer's output
error is small. The ledger uses it for Tables 5.2-5.3 (the thesis' yaw-rate error is
5.5-73 times its output estimation error, the design allows at most ``1 + |S L| / k_l``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smc_mj.errors import ConfigError


@dataclass(frozen=True)
class L2Bound:
    """RMS values [the surface's unit] over a window and their bounds.

    ``sigma_hat``/``sigma_hat_bound``: the recorded surface on the estimated state and its
    bound; ``tracking``/``tracking_bound``: the surface on the true state ``S x - y_d``
    and its bound (the triangle inequality over the three terms above); ``gain``:
    ``S L / k_l`` ``(p,)``."""

    sigma_hat: float
    sigma_hat_bound: float
    tracking: float
    tracking_bound: float
    gain: np.ndarray


def _design(controller) -> tuple[np.ndarray, np.ndarray, float]:
    """``(S, L, k_l)`` of an observer-based sliding-mode controller (the modified surface's
    base row)."""
    observer = getattr(controller, "observer", None)
    if observer is None or not hasattr(controller, "reaching"):
        raise ConfigError("l2 bound: needs a sliding-mode controller with an observer (smc_eid)")
    return getattr(controller.surface, "base", controller.surface).s, observer.L, float(controller.reaching.k_l)


def injection_gain(controller) -> np.ndarray:
    """``S L / k_l`` ``(p,)`` of an observer-based sliding-mode controller: the innovation's
    gain into the surface, divided by the linear reaching gain."""
    S, L, k_l = _design(controller)
    return (S @ L) / k_l


def _rms(v) -> float:
    return float(np.sqrt(np.mean(np.square(v))))


def l2_bound(controller, record, *, window: tuple[float, float] | None = None) -> L2Bound:
    """The bound of the module docstring on a finished run ``record`` of ``controller``
    (its ``t, x, x_hat, y, ref, sigma, u, u_demand`` arrays), over ``window`` [s]
    (default: the whole run). Raises :class:`ConfigError` if the input was clipped in the
    window (the identity needs ``u = u_eq - d_hat``)."""
    S, L, k_l = _design(controller)
    g = (S @ L) / k_l
    t = np.asarray(record.t, dtype=float)
    lo, hi = (t[0], t[-1]) if window is None else window
    m = (t >= lo) & (t <= hi)
    if not np.any(m):
        raise ConfigError(f"l2 bound: no sample in the window [{lo:g}, {hi:g}] s")
    if not np.allclose(np.asarray(record.u)[m], np.asarray(record.u_demand)[m], rtol=0.0, atol=1e-12):
        raise ConfigError("l2 bound: the input was clipped in the window; the identity holds only unclipped")
    C = controller.observer.C
    y_tilde = np.asarray(record.y)[m] - np.asarray(record.x_hat)[m] @ C.T
    w = y_tilde @ g  # S L (y - y_hat) / k_l
    sigma = np.asarray(record.sigma).reshape(len(t), -1)[m, 0]
    duration = max(float(t[m][-1] - t[m][0]), float(controller.period))
    sigma_bound = float(np.sqrt(_rms(w) ** 2 + sigma[0] ** 2 / (k_l * duration)))
    ref = np.asarray(record.ref, dtype=float).reshape(len(t), -1)[m, 0]
    x, x_hat = np.asarray(record.x)[m], np.asarray(record.x_hat)[m]
    tracking = x @ S - ref
    decay = (x_hat @ S - ref) - sigma  # the modified surface's sigma(0) e^(-alpha t); 0 without
    estimation = (x - x_hat) @ S
    return L2Bound(
        sigma_hat=_rms(sigma),
        sigma_hat_bound=sigma_bound,
        tracking=_rms(tracking),
        tracking_bound=sigma_bound + _rms(decay) + _rms(estimation),
        gain=np.asarray(g, dtype=float),
    )


def tracking_factor(gain) -> float:
    """The most the tracking error's RMS can exceed the innovation's: ``1 + |S L| / k_l``
    (when ``S`` picks a measured output, ``S (x - x_hat)`` is one of the innovation's
    components, so ``RMS(S x - y_d) <= (1 + |S L| / k_l) RMS(|y - y_hat|)`` from rest)."""
    return 1.0 + float(np.linalg.norm(gain))
