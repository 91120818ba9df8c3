"""The closed loop: measure -> corrupt -> controller -> actuator -> disturbances ->
physics substeps -> record, once per control period.

The controller is any object with ``reset(t0, y0, ref0, **kw)`` and
``update(t, y, ref) -> u`` (batch 1); if it has a ``telemetry`` attribute
(:class:`~smc_mj.controllers.smc.ControlTelemetry`) its sigma, estimates and
``x_hat`` are recorded too.

Ground truth. At every control sample, with the input and every disturbance
of that instant applied, ``mj_forward`` gives the true ``x'`` and the runner
records the lumped uncertainty the estimators are meant to recover,
``e = B^+ (x' - A x - B u)`` for the nominal ``(A, B)`` of the state view, so
``e - e_hat`` and ``x - x_hat`` are scored, not only the tracking error.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from smc_mj.disturbances import Corruptor, DisturbanceSet
from smc_mj.errors import ConfigError, PlantDiverged
from smc_mj.plants.timers import timers_off


@dataclass
class Record:
    """Per-sample arrays of one run (``N`` control samples).

    ``t (N,)``, ``x (N, n)`` true state in the view, ``x_dot (N, n)``, ``x_hat (N, n)``,
    ``y (N, p)`` corrupted measurement, ``u (N, m)``, ``sigma (N,)``, ``e (N, m)``
    true lumped uncertainty, ``e_hat (N,)``, ``ref (N, q)``, and
    ``disturbances[label] (N,)``, and ``qpos (N, nq)`` for replaying the run.
    ``u`` is the applied input; ``u_demand (N, m)`` what the controller asked for
    before its actuator limits (equal to ``u`` for an ideal actuator).
    """

    t: np.ndarray
    x: np.ndarray
    x_dot: np.ndarray
    x_hat: np.ndarray
    y: np.ndarray
    u: np.ndarray
    sigma: np.ndarray
    e: np.ndarray
    e_hat: np.ndarray
    ref: np.ndarray
    qpos: np.ndarray
    disturbances: dict = field(default_factory=dict)
    u_demand: np.ndarray | None = None

    def __post_init__(self):
        if self.u_demand is None:
            self.u_demand = self.u

    def truncated(self, n: int) -> Record:
        """The first ``n`` samples (a run that ended early, e.g. the ABS wheel stopped)."""
        cut = {
            k: getattr(self, k)[:n]
            for k in ("t", "x", "x_dot", "x_hat", "y", "u", "sigma", "e", "e_hat", "ref", "qpos", "u_demand")
        }
        return Record(**cut, disturbances={k: v[:n] for k, v in self.disturbances.items()})

    def arrays(self) -> dict[str, np.ndarray]:
        """Flat ``name -> array`` mapping (disturbances as ``dist_<label>``)."""
        out = {
            k: getattr(self, k)
            for k in ("t", "x", "x_dot", "x_hat", "y", "u", "sigma", "e", "e_hat", "ref", "qpos", "u_demand")
        }
        out.update({f"dist_{k}": v for k, v in self.disturbances.items()})
        return out


class LinearTruth:
    """The ground truth ``e = B^+ (x' - A x - B u)`` of a linear nominal ``(A, B)`` that is
    not the view's (e.g. an observer's own model (3.43)/(4.3)), as ``truth(x, x', u)``."""

    def __init__(self, A, B):
        self.A, self.B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
        self.B_pinv = np.linalg.pinv(self.B)

    def __call__(self, x, xd, u):
        return self.B_pinv @ (xd - self.A @ x - self.B @ u)

    def rows(self, X, XD, U) -> np.ndarray:
        """``e`` of every run of a batch at once: ``X, XD (B, n)``, ``U (B, m)`` -> ``(B, m)``."""
        return (XD - X @ self.A.T - U @ self.B.T) @ self.B_pinv.T


@timers_off()  # MuJoCo's profiler timers: half of a step's cost here, no physics
def run_closed_loop(
    plant,
    controller,
    *,
    duration: float,
    x0,
    view: str | None = None,
    sensors=None,
    reference: Callable[[float], np.ndarray] | None = None,
    disturbances=(),
    corruptions=(),
    seed: int = 0,
    controller_reset: dict | None = None,
    progress=None,
    truth=None,
) -> Record:
    """Run ``controller`` on ``plant`` for ``duration`` seconds.

    Args:
      plant: a :class:`~smc_mj.plants.models.ModelPlant` (perturbations already applied).
      controller: see module docstring.
      duration: run length [s].
      x0: initial state in the view's coordinates.
      view: state view name (default: the plant's first).
      sensors: sensor names forming the measurement ``y`` (default: the true view
        state is measured).
      reference: ``t -> ref`` passed to the controller (default ``None``).
      disturbances: channels of :mod:`smc_mj.disturbances`.
      corruptions: :class:`~smc_mj.disturbances.SensorCorruption` entries.
      seed: the run's seed; one ``numpy.random.Generator`` drives all randomness.
      controller_reset: extra keyword arguments for ``controller.reset``.
      progress: ``callback(k, n)`` called about a hundred times over the run.
      truth: ``(x, x_dot, u) -> e`` for a nominal model that is not the view's linear
        ``(A, B)`` (e.g. the nonlinear ``f, g`` of chapter 3); default ``B^+ (x' - A x - B u)``.
    """
    from smc_mj import compiled, compiled_loop

    rng = np.random.default_rng(seed)
    v = plant.view(view)
    dist = DisturbanceSet(plant, list(disturbances), rng=rng)
    n_samples = int(round(duration / plant.control_period))
    fast = compiled.use_for(plant, dist, n_samples)
    backend = _MujocoBackend(plant, v, sensors, dist, compiled=fast)
    backend.reset(np.asarray(x0, dtype=float), view)
    if compiled_loop.use_for(backend, v, controller, corruptions=corruptions, truth=truth, n_samples=n_samples):
        return compiled_loop.run(
            backend,
            v,
            controller,
            duration=duration,
            control_period=plant.control_period,
            reference=reference,
            controller_reset=controller_reset,
            progress=progress,
            truth=truth,
        )
    return _loop(
        backend,
        v,
        controller,
        duration=duration,
        control_period=plant.control_period,
        reference=reference,
        corruptions=corruptions,
        rngs=[rng],
        controller_reset=controller_reset,
        progress=progress,
        truth=truth,
    )[0]


def run_analytic(
    plant,
    controller,
    *,
    duration: float,
    x0,
    sensors=None,
    reference: Callable[[float], np.ndarray] | None = None,
    corruptions=(),
    seed: int = 0,
    controller_reset: dict | None = None,
    progress=None,
    truth=None,
) -> Record:
    """The same closed loop on an analytic plant (:class:`~smc_mj.plants.analytic.AnalyticPlant`),
    for the thesis cases that have no physical model (the chapter 3 example). Its
    disturbances are part of the plant's ODE; ``sensors`` name state components."""
    rng = np.random.default_rng(seed)
    v = plant.view()
    backend = _AnalyticBackend(plant, v, sensors)
    backend.reset(np.asarray(x0, dtype=float), None)
    return _loop(
        backend,
        v,
        controller,
        duration=duration,
        control_period=plant.control_period,
        reference=reference,
        corruptions=corruptions,
        rngs=[rng],
        controller_reset=controller_reset,
        progress=progress,
        truth=truth,
    )[0]


@timers_off()
def run_batched(
    plants,
    controller,
    *,
    duration: float,
    x0s,
    view: str | None = None,
    sensors=None,
    reference=None,
    disturbances=None,
    corruptions=(),
    seeds=None,
    controller_reset: dict | None = None,
    truth=None,
    nthread: int = 0,
    progress=None,
) -> list[Record]:
    """Many runs of one model advanced together on ``mujoco.batch.Batch``.

    Each run has its own compiled model (``plants[i].model``: same structure, other
    parameters, through ``Batch.set_models``), initial state, disturbances and seed;
    the controller is one batch-capable object (``batch = len(plants)``) doing one
    numpy call per control step for all runs. Physics steps on ``nthread`` threads
    (0: all cores) with no Python in between unless a force channel has to be written
    before every physics step. Returns one :class:`Record` per run, the same as
    :func:`run_closed_loop` gives for that run: both are the one loop core
    (:func:`_loop`) on a backend of ``B`` simulations (a single run is a batch of one).
    """
    p0 = plants[0]
    if not p0.BATCHABLE:
        raise ConfigError(
            f"{getattr(p0, 'MODEL', p0.where)}: its own per-step force law runs in "
            "Python, so it cannot run on mujoco.batch; use run_closed_loop (in a "
            "sweep: --batch 0, the process pool)"
        )
    v = p0.view(view)
    B = len(plants)
    seeds = list(range(B)) if seeds is None else list(seeds)
    disturbances = disturbances if disturbances is not None else [[] for _ in range(B)]
    rngs = [np.random.default_rng(s) for s in seeds]
    dists = [DisturbanceSet(p, list(ch), rng=r) for p, ch, r in zip(plants, disturbances, rngs, strict=True)]
    backend = _BatchBackend(plants, v, sensors, dists, nthread=nthread)
    backend.reset(np.asarray(x0s, dtype=float).reshape(B, len(v.names)), view)
    return _loop(
        backend,
        v,
        controller,
        duration=duration,
        control_period=p0.control_period,
        reference=reference,
        corruptions=corruptions,
        rngs=rngs,
        controller_reset=controller_reset,
        progress=progress,
        truth=truth,
    )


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
        if compiled:  # the substeps in C (smc_mj.compiled); the reference path otherwise
            from smc_mj.compiled import CompiledSubsteps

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
    attribute names :class:`~smc_mj.disturbances.DisturbanceSet` writes and reads."""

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
    :meth:`~smc_mj.disturbances.DisturbanceSet.apply_forces` per run, on ``(B, ...)``
    rows (the per-run loop was most of a batched period's Python time). The channels'
    values of a whole period come from one call per run and signal
    (:meth:`~smc_mj.disturbances.DisturbanceSet.values_at`) at the physics steps' clock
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


class _Recording:
    """The loop's per-sample arrays for ``B`` runs of ``n_steps`` samples, one vectorised
    write per sample (``T (N,)``, ``X, XD, XH (N, B, n)``, ``Y (N, B, p)``, ``U, UD, E
    (N, B, m)``, ``SIG, EH (N, B)``, ``REF (N, q)``, ``QP (N, B, nq)``, ``DIST[i][label]
    (N,)``), split into one :class:`Record` per run at the end."""

    def __init__(self, n_steps: int, B: int, n: int, p: int, m: int, q: int, nq: int, labels: list):
        self.T = np.empty(n_steps)
        self.X, self.XD = np.empty((n_steps, B, n)), np.empty((n_steps, B, n))
        self.XH = np.full((n_steps, B, n), np.nan)
        self.Y, self.U, self.E = np.empty((n_steps, B, p)), np.empty((n_steps, B, m)), np.empty((n_steps, B, m))
        self.UD = np.empty((n_steps, B, m))
        self.SIG, self.EH = np.full((n_steps, B), np.nan), np.full((n_steps, B), np.nan)
        self.REF, self.QP = np.empty((n_steps, q)), np.empty((n_steps, B, nq))
        self.DIST = [{k: np.empty(n_steps) for k in run} for run in labels]

    def records(self, upto: int) -> list[Record]:
        """One :class:`Record` per run of the first ``upto`` samples (copies)."""
        return [
            Record(
                t=self.T[:upto].copy(),
                x=self.X[:upto, i].copy(),
                x_dot=self.XD[:upto, i].copy(),
                x_hat=self.XH[:upto, i].copy(),
                y=self.Y[:upto, i].copy(),
                u=self.U[:upto, i].copy(),
                sigma=self.SIG[:upto, i].copy(),
                e=self.E[:upto, i].copy(),
                e_hat=self.EH[:upto, i].copy(),
                ref=self.REF[:upto].copy(),
                qpos=self.QP[:upto, i].copy(),
                disturbances={k: a[:upto].copy() for k, a in self.DIST[i].items()},
                u_demand=self.UD[:upto, i].copy(),
            )
            for i in range(self.X.shape[1])
        ]


def _loop(
    backend, v, controller, *, duration, control_period, reference, corruptions, rngs, controller_reset, progress, truth
) -> list[Record]:
    """The closed loop's sample sequence for the ``backend.B`` runs together (every step
    on whole-batch arrays; a single run is a batch of one): measure -> corrupt ->
    controller -> inputs and disturbances -> ground truth -> record -> physics. Returns
    one :class:`Record` per run; a run that ends early (:meth:`finished`) ends them all
    (only single runs do). A :class:`PlantDiverged` of a single run carries the samples
    up to it (``err.record``)."""
    B = backend.B
    corrupt = [Corruptor(backend.index_of, list(corruptions), rng=r) for r in rngs]

    def measured():
        raw = backend.measure()
        if not corruptions:  # what the Corruptors would give: a copy, as floats
            return np.array(raw, dtype=float)
        return np.stack([corrupt[i](raw[i]) for i in range(B)])

    n_steps = int(round(duration / control_period))
    n, m = len(v.names), v.B.shape[1]
    Bpinv = np.linalg.pinv(v.B)
    y0 = measured()
    ref_of = reference if reference is not None else (lambda t: None)
    controller.reset(0.0, y0, ref_of(0.0), **(controller_reset or {}))
    ref0 = ref_of(0.0)
    q = 0 if ref0 is None else np.asarray(ref0).size
    dists = backend.dists
    rec = _Recording(n_steps, B, n, y0.shape[1], m, q, backend.nq, [d.labels if d is not None else [] for d in dists])
    T_, X, XD, XH, Y, U, E, UD, SIG, EH, REF, QP, DIST = (
        rec.T,
        rec.X,
        rec.XD,
        rec.XH,
        rec.Y,
        rec.U,
        rec.E,
        rec.UD,
        rec.SIG,
        rec.EH,
        rec.REF,
        rec.QP,
        rec.DIST,
    )
    records = rec.records

    for k in range(n_steps):
        t = backend.time
        x = backend.state()
        y = y0 if k == 0 else measured()  # the reset's measurement is sample 0
        ref = ref_of(t)
        u = np.asarray(controller.update(t, y, ref), dtype=float).reshape(B, -1)
        xd = backend.apply(t, x, u)  # ground truth x' with this sample's inputs
        T_[k], X[k], XD[k], Y[k], U[k], QP[k] = t, x, xd, y, u, backend.qpos()
        if truth is None:
            E[k] = (xd - x @ v.A.T - u @ v.B.T) @ Bpinv.T
        elif B > 1 and type(truth) is LinearTruth:
            E[k] = truth.rows(x, xd, u)
        else:
            E[k] = [truth(x[i], xd[i], u[i]) for i in range(B)]
        if q:
            REF[k] = np.asarray(ref).reshape(-1)
        UD[k] = u
        tel = getattr(controller, "telemetry", None)
        if tel is not None:
            SIG[k], EH[k] = tel.sigma, tel.e_hat
            if hasattr(tel, "u_demand"):
                UD[k] = np.asarray(tel.u_demand).reshape(B, -1)
            if tel.x_hat.shape[-1] == n:
                XH[k] = tel.x_hat
        for i, d in enumerate(dists):
            for label in DIST[i]:
                DIST[i][label][k] = d.values[label]
        try:
            backend.step()
        except PlantDiverged as err:
            if B == 1:
                err.record = records(k + 1)[0]  # the samples up to the divergence
            raise
        if progress is not None and (k % max(n_steps // 100, 1) == 0 or k == n_steps - 1):
            progress(k + 1, n_steps)
        if backend.finished():
            return records(k + 1)
    return records(n_steps)
