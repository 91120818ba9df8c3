"""Scenario files: the schema, loading (``extends``, ``--set``), the build of a run, the labels.
May import harness/, plants/, control/ and the top-level helpers; never studies/, outputs/ or cli/.

The strict scenario schema (TOML data, validated with pydantic, ``extra="forbid"``).

A scenario names a model and state view, the initial state, the control
period, the reference, the controller and its estimator, the disturbances per
channel, measurement corruption, parameter perturbations, the duration, the
seed and the metric checks. ``extends = "base.toml"`` merges a base file
(tables merge recursively, lists and values are replaced; a ``[controller]`` of another
``type`` replaces the base's whole table and drops its ``metrics.thesis_*`` cells,
``metrics.insensitive`` and ``assumptions``); ``--set a.b=value``
overrides a dotted field, with the value parsed as TOML. Every error is one
line ``FILE: dotted.field: message`` that names the valid choices.

:func:`build` turns a validated scenario into the plant, the controller and
the keyword arguments of :func:`smc_mj.harness.runner.run_closed_loop`.
"""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path
from typing import Annotated, Literal, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from smc_mj.errors import ConfigError, ModelError, SmcMjError, did_you_mean
from smc_mj.shipped import scenarios_dir

SCENARIOS_DIR = scenarios_dir()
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


class DisturbanceSpec(Strict):
    channel: Literal["matched", "joint", "body"]
    target: str
    signal: SignalSpec
    force: Vec3 = [1.0, 0.0, 0.0]
    torque: Vec3 = [0.0, 0.0, 0.0]
    point: Vec3 = [0.0, 0.0, 0.0]
    label: str = ""


class CorruptionSpec(Strict):
    sensors: list[str]
    noise_std: NonNegFloat = 0.0
    bias: float = 0.0
    quantum: NonNegFloat = 0.0
    delay: Annotated[int, Field(ge=0)] = 0


class PerturbationSpec(Strict):
    target: Literal[
        "body_mass",
        "body_inertia",
        "joint_stiffness",
        "joint_damping",
        "joint_frictionloss",
        "actuator_gear",
        "actuator_gain",
        "gravity_angle",
    ]
    name: str
    scale: NonNegFloat | None = None
    value: float | None = None


class VariantSpec(Strict):
    """ECP 220 structural options (:func:`smc_mj.plants.variants.ecp220_variant`)."""

    belt: Literal["rigid", "compliant"] = "rigid"
    belt_stiffness: PositiveFloat = 5.0
    belt_damping: NonNegFloat = 0.01
    backlash: PositiveFloat | None = None
    weights: Annotated[int, Field(ge=0, le=4)] = 4
    weight_radius: NonNegFloat = 0.1
    brake_friction: NonNegFloat = 0.0


class ABSSpec(Strict):
    """ABS rig cases (:class:`smc_mj.plants.abs_rig.ABSOptions`): the friction model and
    its coefficient scale, the vehicle-mass change (fraction), the road gradient [deg],
    the initial speed [rpm] and the car-wheel rim speed [m/s] that ends the run."""

    friction: Literal["inteco", "magic_formula", "burckhardt"] = "inteco"
    friction_scale: PositiveFloat = 1.0
    mass_change: float = 0.0
    grade_deg: float = 0.0
    initial_rpm: PositiveFloat = 1700.0
    stop_speed: PositiveFloat = 0.5

    def options(self):
        from smc_mj.plants.abs_rig import ABSOptions
        from smc_mj.plants.friction import make_friction

        return ABSOptions(
            friction=make_friction(self.friction, scale=self.friction_scale),
            mass_change=self.mass_change,
            grade_deg=self.grade_deg,
            initial_rpm=self.initial_rpm,
            stop_speed=self.stop_speed,
        )


class ManoeuvreSpec(Strict):
    kind: Literal["slc", "dlc", "none"] = "dlc"
    shape: Literal["sine", "smooth"] = "sine"
    amplitude: float = 0.02
    period: PositiveFloat = 3.0
    start: NonNegFloat = 1.0
    hold: NonNegFloat = 1.0


class VehicleSpec(Strict):
    """Active-steering cases (:class:`smc_mj.plants.vehicle.VehicleOptions`); ``speed`` is
    a constant [m/s] or a signal table (e.g. ``{ type = "sine", bias = 50, amplitude = 40,
    frequency = 0.314 }``, frequency in rad/s as every signal)."""

    mu: PositiveFloat = 1.0
    mass_change: float = 0.0
    speed: PositiveFloat | SignalSpec = 40.0
    manoeuvre: ManoeuvreSpec = ManoeuvreSpec()
    tyre: Literal["linear", "magic_formula"] = "linear"
    speed_gain: PositiveFloat = 5.0
    design_speed: PositiveFloat = 40.0
    design_mu: PositiveFloat = 1.0
    reference_adhesion: Literal["design", "road"] = "design"
    command: Literal["correction", "steer"] = "correction"

    def options(self):
        from smc_mj.plants.vehicle import Manoeuvre, VehicleOptions

        d = self.model_dump()
        d["speed"] = self.speed if isinstance(self.speed, float) else self.speed.build()
        d["manoeuvre"] = Manoeuvre(**d["manoeuvre"])
        return VehicleOptions(**d)


PLANT_OPTIONS = {"abs_rig": "abs", "vehicle": "vehicle"}


class MetricsSpec(Strict):
    """``thesis_columns`` maps a thesis table's columns to our metrics, for tables
    reproduced column by column (the row is ``thesis_row``); ``x1_reference`` is the
    set point of the first state for ``rms_x1_error``; ``insensitive`` names the tunable
    fields that move no metric beyond its noise floor, each with the reason (the golden
    bite matrix, :mod:`smc_mj.studies.golden`, exempts them); ``mu`` is the bound on the
    uncertainty's j-th derivative that the design assumes (default: measured in the run),
    from which the theoretical bounds and their margins are computed; ``settle`` [s] is
    left out after each jump of the reference for the ``*_smooth`` bounds (50 tau at the
    thesis' tau = 1 ms)."""

    window: Annotated[list[float], Field(min_length=2, max_length=2)] | None = None
    checks: list[str] = []
    thesis_table: str | None = None
    thesis_row: str | None = None
    thesis_column: str | None = None
    thesis_metric: str = "rms_sigma"
    thesis_columns: dict[str, str] | None = None
    tracking_output: list[float] | None = None
    x1_reference: float = 0.0
    insensitive: dict[str, str] = {}
    mu: PositiveFloat | None = None
    settle: NonNegFloat = 0.05

    @field_validator("thesis_columns")
    @classmethod
    def _columns(cls, v):
        from smc_mj.harness.metrics import METRIC_NAMES

        for col, metric in (v or {}).items():
            if metric not in METRIC_NAMES:
                raise ValueError(f"thesis_columns.{col}: unknown metric {metric!r}; valid: {', '.join(METRIC_NAMES)}")
        return v

    @field_validator("checks")
    @classmethod
    def _checks(cls, v):
        return valid_checks(v)


class AnalyticSpec(Strict):
    """Options of the analytic models. ``ch3_example`` (3.79)-(3.84): the amplitude of
    ``dg_2 = a sin x_2`` (0.1 case 1, 0.6 case 2), the disturbance rate (1 or 10 rad/s),
    ``perturbed``. ``pendulum`` (3.85), the twin of the cart-pole's pendulum view: the
    pole-mass scale (1.5 in section 3.8), and ``d(t) = disturbance_amplitude sin(2 pi
    disturbance_frequency t)`` [rad/s^2] on the angle's acceleration."""

    g_uncertainty: float = 0.1
    disturbance_rate: PositiveFloat = 1.0
    perturbed: bool = True
    pole_mass_scale: PositiveFloat = 1.0
    disturbance_amplitude: float = 0.0
    disturbance_frequency: PositiveFloat = 1.0


ANALYTIC_MODELS = ("ch3_example", "pendulum")
ANALYTIC_FIELDS = {
    "ch3_example": ("g_uncertainty", "disturbance_rate", "perturbed"),
    "pendulum": ("pole_mass_scale", "disturbance_amplitude", "disturbance_frequency"),
}


