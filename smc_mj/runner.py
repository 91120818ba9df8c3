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

from dataclasses import dataclass, field
from typing import Callable

import mujoco
import numpy as np

from smc_mj.disturbances import Corruptor, DisturbanceSet
from smc_mj.errors import ConfigError, PlantDiverged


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

    def truncated(self, n: int) -> "Record":
        """The first ``n`` samples (a run that ended early, e.g. the ABS wheel stopped)."""
        cut = {k: getattr(self, k)[:n] for k in ("t", "x", "x_dot", "x_hat", "y", "u", "sigma",
                                                 "e", "e_hat", "ref", "qpos", "u_demand")}
        return Record(**cut, disturbances={k: v[:n] for k, v in self.disturbances.items()})

    def arrays(self) -> dict[str, np.ndarray]:
        """Flat ``name -> array`` mapping (disturbances as ``dist_<label>``)."""
        out = {k: getattr(self, k) for k in ("t", "x", "x_dot", "x_hat", "y", "u", "sigma", "e",
                                             "e_hat", "ref", "qpos", "u_demand")}
        out.update({f"dist_{k}": v for k, v in self.disturbances.items()})
        return out


def run_closed_loop(plant, controller, *, duration: float, x0, view: str | None = None,
                    sensors=None, reference: Callable[[float], np.ndarray] | None = None,
                    disturbances=(), corruptions=(), seed: int = 0,
                    controller_reset: dict | None = None, progress=None, truth=None) -> Record:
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
    rng = np.random.default_rng(seed)
    v = plant.view(view)
    dist = DisturbanceSet(plant, list(disturbances), rng=rng)
    backend = _MujocoBackend(plant, v, sensors, dist)
    return _loop(backend, v, controller, duration=duration, control_period=plant.control_period,
                 x0=x0, view=view, reference=reference, corruptions=corruptions, rng=rng,
                 controller_reset=controller_reset, progress=progress, truth=truth, dist=dist)


def run_analytic(plant, controller, *, duration: float, x0, sensors=None,
                 reference: Callable[[float], np.ndarray] | None = None, corruptions=(),
                 seed: int = 0, controller_reset: dict | None = None, progress=None,
                 truth=None) -> Record:
    """The same closed loop on an analytic plant (:class:`~smc_mj.plants.analytic.AnalyticPlant`),
    for the thesis cases that have no physical model (the chapter 3 example). Its
    disturbances are part of the plant's ODE; ``sensors`` name state components."""
    rng = np.random.default_rng(seed)
    v = plant.view()
    backend = _AnalyticBackend(plant, v, sensors, None)
    return _loop(backend, v, controller, duration=duration, control_period=plant.control_period,
                 x0=x0, view=None, reference=reference, corruptions=corruptions, rng=rng,
                 controller_reset=controller_reset, progress=progress, truth=truth, dist=None)


def _index_of_factory(names_and_sizes, what: str):
    offsets, pos = {}, 0
    for name, size in names_and_sizes:
        offsets[name] = np.arange(pos, pos + size)
        pos += size

    def index_of(name):
        if name not in offsets:
            raise ConfigError(f"measurement.sensors: {name!r} is not {what}; valid: "
                              f"{', '.join(offsets)}")
        return offsets[name]
    return index_of


class _MujocoBackend:
    """The runner's access to a MuJoCo plant: state, measurement, inputs, truth, stepping."""

    def __init__(self, plant, view, sensors, dist):
        self.plant, self.v, self.d, self.dist = plant, view, plant.data, dist
        self.nq = plant.model.nq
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
        return self.v.state(self.d)

    def measure(self):
        """The sensors at the current state. After ``mj_step`` MuJoCo's sensordata is one
        physics step old (computed at the step's start), so sensors are recomputed here."""
        if self.read is None:
            return self.v.state(self.d).copy()
        if self.per_step is not None:
            self.per_step(self.d)  # accelerometers see this instant's applied forces
        mujoco.mj_forward(self.plant.model, self.d)
        return self.read(self.d)

    def apply(self, t, x, u):
        """Write this sample's input and disturbances; return the true x' (``mj_forward``)."""
        self.dist.set_state(x.reshape(1, -1))
        self.dist.write_control(self.d, t, u)
        if self.per_step is not None:
            self.per_step(self.d)
        mujoco.mj_forward(self.plant.model, self.d)
        return self.v.rate(self.d)

    def qpos(self):
        return self.d.qpos

    def step(self):
        self.plant.step(self.per_step, written=True)  # apply() wrote this instant's forces

    def finished(self):
        return self.plant.finished()


