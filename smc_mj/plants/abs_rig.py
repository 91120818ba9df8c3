"""The Inteco ABS rig on ``models/abs_rig.xml`` (section 4.7).

What MuJoCo does: the three hinges (road wheel, balance lever, car wheel), their
viscous and dry bearing friction, the brake actuator's first-order dynamics
(4.73) and the normal force F_n between the wheels (frictionless contact, the
lever pressed down by its weight M_g, the brake reaction and the tangential
force: (4.64) is not coded, it comes out of the physics).

What this module adds before every physics step: the tangential force
``mu(lambda) F_n`` at the contact point, +x on the car wheel and -x on the road
wheel (4.62)-(4.63), with F_n the contact's normal force from the last
``mj_forward``/``mj_step`` (one physics step, 0.1 ms, old - the tangential force
needs F_n and F_n depends on it, (4.64)), and the road-gradient torque. The
command map ``u -> b(u)`` (4.74) is :meth:`ABSRigPlant.ctrl_of`.

Vehicle mass and road gradient (the thesis' cases 2 and 3), mapped onto the rig:

* the road wheel's inertia J_2 stands for the vehicle's mass (m_eq = J_2 / r_2^2
  on the rim) and the lever's weight for the wheel load: a mass change
  ``dm`` scales J_2 and the lever mass (hence M_g and F_n) by ``1 + dm``;
* a gradient ``theta`` (uphill positive) scales the wheel load by ``cos theta``
  and adds the slope force ``m_eq g sin theta`` on the rim as a torque
  ``-J_2 g sin(theta) / r_2`` on the road wheel.

Why the car wheel collides as a sphere. With two cylinders MuJoCo's general convex
collider returns a normal tilted by about +-3e-3 rad, alternating from one step to the
next. The surfaces slide past each other at the slip velocity (``lambda r_2 z_2``,
3.5 m/s at lambda = 0.2); projected on the tilted normal that is a spurious normal
velocity of +-1 cm/s, reversing every step, which the soft contact's damping turns
into force: with the wheel speeds held and no tangential force, the step-to-step
swing of F_n is 0.04 N at pure rolling, 2 N at 5 % slip and 8 N at 20 % slip; with the
tangential force acting on the lever it reaches 43-83 N (the 59/78 N of the issue).
The sphere-cylinder pair is collided analytically (normal along the line of centres):
1e-3 N step to step in every case. The tests ``test_cause_of_the_noisy_wheel_contact_*``
and ``test_abs_normal_force_is_steady_step_to_step`` keep both facts.

The control state (4.77)-(4.78) is ``x = [lambda, T_b]``: the slip (4.69) of the
wheel speeds (the car wheel's absolute rate, bearing plus lever) and the brake
actuator's activation.
"""

from __future__ import annotations

from collections import namedtuple
from dataclasses import dataclass

import mujoco
import numpy as np

from smc_mj.control.controllers.saturation import InputLimits
from smc_mj.errors import ConfigError, ModelError
from smc_mj.kernels import NotCompiled, PlantKernel, kernel
from smc_mj.plants import analytic
from smc_mj.plants.friction import Inteco, friction_law, kernel_layout
from smc_mj.plants.model_plant import ModelPlant
from smc_mj.plants.mujoco_c import mj_applyFT
from smc_mj.plants.mujoco_plant import NonlinearView


@dataclass(frozen=True)
class ABSOptions:
    """Case settings of the rig.

    ``friction``: a :mod:`~smc_mj.plants.friction` model; ``mass_change`` (fraction,
    e.g. 0.2 for +20 %); ``grade_deg`` [deg, uphill positive]; ``initial_rpm`` of both
    wheels' rims (the car wheel starts at the slip ``x0[0]``); ``stop_speed`` [m/s]: the
    run ends when the car wheel's rim speed falls below it (slip is undefined at rest).
    """

    friction: object = Inteco()
    mass_change: float = 0.0
    grade_deg: float = 0.0
    initial_rpm: float = 1700.0
    stop_speed: float = 0.5

    def __post_init__(self):
        if not -0.9 < self.mass_change < 5.0:
            raise ConfigError(f"abs.mass_change: {self.mass_change!r} must lie in (-0.9, 5)")
        if not -80.0 < self.grade_deg < 80.0:
            raise ConfigError(f"abs.grade_deg: {self.grade_deg!r} must lie in (-80, 80)")
        if not self.initial_rpm > 0 or not self.stop_speed > 0:
            raise ConfigError("abs: initial_rpm and stop_speed must be > 0")


