"""Pieces of ``smc-mj bench``: timings measured within one run on one machine.

Every figure is a ratio of two timings taken in the same process, so machine
load and speed cancel to first order; nothing here is a timed unit test.
"""

from __future__ import annotations

import contextlib
import time
from pathlib import Path

import mujoco
import mujoco.rollout
import numpy as np

from smc_mj.plants.timers import timers_off

# the closed loop's targets against bare stepping: control every 10 physics
# steps, and every step (with sensors, a forward pass more per sample caps it: see forward_cap)
TARGETS = {"every_10": 0.85, "every_1": 0.6}


def section_breakdown(run, sections, *, clock=time.perf_counter) -> dict[str, float]:
    """Where one call of ``run()`` spends its time: ``sections`` is ``[(owner, attribute,
    name), ...]``; each attribute (a function of a module, a method of a class) is wrapped
    for the call with a timer of its *exclusive* time (what nested wrapped calls take is
    theirs), summed per name. Returns ``{name: seconds}`` with ``"total"`` and ``"rest"``
    (the loop's own Python: recording, the reference, the bookkeeping). The wrappers add
    ~0.3 us per call, counted in their sections; the originals are restored after.
    ``clock``: the timer [s] (a test passes a deterministic one)."""
    spent: dict[str, float] = {}
    stack: list[float] = []
    saved = []

    def timed(fn, name):
        def wrapper(*args, **kwargs):
            t0 = clock()
            stack.append(0.0)
            try:
                return fn(*args, **kwargs)
            finally:
                dt = clock() - t0
                inner = stack.pop()
                spent[name] = spent.get(name, 0.0) + dt - inner
                if stack:
                    stack[-1] += dt

        return wrapper

    for owner, attr, name in sections:
        if isinstance(owner, type):  # the class that defines it, so restoring is exact
            owner = next(c for c in owner.__mro__ if attr in c.__dict__)
        original = getattr(owner, attr)
        saved.append((owner, attr, owner.__dict__[attr] if isinstance(owner, type) else original))
        setattr(owner, attr, timed(original, name))
    try:
        t0 = clock()
        run()
        total = clock() - t0
    finally:
        for owner, attr, original in reversed(saved):
            setattr(owner, attr, original)
    spent["total"] = total
    spent["rest"] = total - sum(v for k, v in spent.items() if k != "total")
    return spent


def best_of(fn, repeat: int = 3, *, prepare=None) -> float:
    """The fastest of ``repeat`` wall-clock timings of ``fn()`` [s]; with ``prepare``, each
    repetition times ``fn(prepare())`` and not ``prepare()`` (e.g. building a fresh
    controller)."""
    return best_of_each({"fn": (fn, prepare, None)}, repeat)["fn"]


def best_of_each(timed: dict, repeat: int = 5) -> dict:
    """The fastest of ``repeat`` wall-clock timings [s] of each entry of ``timed``, taken in
    rounds (a round times every entry once, in turn), so that the timings a ratio sets
    against each other share the machine's quiet moments: on this host the same loop takes
    3.3 or 4.7 us a step minutes apart, and timings taken one after the other let a row's
    ratio follow the host instead of the code. ``timed[name] = (fn, prepare, context)``:
    each repetition times ``fn(prepare())`` (``fn()`` where ``prepare`` is None), not
    ``prepare()``, both inside ``context()`` where it is not None."""
    best = dict.fromkeys(timed, float("inf"))
    for _ in range(repeat):
        for name, (fn, prepare, context) in timed.items():
            with context() if context is not None else contextlib.nullcontext():
                arg = () if prepare is None else (prepare(),)
                t0 = time.perf_counter()
                fn(*arg)
                best[name] = min(best[name], time.perf_counter() - t0)
    return best


