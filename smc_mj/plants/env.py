"""Each plant with its disturbances as a ``dm_env`` environment.

A dm_control ``control.Environment`` whose Task applies the same
:class:`~smc_mj.disturbances.DisturbanceSet` (matched on ``ctrl``, mismatched
forces written afresh before *every* physics step) and the same measurement
corruption as :func:`smc_mj.runner.run_closed_loop`, so a learned or
third-party controller is validated under exactly the same disturbances.
Observations are the plant's sensors (corrupted) and the time; the reward is
``-||x - x_ref(t)||^2`` in the chosen state view.
"""

from __future__ import annotations

import collections

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control
from dm_env import specs

from smc_mj.disturbances import Corruptor, DisturbanceSet
from smc_mj.plants.mujoco_plant import NonlinearView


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
      disturbances, corruptions: as for :func:`smc_mj.runner.run_closed_loop`.
      seed: seed of the episode's generator (the same every episode).
      reference: ``t -> x_ref`` for the reward (default zeros).
    """

    def __init__(self, plant, *, x0, view=None, sensors=None, disturbances=(), corruptions=(),
                 seed: int = 0, reference=None):
        super().__init__()
        self.plant, self.view = plant, plant.view(view)
        self.x0 = np.asarray(x0, dtype=float)
        self.sensors = tuple(sensors) if sensors else tuple(
            n for n in (mujoco.mj_id2name(plant.model, mujoco.mjtObj.mjOBJ_SENSOR, i)
                        for i in range(plant.model.nsensor)))
        self._slices = [plant.sensor_slice(s) for s in self.sensors]
        self._channels, self._corruptions = list(disturbances), list(corruptions)
        self.seed, self.reference = seed, reference
        self._new_episode_state()

    def _new_episode_state(self):
        rng = np.random.default_rng(self.seed)
        self.dist = DisturbanceSet(self.plant, self._channels, rng=rng)
        offsets, pos = {}, 0
        for name, sl in zip(self.sensors, self._slices):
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
        ids = self.plant.act_ids
        lo = np.where(physics.model.actuator_ctrllimited[ids], physics.model.actuator_ctrlrange[ids, 0], -np.inf)
        hi = np.where(physics.model.actuator_ctrllimited[ids], physics.model.actuator_ctrlrange[ids, 1], np.inf)
        return specs.BoundedArray(shape=(ids.size,), dtype=float, minimum=lo, maximum=hi,
                                  name=",".join(self.plant.actuators))

    def before_step(self, action, physics):
        d = physics.data.ptr
        self.dist.set_state(self.view.state(d).reshape(1, -1))
        self.dist.write_control(d, d.time, action)

    def get_observation(self, physics):
        data = physics.data.ptr.sensordata
        y = self.corrupt(np.concatenate([data[sl] for sl in self._slices]))
        obs = collections.OrderedDict()
        pos = 0
        for name, sl in zip(self.sensors, self._slices):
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