class MarginSpec(Strict):
    """A robustness margin the scenario guards (``[[margins]]``; :mod:`smc_mj.studies.margin`):
    how far ``field`` may move from its value in ``direction`` (towards ``limit``, the
    end of the range searched) before a run fails ``criterion`` (checks like ``[metrics]
    checks``; empty: the scenario's own checks, or divergence alone when it has none).
    ``set``: overrides every run of the search needs (e.g. a measurement entry whose
    ``delay`` is searched); ``tol``: the final bracket as a fraction of the margin;
    ``reason``: why this margin and this criterion. ``smc-mj golden --update`` records it
    with a band, and the golden check fails when it shrinks past the band. Margins are
    not inherited through ``extends``: each guards the file that declares it."""

    field: str
    direction: Literal["up", "down"]
    limit: float
    criterion: list[str] = []
    set: list[str] = []
    tol: Annotated[float, Field(gt=0, lt=1)] = 0.01
    reason: str = ""

    @field_validator("criterion")
    @classmethod
    def _criterion(cls, v):
        return valid_checks(v, also=("diverged", "checks"))

    @property
    def key(self) -> str:
        return f"{self.field}:{self.direction}"


class MJCFSpec(Strict):
    """The view of a plant read from any MJCF (``model`` a file): the ``joints`` whose
    positions and velocities form the state (hinge or slide), the ``actuators`` that form
    the input, linear ``outputs`` of joint positions the MJCF has no sensor for
    (``{name = {joint = coefficient, ...}}``, measured like sensors), and the
    ``operating_point`` (the state at which MuJoCo's dynamics are linearised into the
    nominal ``(A, B)``; default zeros). See :mod:`smc_mj.plants.generic`."""

    joints: Annotated[list[str], Field(min_length=1)]
    actuators: Annotated[list[str], Field(min_length=1)]
    outputs: dict[str, dict[str, float]] = {}
    operating_point: list[float] | None = None


SHIPPED_MODELS = ("msd", "cartpole", "flexible_joint", "ecp220", "abs_rig", "vehicle", "ch3_example", "pendulum")
DM_CONTROL = "dm_control:"


def is_mjcf_file(model: str) -> bool:
    """``model`` names an MJCF file (a path, or ``dm_control:suite/cartpole.xml``), not a
    shipped plant."""
    return model.endswith(".xml")


def mjcf_file(model: str) -> Path:
    """The file of an MJCF ``model``: a path (already absolute: resolved beside the scenario
    that names it), or a model inside the installed dm_control package."""
    if model.startswith(DM_CONTROL):
        import importlib.util

        spec = importlib.util.find_spec("dm_control")
        if spec is None or spec.origin is None:  # pragma: no cover - dm-control is a dependency
            raise ConfigError(f"model: {model!r}: dm_control is not installed")
        path = Path(spec.origin).parent / model[len(DM_CONTROL) :]
    else:
        path = Path(model)
    if not path.is_file():
        raise ConfigError(f"model: {model!r}: no such MJCF file ({path})")
    return path


class RobustnessSpec(Strict):
    """A robustness check the pytest plugin runs as one test (:mod:`smc_mj.pytest_plugin`):
    the scenario over ``samples`` draws (seeded ``seed``) of the ``vary`` specs (as
    ``smc-mj sweep --vary``), passing when every ``worst_case`` check holds on every run
    (a run that diverges fails it)."""

    vary: Annotated[list[str], Field(min_length=1)]
    samples: Annotated[int, Field(ge=1, le=10_000)] = 8
    seed: Annotated[int, Field(ge=0)] = 0
    worst_case: Annotated[list[str], Field(min_length=1)]

    @field_validator("vary")
    @classmethod
    def _vary(cls, v):
        from smc_mj.scenario.vary import parse_vary

        for spec in v:
            parse_vary(spec)  # a ConfigError names the bad spec
        return v

    @field_validator("worst_case")
    @classmethod
    def _worst(cls, v):
        return valid_checks(v)


class Scenario(Strict):
    description: str
    model: str
    mjcf: MJCFSpec | None = None
    analytic: AnalyticSpec | None = None
    abs: ABSSpec | None = None
    vehicle: VehicleSpec | None = None
    view: str | None = None
    x0: list[float]
    duration: PositiveFloat
    control_period: PositiveFloat
    seed: Annotated[int, Field(ge=0)] = 0
    controller: ControllerSpec
    reference: SignalSpec | None = None
    sensors: list[str] = []
    disturbances: list[DisturbanceSpec] = []
    measurement: list[CorruptionSpec] = []
    perturbations: list[PerturbationSpec] = []
    variant: VariantSpec | None = None
    metrics: MetricsSpec = MetricsSpec()
    actuators: Literal["hardware", "ideal"] | None = None
    assumptions: Literal["enforce", "warn"] = "enforce"
    margins: list[MarginSpec] = []
    robustness: RobustnessSpec | None = None
    extends: str | None = None

    @field_validator("model")
    @classmethod
    def _model(cls, v):
        if v not in SHIPPED_MODELS and not is_mjcf_file(v):
            raise ValueError(
                f"unknown {v!r}{did_you_mean(v, SHIPPED_MODELS)}; valid: {', '.join(SHIPPED_MODELS)}, or an MJCF "
                "file (a path ending in .xml, relative to the scenario, or dm_control:suite/NAME.xml) with [mjcf]"
            )
        return v

    @model_validator(mode="after")
    def _mjcf_view(self):
        if is_mjcf_file(self.model) and self.mjcf is None:
            raise ValueError("mjcf: a model read from an MJCF file needs [mjcf] (joints, actuators)")
        if not is_mjcf_file(self.model) and self.mjcf is not None:
            raise ValueError(f"mjcf: only for a model read from an MJCF file, not the shipped {self.model!r}")
        return self

    @model_validator(mode="after")
    def _run_length(self):
        n = self.duration / self.control_period
        if n < 1:
            raise ValueError(
                f"control_period: {self.control_period:g} s is longer than the duration {self.duration:g} s"
            )
        if n > MAX_SAMPLES:
            raise ValueError(
                f"duration: {self.duration:g} s at a control period of "
                f"{self.control_period:g} s is {n:.3g} samples; at most {MAX_SAMPLES:.0e}"
            )
        w = self.metrics.window
        if w is not None:
            if not 0 <= w[0] < w[1]:
                raise ValueError(f"metrics.window: [{w[0]:g}, {w[1]:g}] must be [t0, t1] with 0 <= t0 < t1 [s]")
            if w[0] > self.duration - self.control_period:
                raise ValueError(
                    f"metrics.window: starts at {w[0]:g} s, after the run's last "
                    f"sample ({self.duration:g} s run); use t0 < duration"
                )
        return self


#: the longest run a scenario may ask for, in control samples (the record is held in memory)
MAX_SAMPLES = 20_000_000


# ----------------------------------------------------------------------------- loading


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _extended(path: Path, name: str) -> Path:
    """The file ``extends = name`` in ``path`` names: a path beside ``path`` or a shipped
    scenario by name (``.toml`` optional)."""
    shipped = Path(name).name  # a shipped base, by name
    for candidate in (
        path.parent / name,
        path.parent / f"{name}.toml",
        SCENARIOS_DIR / shipped,
        SCENARIOS_DIR / f"{shipped}.toml",
    ):
        if candidate.is_file():
            return candidate
    raise ConfigError(
        f"{path}: extends: {name!r} is neither a file beside it nor a shipped scenario (smc-mj list names them)"
    )


_PARSED: dict = {}  # (path, mtime_ns, size) -> the file's TOML tables, for the runs of a sweep


def _parsed(path: Path) -> dict:
    """A scenario file's TOML (a fresh copy; parsed once per process while the file is
    unchanged: a sweep's runs read the same files again and again)."""
    import copy

    st = path.stat()
    key = (str(path), st.st_mtime_ns, st.st_size)
    if key not in _PARSED:
        if len(_PARSED) > 256:
            _PARSED.clear()
        _PARSED[key] = tomllib.loads(path.read_text())
    return copy.deepcopy(_PARSED[key])


