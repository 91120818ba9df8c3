"""One composable sliding-mode controller.

At each control sample, with ``(sigma, phi, beta)`` from the surface (see
:mod:`smc_mj.control.surfaces`) evaluated on the measured state or on the observer's
estimate:

    u_eq = -(phi + reaching(sigma)) / beta            (2.10), (2.30), (3.19), (4.37), (6.25)
    u_n  = -e_hat                                     (2.20), (3.21), (4.31), (5.28), (6.44)
           or the boundary-layer law                  (2.14), (2.38), (2.40)
    u    = u_eq + u_n

``e_hat`` comes from a UDE on sigma (state feedback, chapters 2, 3, 6), from an
augmented observer (the observer-controllers of chapters 3 and 6, the EID of
chapter 4, the DO of chapter 5), or is zero (plain SMC). After ``u`` is
computed every internal state (UDE, observer, the surface's ``z``) is advanced
one period with the *applied* ``u`` held, so the estimator runs in every mode.
With actuator ``limits`` (:mod:`smc_mj.control.controllers.saturation`) the applied ``u``
is the demand clipped to the range, and the estimators see that, not the demand.

The controller is single-input; all arrays carry a leading batch dimension.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smc_mj.control.controllers.saturation import InputLimits
from smc_mj.control.controllers.switching import BoundaryLayer, ReachingLaw
from smc_mj.control.estimators.observers import AugmentedObserver
from smc_mj.control.estimators.ude import UDE, UDEParams
from smc_mj.errors import ConfigError


@dataclass
class ControlTelemetry:
    """What the controller computed at the last sample (arrays of shape ``(batch,)``).

    ``x_hat`` is the state the surface was evaluated on ``(batch, n)``.
    """

    sigma: np.ndarray
    e_hat: np.ndarray
    u_eq: np.ndarray
    u_n: np.ndarray
    u: np.ndarray
    inside: np.ndarray
    x_hat: np.ndarray
    u_demand: np.ndarray


class SlidingModeController:
    """Sliding-mode control with optional UDE, observer and boundary layer.

    Args:
      surface: a surface of :mod:`smc_mj.control.surfaces`.
      reaching: :class:`ReachingLaw`.
      period: control period ``T`` [s].
      ude: UDE parameters (state feedback only), or ``None``.
      observer: an :class:`AugmentedObserver`; the surface then uses ``x_hat`` and
        ``e_hat = d_hat_1``; the measurement passed to :meth:`update` is ``y``.
      boundary: a :class:`BoundaryLayer`, or ``None`` (``u_n = -e_hat`` always).
      time_base: ``"continuous"`` or ``"delta"`` for the UDE.
      batch: number of runs advanced together.
      limits: the actuator range (:class:`InputLimits`), or ``None`` (ideal actuator).
      estimator_input: ``"applied"`` (the clipped ``u``, as built) or ``"demanded"``
        (the unclipped demand: the naive realisation that winds up under saturation,
        kept only to show the difference).
    """

    ESTIMATOR_INPUTS = ("applied", "demanded")

    def __init__(
        self,
        surface,
        reaching: ReachingLaw,
        *,
        period: float,
        ude: UDEParams | None = None,
        observer: AugmentedObserver | None = None,
        boundary: BoundaryLayer | None = None,
        time_base: str = "continuous",
        batch: int = 1,
        limits: InputLimits | None = None,
        estimator_input: str = "applied",
    ):
        if estimator_input not in self.ESTIMATOR_INPUTS:
            raise ConfigError(
                f"estimator_input: unknown {estimator_input!r}; valid: {', '.join(self.ESTIMATOR_INPUTS)}"
            )
        self.limits, self.estimator_input = limits, estimator_input
        if ude is not None and observer is not None:
            raise ConfigError("ude, observer: choose one source of e_hat, not both")
        if observer is not None and observer.m != 1:
            raise ConfigError("observer: the sliding-mode controller is single-input (m = 1)")
        self.surface, self.reaching, self.boundary = surface, reaching, boundary
        self.period, self.batch = float(period), int(batch)
        self.observer = observer
        self.ude = None if ude is None else UDE(ude, period=period, time_base=time_base, batch=batch)
        self.telemetry: ControlTelemetry | None = None

    def reset(
        self, t0: float, measurement0, ref0=None, *, x_hat0=None, d_hat0=None, literal_ude_start: bool = False
    ) -> None:
        """Start at ``t0`` with the first measurement and reference.

        With an observer, ``x_hat0`` is its initial estimate (default zeros), ``d_hat0``
        the initial disturbance chain ``(k, m)`` (default zeros) and the surface starts on
        ``x_hat0``; otherwise the surface starts on ``measurement0``.
        ``literal_ude_start`` starts the UDE as the thesis' closed forms do (see
        :meth:`smc_mj.control.estimators.ude.UDE.reset`).
        """
        if self.observer is not None:
            self.observer.reset(x_hat0, d_hat0)
            x0 = self.observer.x_hat.copy()
        else:
            x0 = np.broadcast_to(np.atleast_2d(measurement0), (self.batch, np.shape(measurement0)[-1]))
        self.surface.reset(t0, x0, ref0)
        if self.ude is not None:
            self.ude.reset(self.surface.evaluate(t0, x0, ref0)[0].reshape(-1, 1), literal=literal_ude_start)

    def update(self, t: float, measurement, ref=None) -> np.ndarray:
        """Control ``u`` ``(batch,)`` at time ``t`` [s]; advances all states one period.

        ``measurement`` is the state ``x`` ``(batch, n)`` or, with an observer, the
        output ``y`` ``(batch, p)``. ``ref`` is what the surface expects.
        """
        x = self.observer.x_hat if self.observer is not None else np.atleast_2d(measurement)
        sigma, phi, beta = self.surface.evaluate(t, x, ref)
        # sigma' does not depend on u: the law (2.10) is undefined (a float beta tested as one)
        if not (beta != 0 if isinstance(beta, float) else np.all(beta != 0)):
            raise ConfigError(
                f"controller: the surface's input gain (s B, b^T g or S B) is 0 at "
                f"t = {t:.6g} s, so the input cannot act on sigma; choose the surface "
                "vector (s, b or S) with a nonzero input gain"
            )
        if self.ude is not None:
            e_hat = self.ude.estimate(sigma.reshape(-1, 1))[:, 0, 0] / beta
        elif self.observer is not None:
            # a copy: the observer's update below advances its state in place, and the
            # telemetry records the estimate this sample's input used
            e_hat = self.observer.d_hat[:, 0, 0].copy() if self.observer.order else np.zeros_like(sigma)
        else:
            e_hat = np.zeros_like(sigma)
        u_eq = -(phi + self.reaching(sigma)) / beta
        if self.boundary is None:
            u_n, inside = -e_hat, np.ones(sigma.shape, dtype=bool)
        else:
            u_n, inside = self.boundary(sigma * beta, e_hat)
        u_demand = u_eq + u_n
        u = u_demand if self.limits is None else self.limits.clip(t, u_demand)
        self.telemetry = ControlTelemetry(
            sigma=sigma, e_hat=e_hat, u_eq=u_eq, u_n=u_n, u=u, inside=inside, x_hat=np.array(x), u_demand=u_demand
        )
        seen = u if self.estimator_input == "applied" else u_demand
        self.surface.advance(x, ref)  # before the observer overwrites x_hat
        if self.ude is not None:
            self.ude.update(sigma, phi + beta * seen)
        if self.observer is not None:
            self.observer.update(seen, measurement)
        return u
