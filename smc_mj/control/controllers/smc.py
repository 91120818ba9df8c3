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

from collections import namedtuple
from dataclasses import dataclass

import numpy as np

from smc_mj.control.controllers.saturation import InputLimits
from smc_mj.control.controllers.switching import BoundaryLayer, ReachingLaw
from smc_mj.control.estimators.observers import AugmentedObserver
from smc_mj.control.estimators.ude import UDE, UDEParams
from smc_mj.control.sampled import block_advance
from smc_mj.errors import ConfigError
from smc_mj.kernels import CompiledLaw, NotCompiled, kernel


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

    def compiled_law(self) -> CompiledLaw | NotCompiled:
        """This controller's law for the compiled loop (after :meth:`reset`; its states are
        this object's own arrays, advanced in place): one run, the linear, output-tracking
        or model-following surface (2.6), (3.15), (6.23), modified or not (2.26), the
        reaching law, no layer or the boundary layer (sat or the estimate inside), the UDE
        on sigma or the augmented observer, or no estimate."""
        from smc_mj.control.surfaces import LinearSurface, ModelFollowingSurface, ModifiedSurface, OutputTrackingSurface

        if self.batch != 1:
            return NotCompiled("not a controller of one run")
        if self.observer is not None and type(self.observer) is not AugmentedObserver:
            return NotCompiled("not the augmented observer")
        modified = type(self.surface) is ModifiedSurface
        base = self.surface.base if modified else self.surface
        if modified and np.ndim(self.surface.alpha):
            return NotCompiled("a modified surface's alpha per run")
        if type(base) not in (LinearSurface, OutputTrackingSurface, ModelFollowingSurface):
            return NotCompiled("not the linear, output-tracking or model-following surface")
        following = type(base) is ModelFollowingSurface
        if following and (base.bA is None or base.beta is None):
            return NotCompiled("a model-following surface on a nonlinear nominal f, g")
        b, r = self.boundary, self.reaching
        if b is not None and (type(b) is not BoundaryLayer or np.ndim(b.rho) or np.ndim(b.eps)):
            return NotCompiled("a boundary layer per run")
        if following:
            s, sA, bAm, z = base.b, base.bA, base.bAm, base.z
            if z.shape != (1,):
                base.z = z = np.array(z, dtype=float).reshape(1)
            period, bbm = base.period, base.bbm
        else:
            s, sA, bAm, z, period, bbm = base.s, base.sA, np.zeros(0), np.zeros(1), 0.0, 0.0
        if self.ude is not None:
            order = self.ude.params.order
            est_c, state, stacked = self.ude.kernel_arrays()
        elif self.observer is not None:
            order, est_c = self.observer.order, np.zeros(1)
            state, stacked = self.observer.kernel_arrays()
        else:
            order, est_c, state, stacked = 0, np.zeros(1), np.zeros(0), np.zeros((2, 0))
        record = SMCLaw(
            beta=float(base.beta),
            k_l=float(r.k_l),
            k_s=float(r.k_s),
            eps_r=float(r.eps),
            modified=modified,
            alpha=float(self.surface.alpha) if modified else 0.0,
            sigma0=float(self.surface.sigma0.reshape(-1)[0]) if modified else 0.0,
            t0=float(self.surface.t0) if modified else 0.0,
            layer=b is not None,
            layer_sat=b is not None and b.inner == "sat",
            rho=0.0 if b is None else float(b.rho),
            eps_b=1.0 if b is None else float(b.eps),
            tracking=type(base) is OutputTrackingSurface,
            following=following,
            s=np.asarray(s, dtype=float),
            sA=np.asarray(sA, dtype=float),
            bAm=np.asarray(bAm, dtype=float),
            z=z,
            bbm=float(bbm),
            period=float(period),
            applied=self.estimator_input == "applied",
            ude=self.ude is not None,
            observer=self.observer is not None,
            order=int(order),
            est_c=est_c,
            est_state=state,
            est_stacked=stacked,
            buf=np.zeros(stacked.shape[0]),
            phi=np.zeros(1),
        )
        return CompiledLaw(smc_law, smc_after, record)