def _read_toml(path: Path, seen=()) -> dict:
    if path in seen:
        raise ConfigError(f"{path}: extends: circular chain {' -> '.join(map(str, seen + (path,)))}")
    try:
        data = _parsed(path)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such scenario file") from None
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: not valid TOML: {err}") from None
    model = data.get("model")
    if isinstance(model, str) and model.endswith(".xml") and not model.startswith(DM_CONTROL):
        data["model"] = str((path.parent / model).resolve())  # beside the file that names it
    if "extends" in data:
        if not isinstance(data["extends"], str):
            raise ConfigError(f"{path}: extends: write a scenario file's path or a shipped scenario's name")
        base = _extended(path, data["extends"])
        inherited = _read_toml(base, seen + (path,))
        inherited.pop("margins", None)  # a margin guards the file that declares it, not its children
        mine, theirs = data.get("controller"), inherited.get("controller")
        if (
            isinstance(mine, dict)
            and isinstance(theirs, dict)
            and mine.get("type", theirs.get("type")) != theirs.get("type")
        ):
            # a controller of another family shares no field with the base's, and the base's
            # thesis cells and insensitive fields describe the base's controller, not this one
            inherited.pop("controller")
            inherited.pop("assumptions", None)  # the base's "warn" is about its own controller
            for key in [k for k in inherited.get("metrics", {}) if k.startswith("thesis_") or k == "insensitive"]:
                inherited["metrics"].pop(key)
        data = _merge(inherited, {k: v for k, v in data.items() if k != "extends"})
    return data


def _set(data: dict, assignment: str, where: str) -> None:
    if "=" not in assignment:
        raise ConfigError(f"{where}: --set {assignment!r}: write field.path=value")
    key, raw = assignment.split("=", 1)
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw  # a bare word is a string
    node = data
    parts = key.strip().split(".")
    for part in parts[:-1]:
        if isinstance(node, list):
            node = _list_item(node, part, key, where)
        else:
            node = node.setdefault(part, {})
        if not isinstance(node, (dict, list)):
            raise ConfigError(f"{where}: --set {key}: {part!r} is not a table or a list")
    if isinstance(node, list):
        _list_item(node, parts[-1], key, where)
        node[int(parts[-1])] = value
    else:
        node[parts[-1]] = value


def _list_item(node: list, part: str, key: str, where: str):
    """``node[int(part)]`` for a dotted path through a list (``perturbations.0.scale``)."""
    if not part.isdigit() or int(part) >= len(node):
        raise ConfigError(f"{where}: --set {key}: {part!r} is not an index of a list of {len(node)} entries")
    return node[int(part)]


def scenario_path(name: str | Path) -> Path:
    """A scenario file: an existing path or a name under ``scenarios/``."""
    p = Path(name)
    if p.exists():
        return p
    cand = SCENARIOS_DIR / (p.name if p.suffix == ".toml" else f"{p.name}.toml")
    if cand.exists():
        return cand
    valid = sorted(f.stem for f in SCENARIOS_DIR.glob("*.toml") if not f.stem.startswith("_"))
    raise ConfigError(f"{name}: no such scenario{did_you_mean(p.stem, valid)}; valid: {', '.join(valid)}")


def _fields_at(loc: tuple, data) -> list[str] | None:
    """The valid field names of the model at ``loc`` (a pydantic error location, whose
    discriminated unions carry the tag), or ``None`` when it cannot be resolved."""
    import typing

    def models_of(ann):
        origin = typing.get_origin(ann)
        if origin is Annotated:
            return models_of(typing.get_args(ann)[0])
        if origin in (Union, getattr(__import__("types"), "UnionType", Union)):
            return [m for a in typing.get_args(ann) for m in models_of(a)]
        if origin is list:
            return [("list", m) for m in models_of(typing.get_args(ann)[0])]
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            return [ann]
        return []

    cands: list = [Scenario]
    for part in loc:
        models = [c for c in cands if isinstance(c, type)]
        lists = [c[1] for c in cands if isinstance(c, tuple)]
        if isinstance(part, int):
            cands = lists
            continue
        tagged = (
            [m for m in models if typing.get_args(m.model_fields.get("type").annotation or ()) == (part,)]
            if all("type" in m.model_fields for m in models) and len(models) > 1
            else []
        )
        if tagged:
            cands = tagged
            continue
        nxt = []
        for m in models:
            if part in m.model_fields:
                nxt += models_of(m.model_fields[part].annotation)
        if not nxt:
            return sorted(models[0].model_fields) if len(models) == 1 else None
        cands = nxt
    models = [c for c in cands if isinstance(c, type)]
    return sorted(models[0].model_fields) if len(models) == 1 else None


def _one_line(err: ValidationError, where: str) -> str:
    e = err.errors()[0]
    loc = ".".join(str(p) for p in e["loc"] if not (isinstance(p, str) and p.endswith("Spec")))
    msg = e["msg"]
    if e["type"] == "extra_forbidden":
        valid = _fields_at(tuple(e["loc"][:-1]), None)
        msg = "unknown field"
        if valid:
            msg += f"{did_you_mean(e['loc'][-1], valid)}; valid: {', '.join(valid)}"
    elif e["type"] == "union_tag_invalid":
        msg = (
            f"unknown type {e['input'].get('type') if isinstance(e['input'], dict) else e['input']!r}; "
            f"valid: {e['ctx']['expected_tags']}"
        )
    msg = msg.removeprefix("Value error, ")
    if not loc and ": " in msg:  # a whole-scenario check names its own field
        return f"{where}: {msg}"
    return f"{where}: {loc or '(top)'}: {msg}"


def load_scenario(name: str | Path, *, overrides=()) -> tuple[Scenario, Path]:
    """Read, merge ``extends``, apply ``--set`` overrides and validate a scenario."""
    path = scenario_path(name)
    data = _read_toml(path)
    for a in overrides:
        _set(data, a, str(path))
    data.pop("extends", None)
    try:
        return Scenario.model_validate(data), path
    except ValidationError as err:
        raise ConfigError(_one_line(err, str(path))) from None


def list_scenarios() -> list[tuple[str, str]]:
    """``(name, description)`` of every shipped scenario."""
    out = []
    for f in sorted(SCENARIOS_DIR.glob("*.toml")):
        if f.stem.startswith("_"):
            continue
        try:
            out.append((f.stem, load_scenario(f)[0].description))
        except SmcMjError as err:
            out.append((f.stem, f"INVALID: {err}"))
    return out


# ----------------------------------------------------------------------------- building


class Built:
    """What :func:`build` makes of a scenario: ``plant``, ``controller``, ``run_kwargs``
    for :func:`smc_mj.harness.runner.run_closed_loop`, the reference ``model`` ``(A_m, b_m,
    x_m0, time_base)`` if any, ``bound_inputs`` for the theoretical bounds, the
    matched/mismatched label of every disturbance (:func:`classify_disturbances`),
    ``actuators`` (``"hardware"``: the MJCF ranges act and the controller applies its
    demand clipped to them; ``"ideal"``: the ranges are lifted) and ``limits``, the
    hardware range in command space (:class:`~smc_mj.control.controllers.saturation.InputLimits`,
    also under ideal actuators, to judge whether the demand would have fitted)."""

    def __init__(self, **kw):
        self.__dict__.update(kw)


