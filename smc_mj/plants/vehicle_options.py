"""The single-track vehicle's options: the driver's manoeuvre (the lane changes, the steps and
the speed profile), the plant's options (speed, command, tyres, steering rate limit) and its
lateral view ``[beta, r]`` (5.76)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from smc_mj.errors import ConfigError
from smc_mj.plants.model_plant import ModelPlant
from smc_mj.plants.mujoco_plant import NonlinearView

SPEED_RATE_STEP = 1e-6  # [s] the central difference of the speed profile's rate
SMOOTH_PEAK = 2.0 * (3.0**0.5 / 2.0) ** 3 * 0.5  # max of sin(2 pi s) sin^2(pi s), at s = 1/3


@dataclass(frozen=True)
class Manoeuvre:
    """Driver front-wheel angle [rad] over time [s] (see module docstring)."""

    kind: str = "dlc"
    shape: str = "sine"
    amplitude: float = 0.02
    period: float = 3.0
    start: float = 1.0
    hold: float = 1.0

    def __post_init__(self):
        if self.kind not in ("slc", "dlc", "none"):
            raise ConfigError(f"vehicle.manoeuvre: unknown {self.kind!r}; valid: slc, dlc, none")
        if self.shape not in ("sine", "smooth"):
            raise ConfigError(f"vehicle.manoeuvre.shape: unknown {self.shape!r}; valid: sine, smooth")

    def _sine(self, t, t0):
        s = (t - t0) / self.period
        if isinstance(s, float):  # a scalar time: the same operations, without the arrays
            return self.amplitude * self._wave(s) if 0 <= s <= 1 else 0.0
        out = np.zeros_like(s)
        inside = (s >= 0) & (s <= 1)  # the wave only where it is on (a run's samples at once)
        out[inside] = self.amplitude * self._wave(s[inside])
        return out

    def _wave(self, s):
        wave = np.sin(2 * np.pi * s)
        if self.shape == "smooth":
            wave = wave * np.sin(np.pi * s) ** 2 / SMOOTH_PEAK
        return wave

    def __call__(self, t):
        scalar = isinstance(t, float)  # the per-step callers' time: kept a scalar
        if not scalar:
            t = np.asarray(t, dtype=float)
        if self.kind == "none":
            return 0.0 if scalar else np.zeros_like(t)
        out = self._sine(t, self.start)
        if self.kind == "dlc":
            out = out - self._sine(t, self.start + self.period + self.hold)
        return out


@dataclass(frozen=True)
class VehicleOptions:
    """Case settings: adhesion ``mu``; ``mass_change`` scales m and J (fraction); the
    speed profile ``speed`` [m/s], a constant or any ``t -> v_x`` (e.g. a sine signal of
    :mod:`smc_mj.harness.disturbances`); the manoeuvre; ``tyre`` ``"linear"`` or ``"magic_formula"``; the
    speed loop gain ``speed_gain`` [1/s]; the design point of the nominal model;
    ``reference_adhesion``, the adhesion of the understeer gradient (5.78) in the reference
    yaw rate (5.77): ``"design"`` (the nominal model's, ``design_mu``) or ``"road"`` (the
    road's ``mu``: a reference that knows the road; the thesis does not say which);
    ``command``, what the controller's ``u`` is: ``"correction"``, the motor's angle added
    to the driver's (``delta = driver(t) + u``, the active steering of section 5.7's
    introduction: the driver's angle is a matched disturbance of the control model), or
    ``"steer"``, the front-wheel angle itself (``delta = u``, (5.74)'s ``u = delta``: the
    controller and its observer know the whole input, the driver's angle enters only the
    reference (5.77))."""

    mu: float = 1.0
    mass_change: float = 0.0
    speed: float | Callable[[float], float] = 40.0
    manoeuvre: Manoeuvre = Manoeuvre()
    tyre: str = "linear"
    speed_gain: float = 5.0
    design_speed: float = 40.0
    design_mu: float = 1.0
    reference_adhesion: str = "design"
    command: str = "correction"

    def __post_init__(self):
        if self.tyre not in ("linear", "magic_formula"):
            raise ConfigError(f"vehicle.tyre: unknown {self.tyre!r}; valid: linear, magic_formula")
        if self.reference_adhesion not in ("design", "road"):
            raise ConfigError(f"vehicle.reference_adhesion: unknown {self.reference_adhesion!r}; valid: design, road")
        if self.command not in ("correction", "steer"):
            raise ConfigError(f"vehicle.command: unknown {self.command!r}; valid: correction, steer")
        if not self.mu > 0 or not -0.9 < self.mass_change < 5:
            raise ConfigError("vehicle: mu must be > 0 and mass_change in (-0.9, 5)")


class LateralView(NonlinearView):
    """``x = [beta, r]`` with the nominal ``(A, B)`` of (5.76) at the design point."""

    name = "lateral"
    names = ("beta", "yaw_rate")
    inputs = ("steer",)
    units = ("rad", "rad/s")
    input_units = ("rad",)  # road-wheel steering angle

    def __init__(self, plant: ModelPlant):  # the VehiclePlant whose view this is
        self.p = plant
        A, B, C, D = plant.nominal.matrices(plant.options.design_speed, plant.options.design_mu)
        self.A, self.B, self.C, self.D = A, B.reshape(2, 1), C, D

    def body_velocity(self, data):
        return self.p.motion(data)[2:]

    def state(self, data) -> np.ndarray:
        vx, vy, r = self.body_velocity(data)
        return np.array([np.arctan2(vy, vx), r])

    def rate(self, data) -> np.ndarray:
        p = self.p
        vx, vy, r = self.body_velocity(data)
        c, s = np.cos(data.qpos[p.q_yaw]), np.sin(data.qpos[p.q_yaw])
        ax, ay = data.qacc[p.d_x], data.qacc[p.d_y]
        vxd = c * ax + s * ay + r * vy
        vyd = -s * ax + c * ay - r * vx
        return np.array([(vx * vyd - vy * vxd) / (vx * vx + vy * vy), float(data.qacc[p.d_yaw])])
