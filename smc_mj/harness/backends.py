"""What the loop talks to: one MuJoCo plant (:class:`_MujocoBackend`), an analytic plant
(:class:`_AnalyticBackend`) or a batch of MuJoCo runs on ``mujoco.batch``
(:class:`_BatchBackend`); each measures, applies an input with the instant's
disturbances and returns the true rate, and steps one control period."""

from __future__ import annotations

import mujoco
import numpy as np

from smc_mj.errors import ConfigError, PlantDiverged


def _index_of_factory(names_and_sizes, what: str):
    offsets, pos = {}, 0
    for name, size in names_and_sizes:
        offsets[name] = np.arange(pos, pos + size)
        pos += size

    def index_of(name):
        if name not in offsets:
            raise ConfigError(f"measurement.sensors: {name!r} is not {what}; valid: {', '.join(offsets)}")
        return offsets[name]

    return index_of


# ------------------------------------------------------------------------ backends
# The loop core (:func:`_loop`) sees ``B`` simulations through one interface, every array
# batch-shaped: ``state() (B, n)``, ``measure() (B, p)`` (the sensors before corruption),
# ``apply(t, x (B, n), u (B, m)) -> x' (B, n)`` (this sample's inputs and disturbances
# written, the true rate), ``step()`` (one control period; raises PlantDiverged),
# ``qpos() (B, nq)``, ``finished()``, ``time``, ``index_of`` and ``dists`` (each run's
# DisturbanceSet, or None).


class _MujocoBackend:
    """One MuJoCo plant (``B = 1``): state, measurement, inputs, truth, stepping."""

    B = 1

    def __init__(self, plant, view, sensors, dist, *, compiled: bool = False):
        self.plant, self.v, self.d, self.dist = plant, view, plant.data, dist
        self.dists = [dist]
        if compiled:  # the substeps in C (smc_mj.harness.compiled); the reference path otherwise
            from smc_mj.harness.compiled import CompiledSubsteps

            self._compiled = CompiledSubsteps(plant, dist)
        else:
            self._compiled = None
        self.nq = plant.model.nq
        self.sensors = list(sensors) if sensors else None
        if sensors:
            self.read, sizes = plant.measurement(list(sensors))
            self.index_of = _index_of_factory(sizes, "measured")
        else:
            self.read = None
            self.index_of = _index_of_factory([(n, 1) for n in view.names], "a state")
        self.per_step = plant.force_callback(dist.per_step)

    def reset(self, x0, view_name):
        self.plant.reset_view(x0, view_name)

    @property
    def time(self):
        return self.d.time

    def state(self):
        return self.v.state(self.d).reshape(1, -1)

    def measure(self):
        """The sensors at the current state. After ``mj_step`` MuJoCo's sensordata is one
        physics step old (computed at the step's start), so sensors are recomputed here."""
        if self.read is None:
            return self.v.state(self.d).reshape(1, -1).copy()
        if self.per_step is not None:
            self.per_step(self.d)  # accelerometers see this instant's applied forces
        mujoco.mj_forward(self.plant.model, self.d)
        return self.read(self.d).reshape(1, -1)

    def apply(self, t, x, u):
        """Write this sample's input and disturbances; return the true x' (``mj_forward``)."""
        self.dist.set_state(x)
        self.dist.write_control(self.d, t, u[0])
        if self.per_step is not None:
            self.per_step(self.d)
        mujoco.mj_forward(self.plant.model, self.d)
        return self.v.rate(self.d).reshape(1, -1)

    def qpos(self):
        return self.d.qpos.reshape(1, -1)

    def step(self):
        if self._compiled is not None:
            self._compiled.step(self.d.time)
        else:
            self.plant.step(self.per_step, written=True)  # apply() wrote this instant's forces

    def finished(self):
        return self.plant.finished()


class _AnalyticBackend:
    """The same access to an :class:`~smc_mj.plants.analytic.AnalyticPlant` (RK4, ZOH
    input; ``B = 1``)."""

    B = 1
    nq = 0
    dists = [None]

    def __init__(self, plant, view, sensors):
        self.plant, self.v = plant, view
        names = list(sensors) if sensors else list(view.names)
        unknown = [s for s in names if s not in view.names]
        if unknown:
            raise ConfigError(f"sensors: unknown state {unknown[0]!r}; valid: {', '.join(view.names)}")
        self.sidx = np.array([view.names.index(s) for s in names])
        self.index_of = _index_of_factory([(n, 1) for n in names], "measured")
        self._u = None

    def reset(self, x0, view_name):
        self.plant.reset(x0)

    @property
    def time(self):
        return self.plant.time

    def state(self):
        return self.plant.x.reshape(1, -1).copy()

    def measure(self):
        return self.plant.x[self.sidx].reshape(1, -1).copy()

    def apply(self, t, x, u):
        self._u = u[0]
        return np.asarray(self.plant.rate(self._u)).reshape(1, -1)

    def qpos(self):
        return np.empty((1, 0))

    def step(self):
        self.plant.step(self._u)

    def finished(self):
        return False


