"""The field types and tables every controller family's schema shares (pydantic,
``extra="forbid"``): :class:`Strict`, the base every table derives from; :class:`FamilySpec`,
a family's controller table (its ``type`` names the family); the UDE, observer and reference
model tables; what the baselines share (:class:`BaselineCommon`)."""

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


class FamilySpec(Strict):
    """A controller table: ``type`` is the registered family's name (or ``"module:Class"`` of
    one outside the package, :func:`smc_mj.families.family_of`); a family's own table derives
    from this one and adds its fields."""

    type: str


class UDESpec(Strict):
    tau: PositiveFloat
    order: Annotated[int, Field(ge=1, le=8)] = 1

    def params(self):
        """The estimator's parameters (:class:`smc_mj.control.estimators.ude.UDEParams`)."""
        from smc_mj.control.estimators.ude import UDEParams

        return UDEParams(self.tau, self.order)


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


class BaselineCommon(FamilySpec):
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
