"""Off-screen videos that replay a recorded run (the simulation is never perturbed).

The backend is chosen in :mod:`smc_mj.gl` (EGL, then OSMesa) before mujoco is
imported; ffmpeg is the binary shipped in the ``imageio-ffmpeg`` wheel, handed
to mediapy with ``mediapy.set_ffmpeg``. Overlays: time, sigma, u, and an arrow
for every injected force or torque. When GL or ffmpeg is missing,
:class:`RenderUnavailable` carries one line naming what was tried and the fix.
"""

from __future__ import annotations

import os
from pathlib import Path

import mujoco
import numpy as np

from smc_mj.gl import BACKEND


class RenderUnavailable(RuntimeError):
    """Rendering could not run here; the message is one line with the fix."""


def ffmpeg_path() -> str:
    """The imageio-ffmpeg binary, set as mediapy's ffmpeg."""
    try:
        import imageio_ffmpeg
        import mediapy

        exe = imageio_ffmpeg.get_ffmpeg_exe()
        mediapy.set_ffmpeg(exe)
        return exe
    except Exception as err:  # noqa: BLE001 - any failure means: no ffmpeg
        raise RenderUnavailable(f"no ffmpeg: imageio-ffmpeg's binary could not be used ({err}); "
                                "fix: pip install imageio-ffmpeg") from None


def _overlay(frame: np.ndarray, lines: list[str]) -> np.ndarray:
    from PIL import Image, ImageDraw

    img = Image.fromarray(frame)
    draw = ImageDraw.Draw(img)
    h = 14
    draw.rectangle([4, 4, 250, 8 + h * len(lines)], fill=(0, 0, 0))
    for i, line in enumerate(lines):
        draw.text((8, 6 + h * i), line, fill=(255, 255, 255))
    return np.asarray(img)


def _add_arrow(scene, start, vec, rgba, scale: float) -> None:
    n = float(np.linalg.norm(vec))
    if n < 1e-12 or scene.ngeom >= scene.maxgeom:
        return
    end = np.asarray(start) + scale * np.asarray(vec)
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.zeros(9),
                        np.asarray(rgba, dtype=np.float32))
    mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_ARROW, 0.01, np.asarray(start, float), end)
    scene.ngeom += 1


def render_run(plant, arrays: dict, path: Path, *, camera: str | None = None, fps: int = 30,
               width: int = 640, height: int = 480, forces=(), force_scale: float = 0.2) -> dict:
    """Replay ``arrays["qpos"]`` into ``path`` (mp4).

    ``forces`` lists ``(label, body_id, point_body, direction)`` of injected wrenches whose
    magnitude ``arrays["dist_<label>"]`` is drawn as an arrow. Returns frame count and size.
    """
    exe = ffmpeg_path()
    import mediapy

    model = plant.model
    data = mujoco.MjData(model)
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    try:
        renderer = mujoco.Renderer(model, height, width)
    except Exception as err:  # noqa: BLE001 - GL context creation failed
        raise RenderUnavailable(
            f"no OpenGL: MUJOCO_GL={BACKEND} could not create a context ({' '.join(str(err).split())}); "
            "fix: install Mesa EGL (libegl1) or OSMesa (libosmesa6) or set MUJOCO_GL") from None
    t = arrays["t"]
    span = t[-1] - t[0] + (t[1] - t[0] if len(t) > 1 else 0.0)  # the run's length [s]
    n_frames = max(int(round(span * fps)), 1)
    idx = np.searchsorted(t, t[0] + np.arange(n_frames) / fps).clip(0, len(t) - 1)
    cam = camera if camera is not None else (
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, 0) if model.ncam else -1)
    frames = []
    try:
        for k in idx:
            data.qpos[:] = arrays["qpos"][k]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=cam)
            for label, bid, point, direction in forces:
                mag = float(arrays.get(f"dist_{label}", np.zeros(len(t)))[k])
                start = data.xpos[bid] + data.xmat[bid].reshape(3, 3) @ np.asarray(point)
                _add_arrow(renderer.scene, start, mag * np.asarray(direction), (0.9, 0.1, 0.1, 1),
                           force_scale)
            frame = renderer.render()
            lines = [f"t = {t[k]:6.3f} s", f"sigma = {arrays['sigma'][k]: .4g}",
                     f"u = {np.asarray(arrays['u'])[k, 0]: .4g}"]
            frames.append(_overlay(frame, lines))
    finally:
        renderer.close()
    path = Path(path)
    os.environ.setdefault("IMAGEIO_FFMPEG_EXE", exe)
    mediapy.write_video(str(path), frames, fps=fps)
    return {"frames": len(frames), "width": width, "height": height, "fps": fps}


def read_video_info(path: Path) -> dict:
    """Decode an mp4 with imageio-ffmpeg's reader: frame count and size."""
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    n = sum(1 for _ in reader)
    w, h = meta["size"]
    return {"frames": n, "width": w, "height": h, "fps": meta.get("fps")}