class _SimData:
    """One simulation's rows of a ``mujoco.batch.Batch``'s bound arrays, with the MjData
    attribute names :class:`~smc_mj.harness.disturbances.DisturbanceSet` writes and reads."""

    def __init__(self, fields: dict, i: int):
        self._f, self._i = fields, i

    def __getattr__(self, name):
        arr = self.__dict__["_f"][name]
        return arr[self.__dict__["_i"]]


BATCH_FIELDS = (
    "time",
    "qpos",
    "qvel",
    "qacc",
    "ctrl",
    "qfrc_applied",
    "xfrc_applied",
    "xpos",
    "xmat",
    "xipos",
    "sensordata",
)


class _BatchForces:
    """The joint and body-wrench channels of a batch's runs written for all of them at
    once, one physics step at a time: the same operations as
    :meth:`~smc_mj.harness.disturbances.DisturbanceSet.apply_forces` per run, on ``(B, ...)``
    rows (the per-run loop was most of a batched period's Python time). The channels'
    values of a whole period come from one call per run and signal
    (:meth:`~smc_mj.harness.disturbances.DisturbanceSet.values_at`) at the physics steps' clock
    as MuJoCo advances it. Built only where every run has the same channels (dofs,
    bodies, directions, points) and every signal evaluates arrays of times, and for two
    runs or more (one run writes its own faster; :meth:`of`)."""

    def __init__(self, dists, layout):
        self.dists = dists
        self.j_dof, self.w_bid, self.w_force, self.w_torque, self.w_point = layout
        self.J = self.K = None

    @classmethod
    def of(cls, dists) -> _BatchForces | None:
        if len(dists) < 2 or any(d is None or not d._has_forces for d in dists):
            return None
        sigs = [sig for d in dists for _, sig, _ in d.joint] + [sig for d in dists for _, sig, *_ in d.wrench]
        if not all(getattr(sig, "vectorised", False) for sig in sigs):
            return None
        layouts = [d.kernel_layout() for d in dists]
        same = all(all(np.array_equal(a, b) for a, b in zip(lay, layouts[0], strict=True)) for lay in layouts[1:])
        return cls(dists, layouts[0]) if same else None

    def load(self, t0: float, h: float, n: int) -> None:
        """Every run's channel values at the period's ``n`` physics steps from ``t0`` (the
        clock as MuJoCo advances it, ``t += h``); ``d.values`` are the first step's."""
        times = [t0]
        for _ in range(n - 1):
            times.append(times[-1] + h)
        t = np.array(times)
        pairs = [d.values_at(t) for d in self.dists]
        self.J = np.stack([jv for jv, _ in pairs])  # (B, n, J)
        self.K = np.stack([wv for _, wv in pairs])  # (B, n, K)
        for i, d in enumerate(self.dists):
            for c, (_, _, label) in enumerate(d.joint):
                d.values[label] = float(self.J[i, 0, c])
            for c, (*_, label) in enumerate(d.wrench):
                d.values[label] = float(self.K[i, 0, c])

    def write(self, f: dict, j: int) -> None:
        """``qfrc_applied``/``xfrc_applied`` of every run for the period's step ``j`` (the
        poses in ``f`` current)."""
        if self.j_dof.size:
            qfrc = f["qfrc_applied"]
            qfrc[:] = 0.0
            for c, dof in enumerate(self.j_dof.tolist()):
                qfrc[:, dof] += self.J[:, j, c]
        if self.w_bid.size:
            xfrc = f["xfrc_applied"]
            xfrc[:] = 0.0
            B = xfrc.shape[0]
            for c, bid in enumerate(self.w_bid.tolist()):
                v = self.K[:, j, c : c + 1]  # (B, 1)
                force = v * self.w_force[c]
                p_world = f["xpos"][:, bid] + f["xmat"][:, bid].reshape(B, 3, 3) @ self.w_point[c]
                r = p_world - f["xipos"][:, bid]
                rx, ry, rz = r[:, 0], r[:, 1], r[:, 2]
                fx, fy, fz = force[:, 0], force[:, 1], force[:, 2]
                xfrc[:, bid, :3] += force
                xfrc[:, bid, 3:] += v * self.w_torque[c] + np.stack(
                    [ry * fz - rz * fy, rz * fx - rx * fz, rx * fy - ry * fx], axis=1
                )