# ---------------------------------------------------------------- the compiled law
# SlidingModeController.update of one run in numba's subset (smc_mj.kernels.CompiledLaw), the
# same operations in the same order. The record: the surface (``s``, ``sA``; ``tracking``
# ``S x - y_d`` with ``ref = [y_d, y_d']``; ``following`` ``b x + z`` with ``z`` advanced by
# ``-T (bAm x + bbm u_m)``, ``u_m = ref[0]``), modified by ``sigma0 e^(-alpha (t - t0))``; the
# reaching law ``k_l sigma + k_s sat(sigma/eps_r)``; the layer ``rho``, ``eps_b`` (``layer_sat``:
# sat inside, else the estimate); the estimate: the UDE on sigma (``est_c`` its first chain
# row, ``est_state``, ``est_stacked`` its sampled block) or the observer's ``d_hat_1`` (its
# block, ``order`` > 0); ``applied``: the estimators see the applied input, not the demand.
SMCLaw = namedtuple(
    "SMCLaw",
    "beta k_l k_s eps_r modified alpha sigma0 t0 layer layer_sat rho eps_b tracking following s sA bAm z bbm "
    "period applied ude observer order est_c est_state est_stacked buf phi",
)


@kernel.inline
def smc_law(c, k, t, x, y, ref, xs):
    n = xs.size
    for i in range(n):
        xs[i] = c.est_state[i] if c.observer else x[i]
    sigma = 0.0
    phi = 0.0
    for i in range(n):
        sigma += xs[i] * c.s[i]
        phi += xs[i] * c.sA[i]
    if c.tracking:
        sigma = sigma - ref[0]
        phi = phi - ref[1]
    elif c.following:
        xam = 0.0
        for i in range(n):
            xam += xs[i] * c.bAm[i]
        sigma = sigma + c.z[0]
        phi = phi - xam - c.bbm * ref[0]
    if c.modified:
        decay = c.sigma0 * np.exp(-c.alpha * (t - c.t0))
        sigma = sigma - decay
        phi = phi + c.alpha * decay
    e_hat = 0.0
    if c.ude:
        e_hat = (sigma * c.est_c[0] + c.est_state[0]) / c.beta
    elif c.observer and c.order:
        e_hat = c.est_state[n]
    reach = c.k_l * sigma
    if c.k_s:
        r = sigma / c.eps_r
        reach = reach + c.k_s * min(max(r, -1.0), 1.0)
    u_eq = -(phi + reach) / c.beta
    if not c.layer:
        u_n = -e_hat
    else:
        sb = sigma * c.beta
        if abs(sb) <= c.eps_b:
            u_n = -c.rho * sb / c.eps_b if c.layer_sat else -e_hat
        else:
            u_n = -c.rho * np.sign(sb)
    c.phi[0] = phi
    return sigma, e_hat, u_eq + u_n


@kernel.inline
def smc_after(c, k, sigma, u, u_d, xs, y, ref):
    seen = u if c.applied else u_d
    if c.following:  # the surface's own state, before the observer moves x_hat
        xam = 0.0
        for i in range(xs.size):
            xam += xs[i] * c.bAm[i]
        c.z[0] = c.z[0] - c.period * (xam + c.bbm * ref[0])
    nz = c.est_state.size
    if c.ude:
        c.buf[nz] = sigma
        c.buf[nz + 1] = c.phi[0] + c.beta * seen
        block_advance(c.est_state, c.est_stacked, c.buf)
    elif c.observer:
        c.buf[nz] = seen
        for i in range(y.size):
            c.buf[nz + 1 + i] = y[i]
        block_advance(c.est_state, c.est_stacked, c.buf)
