"""Each plant with its disturbances as a ``dm_env`` environment.

A dm_control ``control.Environment`` whose Task applies the same
:class:`~smc_mj.harness.disturbances.DisturbanceSet` (matched on ``ctrl``, mismatched
forces written afresh before *every* physics step) and the same measurement
corruption as :func:`smc_mj.harness.runner.run_closed_loop`, so a learned or
third-party controller is validated under exactly the same disturbances.
Observations are the plant's sensors (corrupted) and the time; the reward is
``-||x - x_ref(t)||^2`` in the chosen state view.

The action is the controller's command ``u`` (what :meth:`ModelPlant.ctrl_of` maps to
``ctrl``), bounded by the actuators' hardware range in command space
(:meth:`~smc_mj.plants.mujoco_plant.MujocoPlant.command_limits`; for the vehicle the
road-wheel range itself, which MuJoCo clamps together with the driver's angle). Each
observation spec's ``name`` carries the sensor's unit, e.g. ``"theta_pos [rad]"``
(:func:`sensor_unit`).
"""

from __future__ import annotations

import collections

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control
from dm_env import specs

from smc_mj.errors import ConfigError
from smc_mj.harness.disturbances import Corruptor, DisturbanceSet
from smc_mj.plants.mujoco_plant import NonlinearView

_T = mujoco.mjtSensor
_JOINT_UNITS = {  # (sensor type, joint is a slide) -> unit
    (_T.mjSENS_JOINTPOS, False): "rad",
    (_T.mjSENS_JOINTPOS, True): "m",
    (_T.mjSENS_JOINTVEL, False): "rad/s",
    (_T.mjSENS_JOINTVEL, True): "m/s",
    (_T.mjSENS_JOINTACTFRC, False): "N m",
    (_T.mjSENS_JOINTACTFRC, True): "N",
}
_UNITS = {
    _T.mjSENS_ACCELEROMETER: "m/s^2",
    _T.mjSENS_GYRO: "rad/s",
    _T.mjSENS_VELOCIMETER: "m/s",
    _T.mjSENS_FRAMEPOS: "m",
    _T.mjSENS_FRAMELINVEL: "m/s",
    _T.mjSENS_FRAMEANGVEL: "rad/s",
    _T.mjSENS_FORCE: "N",
    _T.mjSENS_TORQUE: "N m",
}


def sensor_unit(model: mujoco.MjModel, i: int) -> str:
    """The SI unit of sensor ``i`` ("1" where MuJoCo's type has none we know, e.g. user)."""
    typ = _T(int(model.sensor_type[i]))
    if typ in (_T.mjSENS_JOINTPOS, _T.mjSENS_JOINTVEL, _T.mjSENS_JOINTACTFRC):
        slide = int(model.jnt_type[model.sensor_objid[i]]) == int(mujoco.mjtJoint.mjJNT_SLIDE)
        return _JOINT_UNITS[(typ, bool(slide))]
    if typ == _T.mjSENS_ACTUATORFRC:
        trn = model.actuator_trnid[model.sensor_objid[i], 0]
        return "N" if int(model.jnt_type[trn]) == int(mujoco.mjtJoint.mjJNT_SLIDE) else "N m"
    return _UNITS.get(typ, "1")


class DisturbedPhysics(dm_mujoco.Physics):
    """``Physics`` that calls ``per_step(data)`` before every physics step, and recomputes
    the derived quantities afterwards (after ``mj_step`` MuJoCo's sensordata describes the
    state at the step's start), so observations are of the current state, as the
    runner's measurements are."""

    per_step = None

    def step(self, nstep: int = 1) -> None:
        with self.check_invalid_state():
            for _ in range(nstep):
                if self.per_step is not None:
                    self.per_step(self.data.ptr)
                mujoco.mj_step(self.model.ptr, self.data.ptr)
            mujoco.mj_forward(self.model.ptr, self.data.ptr)