def _reference_fn(spec: Scenario, kind: str, plant=None):
    """The controller's reference ``t -> ref``. With no ``reference`` table a plant that
    defines its own (the vehicle's desired yaw rate (5.77)) supplies it."""
    plant_ref = getattr(plant, "reference", None)
    if spec.reference is None and not (kind == "surface" and plant_ref is not None):
        return (lambda t: np.zeros((1, 2))) if kind == "surface" else None
    sig = spec.reference.build() if spec.reference is not None else (lambda t, x=None: plant_ref(t))
    if kind == "model_input":

        def model_input(t):
            return np.array([float(sig(t))])

        if getattr(sig, "vectorised", False) and not getattr(sig, "reads_state", True):
            # the reference at a run's sample times at once (N, 1), as surface_ref.many
            model_input.many = lambda t: np.broadcast_to(np.asarray(sig(t, None), dtype=float), t.shape)[:, None]
        return model_input
    h = 1e-6

    def surface_ref(t):
        return np.array(
            [[float(sig(t)), (float(sig(t + h)) - float(sig(max(t - h, 0.0)))) / (t + h - max(t - h, 0.0))]]
        )

    # the same at a run's sample times at once (N, 2), where the signal takes arrays
    at_once = None
    if spec.reference is None and hasattr(plant, "references"):
        at_once = plant.references
    elif getattr(sig, "vectorised", False) and not getattr(sig, "reads_state", True):
        at_once = lambda t: np.broadcast_to(np.asarray(sig(t, None), dtype=float), t.shape)  # noqa: E731
    if at_once is not None:

        def many(t):
            lo = np.maximum(t - h, 0.0)
            return np.stack([at_once(t), (at_once(t + h) - at_once(lo)) / (t + h - lo)], axis=1)

        surface_ref.many = many
    return surface_ref


def _baseline(c, A, B, T, batch, sensors, where):
    """A baseline controller (:data:`BASELINES`) and its reference model for the
    harness (``(A_m, b_m, x0, "continuous")`` or ``None``)."""
    from smc_mj.control import baseline_design
    from smc_mj.control.controllers.adrc import ADRCController
    from smc_mj.control.controllers.lqr import LQRIntegralController
    from smc_mj.control.controllers.super_twisting import SuperTwistingController

    n = A.shape[0]
    ref_model = None
    if c.model is not None:
        A_m, b_m = c.model.matrices()
        ref_model = (A_m, b_m, c.model.x0)
    observer = None
    if sensors and not isinstance(c, ADRCSpec):
        if len(sensors) != 1 or c.output is None or c.omega_o is None:
            raise ConfigError(
                f"{where}: controller: with measured outputs (sensors) the baseline needs one sensor, "
                "its row (output) and the observer bandwidth (omega_o)"
            )
        # every pole at -omega_o: a Luenberger observer (order 0) or the ESO (a first-order DO)
        eso = c.state_observer == "eso"
        ospec = ObserverSpec(poles=[-c.omega_o] * (n + eso), order=int(eso), kind="do", C=[list(map(float, c.output))])
        observer, _ = _observer(ospec, A, B, T, "continuous", batch)
    if isinstance(c, ADRCSpec):
        if len(sensors) != 1:
            raise ConfigError(
                f"{where}: sensors: ADRC's extended-state observer measures one output; "
                f"give its sensor (sensors = [NAME]), got {len(sensors)}"
            )
        ctl = ADRCController(
            A,
            B,
            c.output,
            omega_c=c.omega_c,
            omega_o=c.omega_o,
            period=T,
            model=ref_model,
            batch=batch,
            setpoint=c.setpoint,
        )
    elif isinstance(c, LQRSpec):
        if c.q is not None:
            Q = np.asarray(c.q, dtype=float)
            if Q.size != n + 1:
                raise ConfigError(f"{where}: controller.q: {Q.size} weights for the {n} states and the integral")
        else:
            Q = baseline_design.lqr_bandwidth_weights(A, B, c.output, c.bandwidth, R=c.r)
        ctl = LQRIntegralController(
            A, B, c.output, Q=Q, R=c.r, period=T, model=ref_model, observer=observer, batch=batch, setpoint=c.setpoint
        )
    else:
        k1, k2 = (c.k1, c.k2) if c.lipschitz is None else baseline_design.super_twisting_gains(c.lipschitz)
        ctl = SuperTwistingController(
            c.s, A, B, k1=k1, k2=k2, period=T, model=ref_model, observer=observer, batch=batch, setpoint=c.setpoint
        )
    model = None if ref_model is None else (*ref_model[:2], c.model.x0, "continuous")
    return ctl, model


def _observer(spec: ObserverSpec, A, B, T, time_base, batch=1):
    from smc_mj.control.design import design_observer
    from smc_mj.control.estimators.dob import disturbance_observer
    from smc_mj.control.estimators.eid import lowpass_eid
    from smc_mj.control.estimators.observers import AugmentedObserver

    A = np.array(spec.A, dtype=float) if spec.A is not None else A
    B = np.array(spec.B, dtype=float) if spec.B is not None else B
    C = np.array(spec.C, dtype=float)
    if spec.order == 0:
        from smc_mj.control.design import observer_gain

        L = observer_gain(A, C, spec.poles)
        return AugmentedObserver(
            A, B, C, L, np.empty((0, 1, C.shape[0])), period=T, time_base=time_base, batch=batch
        ), None
    d = design_observer(A, B, C, spec.poles, order=spec.order, kind=spec.kind, period=T, time_base=time_base)
    if spec.kind == "do":
        return disturbance_observer(A, B, C, d.L, d.J, period=T, time_base=time_base, batch=batch), d
    tau = spec.tau or d.tau
    return lowpass_eid(
        A,
        B,
        C,
        d.L,
        tau=tau,
        order=spec.order,
        period=T,
        time_base=time_base,
        chain=None if (spec.tau or d.tau) else d.chain,
        batch=batch,
    ), d


def build(spec: Scenario, *, where: str = "scenario", batch: int = 1) -> Built:
    """Plant, controller and run arguments of a validated scenario.

    Errors raised while building (a surface with no input gain, an impossible pole
    set, an unknown joint...) are one line prefixed with ``where``. ``batch`` sizes the
    controller for that many runs advanced together (:func:`smc_mj.harness.runner.run_batched`).
    """
    try:
        return _build(spec, where, batch)
    except (ConfigError, ModelError) as err:
        msg = str(err)
        raise type(err)(msg if msg.startswith(where) else f"{where}: {msg}") from None


