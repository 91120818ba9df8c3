"""The scenario schema's controller tables (pydantic, ``extra="forbid"``): the SMC with its UDE,
observer, model-following and boundary-layer options, SMC + EID, the delta-operator design and
the baselines; the field types and checks the whole schema shares (:class:`Strict`)."""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from smc_mj.errors import ConfigError

PositiveFloat = Annotated[float, Field(gt=0)]
NonNegFloat = Annotated[float, Field(ge=0)]
Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


class SignalSpec(Strict):
    """A signal table, checked by :func:`smc_mj.harness.disturbances.build_signal`."""

    model_config = ConfigDict(extra="allow", frozen=True, allow_inf_nan=False)
    type: str

    @model_validator(mode="after")
    def _check(self):
        from smc_mj.harness.disturbances import build_signal

        try:
            build_signal(self.as_dict(), where="signal")
        except ConfigError as err:
            raise ValueError(str(err).removeprefix("signal").lstrip(".: ")) from None
        return self

    def as_dict(self) -> dict:
        return {"type": self.type, **(self.model_extra or {})}

    def build(self):
        from smc_mj.harness.disturbances import build_signal

        return build_signal(self.as_dict())


class UDESpec(Strict):
    tau: PositiveFloat
    order: Annotated[int, Field(ge=1, le=8)] = 1


class ObserverSpec(Strict):
    """Composite observer: ``poles`` (n + 1, tau derived; or n + k m), ``order`` k,
    ``kind`` lowpass (EID filter / UDE observer) or do; ``C`` the measured output rows
    (in the view's coordinates); ``A`` optional observer model (default: the view's A)."""

    poles: list[float]
    order: Annotated[int, Field(ge=0, le=8)] = 1
    kind: Literal["lowpass", "do"] = "lowpass"
    C: list[list[float]]
    A: list[list[float]] | None = None
    B: list[float] | None = None
    tau: PositiveFloat | None = None
    x_hat0: list[float] | None = None
    d_hat0: list[float] | None = None

    @model_validator(mode="after")
    def _matrices(self):
        _matrix("C", self.C)
        if self.A is not None:
            r, c = _matrix("A", self.A)
            if r != c:
                raise ValueError(f"A: must be square, got {r} x {c}")
        return self


MAX_DIM = 64  # states, outputs and poles of a design: far beyond any plant here


def _matrix(name: str, rows) -> tuple[int, int]:
    """Shape of a non-empty rectangular matrix given as rows, or a ValueError naming it."""
    if not rows or not rows[0]:
        raise ValueError(f"{name}: must be a non-empty matrix (a list of rows)")
    widths = {len(r) for r in rows}
    if len(widths) != 1:
        raise ValueError(f"{name}: rows of different lengths {sorted(widths)}")
    if len(rows) > MAX_DIM or len(rows[0]) > MAX_DIM:
        raise ValueError(f"{name}: {len(rows)} x {len(rows[0])} is larger than {MAX_DIM} x {MAX_DIM}")
    return len(rows), len(rows[0])


def valid_checks(checks: list[str], *, also: tuple[str, ...] = ()) -> list[str]:
    """``checks`` when each is a valid check (:func:`smc_mj.harness.metrics.check_error`) or one of
    ``also``; else a ValueError naming the first bad one (a validator's one line)."""
    from smc_mj.harness.metrics import check_error

    for c in checks:
        err = None if c.strip() in also else check_error(c)
        if err:
            raise ValueError(err)
    return checks


def check_vector(where: str, field: str, values, n: int, what: str) -> None:
    """A ConfigError unless ``values`` has ``n`` entries (``what`` names them)."""
    if values is not None and len(values) != n:
        raise ConfigError(f"{where}: {field}: {len(values)} values for {what}")


class ModelSpec(Strict):
    """Reference model: ``A_m``/``b_m`` given, or the second-order ``zeta``/``wn`` of
    (3.82)/(6.84) completed to the view's dimension in companion form."""

    zeta: PositiveFloat | None = None
    wn: PositiveFloat | None = None
    A_m: list[list[float]] | None = None
    b_m: list[float] | None = None
    x0: list[float] | None = None

    @model_validator(mode="after")
    def _one_form(self):
        if (self.A_m is None) == (self.zeta is None or self.wn is None):
            raise ValueError("give either A_m and b_m, or zeta and wn")
        if self.A_m is not None and self.b_m is None:
            raise ValueError("b_m is required with A_m")
        if self.A_m is not None:
            r, c = _matrix("A_m", self.A_m)
            if r != c or len(self.b_m) != r:
                raise ValueError(f"A_m must be square and b_m as long (A_m {r} x {c}, b_m {len(self.b_m)})")
            eig = np.linalg.eigvals(np.array(self.A_m, dtype=float))
            worst = eig[np.argmax(eig.real)]
            # A model to follow must not grow: Re(lambda) <= 0 (the integrator of (2.57)
            # is allowed), up to rounding relative to the matrix's size.
            if worst.real > 1e-9 * max(1.0, float(np.abs(eig).max())):
                raise ValueError(
                    f"A_m is unstable (eigenvalue {worst:.4g}); a reference model needs every eigenvalue in Re <= 0"
                )
        return self

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        if self.A_m is not None:
            return np.array(self.A_m, dtype=float), np.array(self.b_m, dtype=float)
        w, z = self.wn, self.zeta
        return np.array([[0.0, 1.0], [-w * w, -2 * z * w]]), np.array([0.0, w * w])


class BoundaryLayerSpec(Strict):
    type: Literal["boundary_layer"]
    s: list[float]
    k: PositiveFloat
    rho: PositiveFloat
    eps: PositiveFloat
    inner: Literal["sat", "ude"] = "ude"
    alpha: PositiveFloat | None = None
    ude: UDESpec | None = None
    literal_start: bool = False


