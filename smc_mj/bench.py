"""Pieces of ``smc-mj bench``: timings measured within one run on one machine.

Every figure is a ratio of two timings taken in the same process, so machine
load and speed cancel to first order; nothing here is a timed unit test.
"""

from __future__ import annotations

import time

import mujoco
import mujoco.rollout
import numpy as np

TARGETS = {"every_10": 0.8, "every_1": 0.5}


def best_of(fn, repeat: int = 3) -> float:
    """The fastest of ``repeat`` wall-clock timings of ``fn()`` [s]."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def bare_stepping_time(model: mujoco.MjModel, nstep: int, *, repeat: int = 3) -> float:
    """Wall time [s] of ``nstep`` physics steps with no Python in the loop
    (``mujoco.rollout`` from ``qpos0``, zero control)."""
    data = mujoco.MjData(model)
    state = np.zeros(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(model, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    control = np.zeros((1, nstep, model.nu))
    return best_of(lambda: mujoco.rollout.rollout(model, data, state[None], control), repeat)


def render_throughput(model: mujoco.MjModel, *, frames: int = 60, width: int = 640,
                      height: int = 480) -> dict:
    """Frames per second of off-screen rendering, and mp4 encode time [s]."""
    import mediapy

    from smc_mj.render import ffmpeg_path

    ffmpeg_path()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    out = []
    with mujoco.Renderer(model, height, width) as r:
        def go():
            out.clear()
            for _ in range(frames):
                r.update_scene(data)
                out.append(r.render())
        t_render = best_of(go, 2)
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        t_encode = best_of(lambda: mediapy.write_video(f"{tmp}/b.mp4", out, fps=30), 2)
    return {"frames_per_s": frames / t_render, "encode_s_per_frame": t_encode / frames}


def table(rows: list[dict], keys: list[str]) -> str:
    """A plain-text table of ``rows``."""
    widths = [max(len(k), *(len(_fmt(r.get(k))) for r in rows)) for k in keys]
    lines = ["  ".join(k.ljust(w) for k, w in zip(keys, widths))]
    for r in rows:
        lines.append("  ".join(_fmt(r.get(k)).ljust(w) for k, w in zip(keys, widths)))
    return "\n".join(lines)


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)