class _AnalyticBackend:
    """The same access to an :class:`~smc_mj.plants.analytic.AnalyticPlant` (RK4, ZOH input)."""

    nq = 0

    def __init__(self, plant, view, sensors, dist):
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
        return self.plant.x.copy()

    def measure(self):
        return self.plant.x[self.sidx].copy()

    def apply(self, t, x, u):
        self._u = u
        return self.plant.rate(u)

    def qpos(self):
        return np.empty(0)

    def step(self):
        self.plant.step(self._u)

    def finished(self):
        return False


def _loop(backend, v, controller, *, duration, control_period, x0, view, reference, corruptions,
          rng, controller_reset, progress, truth, dist) -> Record:
    corrupt = Corruptor(backend.index_of, list(corruptions), rng=rng)
    n_steps = int(round(duration / control_period))
    n, m = len(v.names), v.B.shape[1]
    Bpinv = np.linalg.pinv(v.B)
    backend.reset(x0, view)
    y0 = corrupt(backend.measure())
    ref_of = reference if reference is not None else (lambda t: None)
    controller.reset(0.0, y0.reshape(1, -1), ref_of(0.0), **(controller_reset or {}))
    p = y0.size
    ref0 = ref_of(0.0)
    q = 0 if ref0 is None else np.asarray(ref0).size
    labels = dist.labels if dist is not None else []
    rec = Record(t=np.empty(n_steps), x=np.empty((n_steps, n)), x_dot=np.empty((n_steps, n)),
                 x_hat=np.full((n_steps, n), np.nan), y=np.empty((n_steps, p)),
                 u=np.empty((n_steps, m)), sigma=np.full(n_steps, np.nan),
                 e=np.empty((n_steps, m)), e_hat=np.full(n_steps, np.nan),
                 ref=np.empty((n_steps, q)), qpos=np.empty((n_steps, backend.nq)),
                 disturbances={k: np.empty(n_steps) for k in labels},
                 u_demand=np.empty((n_steps, m)))
    for k in range(n_steps):
        t = backend.time
        x = backend.state()
        y = y0 if k == 0 else corrupt(backend.measure())  # the reset's measurement is sample 0
        ref = ref_of(t)
        u = np.asarray(controller.update(t, y.reshape(1, -1), ref), dtype=float).reshape(-1)
        xd = backend.apply(t, x, u)  # ground truth x' with this sample's inputs
        rec.t[k], rec.x[k], rec.x_dot[k], rec.y[k], rec.u[k] = t, x, xd, y, u
        rec.u_demand[k] = u
        rec.qpos[k] = backend.qpos()
        rec.e[k] = Bpinv @ (xd - v.A @ x - v.B @ u) if truth is None else truth(x, xd, u)
        if q:
            rec.ref[k] = np.asarray(ref).reshape(-1)
        tel = getattr(controller, "telemetry", None)
        if tel is not None:
            rec.sigma[k], rec.e_hat[k] = tel.sigma[0], tel.e_hat[0]
            if hasattr(tel, "u_demand"):
                rec.u_demand[k] = np.asarray(tel.u_demand).reshape(-1)
            if tel.x_hat.shape[-1] == n:
                rec.x_hat[k] = tel.x_hat[0]
        for label in labels:
            rec.disturbances[label][k] = dist.values[label]
        try:
            backend.step()
        except PlantDiverged as err:
            err.record = rec.truncated(k + 1)  # the samples up to the divergence
            raise
        if progress is not None and (k % max(n_steps // 100, 1) == 0 or k == n_steps - 1):
            progress(k + 1, n_steps)
        if backend.finished():
            return rec.truncated(k + 1)
    return rec


class _SimData:
    """One simulation's rows of a ``mujoco.batch.Batch``'s bound arrays, with the MjData
    attribute names :class:`~smc_mj.disturbances.DisturbanceSet` writes and reads."""

    def __init__(self, fields: dict, i: int):
        self._f, self._i = fields, i

    def __getattr__(self, name):
        arr = self.__dict__["_f"][name]
        return arr[self.__dict__["_i"]]


BATCH_FIELDS = ("time", "qpos", "qvel", "qacc", "ctrl", "qfrc_applied", "xfrc_applied", "xpos",
                "xmat", "xipos", "sensordata")


def run_batched(plants, controller, *, duration: float, x0s, view: str | None = None,
                sensors=None, reference=None, disturbances=None, corruptions=(), seeds=None,
                controller_reset: dict | None = None, truth=None, nthread: int = 0,
                progress=None) -> list[Record]:
    """Many runs of one model advanced together on ``mujoco.batch.Batch``.

    Each run has its own compiled model (``plants[i].model``: same structure, other
    parameters, through ``Batch.set_models``), initial state, disturbances and seed;
    the controller is one batch-capable object (``batch = len(plants)``) doing one
    numpy call per control step for all runs. Physics steps on ``nthread`` threads
    (0: all cores) with no Python in between unless a force channel has to be written
    before every physics step. Returns one :class:`Record` per run, the same as
    :func:`run_closed_loop` gives for that run.
    """
    from mujoco import batch as mjbatch

    B = len(plants)
    p0 = plants[0]
    if not p0.BATCHABLE:
        raise ConfigError(f"{getattr(p0, 'MODEL', p0.where)}: its own per-step force law runs in "
                          "Python, so it cannot run on mujoco.batch; use run_closed_loop (in a "
                          "sweep: --batch 0, the process pool)")
    v = p0.view(view)
    n, m = len(v.names), v.B.shape[1]
    seeds = list(range(B)) if seeds is None else list(seeds)
    disturbances = disturbances if disturbances is not None else [[] for _ in range(B)]
    rngs = [np.random.default_rng(s) for s in seeds]
    dists = [DisturbanceSet(p, list(ch), rng=r) for p, ch, r in zip(plants, disturbances, rngs)]
    bat = mjbatch.Batch(p0.model, nsim=B, nthread=nthread)
    if any(p.model is not p0.model for p in plants):
        bat.set_models([p.model for p in plants])
    f = {name: bat.bind(name) for name in BATCH_FIELDS}
    sims = [_SimData(f, i) for i in range(B)]
    x0s = np.asarray(x0s, dtype=float).reshape(B, n)
    bat.reset()
    for i in range(B):
        f["qpos"][i], f["qvel"][i] = v.lift(x0s[i])
    bat.forward()
    sidx = p0.sensor_index(sensors) if sensors else None
    bad0 = ~np.isclose(f["qpos"] @ v.Sq.T + f["qvel"] @ v.Sv.T, x0s, rtol=1e-6, atol=1e-9).all(axis=1)
    if bad0.any():  # MuJoCo reset a simulation whose initial state it warned about
        raise PlantDiverged(f"batch simulation {int(np.argmax(bad0))} diverged at t = 0 s (MuJoCo reset "
                            "it after a bad-state warning)", time=0.0, joint=None)
    if sensors:
        sizes = [(s, p0.sensor_slice(s).stop - p0.sensor_slice(s).start) for s in sensors]
        index_of = _index_of_factory(sizes, "measured")
    else:
        index_of = _index_of_factory([(nm, 1) for nm in v.names], "a state")
    corrupt = [Corruptor(index_of, list(corruptions), rng=r) for r in rngs]

    def states():
        return f["qpos"] @ v.Sq.T + f["qvel"] @ v.Sv.T

    def measure(i_list=range(B)):
        base = f["sensordata"][:, sidx] if sidx is not None else states()
        return np.stack([corrupt[i](base[i]) for i in i_list])

    n_steps = int(round(duration / p0.control_period))
    ref_of = reference if reference is not None else (lambda t: None)
    y0 = measure()
    controller.reset(0.0, y0, ref_of(0.0), **(controller_reset or {}))
    ref0 = ref_of(0.0)
    q = 0 if ref0 is None else np.asarray(ref0).size
    Bpinv = np.linalg.pinv(v.B)
    # the whole batch is recorded in (n_steps, B, ...) arrays, one vectorised write per
    # sample; they are split into one Record per run at the end
    T_ = np.empty(n_steps)
    X, XD = np.empty((n_steps, B, n)), np.empty((n_steps, B, n))
    XH = np.full((n_steps, B, n), np.nan)
    Y, U, E = np.empty((n_steps, B, y0.shape[1])), np.empty((n_steps, B, m)), np.empty((n_steps, B, m))
    UD = np.empty((n_steps, B, m))
    SIG, EH = np.full((n_steps, B), np.nan), np.full((n_steps, B), np.nan)
    REF, QP = np.empty((n_steps, q)), np.empty((n_steps, B, p0.model.nq))
    DIST = [{k: np.empty(n_steps) for k in d.labels} for d in dists]
    per_step = [d.per_step for d in dists]
    any_forces = any(ps is not None for ps in per_step)
    any_wrench = any(d.stale_poses for d in dists)  # wrenches that need the poses redone
    any_dist = any(d.labels for d in dists)
    for k in range(n_steps):
        t = float(f["time"][0])
        x = states()
        if k == 0:
            y = y0
        else:
            if sidx is not None:
                bat.forward()  # sensordata after a step is one physics step old
            y = measure()
        ref = ref_of(t)
        u = np.asarray(controller.update(t, y, ref), dtype=float).reshape(B, -1)
        if any_dist:
            if any_wrench and sidx is None:
                bat.forward()  # the poses a body wrench follows (measure() did it otherwise)
            for i, d in enumerate(dists):
                d.set_state(x[i:i + 1])
                d.write_control(sims[i], t, u[i])
                if per_step[i] is not None:
                    per_step[i](sims[i])
        else:
            f["ctrl"][:] = 0.0
            f["ctrl"][:, p0.act_ids] = u
        bat.forward()  # ground truth x' with this sample's inputs, every run at once
        xd = f["qvel"] @ v.Sq.T + f["qacc"] @ v.Sv.T
        T_[k], X[k], XD[k], Y[k], U[k], QP[k] = t, x, xd, y, u, f["qpos"]
        if truth is None:
            E[k] = (xd - x @ v.A.T - u @ v.B.T) @ Bpinv.T
        else:
            E[k] = [truth(x[i], xd[i], u[i]) for i in range(B)]
        if q:
            REF[k] = np.asarray(ref).reshape(-1)
        tel = getattr(controller, "telemetry", None)
        UD[k] = u
        if tel is not None:
            SIG[k], EH[k] = tel.sigma, tel.e_hat
            if hasattr(tel, "u_demand"):
                UD[k] = np.asarray(tel.u_demand).reshape(B, -1)
            if tel.x_hat.shape[-1] == n:
                XH[k] = tel.x_hat
        for i, d in enumerate(dists):
            for label in d.labels:
                DIST[i][label][k] = d.values[label]
        if any_forces:
            for j in range(p0.substeps):
                if j:
                    if any_wrench:
                        bat.forward()
                    for i, ps in enumerate(per_step):
                        if ps is not None:
                            ps(sims[i])
                bat.step()
        else:
            bat.step(nstep=p0.substeps)
        # MuJoCo answers a bad qpos/qvel/qacc with a warning and a silent reset of that
        # simulation (its clock restarts): a clock that is not at the period's end is one
        reset = np.abs(np.asarray(f["time"]).reshape(B) - (t + p0.control_period)) > 0.5 * p0.timestep
        finite = np.isfinite(f["qpos"]).all(axis=1)
        if reset.any() or not finite.all():
            bad = int(np.argmax(reset | ~finite))
            raise PlantDiverged(f"batch simulation {bad} diverged at t = {t + p0.control_period:.6g} s"
                                f" ({'MuJoCo reset it after a bad-state warning' if reset[bad] else 'non-finite qpos'})",
                                time=t + p0.control_period, joint=None)
        if progress is not None and (k % max(n_steps // 100, 1) == 0 or k == n_steps - 1):
            progress(k + 1, n_steps)
    return [Record(t=T_.copy(), x=X[:, i].copy(), x_dot=XD[:, i].copy(), x_hat=XH[:, i].copy(),
                   y=Y[:, i].copy(), u=U[:, i].copy(), sigma=SIG[:, i].copy(), e=E[:, i].copy(),
                   e_hat=EH[:, i].copy(), ref=REF.copy(), qpos=QP[:, i].copy(),
                   disturbances=DIST[i], u_demand=UD[:, i].copy()) for i in range(B)]