class SlipView(NonlinearView):
    """``x = [lambda, T_b]`` of (4.77)-(4.78) with the nominal ``(A, B)`` of (4.81)."""

    name = "slip"
    names = ("slip", "brake_torque")
    inputs = ("brake",)
    units = ("1", "N m")
    input_units = ("PWM",)  # duty cycle, 0..1

    def __init__(self, plant: ABSRigPlant):
        self.p = plant
        A, b, _ = plant.analytic.control_model()
        self.A, self.B = A, b.reshape(2, 1)

    def state(self, data) -> np.ndarray:
        z1, z2 = self.p.speeds(data)
        return np.array([1.0 - self.p.r1 * z1 / (self.p.r2 * z2), data.act[self.p.act_adr]])

    def rate(self, data) -> np.ndarray:
        p = self.p
        z1, z2 = p.speeds(data)
        a1 = data.qacc[p.dof_wheel] - data.qacc[p.dof_lever]
        a2 = data.qacc[p.dof_road]
        lam_dot = -p.r1 / p.r2 * (a1 / z2 - z1 * a2 / z2**2)
        return np.array([lam_dot, data.act_dot[p.act_adr]])


class ABSRigPlant(ModelPlant):
    """The two-wheel ABS rig; the only view is ``"slip"`` (:class:`SlipView`)."""

    MODEL = "abs_rig"
    BATCHABLE = False  # the wheel forces are written in Python every physics step
    analytic = analytic.ABSRig()

    def __init__(self, *, control_period: float, source=None, options: ABSOptions | None = None):
        self.options = options or ABSOptions()
        super().__init__(control_period=control_period, source=source, actuators=("brake",))
        m = self.model
        o = self.options
        self.dof_road, self.dof_lever, self.dof_wheel = (self.dof_of(j) for j in ("road", "lever", "wheel"))
        self.qpos_road = int(m.jnt_qposadr[self.joint_id("road")])
        self.qpos_lever = int(m.jnt_qposadr[self.joint_id("lever")])
        self.b_road, self.b_wheel = self.body_id("road_wheel"), self.body_id("car_wheel")
        self.b_lever = self.body_id("lever_arm")
        self.g_road = self.geom_id("road_contact")
        self.g_wheel = self.geom_id("wheel_contact")
        self.r2 = float(m.geom_size[self.geom_id("road_geom"), 0])
        self.r1 = float(m.geom_size[self.geom_id("wheel_geom"), 0])
        self.act_adr = int(m.actuator_actadr[self.act_ids[0]])
        self.b1, self.b2, self.u0 = (self.numeric(n) for n in ("brake_b1", "brake_b2", "brake_u0"))
        # case edits: vehicle mass (road-wheel inertia, wheel load) and gradient
        theta = np.radians(o.grade_deg)
        m.body_inertia[self.b_road] *= 1.0 + o.mass_change
        m.body_mass[self.b_lever] *= (1.0 + o.mass_change) * np.cos(theta)
        g = -float(m.opt.gravity[2])  # the MJCF's gravity, as the lever's weight
        self.grade_torque = float(m.body_inertia[self.b_road, 1]) * g * np.sin(theta) / self.r2
        self.friction = o.friction
        self.views = {"slip": SlipView(self)}
        self._f = np.zeros(6)
        self._zero3 = np.zeros(3)
        self.normal_force = 0.0

    def _build_views(self):
        return {}  # built after the names are resolved (see __init__)

    # ------------------------------------------------------------------ physics
    def speeds(self, data) -> tuple[float, float]:
        """``(z_1, z_2)`` [rad/s]: car wheel (absolute) and road wheel."""
        return (float(data.qvel[self.dof_wheel] - data.qvel[self.dof_lever]), float(data.qvel[self.dof_road]))

    def contact_normal_force(self, data) -> float:
        """Sum of the normal forces [N] of the wheel-wheel contacts in ``data``."""
        total = 0.0
        for i in range(data.ncon):
            c = data.contact[i]
            if {int(c.geom1), int(c.geom2)} == {self.g_road, self.g_wheel}:
                mujoco.mj_contactForce(self.model, data, i, self._f)
                total += self._f[0]
        return total

    def _forces(self, data) -> None:
        z1, z2 = self.speeds(data)
        fn = self.contact_normal_force(data)
        self.normal_force = fn
        lam = 1.0 - self.r1 * z1 / (self.r2 * z2) if z2 > 1e-9 else 0.0
        ft = float(self.friction(lam)) * fn
        point = data.xpos[self.b_road] + np.array([0.0, 0.0, self.r2])
        force = np.array([ft, 0.0, 0.0])
        mujoco.mj_applyFT(self.model, data, force, self._zero3, point, self.b_wheel, data.qfrc_applied)
        mujoco.mj_applyFT(self.model, data, -force, self._zero3, point, self.b_road, data.qfrc_applied)
        data.qfrc_applied[self.dof_road] -= self.grade_torque

    @property
    def internal_forces(self):
        return self._forces

    def command_limits(self):
        """The brake command is a PWM duty cycle, ``0 <= u <= 1`` (the INTECO rig's
        range; the MJCF's ``ctrlrange`` upper end is ``b(1) = b1 + b2``)."""
        if not self.model.actuator_ctrllimited[self.act_ids[0]]:
            return None
        hi = (float(self.model.actuator_ctrlrange[self.act_ids[0], 1]) - self.b2) / self.b1
        return InputLimits([0.0], [hi], names=self.actuators)

    def ctrl_of(self, u, *, time: float) -> np.ndarray:
        """``b(u)`` of (4.74): ``b1 u + b2`` above the dead zone ``u0``, else 0."""
        u = np.asarray(u, dtype=float).reshape(-1)
        return np.where(u >= self.u0, self.b1 * u + self.b2, 0.0)

    # ------------------------------------------------------------------ state
    def reset_view(self, x0, view: str | None = None) -> None:
        """Wheels at ``options.initial_rpm`` (road) and slip ``x0[0]``, brake torque
        ``x0[1]``, the lever at rest on the road wheel (its static contact penetration)."""
        self.view(view)
        lam0, tb0 = (float(v) for v in np.asarray(x0, dtype=float).reshape(-1))
        z2 = self.options.initial_rpm * 2.0 * np.pi / 60.0
        z1 = (1.0 - lam0) * self.r2 * z2 / self.r1
        qvel = np.zeros(self.model.nv)
        qvel[self.dof_road], qvel[self.dof_wheel] = z2, z1
        self.reset(None, qvel)
        self.data.act[self.act_adr] = tb0
        self._settle_lever()

    def _settle_lever(self) -> None:
        """Lever angle with zero lever acceleration (secant iterations on ``qacc``)."""
        d = self.data
        q = [d.qpos[self.qpos_lever], d.qpos[self.qpos_lever] - 1e-4]
        acc = []
        for q_try in q:
            d.qpos[self.qpos_lever] = q_try
            self._forward_with_forces()
            acc.append(d.qacc[self.dof_lever])
        for _ in range(30):
            if abs(acc[-1]) < 1e-6 or acc[-1] == acc[-2]:
                break
            q_new = q[-1] - acc[-1] * (q[-1] - q[-2]) / (acc[-1] - acc[-2])
            d.qpos[self.qpos_lever] = q_new
            self._forward_with_forces()
            q.append(q_new)
            acc.append(d.qacc[self.dof_lever])
        self._warn0[:] = d.warning.number[self._watch_idx]

    def _forward_with_forces(self) -> None:
        for _ in range(2):  # F_n, then the tangential force from it
            self.force_callback()(self.data)
            mujoco.mj_forward(self.model, self.data)

    # ------------------------------------------------------------------ the compiled law
    # The compiled loop runs :meth:`_forces` as :func:`abs_law` (below) with the arrays
    # :meth:`loop_kernel` packs (layouts :data:`A_INTS`, :data:`A_PARAMS`, :data:`A_STATE`).
    def loop_kernel(self, view, sensors, *, times, samples, limits) -> PlantKernel | NotCompiled:
        """The rig in the compiled loop: its slip view and sensor, the command map ``b(u)``,
        its law (the tangential force ``mu(lambda) F_n`` of a shipped friction curve, ``F_n``
        from the MJCF's ``wheel_normal_force`` contact sensor, which is
        ``mj_contactForce``'s number; the gradient torque) and its end when the wheel stops."""
        if type(view) is not SlipView:
            return NotCompiled("the ABS rig's state view is not its slip view")
        if type(self)._forces is not ABSRigPlant._forces or type(self).ctrl_of is not ABSRigPlant.ctrl_of:
            return NotCompiled("a subclass changes the ABS rig's force law or input map")
        curve = kernel_layout(self.friction)
        if curve is None:
            return NotCompiled("the ABS rig's friction curve is not one of the shipped models")
        if mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SENSOR, "wheel_normal_force") < 0:
            return NotCompiled("the ABS rig's MJCF has no wheel_normal_force contact sensor")
        kind, coeffs = curve
        i1, i2, il = (self.sensor_index([n])[0] for n in ("car_speed", "road_speed", "lever_rate"))
        fn_adr = self.sensor_slice("wheel_normal_force").start
        ints = [self.dof_road, self.dof_lever, self.dof_wheel, self.b_road, self.b_wheel, fn_adr, self.act_adr]
        params = [self.r1, self.r2, self.grade_torque, self.b1, self.b2, self.u0, self.options.stop_speed]
        params += [self.r1 / self.r2, self.friction.scale, *coeffs]
        pairs = []
        for n in sensors or []:
            pairs += [(0, SLIP)] if n == "slip" else [(int(i), SENSOR) for i in self.sensor_index([n])]
        sidx, kinds = zip(*pairs, strict=True) if pairs else ((), ())
        st = np.array([self.normal_force, 0.0])
        record = RigLoop(
            ip=np.array([*ints, kind, i1, i2, il], dtype=np.int64),
            fp=np.array(params, dtype=float),
            st=st,
            buf=np.zeros(12),
            z=np.ones(2),
            sidx=np.array(sidx, dtype=np.int64),
            kinds=np.array(kinds, dtype=np.int64),
        )

        def restore() -> None:
            self.normal_force = float(st[0])
            if st[1]:  # two contacts at once would make the loop's run another experiment
                raise ModelError(
                    f"{self.where}: the wheels touched at more than one contact; the compiled loop reads one "
                    "(wheel_normal_force): rerun with SMC_MJ_COMPILED=0"
                )

        return PlantKernel(
            record,
            slip_state,
            slip_rate,
            rig_sensors,
            rig_forces,
            brake_input,
            wheel_stopped,
            reads_sensors=True,
            restore=restore,
        )

    # ------------------------------------------------------------------ runs
    def measurement(self, names):
        """``"slip"`` (4.69) from the wheel-speed sensors, or any MJCF sensor."""
        names = list(names)
        if "slip" not in names:
            return super().measurement(names)
        others = [n for n in names if n != "slip"]
        read_other, sizes_other = super().measurement(others) if others else (None, [])
        i1, i2, il = (self.sensor_index([n])[0] for n in ("car_speed", "road_speed", "lever_rate"))
        r12 = self.r1 / self.r2

        def read(data):
            s = data.sensordata
            lam = 1.0 - r12 * (s[i1] - s[il]) / s[i2]
            vals = {"slip": np.array([lam])}
            if read_other is not None:
                flat = read_other(data)
                pos = 0
                for n, size in sizes_other:
                    vals[n] = flat[pos : pos + size]
                    pos += size
            return np.concatenate([vals[n] for n in names])

        sizes = dict(sizes_other, slip=1)
        return read, [(n, sizes[n]) for n in names]

    def finished(self) -> bool:
        z1, _ = self.speeds(self.data)
        return self.r1 * z1 < self.options.stop_speed

    def run_metrics(self, record) -> dict:
        """Stopping time [s] and distance [m] (road-wheel rim travel) of the run."""
        t_end = float(record.t[-1] + self.control_period)
        q = record.qpos[:, self.qpos_road]
        dist = self.r2 * float(self.data.qpos[self.qpos_road] - q[0])
        return {"stopping_time": t_end, "stopping_distance": dist, "stopped": bool(self.finished())}

    def render_options(self, arrays: dict) -> dict:
        """The front camera and a slip gauge (target lambda_d = 0.2)."""
        return {"camera": "front", "gauge": ("slip", np.asarray(arrays["x"])[:, 0], 0.0, 1.0, 0.2)}


