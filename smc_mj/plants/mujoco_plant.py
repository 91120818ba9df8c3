"""The MuJoCo plant wrapper: load an MJCF, resolve names once, step with ZOH input.

Physics (masses, inertias, timestep, gears, damping) lives in the MJCF; this
class only reads it. Every name a caller uses is resolved at construction and
an unknown name raises :class:`ModelError` listing the valid ones.

After every control period the wrapper checks ``qpos``, ``qvel`` and ``qacc``
for NaN/Inf and MuJoCo's warning counters (``data.warning``; MuJoCo silently
resets the data on a bad ``qacc``), and raises :class:`PlantDiverged` naming the
time and the joint instead of letting a reset pass unnoticed.
"""

from __future__ import annotations

import copy
import math
import os
from collections import OrderedDict, namedtuple
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from smc_mj.control.controllers.saturation import InputLimits
from smc_mj.errors import ConfigError, ModelError, PlantDiverged
from smc_mj.kernels import NotCompiled, PlantKernel, kernel
from smc_mj.shipped import models_dir

MODELS_DIR = models_dir()

_OBJ = {
    "joint": mujoco.mjtObj.mjOBJ_JOINT,
    "actuator": mujoco.mjtObj.mjOBJ_ACTUATOR,
    "sensor": mujoco.mjtObj.mjOBJ_SENSOR,
    "body": mujoco.mjtObj.mjOBJ_BODY,
    "site": mujoco.mjtObj.mjOBJ_SITE,
    "equality": mujoco.mjtObj.mjOBJ_EQUALITY,
    "tendon": mujoco.mjtObj.mjOBJ_TENDON,
    "geom": mujoco.mjtObj.mjOBJ_GEOM,
    "numeric": mujoco.mjtObj.mjOBJ_NUMERIC,
}
_COUNT = {
    "joint": "njnt",
    "actuator": "nu",
    "sensor": "nsensor",
    "body": "nbody",
    "site": "nsite",
    "equality": "neq",
    "tendon": "ntendon",
    "geom": "ngeom",
    "numeric": "nnumeric",
}
_WATCHED = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADCTRL,
    mujoco.mjtWarning.mjWARN_INERTIA,
)


def model_path(name: str | Path) -> Path:
    """A model file: an existing path, or a name under ``models/`` (``"msd"``, ``"msd.xml"``)."""
    p = Path(name)
    if p.exists():
        return p
    cand = MODELS_DIR / (p.name if p.suffix else f"{p.name}.xml")
    if cand.exists():
        return cand
    valid = sorted(f.stem for f in MODELS_DIR.glob("*.xml") if f.stem != "common")
    raise ModelError(f"{name}: no such model file; valid models: {', '.join(valid)}")


#: compiled models by their source (:func:`_source_key`), least recently used first out
_COMPILED: OrderedDict[tuple, mujoco.MjModel] = OrderedDict()
_COMPILED_MAX = 8


def _source_key(path: Path) -> tuple:
    """What a compiled MJCF file depends on, as far as a stat tells: the file and every
    file beside it (its includes, e.g. ``common.xml``), each by name, modification time
    [ns] and size; an edit of any of them is another key."""
    with os.scandir(path.parent) as entries:
        files = sorted((e.name, e.stat().st_mtime_ns, e.stat().st_size) for e in entries if e.is_file())
    return (str(path.resolve()), tuple(files))


def load_model(source: str | Path | mujoco.MjModel) -> mujoco.MjModel:
    """Compile an MJCF file (or pass a compiled model through) with one-line errors.

    A file compiled before in this process (and unchanged since: :func:`_source_key`) is
    not compiled again: the caller gets its own copy of that model (``mj_copyModel``,
    the same bits; a third of the compile's time: a sweep's runs load one file again
    and again)."""
    if isinstance(source, mujoco.MjModel):
        return source
    path = model_path(source)
    key = _source_key(path)
    if key in _COMPILED:
        _COMPILED.move_to_end(key)
        return copy.copy(_COMPILED[key])
    try:
        model = mujoco.MjModel.from_xml_path(str(path))
    except ValueError as err:
        msg = " ".join(str(err).split())
        raise ModelError(f"{path}: malformed MJCF: {msg}") from None
    _COMPILED[key] = copy.copy(model)
    while len(_COMPILED) > _COMPILED_MAX:
        _COMPILED.popitem(last=False)
    return model


