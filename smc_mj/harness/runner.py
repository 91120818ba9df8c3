"""The closed loop: measure -> corrupt -> controller -> actuator -> disturbances ->
physics substeps -> record, once per control period.

The controller is any object with ``reset(t0, y0, ref0, **kw)`` and
``update(t, y, ref) -> u`` (batch 1); if it has a ``telemetry`` attribute
(:class:`~smc_mj.control.controllers.smc.ControlTelemetry`) its sigma, estimates and
``x_hat`` are recorded too.

Ground truth. At every control sample, with the input and every disturbance
of that instant applied, ``mj_forward`` gives the true ``x'`` and the runner
records the lumped uncertainty the estimators are meant to recover,
``e = B^+ (x' - A x - B u)`` for the nominal ``(A, B)`` of the state view, so
``e - e_hat`` and ``x - x_hat`` are scored, not only the tracking error.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from smc_mj.errors import ConfigError, PlantDiverged
from smc_mj.harness.backends import BATCH_FIELDS, _AnalyticBackend, _BatchBackend, _MujocoBackend  # noqa: F401
from smc_mj.harness.disturbances import Corruptor, DisturbanceSet
from smc_mj.harness.record import PATHS, Record, _Recording  # noqa: F401  (PATHS: importable here too)
from smc_mj.harness.truth import LinearTruth
from smc_mj.plants.timers import timers_off

__all__ = ["LinearTruth", "Record", "run_analytic", "run_batched", "run_closed_loop"]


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
      disturbances: channels of :mod:`smc_mj.harness.disturbances`.
      corruptions: :class:`~smc_mj.harness.disturbances.SensorCorruption` entries.
      seed: the run's seed; one ``numpy.random.Generator`` drives all randomness.
      controller_reset: extra keyword arguments for ``controller.reset``.
      progress: ``callback(k, n)`` called about a hundred times over the run.
      truth: ``(x, x_dot, u) -> e`` for a nominal model that is not the view's linear
        ``(A, B)`` (e.g. the nonlinear ``f, g`` of chapter 3); default ``B^+ (x' - A x - B u)``.
    """
    from smc_mj.harness import compiled, compiled_cover

    rng = np.random.default_rng(seed)
    v = plant.view(view)
    dist = DisturbanceSet(plant, list(disturbances), rng=rng)
    n_samples = int(round(duration / plant.control_period))
    fast = compiled.use_for(plant, dist, n_samples)
    backend = _MujocoBackend(plant, v, sensors, dist, compiled=fast)
    backend.reset(np.asarray(x0, dtype=float), view)
    if compiled_cover.use_for(backend, v, controller, corruptions=corruptions, truth=truth, n_samples=n_samples):
        from smc_mj.harness import compiled_loop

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
        path="substeps" if fast else "reference",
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
        path="reference (analytic)",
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
        path="batch",
    )


def _loop(
    backend,
    v,
    controller,
    *,
    duration,
    control_period,
    reference,
    corruptions,
    rngs,
    controller_reset,
    progress,
    truth,
    path: str,
) -> list[Record]:
    """The closed loop's sample sequence for the ``backend.B`` runs together (every step
    on whole-batch arrays; a single run is a batch of one): measure -> corrupt ->
    controller -> inputs and disturbances -> ground truth -> record -> physics. Returns
    one :class:`Record` per run; a run that ends early (:meth:`finished`) ends them all
    (only single runs do). A :class:`PlantDiverged` of a single run carries the samples
    up to it (``err.record``). ``path`` is what the records say ran them (:data:`PATHS`)."""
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

    def records(upto: int) -> list[Record]:
        return rec.records(upto, path=path)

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