# ---------------------------------------------------------------- the compiled law and hooks
# (smc_mj.kernels.PlantKernel): :meth:`ABSRigPlant._forces`, :class:`SlipView` and the slip
# sensor in numba's subset, the same operations in the same order. Layouts of the arrays:
A_INTS = ("dof_road", "dof_lever", "dof_wheel", "b_road", "b_wheel", "fn_adr", "act_adr", "friction")
A_INTS += ("car_speed", "road_speed", "lever_rate")  # sensordata indices of the slip sensor
A_PARAMS = ("r1", "r2", "grade_torque", "b1", "b2", "u0", "stop_speed", "r12", "scale", "c0", "c1", "c2", "c3")
A_PARAMS += ("c4", "c5")  # the friction curve's coefficients (smc_mj.plants.friction.friction_law)
A_STATE = ("normal_force", "contacts_over_one")
SENSOR, SLIP = 0, 1  # what a loop sensor reads: sensordata[sidx], or the slip (4.69)

#: ``ip``, ``fp``, ``st``: :data:`A_INTS`, :data:`A_PARAMS`, :data:`A_STATE`; ``buf (12,)``
#: scratch; ``z (2,)`` the wheel speeds at the sample; ``sidx``, ``kinds`` ``(p,)`` the sensors
RigLoop = namedtuple("RigLoop", "ip fp st buf z sidx kinds")