def _build(spec: Scenario, where: str, batch: int = 1) -> Built:
    from smc_mj.control.controllers import laws
    from smc_mj.control.delta import delta_model
    from smc_mj.control.estimators.ude import UDEParams
    from smc_mj.harness.disturbances import BodyWrench, JointForce, Matched, SensorCorruption
    from smc_mj.plants import analytic
    from smc_mj.plants.models import make_plant
    from smc_mj.plants.perturb import Perturbation, apply_perturbations
    from smc_mj.plants.variants import ecp220_variant

    source = None
    analytic_run = spec.model in ANALYTIC_MODELS
    if analytic_run:
        for field in ("variant", "perturbations", "disturbances"):
            if getattr(spec, field):
                raise ConfigError(
                    f"{where}: {field}: the analytic {spec.model} has its uncertainty "
                    "and disturbance in its equations; use the analytic table"
                )
        opts = spec.analytic or AnalyticSpec()
        wrong = sorted(opts.model_fields_set - set(ANALYTIC_FIELDS[spec.model]))
        if wrong:
            raise ConfigError(
                f"{where}: analytic.{wrong[0]}: not an option of {spec.model}; valid: "
                f"{', '.join(ANALYTIC_FIELDS[spec.model])}"
            )
        kw = {k: getattr(opts, k) for k in ANALYTIC_FIELDS[spec.model]}
        make = analytic.ch3_example_plant if spec.model == "ch3_example" else analytic.pendulum_plant
        plant = make(control_period=spec.control_period, **kw)
    else:
        if spec.analytic is not None:
            raise ConfigError(f"{where}: analytic: only for the analytic models ({', '.join(ANALYTIC_MODELS)})")
        if spec.variant is not None:
            if spec.model != "ecp220":
                raise ConfigError(f"{where}: variant: only the ecp220 has variants")
            source = ecp220_variant(**spec.variant.model_dump())
        plant_kw = {}
        for model_name, field in PLANT_OPTIONS.items():
            opts = getattr(spec, field)
            if opts is not None and spec.model != model_name:
                raise ConfigError(f"{where}: {field}: only for model {model_name!r}")
            if spec.model == model_name:
                plant_kw["options"] = opts.options() if opts is not None else None
        if spec.mjcf is not None:
            from smc_mj.plants.generic import MJCFPlant

            plant = MJCFPlant(
                mjcf_file(spec.model),
                control_period=spec.control_period,
                joints=spec.mjcf.joints,
                actuators=spec.mjcf.actuators,
                outputs=spec.mjcf.outputs,
                operating_point=spec.mjcf.operating_point,
            )
        else:
            plant = make_plant(spec.model, control_period=spec.control_period, source=source, **plant_kw)
        apply_perturbations(plant.model, [Perturbation(**p.model_dump()) for p in spec.perturbations], where=where)
    if analytic_run and spec.actuators == "hardware":
        raise ConfigError(
            f"{where}: actuators: the analytic {spec.model} has no hardware; use 'ideal' (or leave it out)"
        )
    actuators = spec.actuators or ("ideal" if analytic_run else "hardware")
    hardware = None if analytic_run else plant.command_limits()
    if actuators == "ideal" and not analytic_run:
        plant.lift_limits()
    view = plant.view(spec.view)
    if len(spec.x0) != len(view.names):
        raise ConfigError(
            f"{where}: x0: {len(spec.x0)} values for the {len(view.names)} states "
            f"{', '.join(view.names)} of view {view.name!r}"
        )
    A, B = view.A, view.B[:, 0]
    T = spec.control_period
    c = spec.controller
    _check_dimensions(spec, view, where)
    ude = lambda u: None if u is None else UDEParams(u.tau, u.order)  # noqa: E731
    model = None
    truth = None
    sensors = list(spec.sensors)
    design = None
    nominal = None  # the nonlinear nominal (f, g) of (3.5), when the law uses one
    control_model = (A, view.B)
    reset_kw = {}
    if isinstance(c, BoundaryLayerSpec):
        ctl = laws.boundary_layer_smc(
            c.s, A, B, k=c.k, rho=c.rho, eps=c.eps, period=T, inner=c.inner, ude=ude(c.ude), alpha=c.alpha, batch=batch
        )
        reset_kw["literal_ude_start"] = c.literal_start
        ref_kind = None
    elif isinstance(c, ModelFollowingSpec):
        A_m, b_m = c.model.matrices()
        model = (A_m, b_m, c.model.x0, "continuous")
        if c.observer is not None and c.ude is not None:
            raise ConfigError(
                f"{where}: controller: give ude (state feedback) or observer (estimated states), not both"
            )
        if c.observer is not None:
            obs, design = _observer(c.observer, A, B, T, "continuous", batch)
            ctl = laws.observer_model_following(obs, A_m, b_m, k=c.k, period=T, batch=batch)
            control_model = (obs.A, obs.B)  # the law is designed on the observer's model
        else:
            if c.ude is None:
                raise ConfigError(f"{where}: controller.ude: model following needs a UDE or an observer")
            if c.nominal == "linear":
                nom_kw = {"A": A, "B": B}
            else:
                nom = analytic.InvertedPendulum() if c.nominal == "pendulum" else analytic.Ch3Example()
                f, g = nom.f, nom.g
                nominal = (f, g)
                nom_kw = {"f": f, "g": g}
                bvec = np.asarray(c.b, dtype=float)

                def truth(x, xd, u, f=f, g=g, bvec=bvec):
                    """e of (3.5): b^T (x' - f - g u) / (b^T g)."""
                    gb = float(g(x) @ bvec)
                    return np.array([float((xd - f(x) - g(x) * u[0]) @ bvec) / gb])

            ctl = laws.model_following_ude(c.b, A_m, b_m, **nom_kw, k=c.k, ude=ude(c.ude), period=T, batch=batch)
        ref_kind = "model_input"
    elif isinstance(c, SMCEIDSpec):
        obs, design = _observer(c.observer, A, B, T, "continuous", batch)
        if c.sliding_poles is not None:  # the surface designed on the observer's (A, B)
            from smc_mj.control.design import sliding_surface

            S = [float(v) for v in sliding_surface(obs.A, obs.B, c.sliding_poles)]
            c = c.model_copy(update={"S": S})
            spec = spec.model_copy(update={"controller": c})
        ctl = laws.smc_with_eid(obs, c.S, k_l=c.k_l, k_s=c.k_s, eps=c.eps, alpha=c.alpha, period=T, batch=batch)
        ref_kind = "surface"
    elif isinstance(c, BASELINES):
        ctl, model = _baseline(c, A, B, T, batch, sensors, where)
        ref_kind = "model_input" if model is not None else None
    else:
        A_m, b_m = c.model.matrices()
        Ad, Bd = delta_model(A, B, T)
        Amd, bmd = delta_model(A_m, b_m, T)
        model = (Amd, bmd[:, 0], c.model.x0, "delta")
        control_model = (Ad, Bd)
        obs = None
        if c.observer is not None:
            obs, design = _observer(c.observer, Ad, Bd[:, 0], T, "delta", batch)
        ctl = laws.delta_model_following(
            Ad, Bd[:, 0], Amd, bmd[:, 0], k=c.k, period=T, ude=ude(c.ude), observer=obs, batch=batch
        )
        ref_kind = "model_input"
    ctl.limits = hardware if actuators == "hardware" else None
    obs_used = getattr(ctl, "observer", None)
    if obs_used is not None and truth is None and not isinstance(c, DeltaSpec):
        from smc_mj.harness.runner import LinearTruth

        truth = LinearTruth(obs_used.A, obs_used.B)  # e of the observer's own model (3.43)/(4.3)

    if obs_used is not None:
        if not sensors:
            raise ConfigError(
                f"{where}: sensors: an observer-based controller needs the measured "
                "sensors (the rows of observer.C in order)"
            )
        ospec = c if isinstance(c, BASELINES) else getattr(c, "observer", None)  # where x_hat0, d_hat0 are
        reset_kw["x_hat0"] = (
            np.zeros(len(view.names))
            if ospec is None or ospec.x_hat0 is None
            else np.asarray(ospec.x_hat0, dtype=float)
        )
        if ospec is not None and ospec.d_hat0 is not None:
            if len(ospec.d_hat0) != obs_used.order * obs_used.m:
                raise ConfigError(
                    f"{where}: controller.observer.d_hat0: {len(ospec.d_hat0)} values "
                    f"for a chain of order {obs_used.order} with {obs_used.m} input(s)"
                )
            reset_kw["d_hat0"] = np.asarray(ospec.d_hat0, dtype=float)
    chan = []
    for i, dsp in enumerate(spec.disturbances):
        sig = dsp.signal.build()
        label = dsp.label or f"{dsp.channel}_{dsp.target}_{i}"
        if dsp.channel == "matched":
            chan.append(Matched(dsp.target, sig, label=label))
        elif dsp.channel == "joint":
            chan.append(JointForce(dsp.target, sig, label=label))
        else:
            chan.append(BodyWrench(dsp.target, sig, force=dsp.force, torque=dsp.torque, point=dsp.point, label=label))
    run_kwargs = dict(
        duration=spec.duration,
        x0=np.array(spec.x0, dtype=float),
        sensors=sensors or None,
        reference=_reference_fn(spec, ref_kind, plant),
        corruptions=[
            SensorCorruption(tuple(m.sensors), m.noise_std, m.bias, m.quantum, m.delay) for m in spec.measurement
        ],
        seed=spec.seed,
        controller_reset=reset_kw,
        truth=truth,
    )
    if not analytic_run:
        run_kwargs.update(view=view.name, disturbances=chan)
    directions = {} if analytic_run else disturbance_directions(plant, view, chan, x0=spec.x0)
    labels = {k: _label(view, v) for k, v in directions.items()}
    violations = check_assumptions(
        spec, view, ctl, chan, directions, labels, model=model, control_model=control_model, nominal=nominal
    )
    if violations and spec.assumptions == "enforce":
        raise ConfigError(f'{where}: {violations[0].line()} (or set assumptions = "warn" to run outside it)')
    return Built(
        plant=plant,
        view=view,
        controller=ctl,
        run_kwargs=run_kwargs,
        model=model,
        design=design,
        spec=spec,
        analytic=analytic_run,
        actuators=actuators,
        limits=hardware,
        labels=labels,
        violations=violations,
        nominal=nominal,
    )