def names_of(model: mujoco.MjModel, kind: str) -> list[str]:
    """All names of one object kind (``"joint"``, ``"actuator"``, ...)."""
    return [mujoco.mj_id2name(model, _OBJ[kind], i) or "" for i in range(getattr(model, _COUNT[kind]))]


def resolve(model: mujoco.MjModel, kind: str, name: str, *, where: str = "model") -> int:
    """Id of a named object; :class:`ModelError` listing the valid names if unknown."""
    i = mujoco.mj_name2id(model, _OBJ[kind], name)
    if i < 0:
        valid = [n for n in names_of(model, kind) if n]
        plural = "bodies" if kind == "body" else f"{kind}s"
        raise ModelError(f"{where}: unknown {kind} {name!r}; valid {plural}: {', '.join(valid)}")
    return i


@dataclass(frozen=True)
class StateView:
    """A linear state of the plant in some model's coordinates.

    ``x = Sq qpos + Sv qvel`` and, for hinge/slide joints, ``x' = Sq qvel + Sv qacc``.
    ``lift`` maps ``x`` back to ``(qpos, qvel)`` (``Lq``, ``Lv``), for initial
    states and linearisation. ``A, B`` is the nominal analytic model in these
    coordinates (``B`` per actuator in ``inputs``). ``units`` gives each state's SI
    unit and ``input_units`` each input's (shown on plots, the console and the report).
    """

    name: str
    names: tuple[str, ...]
    Sq: np.ndarray
    Sv: np.ndarray
    Lq: np.ndarray
    Lv: np.ndarray
    A: np.ndarray
    B: np.ndarray
    inputs: tuple[str, ...]
    units: tuple[str, ...] = ()
    input_units: tuple[str, ...] = ()

    def state(self, data) -> np.ndarray:
        return self.Sq @ data.qpos + self.Sv @ data.qvel

    def rate(self, data) -> np.ndarray:
        return self.Sq @ data.qvel + self.Sv @ data.qacc

    def lift(self, x) -> tuple[np.ndarray, np.ndarray]:
        x = np.asarray(x, dtype=float)
        return self.Lq @ x, self.Lv @ x


class NonlinearView:
    """A plant state that is not linear in ``(qpos, qvel)`` (the ABS slip, the vehicle's
    side slip). Subclasses set ``name``, ``names``, ``inputs``, the nominal ``A``, ``B``
    and define ``state(data)`` and ``rate(data)``; the plant sets the state itself
    (``reset_view``), so there is no ``lift``. Such plants run on the single-run loop.
    ``units``/``input_units`` as for :class:`StateView`."""

    name: str = ""
    names: tuple[str, ...] = ()
    inputs: tuple[str, ...] = ()
    units: tuple[str, ...] = ()
    input_units: tuple[str, ...] = ()

    def lift(self, x):
        raise ConfigError(f"view {self.name!r}: the plant sets this state itself (reset_view)")


# ---------------------------------------------------------------- the compiled loop's hooks
# (smc_mj.kernels.PlantKernel) of a plant with a linear view x = Sq qpos + Sv qvel and plain
# sensors: the record and the hooks, the same operations in the same order as StateView's

#: ``Sq``, ``Sv`` ``(n, nq)``, ``(n, nv)`` the view; ``sidx`` ``(p,)`` the sensors' indices
LinearLoop = namedtuple("LinearLoop", "Sq Sv sidx")


@kernel.inline
def view_row(Sq, Sv, a, b, i):
    """Row ``i`` of ``Sq a + Sv b`` (``x`` from ``qpos, qvel``; ``x'`` from ``qvel, qacc``),
    each product summed in order."""
    acc = 0.0
    for j in range(a.size):
        acc += Sq[i, j] * a[j]
    acc2 = 0.0
    for j in range(b.size):
        acc2 += Sv[i, j] * b[j]
    return acc + acc2


@kernel.inline
def linear_state(mj, pk, x):
    for i in range(x.size):
        x[i] = view_row(pk.Sq, pk.Sv, mj.qpos, mj.qvel, i)


@kernel.inline
def linear_rate(mj, pk, x, xd):
    for i in range(x.size):
        xd[i] = view_row(pk.Sq, pk.Sv, mj.qvel, mj.qacc, i)


