"""The scenario schema (pydantic, ``extra="forbid"``): :class:`Scenario` and its tables other than
the controller's (disturbances, corruption, perturbations, variants, the ABS rig and the vehicle,
metrics, the analytic models, margins, MJCF views, robustness)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import BeforeValidator, Field, SerializeAsAny, field_validator, model_validator

from smc_mj.errors import ConfigError, did_you_mean
from smc_mj.families import FamilySpec, NonNegFloat, PositiveFloat, Strict, Vec3, validate_spec
from smc_mj.plants.registry import PLANTS
from smc_mj.scenario.fields import SignalSpec, valid_checks

#: a controller table, validated by the ``Spec`` of the family its ``type`` names
ControllerSpec = Annotated[SerializeAsAny[FamilySpec], BeforeValidator(validate_spec)]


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
    thesis' tau = 1 ms); ``bounds``: ``"enforce"`` (a violated theorem bound fails the
    run's checks) or ``"report"`` (it is shown, in red, and fails nothing)."""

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
    bounds: Literal["enforce", "report"] = "enforce"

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


#: every ``model`` a scenario may name besides an MJCF file: the shipped MuJoCo plants (the
#: registry's, one module each) and the analytic models
SHIPPED_MODELS = (*PLANTS, *ANALYTIC_MODELS)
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