def check_assumptions(
    spec: Scenario, view, ctl, channels, directions, labels, *, model, control_model, nominal=None
) -> list:
    """The thesis' checkable assumptions that apply to the scenario's controller
    (:mod:`smc_mj.control.assumptions`): 2.1 and 2.2 for the boundary-layer SMC of ch. 2, 3.1 and
    3.3 for model following, 4.1 for every EID observer (chs. 3-5), 6.3 and 6.4 for the
    delta-operator design. ``control_model``: the ``(A, B)`` the law is designed on
    (delta-domain for ch. 6); ``nominal``: the nonlinear ``(f, g)`` of (3.5) if used."""
    from smc_mj.control import assumptions as asm

    c = spec.controller
    out = []
    if isinstance(c, BoundaryLayerSpec):
        out += asm.matching(labels, assumption="2.1")
        out += asm.switching_gain(c.rho, matched_peak(spec, view, channels, directions, labels))
    elif isinstance(c, (ModelFollowingSpec, DeltaSpec)):
        A_m, b_m = model[0], model[1]
        delta = isinstance(c, DeltaSpec)
        out += asm.matching(labels, assumption="3.1" if not delta else "6.1")
        if nominal is not None:
            f, g = nominal
            x0 = np.asarray(spec.x0, dtype=float)
            r = np.random.default_rng(0).uniform(-1.0, 1.0, (16, x0.size))
            pts = np.vstack([x0, x0 + r * (np.abs(x0) + 1.0)])
            out += asm.model_matching_nonlinear(f, g, A_m, np.asarray(b_m).reshape(-1), pts)
        else:
            A, Bm = control_model
            out += asm.model_matching(Bm, A - A_m, np.asarray(b_m).reshape(-1, 1), assumption="6.3" if delta else "3.3")
    obs = getattr(ctl, "observer", None)
    if obs is not None and obs.order >= 1:
        out += asm.eid_existence(obs.A, obs.B, obs.C, assumption="6.4" if isinstance(c, DeltaSpec) else "4.1")
    return out


def matched_peak(spec: Scenario, view, channels, directions, labels) -> float:
    """``max_t |e(0, t)|`` [input unit]: the matched disturbances' peak as the control
    model sees it (``B^+`` of each channel's direction times its signal at ``x = 0``,
    sampled at the control period). Channels with noise (unbounded) are left out."""
    from smc_mj.harness.disturbances import Noise

    Bp = np.linalg.pinv(view.B)
    t = np.arange(0.0, spec.duration + 0.5 * spec.control_period, spec.control_period)
    total = np.zeros(t.size)
    x = np.zeros(len(view.names))
    for ch in channels:
        if labels.get(ch.label) != "matched" or _contains(ch.signal, Noise):
            continue
        gain = float((Bp @ directions[ch.label])[0])
        sig = ch.signal.bind(np.random.default_rng(spec.seed))
        try:  # the signals written with numpy take the whole time grid at once
            values = np.broadcast_to(np.asarray(sig(t, x), dtype=float), t.shape)
        except (ValueError, TypeError):  # a scalar-only signal (pulse, step)
            values = np.array([float(sig(tk, x)) for tk in t])
        total += gain * values
    return float(np.max(np.abs(total))) if t.size else 0.0


def _contains(signal, kind) -> bool:
    if isinstance(signal, kind):
        return True
    return any(_contains(p, kind) for p in getattr(signal, "terms", ()))


def _check_dimensions(spec: Scenario, view, where: str) -> None:
    """Every vector and matrix of the controller against the view's state dimension."""
    n = len(view.names)
    states = f"the {n} states {', '.join(view.names)} of view {view.name!r}"
    c = spec.controller
    for field in ("s", "b", "S", "output", "setpoint", "x_hat0"):
        check_vector(where, f"controller.{field}", getattr(c, field, None), n, states)
    model = getattr(c, "model", None)
    if model is not None:
        if model.A_m is not None:
            check_vector(where, "controller.model.A_m", model.A_m, n, states)
        check_vector(where, "controller.model.x0", model.x0, n, states)
    o = getattr(c, "observer", None)
    if o is not None:
        if len(o.C[0]) != n:
            raise ConfigError(f"{where}: controller.observer.C: {len(o.C[0])} columns for {states}")
        if o.A is not None:
            check_vector(where, "controller.observer.A", o.A, n, states)
        for field in ("B", "x_hat0"):
            check_vector(where, f"controller.observer.{field}", getattr(o, field), n, states)
        if len(o.poles) > MAX_DIM:
            raise ConfigError(f"{where}: controller.observer.poles: {len(o.poles)} poles; at most {MAX_DIM}")
        if len(spec.sensors) not in (0, len(o.C)):
            raise ConfigError(
                f"{where}: sensors: {len(spec.sensors)} sensors for the {len(o.C)} "
                "rows of controller.observer.C (one sensor per row, in order)"
            )


def classify_disturbances(plant, view, channels, *, x0=None) -> dict[str, str]:
    """Label each disturbance matched or mismatched *relative to the control model*:
    its input direction in the view (:func:`disturbance_directions`) against range(B).
    A disturbance with no direct effect on the view's ``x'`` (it acts through dynamics
    the model leaves out) is mismatched."""
    return {k: _label(view, v) for k, v in disturbance_directions(plant, view, channels, x0=x0).items()}


def _label(view, direction) -> str:
    """ "matched" when the direction lies in range(B) (to rounding), else "mismatched"."""
    from smc_mj.control.assumptions import range_residual

    if not np.linalg.norm(direction) > 0:
        return "mismatched"
    return "matched" if range_residual(view.B, direction) <= 1e-6 else "mismatched"


def disturbance_directions(plant, view, channels, *, x0=None) -> dict[str, np.ndarray]:
    """Each channel's input direction in the view: the change of ``x'`` a unit value of
    its signal causes in MuJoCo (at the view's origin, or the plant's state at ``x0``
    for a nonlinear view)."""
    import mujoco

    from smc_mj.harness.disturbances import DisturbanceSet

    out = {}
    for ch in channels:
        if hasattr(view, "Sq"):
            d = mujoco.MjData(plant.model)
            d.qpos[:], d.qvel[:] = view.lift(np.zeros(len(view.names)))
        else:  # a nonlinear view: the plant's own initial state at x0
            plant.reset_view(np.zeros(len(view.names)) if x0 is None else x0)
            d = copy.copy(plant.data)
            d.qfrc_applied[:], d.xfrc_applied[:] = 0.0, 0.0  # the channel's effect alone
        unit = type(ch)(**{**ch.__dict__, "signal": _Unit()})
        ds = DisturbanceSet(plant, [unit], rng=np.random.default_rng(0))
        ds.set_state(np.zeros((1, len(view.names))))
        mujoco.mj_forward(plant.model, d)
        base = view.rate(d).copy()
        ds.write_control(d, 0.0, np.zeros(len(plant.act_ids)))
        ds.apply_forces(d)
        mujoco.mj_forward(plant.model, d)
        out[ch.label] = view.rate(d) - base
    return out


class _Unit:
    """A unit signal for probing a channel's input direction."""

    def bind(self, rng):
        return self

    def __call__(self, t, x=None):
        return 1.0


def model_states(built: Built, t, ref) -> np.ndarray | None:
    """States of the reference model driven by the recorded ``u_m`` (``ref (N, 1)``).

    Continuous models are advanced exactly under ZOH; delta-domain models by their
    own recursion. ``None`` when the scenario has no reference model.
    """
    if built.model is None:
        return None
    from smc_mj.control.sampled import SampledLTI

    A_m, b_m, x0, time_base = built.model
    blk = SampledLTI(A_m, np.asarray(b_m).reshape(-1, 1), period=built.spec.control_period, time_base=time_base)
    blk.reset(None if x0 is None else np.asarray(x0, dtype=float))
    ref = np.asarray(ref, dtype=float).reshape(len(t), -1)
    if ref.shape[1] == 0:  # no reference signal: the model's free response (u_m = 0)
        ref = np.zeros((len(t), 1))
    return blk.responses(ref)