@kernel.inline
def rig_speeds(qvel, ip):
    """:meth:`ABSRigPlant.speeds`: the car wheel's angular speed relative to the lever ``z1``
    and the road wheel's ``z2`` [rad/s]."""
    return qvel[ip[2]] - qvel[ip[1]], qvel[ip[0]]


@kernel
def abs_law(m_ptr, d_ptr, qvel, sensordata, xpos, qfrc, ip, fp, st, buf):
    """:meth:`ABSRigPlant._forces`: the tangential force ``mu(lambda) F_n`` at the contact
    point (+x on the car wheel, -x on the road wheel, by ``mj_applyFT``) and the
    road-gradient torque, added to ``qfrc``; ``F_n`` from the ``wheel_normal_force`` contact
    sensor of the last forward pass (what ``mj_contactForce`` gives there; more than one
    contact is flagged in ``st[1]``)."""
    z1, z2 = rig_speeds(qvel, ip)
    found = sensordata[ip[5]]
    fn = sensordata[ip[5] + 1] if found > 0 else 0.0
    if found > 1:
        st[1] = 1.0
    st[0] = fn
    lam = 1.0 - fp[0] * z1 / (fp[1] * z2) if z2 > 1e-9 else 0.0
    ft = friction_law(lam, ip[7], fp[8], fp[9:]) * fn
    b = ip[3]
    buf[0], buf[1], buf[2] = ft, 0.0, 0.0  # the force on the car wheel
    buf[3], buf[4], buf[5] = 0.0, 0.0, 0.0  # no torque
    buf[6], buf[7], buf[8] = xpos[b, 0] + 0.0, xpos[b, 1] + 0.0, xpos[b, 2] + fp[1]  # the contact point
    buf[9], buf[10], buf[11] = -ft, -0.0, -0.0  # the reaction on the road wheel
    a = buf.ctypes.data
    q = qfrc.ctypes.data
    mj_applyFT(m_ptr, d_ptr, a, a + 24, a + 48, ip[4], q)
    mj_applyFT(m_ptr, d_ptr, a + 72, a + 24, a + 48, ip[3], q)
    qfrc[ip[0]] -= fp[2]


