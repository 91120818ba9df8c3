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
from smc_mj.errors import ConfigError


@dataclass
class Record:
    """Per-sample arrays of one run (``N`` control samples).

    ``t (N,)``, ``x (N, n)`` true state in the view, ``x_dot (N, n)``, ``x_hat (N, n)``,
    ``y (N, p)`` corrupted measurement, ``u (N, m)``, ``sigma (N,)``, ``e (N, m)``
    true lumped uncertainty, ``e_hat (N,)``, ``ref (N, q)``, and
    ``disturbances[label] (N,)``, and ``qpos (N, nq)`` for replaying the run.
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

    def arrays(self) -> dict[str, np.ndarray]:
        """Flat ``name -> array`` mapping (disturbances as ``dist_<label>``)."""
        out = {k: getattr(self, k) for k in ("t", "x", "x_dot", "x_hat", "y", "u", "sigma", "e",
                                             "e_hat", "ref", "qpos")}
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
    if sensors:
        sidx = plant.sensor_index(sensors)
        offsets, pos = {}, 0
        for name in sensors:
            sl = plant.sensor_slice(name)
            offsets[name] = np.arange(pos, pos + sl.stop - sl.start)
            pos += sl.stop - sl.start

        def index_of(name):
            if name not in offsets:
                raise ConfigError(f"measurement.sensors: {name!r} is not measured; measured: "
                                  f"{', '.join(sensors)}")
            return offsets[name]
    else:
        sidx = None

        def index_of(name):
            if name not in v.names:
                raise ConfigError(f"measurement.sensors: unknown state {name!r}; valid: "
                                  f"{', '.join(v.names)}")
            return np.array([v.names.index(name)])
    corrupt = Corruptor(index_of, list(corruptions), rng=rng)

    n_steps = int(round(duration / plant.control_period))
    n, m = len(v.names), v.B.shape[1]
    Bpinv = np.linalg.pinv(v.B)
    d = plant.data
    plant.reset_view(x0, view)

    def measure():
        return (d.sensordata[sidx] if sidx is not None else v.state(d)).copy()

    y0 = corrupt(measure())
    ref_of = reference if reference is not None else (lambda t: None)
    controller.reset(0.0, y0.reshape(1, -1), ref_of(0.0), **(controller_reset or {}))

    p = y0.size
    ref0 = ref_of(0.0)
    q = 0 if ref0 is None else np.asarray(ref0).size
    rec = Record(t=np.empty(n_steps), x=np.empty((n_steps, n)), x_dot=np.empty((n_steps, n)),
                 x_hat=np.full((n_steps, n), np.nan), y=np.empty((n_steps, p)),
                 u=np.empty((n_steps, m)), sigma=np.full(n_steps, np.nan),
                 e=np.empty((n_steps, m)), e_hat=np.full(n_steps, np.nan),
                 ref=np.empty((n_steps, q)), qpos=np.empty((n_steps, plant.model.nq)),
                 disturbances={k: np.empty(n_steps) for k in dist.labels})
    per_step = dist.per_step
    for k in range(n_steps):
        t = d.time
        x = v.state(d)
        y = y0 if k == 0 else corrupt(measure())  # the reset's measurement is sample 0
        ref = ref_of(t)
        u = np.asarray(controller.update(t, y.reshape(1, -1), ref), dtype=float).reshape(-1)
        dist.set_state(x.reshape(1, -1))
        dist.write_control(d, t, u)
        if per_step is not None:
            per_step(d)
        mujoco.mj_forward(plant.model, d)  # ground truth x' with this sample's inputs
        xd = v.rate(d)
        rec.t[k], rec.x[k], rec.x_dot[k], rec.y[k], rec.u[k] = t, x, xd, y, u
        rec.qpos[k] = d.qpos
        rec.e[k] = Bpinv @ (xd - v.A @ x - v.B @ u) if truth is None else truth(x, xd, u)
        if q:
            rec.ref[k] = np.asarray(ref).reshape(-1)
        tel = getattr(controller, "telemetry", None)
        if tel is not None:
            rec.sigma[k], rec.e_hat[k] = tel.sigma[0], tel.e_hat[0]
            if tel.x_hat.shape[-1] == n:
                rec.x_hat[k] = tel.x_hat[0]
        for label in dist.labels:
            rec.disturbances[label][k] = dist.values[label]
        plant.step(per_step)
        if progress is not None and (k % max(n_steps // 100, 1) == 0 or k == n_steps - 1):
            progress(k + 1, n_steps)
    return rec