def tracking_error(built: Built, rec) -> np.ndarray | None:
    """The tracking error the scenario is judged by: first state minus the reference
    model's (model following), the true ``S x - r`` (SMC + EID), or ``None``; a
    scenario's ``metrics.tracking_output`` row ``c`` makes it the regulated output
    ``c x`` instead."""
    row = built.spec.metrics.tracking_output
    if row is not None:
        if len(row) != rec.x.shape[1]:
            raise ConfigError(f"metrics.tracking_output: {len(row)} values for {rec.x.shape[1]} states")
        return rec.x @ np.asarray(row, dtype=float)
    xm = model_states(built, rec.t, rec.ref)
    if xm is not None:
        return rec.x[:, 0] - xm[:, 0]
    c = built.spec.controller
    if isinstance(c, SMCEIDSpec):
        S = np.asarray(c.S if c.S is not None else c.observer.C[0], dtype=float)
        return rec.x @ S - rec.ref[:, 0]
    return None


def run_units(built: Built, bound=None) -> dict[str, str]:
    """Each metric's unit for this scenario's run (:func:`smc_mj.harness.metrics.metric_units`):
    sigma's from the controller's surface, the tracking error's from what
    :func:`tracking_error` measures."""
    from smc_mj.harness.metrics import metric_units, surface_weights

    row, c = built.spec.metrics.tracking_output, built.spec.controller
    if row is None and isinstance(c, SMCEIDSpec) and built.model is None:
        row = c.S if c.S is not None else c.observer.C[0]
    return metric_units(
        built.view,
        sigma_weights=surface_weights(getattr(built.controller, "surface", None)),
        tracking_weights=row,
        bound_order=bound.order if bound is not None else None,
    )


def ude_gain(built: Built, rec=None) -> float:
    """The input gain ``s b`` the first-order UDE's error equation sees ((2.47)-(2.48)):
    the surface times the input column in the boundary layer; ``b^T g(x)`` for the
    state-feedback model following, at its largest over ``rec``'s states (at ``x0``
    before a run) when the nominal model is nonlinear."""
    c = built.spec.controller
    if isinstance(c, BoundaryLayerSpec):
        return float(np.asarray(c.s) @ built.view.B[:, 0])
    b = np.asarray(c.b, dtype=float)
    if built.nominal is None:
        return abs(float(b @ built.view.B[:, 0]))
    X = np.atleast_2d(np.asarray(built.spec.x0 if rec is None else rec.x, dtype=float))
    return float(np.max(np.abs(np.asarray(built.nominal[1](X)) @ b)))


def theory_limit(built: Built, field: str, direction: str, *, mu: float | None = None, rec=None) -> dict | None:
    """Where the thesis' theory bounds a margin, its limit for ``field`` moved in
    ``direction``: ``{"field", "direction", "limit", "source"}``, or ``None`` where it
    speaks not.

    * The first-order UDE's ``tau`` up: the Lyapunov argument of (2.47)-(2.48) needs
      ``tau < 2/|s b|``; in the boundary layer, given ``mu`` (the bound on ``|e'|``,
      measured in the scenario's run), the loop stays in the layer while the (2.48)
      bound ``|s b| mu / (k (1/tau - |s b|/2))`` is below ``eps``, i.e. ``tau < 1 /
      (|s b| mu / (k eps) + |s b|/2)``; the smaller of the two.
    * The delta-domain design's ``control_period`` up: every designed eigenvalue in the
      circle of centre ``-1/T``, radius ``1/T`` (section 6.6) and ``k < 2/T`` (6.29).

    These are sufficient conditions of proofs, so a physics margin beyond them is
    expected; one inside them is a finding."""
    from smc_mj.control.design import delta_period_limit, ude_tau_limit

    c = built.spec.controller
    if direction != "up":
        return None
    ude = getattr(c, "ude", None)
    if (
        field == "controller.ude.tau"
        and ude is not None
        and ude.order == 1
        and getattr(c, "observer", None) is None
        and isinstance(c, (BoundaryLayerSpec, ModelFollowingSpec))
    ):
        sb = abs(ude_gain(built, rec))
        limit, source = ude_tau_limit(sb), "(2.47)-(2.48): 1/tau > |s b|/2"
        if isinstance(c, BoundaryLayerSpec) and mu is not None and np.isfinite(mu) and mu > 0:
            layer = 1.0 / (sb * mu / (c.k * c.eps) + sb / 2)
            if layer < limit:
                limit = layer
                source = (
                    f"(2.48): the sigma bound inside the layer eps = {c.eps:g} "
                    f"(mu = {mu:.4g} measured in the scenario's run)"
                )
        return {"field": field, "direction": direction, "limit": float(limit), "source": source}
    if field == "control_period" and isinstance(c, DeltaSpec):
        poles = list(c.observer.poles) if c.observer is not None else []
        return {
            "field": field,
            "direction": direction,
            "limit": delta_period_limit(poles, k=c.k),
            "source": "section 6.6: observer eigenvalues in the circle (-1/T, 1/T); (6.29): k < 2/T",
        }
    return None


def bound_for(built: Built, rec=None):
    """:func:`theorem_bound`, or ``None`` where the error system that theorem bounds is
    not stable at this design (a delta design sampled beyond its stability circle, an
    observer whose poles were moved into the right half-plane by a sweep): there the
    theorem gives no bound, and the run is still scored on everything else."""
    from smc_mj.errors import NotStable

    try:
        return theorem_bound(built, rec)
    except NotStable:
        return None


