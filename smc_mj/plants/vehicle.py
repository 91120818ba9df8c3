"""The single-track vehicle on ``models/vehicle.xml`` (section 5.7).

MuJoCo integrates the planar rigid body (x, y, yaw). Before every physics step this
module computes and applies at the axles, in the body frame:

* the lateral tyre forces from the slip angles ``alpha_f = delta - atan((v_y + l_f r)/v_x)``,
  ``alpha_r = -atan((v_y - l_r r)/v_x)`` (the exact form of (5.62)-(5.63), with the sign
  that gives the thesis' own (5.76)), ``F_ss = mu C alpha`` (linear) or the saturating
  ``mu F_z sin(c atan(B alpha))`` with ``B c F_z = C`` (same cornering stiffness, peak
  ``mu F_z``), lagged by the relaxation length: ``F' = (v_x / a)(F_ss - F)`` (exact over a
  physics step). The front force acts along the steered wheel's lateral axis
  (``F cos(delta)`` lateral as in (5.59)-(5.60), ``-F sin(delta)`` longitudinal);
* the speed loop's longitudinal force, ``m (v_ref' + k_v (v_ref - v_x) - v_y r) + F_f sin(delta)``
  at the centre of gravity, so ``v_x`` follows the speed profile (constant, or a sinusoid
  as in case 3).

The front-wheel angle is ``delta = driver(t) + u`` (the controller's ``u``; actuator
"steer"). The control state is ``x = [beta, r]`` (side slip ``atan(v_y/v_x)`` and yaw
rate); the nominal model is (5.76) at the design speed and adhesion.

Driver manoeuvres (front-wheel angle profiles, after ISO 3888, whose tracks are cone
lanes rather than steering inputs; these are the open-loop steering inputs of a lane
change at highway speed):

* ``slc`` single lane change: one full sine period of amplitude ``A`` and length ``T``
  starting at ``t0`` (A = 0.02 rad, T = 3 s, t0 = 1 s: at 40 m/s the car, under the
  reference yaw rate (5.77), moves one 3.5 m lane over and returns to its heading);
* ``dlc`` double lane change: the same sine, a hold of ``hold`` s, then the opposite sine
  (out and back, as ISO 3888-1's obstacle avoidance).

``shape = "sine"`` is the plain sine period (the driver's rate jumps at its ends);
``"smooth"`` is ``sin(2 pi s) sin^2(pi s)`` scaled to the same peak ``A``, with zero angle,
rate and acceleration at both ends (a driver who eases in and out; the EID's derivatives
stay bounded, which is what a higher-order DO needs).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from smc_mj.control.controllers.saturation import InputLimits
from smc_mj.errors import ConfigError
from smc_mj.kernels import NotCompiled, PlantKernel, kernel
from smc_mj.plants import analytic
from smc_mj.plants.model_plant import ModelPlant
from smc_mj.plants.mujoco_plant import never_ends
from smc_mj.plants.vehicle_options import SMOOTH_PEAK, SPEED_RATE_STEP, LateralView, Manoeuvre, VehicleOptions  # noqa: F401


class VehiclePlant(ModelPlant):
    """Single-track vehicle; the only view is ``"lateral"`` (:class:`LateralView`)."""

    MODEL = "vehicle"
    BATCHABLE = False  # the tyre forces are written in Python every physics step

    def __init__(self, *, control_period: float, source=None, options: VehicleOptions | None = None):
        self.options = o = options or VehicleOptions()
        super().__init__(control_period=control_period, source=source, actuators=("steer",))
        m = self.model
        self.q_yaw = int(m.jnt_qposadr[self.joint_id("yaw")])
        self.d_x, self.d_y, self.d_yaw = (self.dof_of(j) for j in ("x", "y", "yaw"))
        self.body = self.body_id("chassis")
        self.l_f = float(m.site_pos[self.site_id("front_axle"), 0])
        self.l_r = -float(m.site_pos[self.site_id("rear_axle"), 0])
        self.C_f, self.C_r = self.numeric("C_f"), self.numeric("C_r")
        self.a_f, self.a_r = self.numeric("relaxation_f"), self.numeric("relaxation_r")
        self.shape = self.numeric("tyre_shape")
        # nominal (design) model from the MJCF's own numbers, before the case edits
        self.nominal = analytic.Bicycle(
            m=float(m.body_mass[self.body]),
            J=float(m.body_inertia[self.body, 2]),
            l_f=self.l_f,
            l_r=self.l_r,
            C_f=self.C_f,
            C_r=self.C_r,
            a_f=self.a_f,
            a_r=self.a_r,
        )
        m.body_mass[self.body] *= 1.0 + o.mass_change
        m.body_inertia[self.body] *= 1.0 + o.mass_change
        self.mass = float(m.body_mass[self.body])
        wheelbase = self.l_f + self.l_r
        g = -float(m.opt.gravity[2])
        self.F_z = (self.mass * g * self.l_r / wheelbase, self.mass * g * self.l_f / wheelbase)
        self.steer_id = int(self.act_ids[0])
        self.views = {"lateral": LateralView(self)}
        self.tyre_forces = np.zeros(2)
        self._t_tyre = 0.0
        self._u = 0.0
        # the road-wheel actuator's rate limit [rad/s] (MJCF numeric steer_rate_max)
        self.steer_rate_max = self.numeric("steer_rate_max")
        self._reset_steer()
        self._profile = None  # a constant speed profile's arrays (_law_profile)

    def _build_views(self):
        return {}  # built after the names are resolved (see __init__)

    # ------------------------------------------------------------------ inputs
    def command_limits(self):
        """The road-wheel angle range less the driver's angle: ``u = delta - driver(t)`` (the
        range itself when ``u`` is the front-wheel angle, ``command = "steer"``)."""
        lim = super().command_limits()
        if lim is None or self.options.command == "steer":
            return lim
        return InputLimits(lim.lo, lim.hi, offset=lambda t: np.array([self.options.manoeuvre(t)]), names=lim.names)

    def lift_limits(self) -> None:
        """Ideal actuators: no steering lock and no rate limit."""
        super().lift_limits()
        self.steer_rate_max = np.inf

    def ctrl_of(self, u, *, time: float) -> np.ndarray:
        """``delta = driver(time) + u`` [rad] for the steering actuator (``delta = u`` when
        ``command = "steer"``)."""
        u = np.asarray(u, dtype=float).reshape(-1)
        return u if self.options.command == "steer" else u + self.options.manoeuvre(time)

    def steady_force(self, alpha, axle: int) -> float:
        C = (self.C_f, self.C_r)[axle]
        if self.options.tyre == "linear":
            return self.options.mu * C * alpha
        Fz = self.F_z[axle]
        B = C / (self.shape * Fz)
        return self.options.mu * Fz * np.sin(self.shape * np.arctan(B * alpha))

    def _reset_steer(self) -> None:
        self._steer = self._steer_prev = 0.0
        self._t_steer = self._t_prev = 0.0
        self._steer_fresh, self._steer_limited = True, False
        self.steer_steps = self.steer_rate_hits = 0

    def steer_angle(self, data) -> float:
        """The applied road-wheel angle ``delta`` [rad] for the physics step starting at
        ``data.time``: the demand (the ``ctrl`` of "steer") reached from the previous
        step's angle at no more than ``steer_rate_max``. Calls within one step use the
        latest demand (idempotent); at the reset's instant the wheels stand at the demand."""
        demand = float(data.ctrl[self.steer_id])
        t = data.time
        if t < self._t_steer:  # the clock went back: a reset that did not pass reset_view
            self._reset_steer()
        if t > self._t_steer:  # a new physics step: the previous one's angle is final
            if not self._steer_fresh:
                self.steer_steps += 1
                self.steer_rate_hits += int(self._steer_limited)
            self._steer_prev, self._t_prev = self._steer, self._t_steer
            self._t_steer, self._steer_fresh = t, False
        if self._steer_fresh:
            self._steer, self._steer_limited = demand, False
            return demand
        step = self.steer_rate_max * (t - self._t_prev)
        move = demand - self._steer_prev
        self._steer_limited = abs(move) > step * (1 + 1e-9)
        self._steer = self._steer_prev + (np.copysign(step, move) if self._steer_limited else move)
        return self._steer

    def motion(self, data) -> tuple[float, float, float, float, float]:
        """``(cos psi, sin psi, v_x, v_y, r)``: the heading's cosine and sine, the body-frame
        velocity [m/s] and the yaw rate [rad/s]."""
        c, s = np.cos(data.qpos[self.q_yaw]), np.sin(data.qpos[self.q_yaw])
        xd, yd = data.qvel[self.d_x], data.qvel[self.d_y]
        return c, s, c * xd + s * yd, -s * xd + c * yd, float(data.qvel[self.d_yaw])

    def _forces(self, data) -> None:
        o = self.options
        c, s, vx, vy, r = self.motion(data)
        delta = self.steer_angle(data)
        h = data.time - self._t_tyre
        if h > 0:  # the tyre lag advances once per physics step (idempotent within one)
            vxa, alpha_f, alpha_r = self._slips(vx, vy, r, delta)
            for i, (alpha, a) in enumerate(((alpha_f, self.a_f), (alpha_r, self.a_r))):
                k = 1.0 - np.exp(-h * vxa / a)
                self.tyre_forces[i] += k * (self.steady_force(alpha, i) - self.tyre_forces[i])
            self._t_tyre = data.time
        Ff, Fr = self.tyre_forces
        t = data.time
        v_ref = self.speed(t)
        # the speed loop's drive force F_x = m (v_ref' + k_v (v_ref - v_x) - v_y r) + F_f sin(delta)
        # cancels the front tyre's longitudinal component -F_f sin(delta): the net body-x force
        fbx = self.mass * (self.speed_rate(t) + o.speed_gain * (v_ref - vx) - vy * r)
        cos_delta = np.cos(delta)
        fby = Ff * cos_delta + Fr
        wrench = data.xfrc_applied[self.body]
        wrench[0] += c * fbx - s * fby
        wrench[1] += s * fbx + c * fby
        wrench[5] += self.l_f * Ff * cos_delta - self.l_r * Fr

    @property
    def internal_forces(self):
        return self._forces

    # ------------------------------------------------------------------ the compiled law
    # The compiled loop runs :meth:`_forces` as :func:`vehicle_law` (below, the same
    # operations in the same order) with the arrays these pack; the law's state is put
    # back on the plant after it ran.
    def _law_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """``(ints (7,), params (13,))``: the addresses and parameters of the law
        (:data:`V_INTS`, :data:`V_PARAMS`)."""
        o = self.options
        ints = [self.q_yaw, self.d_x, self.d_y, self.d_yaw, self.body, self.steer_id, o.tyre == "linear"]
        params = [self.l_f, self.l_r, self.a_f, self.a_r, self.C_f, self.C_r, o.mu, *self.F_z, self.shape]
        params += [self.mass, o.speed_gain, self.steer_rate_max]
        return np.array(ints, dtype=np.int64), np.array(params, dtype=float)

    def _law_state(self) -> np.ndarray:
        """The law's state ``(13,)`` (:data:`V_STATE`): the steering limiter's, the tyre
        forces, their clock, and two slots the compiled law keeps for itself (``cos(delta)``
        while ``delta`` holds; NaN: none yet)."""
        F_f, F_r = self.tyre_forces.tolist()
        return np.array(
            [
                self._steer,
                self._steer_prev,
                self._t_steer,
                self._t_prev,
                self._steer_fresh,
                self._steer_limited,
                self.steer_steps,
                self.steer_rate_hits,
                F_f,
                F_r,
                self._t_tyre,
                np.nan,
                np.nan,
            ]
        )

    def _law_restore(self, st: np.ndarray) -> None:
        """Take the state :meth:`_law_state` packed, as the compiled law left it."""
        (steer, prev, t_steer, t_prev, fresh, limited, steps, hits, F_f, F_r, t_tyre) = st[:11].tolist()
        self._steer, self._steer_prev, self._t_steer, self._t_prev = steer, prev, t_steer, t_prev
        self._steer_fresh, self._steer_limited = bool(fresh), bool(limited)
        self.steer_steps, self.steer_rate_hits = int(steps), int(hits)
        self.tyre_forces[0], self.tyre_forces[1] = F_f, F_r
        self._t_tyre = t_tyre

    def _law_profile(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The speed profile and its rate at the physics steps' ``times (n,)`` [s], as
        :meth:`speed` and :meth:`speed_rate` give them one time at a time."""
        s, n = self.options.speed, times.size
        if not callable(s):
            if self._profile is None or self._profile[0].shape != (n,):
                self._profile = np.full(n, float(s)), np.zeros(n)
            return self._profile
        dt = SPEED_RATE_STEP
        return self.speeds(times), (self.speeds(times + dt) - self.speeds(times - dt)) / (2.0 * dt)

    def step_kernel(self, times: np.ndarray, *, sensors=None, off=None) -> PlantKernel | NotCompiled:
        """The vehicle's force law for the compiled paths at the physics steps ``times`` [s]
        (see :meth:`MujocoPlant.step_kernel`); ``off`` ``(N,)``: the driver's angle added to
        ``ctrl`` at each sample (none: ``ctrl = u``)."""
        if self.internal_forces is None:
            return NotCompiled("the vehicle runs without its force law")
        ints, params = self._law_arrays()
        v_ref, v_rate = self._law_profile(times) if times.size else (np.zeros(0), np.zeros(0))
        sidx, kinds = self._loop_sensor_kinds(sensors or [])
        st = self._law_state()
        record = VehicleLoop(
            ip=ints,
            fp=params,
            st=st,
            v_ref=np.ascontiguousarray(v_ref),
            v_rate=np.ascontiguousarray(v_rate),
            off=np.zeros(0) if off is None else off,
            D=float(self.views["lateral"].D[0]),
            sidx=sidx,
            kinds=kinds,
        )
        return PlantKernel(
            record,
            lateral_state,
            lateral_rate,
            vehicle_sensors,
            vehicle_forces,
            steer_input,
            never_ends,
            restore=lambda: self._law_restore(st),
        )

    def loop_kernel(self, view, sensors, *, times, samples, limits) -> PlantKernel | NotCompiled:
        """The vehicle in the compiled loop: its lateral view ``[beta, r]``, its derived
        sensors (``lateral_acc_state = a_y - D delta``, ``yaw_rate``, ``steer_angle``) or
        plain ones, the driver's angle added to ``ctrl`` and taken off the input range."""
        if type(view) is not LateralView:
            return NotCompiled("the vehicle's state view is not its lateral one")
        if type(self)._forces is not VehiclePlant._forces or type(self).ctrl_of is not VehiclePlant.ctrl_of:
            return NotCompiled("a subclass changes the vehicle's force law or input map")
        moving = limits is not None and limits.offset is not None
        driver = None
        if moving or self.options.command != "steer":  # the driver's angle, at every sample at once
            driver = np.ascontiguousarray(self.options.manoeuvre(samples), dtype=float)
        pk = self.step_kernel(times, sensors=sensors, off=driver if self.options.command != "steer" else None)
        if not pk or not moving:
            return pk
        lim = np.ascontiguousarray(np.stack([limits.lo[0] - driver, limits.hi[0] - driver], axis=1))
        return pk._replace(limits=lim)

    def speeds(self, t: np.ndarray) -> np.ndarray:
        """:meth:`speed` at the times ``t (N,)``: a profile that takes arrays in one call, a
        plain ``t -> v_x`` callable one time at a time."""
        s = self.options.speed
        if not callable(s):
            return np.full(t.shape, float(s))
        if not getattr(s, "vectorised", False):
            return np.array([self.speed(x) for x in t.tolist()])
        return np.broadcast_to(np.asarray(s(t), dtype=float), t.shape)

    # ------------------------------------------------------------------ state
    def reset_view(self, x0, view: str | None = None) -> None:
        """Speed ``v_x(0)`` of the profile, side slip ``x0[0]``, yaw rate ``x0[1]``, heading 0,
        tyres unloaded."""
        self.view(view)
        beta, r = (float(v) for v in np.asarray(x0, dtype=float).reshape(-1))
        vx = self.speed(0.0)
        qvel = np.zeros(self.model.nv)
        qvel[self.d_x], qvel[self.d_y], qvel[self.d_yaw] = vx, vx * np.tan(beta), r
        self.tyre_forces[:] = 0.0
        self._t_tyre = 0.0
        self._reset_steer()
        self.reset(None, qvel)

    def speed(self, t: float) -> float:
        """The speed profile ``v_x(t)`` [m/s]."""
        s = self.options.speed
        return float(s(t)) if callable(s) else float(s)

    def speed_rate(self, t: float, h: float = SPEED_RATE_STEP) -> float:
        """``v_x'(t)`` [m/s^2] of the profile (central difference; 0 for a constant)."""
        if not callable(self.options.speed):
            return 0.0
        return (self.speed(t + h) - self.speed(t - h)) / (2.0 * h)

    def quasi_static(self) -> None:
        """Tyre forces at their steady values for the current state (no relaxation lag),
        as the thesis' model (5.61) assumes; used for the linearisation."""
        _, alpha_f, alpha_r = self.slip_angles(self.data)
        self.tyre_forces[:] = self.steady_force(alpha_f, 0), self.steady_force(alpha_r, 1)
        self._t_tyre = self.data.time

    def slip_angles(self, data) -> tuple[float, float, float]:
        """``(|v_x|, alpha_f, alpha_r)``: speed (at least 0.5 m/s) and slip angles [rad]."""
        vx, vy, r = self.views["lateral"].body_velocity(data)
        return self._slips(vx, vy, r, self.steer_angle(data))

    def _slips(self, vx, vy, r, delta) -> tuple[float, float, float]:
        vxa = max(abs(vx), 0.5)
        return (vxa, delta - np.arctan2(vy + self.l_f * r, vxa), -np.arctan2(vy - self.l_r * r, vxa))

    def reference(self, t) -> float:
        """Desired yaw rate (5.77) [rad/s] from the driver's angle and the speed profile, with
        the understeer gradient (5.78) at ``options.reference_adhesion``; ``beta_d = 0``."""
        o = self.options
        return float(self.nominal.reference_yaw_rate(o.manoeuvre(t), self.speed(t), mu=self._reference_mu))

    def references(self, t: np.ndarray) -> np.ndarray:
        """:meth:`reference` at the times ``t (N,)`` at once (a run's samples, for the
        compiled loop; equal to it up to the last bits of the vectorised sine)."""
        v = self.speeds(t)
        return np.asarray(self.nominal.reference_yaw_rate(self.options.manoeuvre(t), v, mu=self._reference_mu))

    @property
    def _reference_mu(self) -> float:
        o = self.options
        return o.mu if o.reference_adhesion == "road" else o.design_mu

    def measurement(self, names):
        """MJCF sensors, or ``"lateral_acc"`` (IMU y), ``"yaw_rate"`` (IMU z), ``"steer_angle"``
        and ``"lateral_acc_state"``: ``a_y - D delta``, the lateral acceleration less the
        nominal direct feedthrough of (5.75), which is what ``y = C x`` of the observer sees."""
        names = list(names)
        if not self._derived(names):
            return super().measurement(names)
        iy, ir = self._imu_index()
        D = float(self.views["lateral"].D[0])

        def read(data):
            s = data.sensordata
            ay, r, delta = s[iy], s[ir], self.steer_angle(data)
            vals = {"lateral_acc": ay, "yaw_rate": r, "steer_angle": delta, "lateral_acc_state": ay - D * delta}
            return np.array([vals[n] for n in names])

        return read, [(n, 1) for n in names]

    DERIVED_SENSORS = ("lateral_acc", "yaw_rate", "steer_angle", "lateral_acc_state")

    def _derived(self, names: list) -> bool:
        """Whether ``names`` are the derived sensors (all of them: they cannot be mixed)."""
        derived = self.DERIVED_SENSORS
        if not any(n in derived for n in names):
            return False
        unknown = [n for n in names if n not in derived]
        if unknown:
            raise ConfigError(
                f"sensors: {unknown[0]!r} cannot be mixed with the derived vehicle sensors; valid: {', '.join(derived)}"
            )
        return True

    def _imu_index(self) -> tuple[int, int]:
        """``sensordata`` indices of the IMU's lateral acceleration (y) and yaw rate (z)."""
        return self.sensor_slice("imu_acc").start + 1, self.sensor_slice("imu_gyro").start + 2

    def _loop_sensor_kinds(self, names) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`measurement`'s sensors for the compiled loop: ``(sidx, kinds)``, each
        ``sensordata[sidx]`` (:data:`SENSOR`), less ``D`` times the road-wheel angle
        (:data:`ACC_STATE`), or that angle (:data:`STEER`)."""
        names = list(names)
        if not self._derived(names):
            sidx = self.loop_sensors(names)
            return sidx, np.full(sidx.size, SENSOR, dtype=np.int64)
        iy, ir = self._imu_index()
        where = {
            "lateral_acc": (iy, SENSOR),
            "lateral_acc_state": (iy, ACC_STATE),
            "yaw_rate": (ir, SENSOR),
            "steer_angle": (0, STEER),
        }
        index, kind = zip(*(where[n] for n in names), strict=True)
        return np.array(index, dtype=np.int64), np.array(kind, dtype=np.int64)

    def run_metrics(self, record) -> dict:
        """Peak lateral offset [m] of the path, and the share of physics steps at which
        the steering rate limit held the road wheel back from the demand."""
        q_y = int(self.model.jnt_qposadr[self.joint_id("y")])
        return {
            "peak_lateral_offset": float(np.max(np.abs(record.qpos[:, q_y]))),
            "steer_rate_limited": self.steer_rate_hits / max(self.steer_steps, 1),
        }

    def render_options(self, arrays: dict) -> dict:
        """The top camera following the car, and its path so far."""
        return {"camera": "top", "trail_body": self.body}


# ---------------------------------------------------------------- the compiled law and hooks
# (smc_mj.kernels.PlantKernel): :meth:`VehiclePlant._forces` and :class:`LateralView` in
# numba's subset, the same operations in the same order. Layouts of the record's arrays:
V_INTS = ("q_yaw", "d_x", "d_y", "d_yaw", "body", "steer_id", "linear")
V_PARAMS = ("l_f", "l_r", "a_f", "a_r", "C_f", "C_r", "mu", "F_zf", "F_zr", "shape", "mass", "speed_gain", "rate_max")
V_STATE = ("steer", "steer_prev", "t_steer", "t_prev", "fresh", "limited", "steps", "hits", "F_f", "F_r", "t_tyre")
V_STATE += ("delta_seen", "cos_delta")  # the compiled law's own: cos(delta) while delta holds
SENSOR, ACC_STATE, STEER = 0, 1, 2  # what a loop sensor reads (VehiclePlant._loop_sensor_kinds)

#: ``ip``, ``fp``, ``st``: :data:`V_INTS`, :data:`V_PARAMS`, :data:`V_STATE` (the state updated
#: in place); ``v_ref``, ``v_rate`` ``(N n_sub,)`` the speed profile at every physics step;
#: ``off`` ``(N,)`` the driver's angle added to ``ctrl`` (empty: none); ``D`` the lateral
#: acceleration's feedthrough; ``sidx``, ``kinds`` ``(p,)`` the sensors
VehicleLoop = namedtuple("VehicleLoop", "ip fp st v_ref v_rate off D sidx kinds")


@kernel
def steady_force(alpha, C, F_z, linear, mu, shape):
    if linear:
        return mu * C * alpha
    B = C / (shape * F_z)
    return mu * F_z * np.sin(shape * np.arctan(B * alpha))


@kernel
def vehicle_law(t, v_ref, v_rate, qpos, qvel, ctrl, xfrc, ip, fp, st):
    """:meth:`VehiclePlant._forces` at time ``t`` with the speed profile's ``v_ref``/``v_rate``
    there: the steering rate limit, the tyre lag, the lateral tyre forces and the speed
    loop, added to ``xfrc``."""
    l_f, l_r, a_f, a_r, C_f, C_r = fp[0], fp[1], fp[2], fp[3], fp[4], fp[5]
    mu, F_zf, F_zr, shape, mass, gain, rate_max = fp[6], fp[7], fp[8], fp[9], fp[10], fp[11], fp[12]
    yaw = qpos[ip[0]]
    c, s = np.cos(yaw), np.sin(yaw)
    xd, yd = qvel[ip[1]], qvel[ip[2]]
    vx, vy, r = c * xd + s * yd, -s * xd + c * yd, qvel[ip[3]]
    # the road-wheel angle (VehiclePlant.steer_angle)
    demand = ctrl[ip[5]]
    if t < st[2]:  # the clock went back
        st[0] = st[1] = st[2] = st[3] = 0.0
        st[4], st[5], st[6], st[7] = 1.0, 0.0, 0.0, 0.0
    if t > st[2]:
        if st[4] == 0.0:
            st[6] += 1.0
            st[7] += st[5]
        st[1], st[3] = st[0], st[2]
        st[2], st[4] = t, 0.0
    if st[4] != 0.0:
        st[0], st[5] = demand, 0.0
        delta = demand
    else:
        step = rate_max * (t - st[3])
        move = demand - st[1]
        limited = abs(move) > step * (1 + 1e-9)
        st[5] = 1.0 if limited else 0.0
        st[0] = st[1] + (np.copysign(step, move) if limited else move)
        delta = st[0]
    h = t - st[10]
    if h > 0:  # the tyre lag advances once per physics step (the slips are read only here)
        vxa = max(abs(vx), 0.5)
        alpha_f = delta - np.arctan2(vy + l_f * r, vxa)
        alpha_r = -np.arctan2(vy - l_r * r, vxa)
        e_f = np.exp(-h * vxa / a_f)
        e_r = e_f if a_r == a_f else np.exp(-h * vxa / a_r)  # the same number when a_r = a_f
        st[8] += (1.0 - e_f) * (steady_force(alpha_f, C_f, F_zf, ip[6], mu, shape) - st[8])
        st[9] += (1.0 - e_r) * (steady_force(alpha_r, C_r, F_zr, ip[6], mu, shape) - st[9])
        st[10] = t
    Ff, Fr = st[8], st[9]
    fbx = mass * (v_rate + gain * (v_ref - vx) - vy * r)
    if delta != st[11]:  # cos(delta), kept while the road-wheel angle holds (NaN at first)
        st[11], st[12] = delta, np.cos(delta)
    cos_delta = st[12]
    fby = Ff * cos_delta + Fr
    b = ip[4]
    xfrc[b, 0] += c * fbx - s * fby
    xfrc[b, 1] += s * fbx + c * fby
    xfrc[b, 5] += l_f * Ff * cos_delta - l_r * Fr


@kernel.inline
def vehicle_forces(m_ptr, d_ptr, t, j, mj, pk):
    mj.qfrc[:] = 0.0
    mj.xfrc[:, :] = 0.0
    vehicle_law(t, pk.v_ref[j], pk.v_rate[j], mj.qpos, mj.qvel, mj.ctrl, mj.xfrc, pk.ip, pk.fp, pk.st)
    return True


@kernel.inline
def lateral_view(qpos, qvel, qacc, ip, x, xd, rate):
    """:class:`LateralView`'s ``x = [beta, r]`` into ``x``, or with ``rate`` its ``x'`` into
    ``xd``."""
    c, s = np.cos(qpos[ip[0]]), np.sin(qpos[ip[0]])
    xdot, ydot = qvel[ip[1]], qvel[ip[2]]
    vx, vy, r = c * xdot + s * ydot, -s * xdot + c * ydot, qvel[ip[3]]
    if not rate:
        x[0], x[1] = np.arctan2(vy, vx), r
        return
    ax, ay = qacc[ip[1]], qacc[ip[2]]
    vxd = c * ax + s * ay + r * vy
    vyd = -s * ax + c * ay - r * vx
    xd[0], xd[1] = (vx * vyd - vy * vxd) / (vx * vx + vy * vy), qacc[ip[3]]


@kernel.inline
def lateral_state(mj, pk, x):
    lateral_view(mj.qpos, mj.qvel, mj.qacc, pk.ip, x, x, False)


@kernel.inline
def lateral_rate(mj, pk, x, xd):
    lateral_view(mj.qpos, mj.qvel, mj.qacc, pk.ip, x, xd, True)


@kernel.inline
def vehicle_sensors(mj, pk, y):
    for i in range(pk.sidx.size):
        if pk.kinds[i] == SENSOR:
            y[i] = mj.sensordata[pk.sidx[i]]
        elif pk.kinds[i] == ACC_STATE:
            y[i] = mj.sensordata[pk.sidx[i]] - pk.D * pk.st[0]
        else:
            y[i] = pk.st[0]


@kernel.inline
def steer_input(pk, k, u, ctrl, act):
    ctrl[act] = u + pk.off[k] if pk.off.size else u
