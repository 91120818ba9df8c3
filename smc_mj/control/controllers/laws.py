"""The thesis' control laws, each built from :class:`SlidingModeController`.

=========================================  =======================================
factory                                    thesis
=========================================  =======================================
:func:`boundary_layer_smc`                 (2.13)-(2.14), (2.37)-(2.40)
:func:`model_following_ude`                (3.9)-(3.21), (3.29), (3.41)
:func:`observer_model_following`           (3.45)-(3.55)
:func:`smc_with_eid`                       (4.39) with a low-pass EID, (5.36) with a DO
:func:`delta_model_following`              (6.20)-(6.25), (6.35), (6.52); (6.55), (6.64)
=========================================  =======================================
"""

from __future__ import annotations

import numpy as np

from smc_mj.control.controllers.smc import SlidingModeController
from smc_mj.control.controllers.switching import BoundaryLayer, ReachingLaw
from smc_mj.control.estimators.observers import AugmentedObserver
from smc_mj.control.estimators.ude import UDEParams
from smc_mj.control.surfaces import (
    LinearSurface,
    ModelFollowingSurface,
    ModifiedSurface,
    OutputTrackingSurface,
)
from smc_mj.errors import ConfigError


def boundary_layer_smc(
    s,
    A,
    b,
    *,
    k: float,
    rho: float,
    eps: float,
    period: float,
    inner: str = "ude",
    ude: UDEParams | None = None,
    alpha: float | None = None,
    batch: int = 1,
) -> SlidingModeController:
    """Chapter 2: ``-rho sgn`` outside ``|sigma s b| <= eps``, ``sat`` or UDE inside.

    ``inner`` is ``"sat"`` (corrected (2.14)) or ``"ude"`` ((2.38) for
    ``ude.order = 1``, (2.40) for 2, any order k). ``alpha`` switches to the
    modified surface (2.26); the layer is then tested on the surface in use
    (``sigma*``), so a run starting with ``sigma*(0) = 0`` starts inside the layer.
    With ``inner="sat"`` a UDE may still be given: it then only reports ``e_hat``.
    """
    surface: LinearSurface | ModifiedSurface = LinearSurface(s, A, b)
    if alpha is not None:
        surface = ModifiedSurface(surface, alpha)
    if inner == "ude" and ude is None:
        raise ConfigError("ude: inner='ude' needs UDE parameters")
    layer = BoundaryLayer(rho=rho, eps=eps, inner="sat" if inner == "sat" else "estimate")
    return SlidingModeController(surface, ReachingLaw(k), period=period, ude=ude, boundary=layer, batch=batch)


def model_following_ude(
    b,
    A_m,
    b_m,
    *,
    f=None,
    g=None,
    A=None,
    B=None,
    k: float,
    ude: UDEParams,
    period: float,
    batch: int = 1,
) -> SlidingModeController:
    """Chapter 3: model following of ``x' = f + g (u + e)`` with a k-th order UDE
    (``f, g`` the nonlinear nominal, or ``A, B`` a linear one: ``f = A x``, ``g = B``).

    ``u_eq = -L + M u_m - (b^T g)^-1 k sigma`` (3.19) where ``L, M`` of Assumption 3.3
    are taken along ``b``: ``L = (b^T g)^-1 b^T (f - A_m x)``, ``M = (b^T g)^-1 b^T b_m``.
    The reference passed to ``update`` is ``u_m``.
    """
    surface = ModelFollowingSurface(b, A_m, b_m, f=f, g=g, A=A, B=B, period=period)
    return SlidingModeController(surface, ReachingLaw(k), period=period, ude=ude, batch=batch)


def observer_model_following(
    observer: AugmentedObserver, A_m, b_m, *, k: float, period: float, batch: int = 1
) -> SlidingModeController:
    """Chapter 3 observer-controller (3.52)-(3.55) (or chapter 6's (6.55) in delta form):
    the model-following law on ``x_hat`` with ``e_hat`` from the observer."""
    B = observer.B[:, 0]
    surface = ModelFollowingSurface(B, A_m, b_m, A=observer.A, B=B, period=period)
    return SlidingModeController(surface, ReachingLaw(k), period=period, observer=observer, batch=batch)


def smc_with_eid(
    observer: AugmentedObserver,
    S=None,
    *,
    k_l: float,
    k_s: float,
    eps: float,
    alpha: float | None,
    period: float,
    batch: int = 1,
) -> SlidingModeController:
    """Chapters 4-5: ``u = u_eq - d_hat`` with the output-tracking surface on ``x_hat``.

    ``u_eq = -(S B)^-1 {S A x_hat + alpha sigma(0) e^(-alpha t) - y_d' + k_l sigma* +
    k_s sat(sigma*)}`` ((4.37), (5.34)). ``S`` defaults to ``C`` (needs ``C B != 0``);
    for an output of higher relative degree pass a surface row with ``S B != 0``.
    The reference is ``[y_d, y_d']``.
    """
    S = observer.C[0] if S is None else np.asarray(S, dtype=float)
    surface: OutputTrackingSurface | ModifiedSurface = OutputTrackingSurface(S, observer.A, observer.B[:, 0])
    if alpha is not None:
        surface = ModifiedSurface(surface, alpha)
    return SlidingModeController(surface, ReachingLaw(k_l, k_s, eps), period=period, observer=observer, batch=batch)


def delta_model_following(
    A,
    B,
    A_m,
    b_m,
    *,
    k: float,
    period: float,
    ude: UDEParams | None = None,
    observer: AugmentedObserver | None = None,
    batch: int = 1,
) -> SlidingModeController:
    """Chapter 6: discrete model following in the delta domain (6.20)-(6.25).

    ``A, B, A_m, b_m`` are delta-domain matrices (:func:`smc_mj.control.delta.delta_model`).
    With ``ude`` it is the state-feedback law with the k-th order delta-UDE ((6.35)
    for k = 1, (6.52) for k = 2); with a delta-domain ``observer`` it is the
    observer-controller (6.55), (6.64). The discrete sliding condition (6.29)
    needs ``k < 2/T``.
    """
    if k >= 2.0 / period:
        raise ConfigError(f"k: the discrete sliding condition (6.29) needs k < 2/T = {2 / period:g}")
    if observer is not None:
        return observer_model_following(observer, A_m, b_m, k=k, period=period, batch=batch)
    surface = ModelFollowingSurface(B, A_m, b_m, A=A, B=B, period=period)
    return SlidingModeController(surface, ReachingLaw(k), period=period, ude=ude, time_base="delta", batch=batch)