def theorem_bound(built: Built, rec=None):
    """The run's theoretical bounds (:class:`smc_mj.harness.metrics.Bound`) from the design
    helpers, or ``None`` when the thesis proves none for the design: (2.47)-(2.48) for the
    first-order UDE in the layer and (carried over, ``s b -> b^T g(x)`` at its largest over
    the run's states) for the state-feedback model following with the first-order UDE;
    for the composite observers, the L1 gains (:func:`smc_mj.control.design.error_system_gains`)
    of the error systems the theorems bound ((3.58) with (3.70) and (3.78) for the
    model-following observer-controller, (4.16) with (4.61)/(5.58) for SMC + EID/DO,
    (6.66) with (6.55) in the delta domain), with the theorems' own Lyapunov chains kept
    in ``Bound.theorem``. ``rec``: the run (:class:`smc_mj.harness.runner.Record`), whose peaks of
    the error systems' other inputs (:func:`bound_inputs`: the mismatched residual, the
    held measurement and input) enter the composite bounds (``Bound.inputs``), and whose
    states the state-feedback bound reads; ``None``: before a run (``mu``'s part alone)."""
    from smc_mj.control.design import (
        eid_layer_bound,
        eid_sigma_bound,
        error_system_gains,
        lyapunov_bound,
        model_following_bound,
        observer_sigma_bound,
        ude_bounds,
    )
    from smc_mj.control.estimators.observers import augmented_pair, stack_gains
    from smc_mj.harness.metrics import Bound

    c = built.spec.controller
    T = built.spec.control_period
    mu = built.spec.metrics.mu
    feedback = isinstance(c, ModelFollowingSpec) and c.observer is None
    if (feedback or isinstance(c, BoundaryLayerSpec) and c.inner == "ude") and c.ude and c.ude.order == 1:
        # (2.47)-(2.48): sigma' = -k sigma + s b e~ and e~' = -e~/tau + e'. For the
        # state-feedback law (3.9)-(3.29) s b -> b^T g(x), taken at its largest over the
        # run's states (the thesis states no ch. 3 bound for this law)
        sb = abs(ude_gain(built, rec))
        if not (1.0 / c.ude.tau > sb / 2 and c.k > sb / 2):
            return None  # the Lyapunov argument of (2.47)-(2.48) needs both
        return Bound(
            1,
            lambda m: ude_bounds(sb, c.k, c.ude.tau, m)[0],
            lambda m: ude_bounds(sb, c.k, c.ude.tau, m)[1],
            allowance=T / c.ude.tau,
            mu=mu,
            source="(2.47)-(2.48)" + (" with s b -> b^T g(x)" if feedback else ""),
        )
    if built.design is not None:
        obs = built.controller.observer
        M = built.design.error_matrix
        n = obs.A.shape[0]
        _, G, E = augmented_pair(obs.A, obs.B, obs.C, obs.order)
        if obs.order == 0:
            return None  # no chain, no estimate of e: the theorems bound nothing here
        delta = built.model is not None and built.model[3] == "delta"
        peaks = {} if rec is None else bound_inputs(built, rec, obs, delta=delta)

        def gain(name, m):
            return sum(g * (m if ch == "mu" else peaks.get(ch, 0.0)) for ch, g in gains[name].items())

        lam1 = lambda m: lyapunov_bound(M, E, m)  # noqa: E731
        J = built.design.L
        K = stack_gains(obs.L, obs.K_chain)
        tracking = theorem = None
        if isinstance(c, (ModelFollowingSpec, DeltaSpec)):
            # (3.70)/(6.55): sigma^' = -k sigma^ + B^T J C x~ (the law's surface is B^T x^:
            # (3.52)); (3.78) for the continuous law
            b = Bo = obs.B[:, 0]
            model = None
            if not delta:
                A_m = built.model[0]
                L_match = np.linalg.pinv(obs.B) @ (obs.A - A_m)  # Assumption 3.3: A - A_m = B L
                beta = float(b @ Bo)
                model = (A_m, Bo, L_match, c.k / beta)
            gains = error_system_gains(
                M, E, n, drive=b @ J @ G, k=c.k, model=model, period=T if delta else None, K=K, drive_y=b @ J
            )
            sigma = lambda m: gain("sigma", m)  # noqa: E731
            if model is not None:
                tracking = lambda m: gain("tracking", m)  # noqa: E731
                src = "(3.58), (3.70), (3.78)"

                def theorem(m):
                    l3 = observer_sigma_bound(b, J, obs.C, c.k, lam1(m))
                    return (
                        lam1(m),
                        l3,
                        model_following_bound(A_m, Bo, L_match, k=c.k, beta=beta, lambda1=lam1(m), lambda3=l3),
                    )
            else:
                src = "(6.66), (6.55)"

                def theorem(m):
                    return lam1(m), observer_sigma_bound(b, J, obs.C, c.k, lam1(m)), None
        elif isinstance(c, SMCEIDSpec):
            S = np.asarray(c.S if c.S is not None else c.observer.C[0], dtype=float)
            gains = error_system_gains(M, E, n, drive=S @ J @ G, K=K, drive_y=S @ J)
            sigma = lambda m: eid_layer_bound(gain("drive", m), c.k_l, c.k_s, c.eps)  # noqa: E731
            src = "(4.16), (4.61)/(5.58)"

            def theorem(m):
                return lam1(m), eid_sigma_bound(S, J, obs.C, c.k_l, c.k_s, c.eps, lam1(m)), None
        else:
            return None
        rate = 0.0 if delta else float(np.max(np.abs(np.linalg.eigvals(M))))
        return Bound(
            obs.order,
            lambda m: gain("e_tilde", m),
            sigma,
            allowance=T * rate,
            mu=mu,
            source=src + ": the L1 gains of the error system (the theorem's chain in bound_*_theorem)",
            tracking=tracking,
            theorem=theorem,
            inputs=peaks,
        )
    return None


def bound_inputs(built: Built, rec, obs, *, delta: bool = False) -> dict[str, float]:
    """The peaks over the judged samples (:func:`smc_mj.harness.metrics.judged_mask`) of the inputs
    a composite observer's error system has besides ``d^j e/dt^j``
    (:func:`smc_mj.control.design.error_system_gains`' channels), zero where the theorems' setting
    holds exactly:

    * ``"residual"``: ``||x' - A x - B (u + e)||``, what the matching conditions leave out
      (the model ``(A, B)`` with the recorded lumped uncertainty ``e`` explains the rest);
    * ``"hold_y"``: ``C x(t) - y_k``, the measurement the sampled observer holds over a
      period: ``||C x_k - y_k||`` (sensor noise, a sensor that is not ``C x``) plus half of
      ``||C (x_(k+1) - x_k)||``, the ramp's mean (a ramp of slope ``y'`` over ``[0, T)``
      acts through a filter much slower than ``T`` as its mean ``y' T / 2``; the
      neglected sawtooth is O(T |eig|), the sampling allowance);
    * ``"hold_u"``: half of ``|u_(k+1) - u_k|``, the input held against the law run
      continuously (the same ramp argument).

    ``delta``: a delta-domain observer ``(A, B)`` ((6.55)): ``r = (x_(k+1) - x_k)/T - A x_k
    - B (u_k + e_k)`` and ``"hold_y"`` the sensor's error alone (nothing is held between
    samples).
    """
    from smc_mj.harness.metrics import judged_mask

    ok = judged_mask(rec.t, rec.ref, rec.e, built.spec.metrics.window, built.spec.metrics.settle)
    nxt = np.append(ok[1:], False) & ok  # samples whose successor is judged too
    A, B, C = obs.A, obs.B, obs.C
    if delta:
        T = built.spec.control_period
        r = np.diff(rec.x, axis=0) / T - rec.x[:-1] @ A.T - (rec.u[:-1] + rec.e[:-1]) @ B.T
    else:
        r = rec.x_dot - rec.x @ A.T - (rec.u + rec.e) @ B.T
    sensor = np.linalg.norm(rec.x @ C.T - rec.y, axis=1)
    ramp_y = np.linalg.norm(np.diff(rec.x, axis=0) @ C.T, axis=1) / 2.0
    ramp_u = np.abs(np.diff(rec.u[:, 0])) / 2.0

    def peak(v, mask):
        v = v[mask[: len(v)]]
        return float(np.max(v)) if v.size and np.isfinite(v).all() else 0.0

    if delta:
        return {"residual": peak(np.linalg.norm(r, axis=1), nxt), "hold_y": peak(sensor, ok), "hold_u": 0.0}
    return {
        "residual": peak(np.linalg.norm(r, axis=1), ok),
        "hold_y": peak(sensor, ok) + peak(ramp_y, nxt),
        "hold_u": peak(ramp_u, nxt),
    }


def run_metrics(built: Built, rec, *, bound=...) -> dict:
    """The metrics of a finished run of ``built`` (:func:`smc_mj.harness.metrics.compute` with the
    scenario's window, tracking error, bound, set point, output estimation error and
    the plant's own results). ``bound``: the run's :func:`bound_for`, when the caller already
    has it (``None`` is "no bound"; omitted, it is computed here)."""
    from smc_mj.harness import metrics as metrics_mod

    obs = getattr(built.controller, "observer", None)
    y_tilde = None
    if obs is not None and rec.y.shape[1] == obs.C.shape[0] and np.isfinite(rec.x_hat).all():
        y_tilde = rec.y - rec.x_hat @ obs.C.T
    plant_m = {} if built.analytic else built.plant.run_metrics(rec)
    lim = getattr(built, "limits", None)
    limits = None
    if lim is not None and lim.bounded:
        lo, hi = zip(*(lim.bounds(t) for t in rec.t), strict=True) if lim.offset is not None else (lim.lo, lim.hi)
        limits = (np.asarray(lo), np.asarray(hi))
    return metrics_mod.compute(
        rec,
        window=built.spec.metrics.window,
        limits=limits,
        tracking=tracking_error(built, rec),
        bound=bound_for(built, rec) if bound is ... else bound,
        x1_reference=built.spec.metrics.x1_reference,
        y_tilde=y_tilde,
        settle=built.spec.metrics.settle,
        discrete_gain=(built.spec.controller.k if isinstance(built.spec.controller, DeltaSpec) else None),
        plant_metrics={k: v for k, v in plant_m.items() if k in metrics_mod.PLANT_METRICS},
    )