class PlantTask(control.Task):
    """Task of one plant, view, initial state and disturbance set.

    Args:
      plant: a :class:`~smc_mj.plants.models.ModelPlant` (names are resolved on it).
      x0: initial state in the view's coordinates.
      view: state view name.
      sensors: observed sensor names (default: all).
      disturbances, corruptions: as for :func:`smc_mj.harness.runner.run_closed_loop`.
      seed: seed of the episode's generator (the same every episode).
      reference: ``t -> x_ref`` for the reward (default zeros).
    """

    def __init__(
        self, plant, *, x0, view=None, sensors=None, disturbances=(), corruptions=(), seed: int = 0, reference=None
    ):
        super().__init__()
        self.plant, self.view = plant, plant.view(view)
        self.x0 = np.asarray(x0, dtype=float).reshape(-1)
        if self.x0.size != len(self.view.names) or not np.isfinite(self.x0).all():
            raise ConfigError(
                f"x0: need {len(self.view.names)} finite values for the states "
                f"{', '.join(self.view.names)} of view {self.view.name!r}, got "
                f"{np.asarray(x0).tolist()}"
            )
        every = [mujoco.mj_id2name(plant.model, mujoco.mjtObj.mjOBJ_SENSOR, i) for i in range(plant.model.nsensor)]
        if isinstance(sensors, str):
            raise ConfigError(f"sensors: give a list of names, not the string {sensors!r}")
        self.sensors = tuple(sensors) if sensors else tuple(every)
        unknown = [n for n in self.sensors if n not in every]
        if unknown:
            raise ConfigError(f"sensors: unknown {unknown[0]!r} in {plant.MODEL}; valid: {', '.join(every)}")
        self._slices = [plant.sensor_slice(s) for s in self.sensors]
        self._units = {n: sensor_unit(plant.model, every.index(n)) for n in self.sensors}
        self._channels, self._corruptions = list(disturbances), list(corruptions)
        self.seed, self.reference = seed, reference
        self._new_episode_state()

    def _new_episode_state(self):
        rng = np.random.default_rng(self.seed)
        self.dist = DisturbanceSet(self.plant, self._channels, rng=rng)
        offsets, pos = {}, 0
        for name, sl in zip(self.sensors, self._slices, strict=True):
            offsets[name] = np.arange(pos, pos + sl.stop - sl.start)
            pos += sl.stop - sl.start
        self.corrupt = Corruptor(offsets.__getitem__, self._corruptions, rng=rng)

    def initialize_episode(self, physics):
        self._new_episode_state()
        if isinstance(self.view, NonlinearView):  # the plant sets the state (and its own)
            self.plant.reset_view(self.x0, self.view.name)
            src = self.plant.data
            with physics.reset_context():
                physics.data.qpos[:], physics.data.qvel[:] = src.qpos, src.qvel
                physics.data.act[:] = src.act
        else:
            qpos, qvel = self.view.lift(self.x0)
            with physics.reset_context():
                physics.data.qpos[:] = qpos
                physics.data.qvel[:] = qvel
        # the plant's own force law (ABS wheel forces, tyres), then the disturbance channels
        physics.per_step = self.plant.force_callback(self.dist.per_step)

    def action_spec(self, physics):
        n = self.plant.act_ids.size
        lim = self.plant.command_limits()
        lo, hi = (np.full(n, -np.inf), np.full(n, np.inf)) if lim is None else (lim.lo, lim.hi)
        return specs.BoundedArray(shape=(n,), dtype=float, minimum=lo, maximum=hi, name=",".join(self.plant.actuators))

    def observation_spec(self, physics):
        obs = collections.OrderedDict()
        for name, sl in zip(self.sensors, self._slices, strict=True):
            obs[name] = specs.Array(shape=(sl.stop - sl.start,), dtype=float, name=f"{name} [{self._units[name]}]")
        obs["time"] = specs.Array(shape=(1,), dtype=float, name="time [s]")
        return obs

    def before_step(self, action, physics):
        d = physics.data.ptr
        self.dist.set_state(self.view.state(d).reshape(1, -1))
        self.dist.write_control(d, d.time, action)

    def get_observation(self, physics):
        data = physics.data.ptr.sensordata
        y = self.corrupt(np.concatenate([data[sl] for sl in self._slices]))
        obs = collections.OrderedDict()
        pos = 0
        for name, sl in zip(self.sensors, self._slices, strict=True):
            obs[name] = y[pos : pos + sl.stop - sl.start].copy()
            pos += sl.stop - sl.start
        obs["time"] = np.array([physics.data.time])
        return obs

    def get_reward(self, physics):
        x = self.view.state(physics.data.ptr)
        ref = np.zeros_like(x) if self.reference is None else np.asarray(self.reference(physics.data.time))
        return float(-np.sum((x - ref) ** 2))


def make_env(plant, *, time_limit: float, **task_kwargs) -> control.Environment:
    """A ``dm_env`` environment acting once per ``plant.control_period``."""
    physics = DisturbedPhysics.from_model(dm_mujoco.wrapper.MjModel(plant.model))
    task = PlantTask(plant, **task_kwargs)
    return control.Environment(physics, task, time_limit=time_limit, n_sub_steps=plant.substeps)