@kernel.inline
def rig_forces(m_ptr, d_ptr, t, j, mj, pk):
    mj.qfrc[:] = 0.0
    mj.xfrc[:, :] = 0.0
    abs_law(m_ptr, d_ptr, mj.qvel, mj.sensordata, mj.xpos, mj.qfrc, pk.ip, pk.fp, pk.st, pk.buf)
    return True


@kernel.inline
def slip_state(mj, pk, x):
    z1, z2 = rig_speeds(mj.qvel, pk.ip)  # SlipView.state; its rate below, on the same state
    pk.z[0], pk.z[1] = z1, z2
    x[0], x[1] = 1.0 - pk.fp[0] * z1 / (pk.fp[1] * z2), mj.act[pk.ip[6]]


@kernel.inline
def slip_rate(mj, pk, x, xd):
    a1, a2 = rig_speeds(mj.qacc, pk.ip)
    z1, z2 = pk.z[0], pk.z[1]
    xd[0] = -pk.fp[0] / pk.fp[1] * (a1 / z2 - z1 * a2 / z2**2.0)
    xd[1] = mj.act_dot[pk.ip[6]]


@kernel.inline
def rig_sensors(mj, pk, y):
    sv, ip = mj.sensordata, pk.ip
    for i in range(pk.sidx.size):
        if pk.kinds[i] == SENSOR:
            y[i] = sv[pk.sidx[i]]
        else:  # the slip from the wheel-speed sensors
            y[i] = 1.0 - pk.fp[7] * (sv[ip[8]] - sv[ip[10]]) / sv[ip[9]]


@kernel.inline
def brake_input(pk, k, u, ctrl, act):
    """``b(u)`` of (4.74): ``b1 u + b2`` above the dead zone ``u0``."""
    ctrl[act] = pk.fp[3] * u + pk.fp[4] if u >= pk.fp[5] else 0.0


@kernel.inline
def wheel_stopped(mj, pk):
    """The car wheel's rim speed is below ``stop_speed``."""
    return pk.fp[0] * rig_speeds(mj.qvel, pk.ip)[0] < pk.fp[6]