class _BatchBackend:
    """``B`` runs of one model on ``mujoco.batch.Batch`` (see :func:`run_batched`)."""

    def __init__(self, plants, view, sensors, dists, *, nthread: int = 0):
        from mujoco import batch as mjbatch

        self.B, self.p0, self.v, self.dists = len(plants), plants[0], view, dists
        self.nq = self.p0.model.nq
        self.bat = mjbatch.Batch(self.p0.model, nsim=self.B, nthread=nthread)
        if any(p.model is not self.p0.model for p in plants):
            self.bat.set_models([p.model for p in plants])
        self.f = {name: self.bat.bind(name) for name in BATCH_FIELDS}
        self.sims = [_SimData(self.f, i) for i in range(self.B)]
        self.sidx = self.p0.sensor_index(sensors) if sensors else None
        if sensors:
            sizes = [(s, self.p0.sensor_slice(s).stop - self.p0.sensor_slice(s).start) for s in sensors]
            self.index_of = _index_of_factory(sizes, "measured")
        else:
            self.index_of = _index_of_factory([(nm, 1) for nm in view.names], "a state")
        self.per_step = [d.per_step for d in dists]
        self.any_forces = any(ps is not None for ps in self.per_step)
        self.any_dist = any(d.labels for d in dists)
        self.any_wrench = any(d.stale_poses for d in dists)  # wrenches that need the poses redone
        self.forces = _BatchForces.of(dists)  # all runs' force channels at once, where it can
        self._t = 0.0

    def reset(self, x0s, view_name):
        f, v = self.f, self.v
        self.bat.reset()
        for i in range(self.B):
            f["qpos"][i], f["qvel"][i] = v.lift(x0s[i])
        self.bat.forward()
        bad0 = ~np.isclose(self.state(), x0s, rtol=1e-6, atol=1e-9).all(axis=1)
        if bad0.any():  # MuJoCo reset a simulation whose initial state it warned about
            raise PlantDiverged(
                f"batch simulation {int(np.argmax(bad0))} diverged at t = 0 s (MuJoCo "
                "reset it after a bad-state warning)",
                time=0.0,
                joint=None,
            )
        self._fresh = True  # sensors are current until the first step

    @property
    def time(self):
        return float(self.f["time"][0])

    def state(self):
        return self.f["qpos"] @ self.v.Sq.T + self.f["qvel"] @ self.v.Sv.T

    def measure(self):
        if self.sidx is None:
            return self.state()
        if not self._fresh:
            self.bat.forward()  # sensordata after a step is one physics step old
        return self.f["sensordata"][:, self.sidx].copy()

    def apply(self, t, x, u):
        f = self.f
        if self.any_dist:
            if self.any_wrench and self.sidx is None:
                self.bat.forward()  # the poses a body wrench follows (measure() did it otherwise)
            for i, d in enumerate(self.dists):
                d.set_state(x[i : i + 1])
                d.write_control(self.sims[i], t, u[i])
                if self.per_step[i] is not None and self.forces is None:
                    self.per_step[i](self.sims[i])
            if self.forces is not None:
                self.forces.load(float(f["time"][0]), self.p0.timestep, self.p0.substeps)
                self.forces.write(f, 0)
        else:
            f["ctrl"][:] = 0.0
            f["ctrl"][:, self.p0.act_ids] = u
        self.bat.forward()  # ground truth x' with this sample's inputs, every run at once
        self._t = t
        return f["qvel"] @ self.v.Sq.T + f["qacc"] @ self.v.Sv.T

    def qpos(self):
        return self.f["qpos"]

    def step(self):
        p0, f = self.p0, self.f
        if self.any_forces:
            for j in range(p0.substeps):
                if j:
                    if self.any_wrench:
                        self.bat.forward()
                    if self.forces is not None:
                        self.forces.write(self.f, j)
                    else:
                        for i, ps in enumerate(self.per_step):
                            if ps is not None:
                                ps(self.sims[i])
                self.bat.step()
        else:
            self.bat.step(nstep=p0.substeps)
        self._fresh = False
        # MuJoCo answers a bad qpos/qvel/qacc with a warning and a silent reset of that
        # simulation (its clock restarts): a clock that is not at the period's end is one
        t_end = self._t + p0.control_period
        reset = np.abs(np.asarray(f["time"]).reshape(self.B) - t_end) > 0.5 * p0.timestep
        finite = np.isfinite(f["qpos"]).all(axis=1)
        if reset.any() or not finite.all():
            bad = int(np.argmax(reset | ~finite))
            raise PlantDiverged(
                f"batch simulation {bad} diverged at t = {t_end:.6g} s"
                f" ({'MuJoCo reset it after a bad-state warning' if reset[bad] else 'non-finite qpos'})",
                time=t_end,
                joint=None,
            )

    def finished(self):
        return False


# ------------------------------------------------------------------------ the loop core
