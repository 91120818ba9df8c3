"""What the baseline controllers share: the state they act on, the reference state, the
actuator range and the telemetry the harness records.

The baselines (:mod:`.super_twisting`, :mod:`.adrc`, :mod:`.lqr`) are designed on the same
nominal ``x' = A x + B u`` as the thesis' laws and run under the same sampling (one update
per control period, the input held). They act on

* the measured state ``x`` (state feedback, as the chapter 2 designs), or an observer's
  ``x_hat`` when only an output ``y = c x`` is measured (``observer``: an
  :class:`~smc_mj.control.estimators.observers.AugmentedObserver`, order 0 for a Luenberger
  observer, order 1 for ADRC's extended-state observer);
* the error ``x_hat - x_r`` from a reference state: a constant set point ``x_r`` (default
  0: regulation; e.g. the ABS rig's slip target), or the state
  of a reference model ``x_m' = A_m x_m + b_m u_m`` advanced exactly under ZOH from the
  reference input ``u_m`` passed to :meth:`update` (model following, as chapters 3 and 6;
  the same block and start as the harness' ``model_states``, so the tracking error is
  scored on the same ``x_m``), with the feedforward ``u_ff = B^+ (x_r' - A x_r)``.

A law may keep one integral state per run (:attr:`BaselineController.integral`: the
super-twisting's ``v``, the LQR's integral of the output error), advanced by forward Euler
over each period from :meth:`~BaselineController.integrand` and held while the actuator
range clips ``u`` (no wind-up).

All arrays carry a leading batch dimension; telemetry is a
:class:`~smc_mj.control.controllers.smc.ControlTelemetry`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections import namedtuple

import numpy as np

from smc_mj.control.controllers.saturation import InputLimits
from smc_mj.control.controllers.smc import ControlTelemetry
from smc_mj.control.estimators.observers import AugmentedObserver, as_input_matrix
from smc_mj.control.sampled import SampledLTI, block_advance
from smc_mj.errors import ConfigError, check_shape
from smc_mj.kernels import CompiledLaw, NotCompiled, kernel


class ReferenceState:
    """``x_r`` and ``x_r'`` at each sample: a set point (default zero), or a reference model under ZOH.

    Args:
      n: state dimension.
      model: ``(A_m (n, n), b_m (n,), x0 (n,) or None)`` or ``None`` (a set point).
      period: control period [s].
      batch: runs advanced together.
      setpoint: ``(n,)`` the constant ``x_r`` without a model (default 0).
    """

    def __init__(self, n: int, model=None, *, period: float, batch: int = 1, setpoint=None):
        self.n, self.batch = int(n), int(batch)
        self.block = None
        if model is not None and setpoint is not None:
            raise ConfigError("setpoint, model: a reference model or a set point, not both")
        self.setpoint = np.zeros(n) if setpoint is None else check_shape("setpoint", np.asarray(setpoint, float), (n,))
        if model is not None:
            A_m, b_m, x0 = model
            self.A_m = check_shape("A_m", np.atleast_2d(np.asarray(A_m, dtype=float)), (n, n))
            self.b_m = check_shape("b_m", np.asarray(b_m, dtype=float).reshape(-1), (n,))
            self.x0 = None if x0 is None else check_shape("model.x0", np.asarray(x0, dtype=float), (n,))
            self.block = SampledLTI(self.A_m, self.b_m.reshape(-1, 1), period=period, batch=batch)
        self.reset()

    def reset(self) -> None:
        if self.block is not None:
            self.block.reset(self.x0)

    def current(self, ref) -> tuple[np.ndarray, np.ndarray]:
        """``(x_r, x_r')`` ``(batch, n)`` for the reference input ``ref`` (``u_m``)."""
        if self.block is None:
            return np.broadcast_to(self.setpoint, (self.batch, self.n)), np.zeros((self.batch, self.n))
        um = self._um(ref)
        x_r = self.block.state
        return x_r, x_r @ self.A_m.T + um * self.b_m

    def advance(self, ref) -> None:
        if self.block is not None:
            self.block.update(self._um(ref))

    def _um(self, ref) -> np.ndarray:
        if ref is None:
            return np.zeros((self.batch, 1))
        return np.broadcast_to(np.asarray(ref, dtype=float).reshape(-1, 1)[:1], (self.batch, 1))


class BaselineController(ABC):
    """The shared loop of a baseline law (module docstring); a subclass gives :meth:`law`
    and, if it integrates, :meth:`integrand`.

    Args:
      A, B: ``(n, n)``, ``(n,)``/``(n, 1)`` nominal model.
      period: control period ``T`` [s].
      model: the reference model ``(A_m, b_m, x0)`` or ``None`` (a set point).
      setpoint: ``(n,)`` the constant reference state without a model (default 0).
      observer: an :class:`AugmentedObserver` when only an output is measured, or ``None``.
      batch: runs advanced together.
      limits: the actuator range (:class:`InputLimits`) or ``None``.
    """

    def __init__(
        self,
        A,
        B,
        *,
        period: float,
        model=None,
        observer: AugmentedObserver | None = None,
        batch: int = 1,
        limits: InputLimits | None = None,
        setpoint=None,
    ):
        self.A = np.atleast_2d(np.asarray(A, dtype=float))
        self.n = self.A.shape[0]
        self.B = check_shape("B", as_input_matrix(B), (self.n, 1))
        self.Bpinv = np.linalg.pinv(self.B)
        self.period, self.batch = float(period), int(batch)
        if observer is not None and (observer.m != 1 or observer.n != self.n):
            raise ConfigError("observer: a single-input observer of the same state is needed")
        self.observer, self.limits = observer, limits
        self.reference = ReferenceState(self.n, model, period=period, batch=batch, setpoint=setpoint)
        self.integral = np.zeros(self.batch)
        self.telemetry: ControlTelemetry | None = None

    def reset(self, t0: float, measurement0, ref0=None, *, x_hat0=None, d_hat0=None) -> None:
        """Start at ``t0``; with an observer ``x_hat0`` (default zeros) and ``d_hat0``."""
        if self.observer is not None:
            self.observer.reset(x_hat0, d_hat0)
        self.reference.reset()
        self.integral = np.zeros(self.batch)

    def state_of(self, measurement) -> np.ndarray:
        """The state the law acts on ``(batch, n)``."""
        if self.observer is not None:
            return self.observer.x_hat
        x = np.atleast_2d(np.asarray(measurement, dtype=float))
        if x.shape[-1] != self.n:
            raise ConfigError(
                f"sensors: the law feeds back the {self.n} states but {x.shape[-1]} values are measured; "
                "give the measured output row (output) and the observer bandwidth (omega_o)"
            )
        return x

    @abstractmethod
    def law(self, t: float, x, e_x, xr, xr_dot, u_ff):
        """``(u_eq, u_n, sigma, e_hat)`` ``(batch,)`` each, from the state ``x``, its error
        ``e_x = x - x_r``, the reference ``x_r``, ``x_r'`` and the feedforward ``u_ff``."""

    def integrand(self, sigma) -> np.ndarray | None:
        """The rate of :attr:`integral` ``(batch,)`` given this sample's ``sigma``, or
        ``None`` for a law without one."""
        return None

    def update(self, t: float, measurement, ref=None) -> np.ndarray:
        """Control ``u`` ``(batch,)`` at ``t`` [s]; advances every state one period."""
        x = self.state_of(measurement)
        xr, xr_dot = self.reference.current(ref)
        e_x = x - xr
        u_ff = (xr_dot - xr @ self.A.T) @ self.Bpinv[0]
        u_eq, u_n, sigma, e_hat = self.law(t, x, e_x, xr, xr_dot, u_ff)
        u_demand = u_eq + u_n
        u = u_demand if self.limits is None else self.limits.clip(t, u_demand)
        self.telemetry = ControlTelemetry(
            sigma=sigma,
            e_hat=e_hat,
            u_eq=u_eq,
            u_n=u_n,
            u=u,
            inside=np.ones(sigma.shape, dtype=bool),
            x_hat=np.array(x),
            u_demand=u_demand,
        )
        rate = self.integrand(sigma)
        if rate is not None:  # held where the range clipped u
            self.integral = np.where(u != u_demand, self.integral, self.integral + self.period * rate)
        self.reference.advance(ref)
        if self.observer is not None:
            self.observer.update(u, measurement)
        return u

    def compiled_law(self) -> CompiledLaw | NotCompiled:
        """This law for the compiled loop (:class:`~smc_mj.kernels.CompiledLaw`), or why it
        has none; a subclass with a compiled twin of :meth:`law` overrides this and builds
        its record with :meth:`baseline_record`."""
        return NotCompiled(f"{type(self).__name__} has no compiled law")

    def baseline_record(self, *, gain, row, K_i=0.0, k1=0.0, k2=0.0, beta=1.0, integrates=False):
        """:data:`BaselineLaw` of this controller (after :meth:`reset`: the states are its own
        arrays, advanced in place), or why there is none: one run, the augmented observer."""
        if self.batch != 1:
            return NotCompiled("not a controller of one run")
        if self.observer is not None and type(self.observer) is not AugmentedObserver:
            return NotCompiled("not the augmented observer")
        ref, e = self.reference, np.zeros(0)
        block = ref.block
        A_m, b_m = (ref.A_m, ref.b_m) if block is not None else (np.zeros((0, 0)), e)
        rm_state, rm_stacked = block.kernel_arrays() if block is not None else (e, np.zeros((0, 0)))
        obs = self.observer
        state, stacked = obs.kernel_arrays() if obs is not None else (e, np.zeros((2, 0)))

        def vec(a):
            return np.ascontiguousarray(a, dtype=float)

        return BaselineLaw(
            gain=vec(gain),
            row=vec(row),
            setpoint=vec(ref.setpoint),
            A=vec(self.A),
            Bp=vec(self.Bpinv[0]),
            A_m=vec(A_m),
            b_m=vec(b_m),
            follows=block is not None,
            rm_state=rm_state,
            rm_stacked=rm_stacked,
            integral=self.integral,
            K_i=float(K_i),
            k1=float(k1),
            k2=float(k2),
            beta=float(beta),
            period=self.period,
            integrates=bool(integrates),
            xr=np.zeros(self.n),
            xrd=np.zeros(self.n),
            rbuf=np.zeros(self.n),
            rate=np.zeros(1),
            observer=obs is not None,
            order=0 if obs is None else int(obs.order),
            est_state=state,
            est_stacked=stacked,
            buf=np.zeros(stacked.shape[0]),
        )


# ---------------------------------------------------------------- the compiled laws' shared part
# BaselineController.update of one run in numba's subset (smc_mj.kernels.CompiledLaw), the
# same operations in the same order: the state acted on (the observer's x_hat or x), the
# reference state and its rate (``follows``: the model ``A_m``, ``b_m`` under ZOH in
# ``rm_state``/``rm_stacked``; else the set point), the feedforward ``u_ff = B^+ (x_r' - A x_r)``
# (``Bp`` = B^+), the error's products with the law's ``row`` and ``gain``; after the law the
# integral (``integrates``; its rate the law put in ``rate``) held where the range clipped u,
# the model advanced with ``u_m = ref[0]``, the observer with the applied u and y.
BaselineLaw = namedtuple(
    "BaselineLaw",
    "gain row setpoint A Bp A_m b_m follows rm_state rm_stacked integral K_i k1 k2 beta period integrates "
    "xr xrd rbuf rate observer order est_state est_stacked buf",
)


@kernel.inline
def baseline_errors(c, k, x, xs, um):
    """The state acted on into ``xs``, ``x_r``/``x_r'`` into ``c.xr``/``c.xrd``; returns
    ``(u_ff, row e_x, gain e_x)``."""
    n = xs.size
    for i in range(n):
        xs[i] = c.est_state[i] if c.observer else x[i]
    for i in range(n):
        c.xr[i] = c.rm_state[i] if c.follows else c.setpoint[i]
    for i in range(n):
        acc = 0.0
        if c.follows:
            for j in range(n):
                acc += c.xr[j] * c.A_m[i, j]
            acc = acc + um * c.b_m[i]
        c.xrd[i] = acc
    u_ff = 0.0
    for i in range(n):
        ax = 0.0
        for j in range(n):
            ax += c.xr[j] * c.A[i, j]
        u_ff += (c.xrd[i] - ax) * c.Bp[i]
    on_row = 0.0
    on_gain = 0.0
    for i in range(n):
        e = xs[i] - c.xr[i]
        on_row += e * c.row[i]
        on_gain += e * c.gain[i]
    return u_ff, on_row, on_gain


@kernel.inline
def baseline_after(c, k, sigma, u, u_d, xs, y, ref):
    if c.integrates and u == u_d:
        c.integral[0] = c.integral[0] + c.period * c.rate[0]
    if c.follows:
        n = c.rm_state.size
        for j in range(n):
            acc = 0.0
            for i in range(n):
                acc += c.rm_state[i] * c.rm_stacked[i, j]
            c.rbuf[j] = acc + ref[0] * c.rm_stacked[n, j]
        for j in range(n):
            c.rm_state[j] = c.rbuf[j]
    if c.observer:
        nz = c.est_state.size
        c.buf[nz] = u
        for i in range(y.size):
            c.buf[nz + 1 + i] = y[i]
        block_advance(c.est_state, c.est_stacked, c.buf)