class ModelFollowingSpec(Strict):
    """Model following (3.9)-(3.21): ``b`` the surface direction; ``nominal`` picks the
    analytic ``f, g`` (``"linear"``: the view's ``A, B``). With an ``observer`` it is the
    observer-controller (3.52)-(3.55) and only ``observer.C`` is measured."""

    type: Literal["model_following"]
    b: list[float]
    model: ModelSpec
    k: PositiveFloat
    nominal: Literal["linear", "pendulum", "ch3"] = "linear"
    ude: UDESpec | None = None
    observer: ObserverSpec | None = None


class SMCEIDSpec(Strict):
    """SMC + EID (4.39)/(5.36) on the observer's ``x_hat``; ``S`` the surface row (default
    C's first row), or ``sliding_poles``: the ``n - 1`` eigenvalues of the sliding dynamics,
    from which ``S`` is designed on the observer's ``(A, B)``
    (:func:`smc_mj.control.design.sliding_surface`). The reference signal is the surface reference
    ``r(t)``; its derivative is taken numerically. ``observer.order = 0`` is plain SMC."""

    @model_validator(mode="after")
    def _one_surface(self):
        if self.S is not None and self.sliding_poles is not None:
            raise ValueError("S, sliding_poles: give the surface row or its sliding poles, not both")
        return self

    type: Literal["smc_eid"]
    S: list[float] | None = None
    sliding_poles: list[float] | None = None
    k_l: PositiveFloat
    k_s: NonNegFloat = 0.0
    eps: PositiveFloat = 1.0
    alpha: PositiveFloat | None = None
    observer: ObserverSpec


class DeltaSpec(Strict):
    """Discrete model following in the delta domain (6.20)-(6.25), T = control period."""

    type: Literal["delta_model_following"]
    model: ModelSpec
    k: PositiveFloat
    ude: UDESpec | None = None
    observer: ObserverSpec | None = None


class BaselineCommon(Strict):
    """What the baseline controllers share (:mod:`smc_mj.control.controllers.baseline`): an
    optional reference ``model`` to follow or a constant ``setpoint`` state (neither:
    regulate the state to 0), the row
    ``output`` of the measured output (with one sensor: the observer's ``C``), and
    ``omega_o`` [rad/s], the observer bandwidth (every observer pole at ``-omega_o``) when
    only that output is measured, and which observer gives the state then:
    ``state_observer = "luenberger"`` (the plant's model alone) or ``"eso"`` (extended by a
    disturbance state, whose estimate the law does not use: an unbiased state under a
    persistent disturbance; ADRC always has its ESO); ``x_hat0`` and ``d_hat0``, the
    observer's start (default zeros), as the thesis scenario's observer starts."""

    model: ModelSpec | None = None
    setpoint: list[float] | None = None
    output: list[float] | None = None
    omega_o: PositiveFloat | None = None
    state_observer: Literal["luenberger", "eso"] = "luenberger"
    x_hat0: list[float] | None = None
    d_hat0: list[float] | None = None

    @model_validator(mode="after")
    def _one_reference(self):
        if self.model is not None and self.setpoint is not None:
            raise ValueError("model, setpoint: follow a reference model or hold a set point, not both")
        return self


class SuperTwistingSpec(BaselineCommon):
    """Super-twisting SMC on ``sigma = s (x - x_r)`` (:mod:`smc_mj.control.controllers.super_twisting`):
    the gains ``k1``, ``k2``, or ``lipschitz`` = L, the bound on ``|d/dt (s B e)|``, from
    which :func:`smc_mj.control.baseline_design.super_twisting_gains` designs them."""

    type: Literal["super_twisting"]
    s: list[float]
    k1: PositiveFloat | None = None
    k2: PositiveFloat | None = None
    lipschitz: PositiveFloat | None = None

    @model_validator(mode="after")
    def _gains(self):
        if (self.lipschitz is None) == (self.k1 is None or self.k2 is None) or (
            self.lipschitz is not None and (self.k1 is not None or self.k2 is not None)
        ):
            raise ValueError("give the gains k1 and k2, or lipschitz (the bound L they are designed from), not both")
        return self


class ADRCSpec(BaselineCommon):
    """Linear ADRC (:mod:`smc_mj.control.controllers.adrc`): the extended-state observer on the
    measured ``output`` (one sensor) with its poles at ``-omega_o``, the state feedback's at
    ``-omega_c``."""

    type: Literal["adrc"]
    omega_c: PositiveFloat
    output: list[float]
    omega_o: PositiveFloat


class LQRSpec(BaselineCommon):
    """LQR with integral action on the regulated ``output`` ``z = output x``
    (:mod:`smc_mj.control.controllers.lqr`): the weights ``q`` (diagonal, the states then the
    integral) and ``r``, or ``bandwidth`` [rad/s], the slowest closed-loop pole, from which
    :func:`smc_mj.control.baseline_design.lqr_bandwidth_weights` sets the output weight."""

    type: Literal["lqr"]
    output: list[float]
    q: list[float] | None = None
    r: PositiveFloat = 1.0
    bandwidth: PositiveFloat | None = None

    @model_validator(mode="after")
    def _weights(self):
        if (self.q is None) == (self.bandwidth is None):
            raise ValueError("give the weights q (and r) or the bandwidth they are set from, not both")
        return self


BASELINES = (SuperTwistingSpec, ADRCSpec, LQRSpec)

ControllerSpec = Annotated[
    BoundaryLayerSpec | ModelFollowingSpec | SMCEIDSpec | DeltaSpec | SuperTwistingSpec | ADRCSpec | LQRSpec,
    Field(discriminator="type"),
]