def bare_stepper(model: mujoco.MjModel, nstep: int):
    """``nstep`` physics steps with no Python in the loop, as a callable
    (``mujoco.rollout`` from ``qpos0``, zero control); time it with MuJoCo's profiler timers
    off, as smc_mj's runs step (:func:`smc_mj.plants.timers.timers_off`)."""
    data = mujoco.MjData(model)
    state = np.zeros(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(model, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    control = np.zeros((1, nstep, model.nu))
    return lambda: mujoco.rollout.rollout(model, data, state[None], control)


_INPUTS = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_QFRC_APPLIED | mujoco.mjtState.mjSTATE_XFRC_APPLIED


def run_periods(run) -> tuple[np.ndarray, np.ndarray]:
    """The physics state (``mjSTATE_FULLPHYSICS``, ``(N, nstate)``) and the inputs
    (``ctrl``, ``qfrc_applied``, ``xfrc_applied``, ``(N, ninput)``) from which each of the
    ``N`` control periods of ``run()`` (a run on the reference path) starts its physics
    steps, taken as :class:`smc_mj.harness.runner._MujocoBackend` steps (not timed)."""
    from smc_mj.harness import runner

    full = mujoco.mjtState.mjSTATE_FULLPHYSICS
    states: list[np.ndarray] = []
    inputs: list[np.ndarray] = []
    original = runner._MujocoBackend.step

    def step(backend):
        m, d = backend.plant.model, backend.d
        for sig, into in ((full, states), (_INPUTS, inputs)):
            into.append(np.empty(mujoco.mj_stateSize(m, sig)))
            mujoco.mj_getState(m, d, into[-1], sig)
        original(backend)

    runner._MujocoBackend.step = step
    try:
        run()
    finally:
        runner._MujocoBackend.step = original
    return np.array(states), np.array(inputs)


def replay_stepper(model: mujoco.MjModel, states, inputs, every: int):
    """MuJoCo stepping a run's own physics steps with no Python in the loop, as a callable:
    ``mujoco.rollout`` of ``every`` steps from each period's state with its inputs held
    (:func:`run_periods`), all periods in one call. A plant at rest with zero input
    (:func:`bare_stepper`) costs MuJoCo less than the same plant moving under control
    (measured: the ECP 220 every step 5.0-5.4 us at rest, 6.1-6.3 us along its run), so
    this is bare stepping of the same steps. Time it with the profiler timers off."""
    data = mujoco.MjData(model)
    control = np.repeat(np.asarray(inputs)[:, None, :], every, axis=1)
    return lambda: replay(model, data, states, control)


@timers_off()
def host_scaling(model: mujoco.MjModel, states, inputs, every: int, threads: int, *, repeat: int = 3) -> float:
    """How MuJoCo stepping itself scales on this host, the ceiling of a sweep's scaling:
    ``threads`` copies of a run's own steps (:func:`replay_stepper`, each with its own
    MjData) side by side on as many threads (``mujoco.rollout`` releases the GIL) against
    one alone, ``threads x t_alone / t_together``, best of ``repeat`` in rounds. Shared
    caches, memory bandwidth and clocks make it less than ``threads`` (measured here:
    1.90-1.97 on 2 threads)."""
    import threading

    steppers = [replay_stepper(model, states, inputs, every) for _ in range(threads)]

    def together():
        running = [threading.Thread(target=f) for f in steppers]
        for th in running:
            th.start()
        for th in running:
            th.join()

    t = best_of_each({"alone": (steppers[0], None, None), "together": (together, None, None)}, repeat)
    return threads * t["alone"] / t["together"]


@timers_off()
def replay_stepping_time(model: mujoco.MjModel, states, inputs, every: int, *, repeat: int = 3) -> float:
    """Wall time [s] of :func:`replay_stepper`, MuJoCo's profiler timers off."""
    return best_of(replay_stepper(model, states, inputs, every), repeat)


def replay(model: mujoco.MjModel, data: mujoco.MjData, states, control) -> np.ndarray:
    """``mujoco.rollout`` of ``control`` ``(N, every, ninput)`` (:data:`_INPUTS`) from each
    of ``states`` ``(N, nstate)``; the states after every step ``(N, every, nstate)``."""
    out, _ = mujoco.rollout.rollout(model, data, np.asarray(states), control, control_spec=_INPUTS)
    return out


@timers_off()
def forward_cap(model: mujoco.MjModel, every: int, *, sensors: bool, calls: int = 2000) -> dict:
    """What MuJoCo's own work per control sample allows against bare stepping, measured:
    ``every`` physics steps (``step_us``: ``mj_step`` [us]) and, with ``sensors``, the
    stages that ``ctrl`` and the forces reach run again once ``u`` is known (``skip_us``:
    ``mj_forwardSkip`` from the velocity stage): the sensors' full forward pass is the
    period's first step's own, as the truth's is without sensors (``cap`` 1).
    ``cap = every step / (every step + skip)``. Each call is timed in a Python loop of
    ``calls`` from ``qpos0``, less the loop's own cost (an empty call)."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    vel = int(mujoco.mjtStage.mjSTAGE_VEL)

    def per_call(fn) -> float:
        def go():
            for _ in range(calls):
                fn(model, data)

        return best_of(go, 3) / calls

    empty = per_call(lambda m, d: None)
    saved = np.empty(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(model, data, saved, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    step = max(per_call(mujoco.mj_step) - empty, 1e-9)
    mujoco.mj_setState(model, data, saved, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    mujoco.mj_forward(model, data)
    skip = max(per_call(lambda m, d: mujoco.mj_forwardSkip(m, d, vel, 1)) - empty, 0.0)  # as the loop's truth
    extra = skip if sensors else 0.0
    return {
        "step_us": 1e6 * step,
        "skip_us": 1e6 * skip,
        "cap": every * step / (every * step + extra),
    }


def render_throughput(
    model: mujoco.MjModel, *, frames: int = 60, width: int = 640, height: int = 480, preset: str = "draft"
) -> dict:
    """Frames per second of off-screen rendering at a render ``preset``, the mp4 encode
    time per frame [s], and both together (``total_frames_per_s``: render + encode)."""
    import mediapy

    from smc_mj.outputs.render import ffmpeg_path, quality

    look = quality(preset)
    ffmpeg_path()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    was = look.apply(model)
    out = []
    cam = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, 0) if model.ncam else -1
    try:
        with mujoco.Renderer(model, height, width) as r:

            def go():
                out.clear()
                for _ in range(frames):
                    r.update_scene(data, camera=cam)
                    look.flags(r.scene)
                    out.append(r.render())

            t_render = best_of(go, 2)
    finally:
        look.restore(model, was)
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        t_encode = best_of(lambda: mediapy.write_video(f"{tmp}/b.mp4", out, fps=30, ffmpeg_args=list(look.encoder)), 2)
    return {
        "preset": preset,
        "frames_per_s": frames / t_render,
        "encode_s_per_frame": t_encode / frames,
        "total_frames_per_s": frames / (t_render + t_encode),
    }


def video_throughput(
    model: mujoco.MjModel, *, frames: int = 120, width: int = 640, height: int = 480, preset: str = "draft"
) -> float:
    """Frames per second of a video as ``--render`` makes it, end to end: the replay,
    the overlay (time, sigma, u) and ffmpeg encoding the frames as they come
    (:func:`smc_mj.outputs.render.render_run`, best of 2), ``frames`` frames at 30 per
    second of the model swinging about ``qpos0``."""
    import tempfile
    from types import SimpleNamespace

    from smc_mj.outputs import progress
    from smc_mj.outputs.render import render_run

    t = np.arange(frames) / 30.0
    qpos = np.tile(model.qpos0, (frames, 1)) + 0.2 * np.sin(2 * np.pi * t)[:, None]
    arrays = {"t": t, "qpos": qpos, "sigma": np.sin(t), "u": np.cos(t)[:, None]}
    quiet = progress.QUIET["on"]
    progress.QUIET["on"] = True  # no bar in the bench's table
    try:
        with tempfile.TemporaryDirectory() as tmp:
            video = Path(tmp) / "v.mp4"
            plant = SimpleNamespace(model=model)  # render_run reads the plant's model only
            size = {"width": width, "height": height}
            best = best_of(lambda: render_run(plant, arrays, video, fps=30, **size, label="bench", preset=preset), 2)
    finally:
        progress.QUIET["on"] = quiet
    return frames / best


def table(rows: list[dict], keys: list[str]) -> str:
    """A plain-text table of ``rows``."""
    widths = [max(len(k), *(len(_fmt(r.get(k))) for r in rows)) for k in keys]
    lines = ["  ".join(k.ljust(w) for k, w in zip(keys, widths, strict=True))]
    for r in rows:
        lines.append("  ".join(_fmt(r.get(k)).ljust(w) for k, w in zip(keys, widths, strict=True)))
    return "\n".join(lines)


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)


# ----------------------------------------------------------------- other simulators
# The same sampled closed loop (the ch. 2 plant (2.49) under the boundary-layer SMC
# with a first-order UDE, control held over each period) integrated by the tools a
# user might pick instead: scipy's solve_ivp and python-control's
# input_output_response, each restarted every control period with the input held.

CH2_LOOP = {"period": 1e-3, "duration": 2.0, "tau": 0.01}


def ch2_controller():
    from smc_mj.control.controllers.laws import boundary_layer_smc
    from smc_mj.control.estimators.ude import UDEParams
    from smc_mj.plants.analytic import Ch2Example

    nominal = Ch2Example(perturbed=False)
    c = boundary_layer_smc(
        [4.0, 1.0],
        nominal.A,
        nominal.b,
        k=5.0,
        rho=20.0,
        eps=0.02,
        period=CH2_LOOP["period"],
        ude=UDEParams(CH2_LOOP["tau"], 1),
        alpha=10.0,
    )
    c.reset(0.0, np.array([[1.0, 0.0]]))
    return c


def _ch2_rhs():
    from smc_mj.plants.analytic import Ch2Example

    p = Ch2Example()
    Ap, bp = p.matrices()
    return lambda t, x, u: Ap @ x + bp * u + p.b * np.sin(t)


def sampled_loop(tool: str, tol: float) -> np.ndarray:
    """States at every sample ``(N, 2)`` of the loop integrated by ``tool`` at ``tol``:
    ``"rk4"`` (fixed step ``tol`` [s], the reference), ``"solve_ivp"`` (RK45, rtol = tol)
    or ``"python-control"`` (``input_output_response``, rtol = tol)."""
    import scipy.integrate

    T, n = CH2_LOOP["period"], int(round(CH2_LOOP["duration"] / CH2_LOOP["period"]))
    ctl = ch2_controller()
    rhs = _ch2_rhs()
    x = np.array([1.0, 0.0])
    xs = np.empty((n, 2))
    if tool == "python-control":
        import control

        plant = control.nlsys(lambda t, x, u, params: rhs(t, x, u[0]), None, inputs=1, outputs=2, states=2, name="ch2")
    for k in range(n):
        t0 = k * T
        xs[k] = x
        u = float(ctl.update(t0, x[None])[0])
        if tool == "rk4":
            m = max(int(round(T / tol)), 1)
            h = T / m
            for j in range(m):
                t = t0 + j * h
                k1 = rhs(t, x, u)
                k2 = rhs(t + h / 2, x + h / 2 * k1, u)
                k3 = rhs(t + h / 2, x + h / 2 * k2, u)
                k4 = rhs(t + h, x + h * k3, u)
                x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        elif tool == "solve_ivp":
            sol = scipy.integrate.solve_ivp(rhs, (t0, t0 + T), x, args=(u,), rtol=tol, atol=tol * 1e-3)
            x = sol.y[:, -1]
        elif tool == "python-control":
            res = control.input_output_response(
                plant, [t0, t0 + T], U=[u, u], X0=x, solve_ivp_kwargs={"rtol": tol, "atol": tol * 1e-3}
            )
            x = np.asarray(res.states)[:, -1]
        else:
            raise ValueError(tool)
    return xs


def matched_accuracy(tool: str, reference: np.ndarray, *, target: float = 1e-3) -> dict:
    """The loosest tolerance of ``tool`` whose states stay within ``target`` of the
    reference at every sample (stricter than the final state alone, which the
    regulator drives to ~0 whatever the accuracy), and the wall time at it."""
    for tol in (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8):
        t0 = time.perf_counter()
        x = sampled_loop(tool, tol)
        wall = time.perf_counter() - t0
        err = float(np.max(np.abs(x - reference)))  # over all samples
        if err <= target:
            return {"tool": tool, "tolerance": tol, "final_error": err, "wall_s": wall}
    return {"tool": tool, "tolerance": None, "final_error": err, "wall_s": wall}