@kernel.inline
def sensor_row(mj, pk, y):
    for i in range(pk.sidx.size):
        y[i] = mj.sensordata[pk.sidx[i]]


@kernel.inline
def no_forces(m_ptr, d_ptr, t, j, mj, pk):
    return False


@kernel.inline
def direct_input(pk, k, u, ctrl, act):
    ctrl[act] = u


@kernel.inline
def never_ends(mj, pk):
    return False


class MujocoPlant:
    """One MuJoCo model stepped at a control period with zero-order-hold input.

    Args:
      source: MJCF path or model name under ``models/``, or a compiled ``MjModel``.
      control_period: [s], a whole multiple of the MJCF timestep.
      actuators: the actuator names driven by ``u`` (default: all, in model order).
    """

    def __init__(self, source, *, control_period: float, actuators: tuple[str, ...] | None = None):
        self.model = load_model(source)
        self.data = mujoco.MjData(self.model)
        self.where = getattr(source, "name", None) or str(source)
        dt = float(self.model.opt.timestep)
        ratio = control_period / dt
        if not control_period > 0 or abs(ratio - round(ratio)) > 1e-9 * max(ratio, 1) or round(ratio) < 1:
            raise ConfigError(
                f"control_period: {control_period!r} s is not a whole multiple of the "
                f"MJCF timestep {dt:g} s; use e.g. {max(round(ratio), 1) * dt:g}"
            )
        self.timestep, self.control_period, self.substeps = dt, float(control_period), int(round(ratio))
        names = actuators if actuators is not None else tuple(names_of(self.model, "actuator"))
        self.actuators = tuple(names)
        self.act_ids = np.array([self.actuator_id(n) for n in names], dtype=int)
        self._jnt_of_dof = self.model.dof_jntid.copy()
        self._warn0 = np.zeros(len(_WATCHED), dtype=int)
        self._watch_idx = np.array([int(w) for w in _WATCHED])

    # ------------------------------------------------------------------ names
    def joint_id(self, name: str) -> int:
        return resolve(self.model, "joint", name, where=self.where)

    def actuator_id(self, name: str) -> int:
        return resolve(self.model, "actuator", name, where=self.where)

    def body_id(self, name: str) -> int:
        return resolve(self.model, "body", name, where=self.where)

    def site_id(self, name: str) -> int:
        return resolve(self.model, "site", name, where=self.where)

    def geom_id(self, name: str) -> int:
        return resolve(self.model, "geom", name, where=self.where)

    def numeric(self, name: str) -> float:
        """A ``<custom><numeric>`` value of the MJCF (a physical constant kept there)."""
        i = resolve(self.model, "numeric", name, where=self.where)
        return float(self.model.numeric_data[self.model.numeric_adr[i]])

    def dof_of(self, joint: str) -> int:
        """The first dof address of a named joint."""
        return int(self.model.jnt_dofadr[self.joint_id(joint)])

    def sensor_slice(self, name: str) -> slice:
        i = resolve(self.model, "sensor", name, where=self.where)
        adr, dim = int(self.model.sensor_adr[i]), int(self.model.sensor_dim[i])
        return slice(adr, adr + dim)

    def sensor_index(self, names) -> np.ndarray:
        """Indices into ``sensordata`` for the named sensors, concatenated."""
        return np.concatenate([np.arange(s.start, s.stop) for s in map(self.sensor_slice, names)])

    # ------------------------------------------------------------------ state
    @property
    def time(self) -> float:
        return float(self.data.time)

    def reset(self, qpos=None, qvel=None) -> None:
        """Reset to ``qpos0`` (or the given ``qpos``/``qvel``) and run ``mj_forward``."""
        mujoco.mj_resetData(self.model, self.data)
        if qpos is not None:
            self.data.qpos[:] = qpos
        if qvel is not None:
            self.data.qvel[:] = qvel
        mujoco.mj_forward(self.model, self.data)
        self._warn0[:] = self.data.warning.number[self._watch_idx]

    # ------------------------------------------------------------------ actuator limits
    def command_limits(self):
        """The driven actuators' hardware range in command space
        (:class:`~smc_mj.control.controllers.saturation.InputLimits`) from the MJCF's
        ``ctrlrange`` (``+-inf`` where an actuator is not ``ctrllimited``), or ``None``
        when none is limited. Plants whose :meth:`ctrl_of` is not the identity override it."""
        m, ids = self.model, self.act_ids
        limited = m.actuator_ctrllimited[ids].astype(bool)
        if not limited.any():
            return None
        lo = np.where(limited, m.actuator_ctrlrange[ids, 0], -np.inf)
        hi = np.where(limited, m.actuator_ctrlrange[ids, 1], np.inf)
        return InputLimits(lo, hi, names=self.actuators)

    def lift_limits(self) -> None:
        """Ideal actuators: MuJoCo stops clamping every actuator's ``ctrl``."""
        self.model.actuator_ctrllimited[:] = 0

    def set_control(self, u) -> None:
        """Write ``u`` (one value per driven actuator) into ``ctrl``."""
        self.data.ctrl[self.act_ids] = self.ctrl_of(u, time=self.data.time)

    # ------------------------------------------------------------------ plant hooks
    # Plants with their own force laws (tyre and wheel forces), input maps (a dead
    # zone), derived measurements or an end condition override these.

    internal_forces: Callable[[mujoco.MjData], None] | None = None
    """``f(data)`` adding the plant's own applied forces before every physics step."""

    BATCHABLE: bool = True
    """Whether runs can advance together on ``mujoco.batch`` (no Python force law of its own)."""

    def ctrl_of(self, u, *, time: float) -> np.ndarray:
        """The ``ctrl`` values of the driven actuators for the command ``u`` at ``time`` [s]."""
        return np.asarray(u, dtype=float).reshape(-1)

    def force_callback(self, extra=None):
        """The per-physics-step writer of applied forces, or ``None`` if there are none.

        It clears ``qfrc_applied``/``xfrc_applied``, adds :attr:`internal_forces`, then
        ``extra(data, clear=False)`` (the disturbance channels).
        """
        own = self.internal_forces
        if own is None:
            return extra

        def write(data):
            data.qfrc_applied[:] = 0.0
            data.xfrc_applied[:] = 0.0
            own(data)
            if extra is not None:
                extra(data, clear=False)

        return write

    def measurement(self, names) -> tuple[Callable[[mujoco.MjData], np.ndarray], list]:
        """``(read(data) -> y, [(name, size), ...])`` for the named sensors."""
        idx = self.sensor_index(names)
        sizes = [(s, self.sensor_slice(s).stop - self.sensor_slice(s).start) for s in names]
        return (lambda data: data.sensordata[idx].copy()), sizes

    def watched_warnings(self) -> tuple[np.ndarray, np.ndarray]:
        """``(index, count)`` ``int64``: the MuJoCo warnings a divergence check watches and
        their counts at the reset (a count above it is a divergence)."""
        return self._watch_idx.astype(np.int64), self._warn0.astype(np.int64)

    def loop_sensors(self, names) -> np.ndarray:
        """The ``sensordata`` index the compiled loop reads for each entry of
        :meth:`measurement`'s ``names`` (a sensor of several entries gives each) ``(p,)``."""
        names = list(names)
        return np.asarray(self.sensor_index(names) if names else [], dtype=np.int64)

    def step_kernel(self, times: np.ndarray, *, sensors=None) -> PlantKernel | NotCompiled:
        """The plant's force law for the compiled substeps at the physics steps ``times``
        [s]: none (the disturbance channels alone), or why it has no compiled twin."""
        if self.internal_forces is not None:
            return NotCompiled("the plant has its own force law")
        e = np.zeros((0, 0))
        record = LinearLoop(Sq=e, Sv=e, sidx=np.zeros(0, dtype=np.int64))
        return PlantKernel(record, linear_state, linear_rate, sensor_row, no_forces, direct_input, never_ends)

    def loop_kernel(
        self, view, sensors, *, times: np.ndarray, samples: np.ndarray, limits
    ) -> PlantKernel | NotCompiled:
        """This plant's part of the compiled loop (:class:`~smc_mj.kernels.PlantKernel`) for a
        run in ``view`` reading ``sensors`` (names or ``None``), with the physics steps at
        ``times`` and the samples at ``samples`` [s] and the controller's input range
        ``limits``; or why it has none: a linear view of hinge and slide joints, the driven
        actuator's ``ctrl = u``, no force law of its own, plain sensors."""
        cls = type(self)
        if self.internal_forces is not None or cls.ctrl_of is not MujocoPlant.ctrl_of:
            return NotCompiled("the plant has its own force law or input map")
        if cls.finished is not MujocoPlant.finished or cls.measurement is not MujocoPlant.measurement:
            return NotCompiled("the plant ends runs early or derives its measurements")
        if (
            not isinstance(view, StateView)
            or type(view).state is not StateView.state
            or type(view).rate is not StateView.rate
        ):
            return NotCompiled("the state view is nonlinear")
        if self.model.nq != self.model.nv:
            return NotCompiled("ball or free joints")
        record = LinearLoop(
            Sq=np.ascontiguousarray(view.Sq, dtype=float),
            Sv=np.ascontiguousarray(view.Sv, dtype=float),
            sidx=self.loop_sensors(sensors or []),
        )
        return PlantKernel(record, linear_state, linear_rate, sensor_row, no_forces, direct_input, never_ends)

    def finished(self) -> bool:
        """True when the run should end early (e.g. the ABS wheel has stopped)."""
        return False

    def run_metrics(self, record) -> dict:
        """Plant-specific results of a finished run (e.g. stopping distance)."""
        return {}

    def quasi_static(self) -> None:
        """Set internal states outside MjData to their quasi-static values (none here)."""

    def render_options(self, arrays: dict) -> dict:
        """Extra keyword arguments of :func:`smc_mj.outputs.render.render_run` for this plant."""
        return {}

    def forward(self) -> None:
        """``mj_forward``: accelerations and sensors for the current state and inputs."""
        mujoco.mj_forward(self.model, self.data)

    def step(self, per_step: Callable[[mujoco.MjData], None] | None = None, *, written: bool = False) -> None:
        """Advance one control period (``substeps`` physics steps, input held).

        ``per_step(data)`` is called before every physics step, e.g. to write
        time-varying applied forces afresh; ``written`` says they were already written
        for this instant (the runner's ground-truth ``mj_forward`` did), so the first
        physics step uses them as they are. Checks for divergence at the end.
        """
        self._t_start = self.data.time
        if per_step is None:
            mujoco.mj_step(self.model, self.data, nstep=self.substeps)
        else:
            for j in range(self.substeps):
                if j or not written:
                    per_step(self.data)
                mujoco.mj_step(self.model, self.data)
        self.check()

    def check(self, *, period_start: float | None = None) -> None:
        """Raise :class:`PlantDiverged` on NaN/Inf or a new MuJoCo warning.

        MuJoCo resets the data (and its clock) on a bad ``qacc``, so the time reported
        is the end of the control period in which it happened (the period that started
        at ``period_start`` [s] where a compiled path stepped it).
        """
        if period_start is not None:
            self._t_start = float(period_start)
        d = self.data
        # fast path: no new warning and every sum finite (a NaN or Inf makes the sum so);
        # lists and math.isfinite cost a third of np.array_equal and np.isfinite here
        if d.warning.number[self._watch_idx].tolist() == self._warn0.tolist() and math.isfinite(
            d.qacc.sum() + d.qvel.sum() + d.qpos.sum()
        ):
            return
        t_fail = getattr(self, "_t_start", d.time) + self.control_period
        bad_dof = None
        for w_i, w in enumerate(_WATCHED):
            if d.warning[w].number > self._warn0[w_i]:
                info = int(d.warning[w].lastinfo)
                bad_dof = info if 0 <= info < self.model.nv else 0
                what = mujoco.mjtWarning(w).name
                raise PlantDiverged(
                    self._diverged_msg(what, bad_dof, t_fail), time=t_fail, joint=self._joint_name(bad_dof)
                )
        for arr, what in ((d.qacc, "qacc"), (d.qvel, "qvel")):
            finite = np.isfinite(arr)
            if not finite.all():
                bad_dof = int(np.argmin(finite))
                raise PlantDiverged(
                    self._diverged_msg(f"non-finite {what}", bad_dof, t_fail),
                    time=t_fail,
                    joint=self._joint_name(bad_dof),
                )
        if not np.isfinite(d.qpos).all():
            raise PlantDiverged(f"{self.where}: non-finite qpos at t = {t_fail:.6g} s", time=t_fail, joint=None)

    def _joint_name(self, dof: int) -> str:
        return names_of(self.model, "joint")[int(self._jnt_of_dof[dof])]

    def _diverged_msg(self, what: str, dof: int, t: float) -> str:
        return f"{self.where}: plant diverged at t = {t:.6g} s in joint {self._joint_name(dof)!r} ({what})"
