"""Off-screen videos that replay a recorded run (the simulation is never perturbed).

The backend is chosen in :mod:`smc_mj.outputs.gl` (EGL, then OSMesa) before mujoco is
imported; ffmpeg is the binary shipped in the ``imageio-ffmpeg`` wheel, handed
to mediapy with ``mediapy.set_ffmpeg``. Overlays: time, sigma, u, and an arrow
for every injected force or torque. When GL or ffmpeg is missing,
:class:`RenderUnavailable` carries one line naming what was tried and the fix.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from smc_mj.atomic import temp_beside
from smc_mj.outputs.gl import BACKEND, NOTE


class RenderUnavailable(RuntimeError):
    """Rendering could not run here; the message is one line with the fix."""


@dataclass(frozen=True)
class RenderQuality:
    """What a frame costs on software GL: ``shadows`` (the shadow map pass, about 2/3 of a
    frame), the floor ``reflection``, ``samples`` of multisample anti-aliasing
    (``vis.quality.offsamples``; each doubles the fill cost here) and ``slices``, the
    tessellation of round geoms (``vis.quality.numslices``, with ``numstacks`` half of
    it; ``None``: the model's own, 28 and 16 in MuJoCo's default; the ECP 220's 16
    cylinders: 122 frames/s at 28 slices, 164 at 16) and ``encoder``, ffmpeg's
    arguments for the H.264 encoder (``-preset veryfast``: about half x264's default
    encoding time a frame, at a slightly lower PSNR)."""

    shadows: bool
    reflection: bool
    samples: int
    slices: int | None = None
    encoder: tuple[str, ...] = ()

    def apply(self, model: mujoco.MjModel) -> tuple[int, int, int]:
        """Set the model's off-screen samples and tessellation (before the renderer is
        made, which builds its meshes from them); return what they were, for
        :meth:`restore`."""
        q = model.vis.quality
        was = (int(q.offsamples), int(q.numslices), int(q.numstacks))
        q.offsamples = self.samples
        if self.slices is not None:
            q.numslices, q.numstacks = self.slices, max(self.slices // 2, 4)
        return was

    @staticmethod
    def restore(model: mujoco.MjModel, was: tuple[int, int, int]) -> None:
        """The model's settings as :meth:`apply` found them."""
        q = model.vis.quality
        q.offsamples, q.numslices, q.numstacks = was

    def flags(self, scene) -> None:
        """Switch the scene's shadow and reflection passes (after ``update_scene``)."""
        scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = int(self.shadows)
        scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = int(self.reflection)


# ``draft`` (the default: no shadows or reflection, fast encoding; about ten times the
# frame rate of ``report`` in `smc-mj bench`'s render rows) and ``report`` (shadows, the
# floor reflection, 4x anti-aliasing, the model's own tessellation and x264's default).
QUALITY = {
    "draft": RenderQuality(shadows=False, reflection=False, samples=0, slices=16, encoder=("-preset", "veryfast")),
    "report": RenderQuality(shadows=True, reflection=True, samples=4),
}


def quality(name: str) -> RenderQuality:
    """A render preset by name; unknown names list the valid ones."""
    if name not in QUALITY:
        from smc_mj.errors import ConfigError

        raise ConfigError(f"--render-quality: unknown {name!r}; valid: {', '.join(QUALITY)}")
    return QUALITY[name]


def ffmpeg_path() -> str:
    """The imageio-ffmpeg binary, set as mediapy's ffmpeg."""
    try:
        import imageio_ffmpeg
        import mediapy

        exe = imageio_ffmpeg.get_ffmpeg_exe()
        mediapy.set_ffmpeg(exe)
        return exe
    except Exception as err:  # noqa: BLE001 - any failure means: no ffmpeg
        raise RenderUnavailable(
            f"no ffmpeg: imageio-ffmpeg's binary could not be used ({err}); fix: pip install imageio-ffmpeg"
        ) from None


@functools.lru_cache(maxsize=8)
def _font(height: int):
    """The overlay font, scaled with the frame (a 480-pixel frame: 17 px); loaded once
    per size (FreeType loading costs more than drawing a frame's text)."""
    from PIL import ImageFont

    return ImageFont.load_default(size=max(11, round(height / 28)))


class _Shifted:
    """An ``ImageDraw`` on a region of the frame that takes the frame's coordinates
    (shifted by ``(dx, dy)`` into the region's image)."""

    def __init__(self, draw, dx: int, dy: int):
        self._draw, self._dx, self._dy = draw, dx, dy

    def _xy(self, xy) -> list[float]:
        return [c + (self._dx if i % 2 == 0 else self._dy) for i, c in enumerate(xy)]

    def rectangle(self, xy, **kw) -> None:
        self._draw.rectangle(self._xy(xy), **kw)

    def line(self, xy, **kw) -> None:
        self._draw.line(self._xy(xy), **kw)

    def text(self, xy, text: str, **kw) -> None:
        self._draw.text(tuple(self._xy(xy)), text, **kw)


def _painted(frame: np.ndarray, box, paint, *, margin: int = 4, inplace: bool = False) -> np.ndarray:
    """A copy of ``frame`` (``frame`` itself with ``inplace``) with ``paint(draw)`` drawn,
    in the frame's coordinates, on the region ``box`` ``(x0, y0, x1, y1)`` [px] widened by
    ``margin`` alone (PIL draws on a copy of that region, which is put back): the same
    pixels as drawing on the whole frame through PIL, without converting the whole frame
    to an image and back."""
    from PIL import Image, ImageDraw

    h, w = frame.shape[:2]
    x0, y0 = max(int(np.floor(box[0])) - margin, 0), max(int(np.floor(box[1])) - margin, 0)
    x1, y1 = min(int(np.ceil(box[2])) + margin + 1, w), min(int(np.ceil(box[3])) + margin + 1, h)
    if x1 <= x0 or y1 <= y0:
        return frame
    img = Image.fromarray(np.ascontiguousarray(frame[y0:y1, x0:x1]))
    paint(_Shifted(ImageDraw.Draw(img), -x0, -y0))
    out = frame if inplace else frame.copy()
    out[y0:y1, x0:x1] = np.asarray(img)
    return out


def _overlay(frame: np.ndarray, lines: list[str]) -> np.ndarray:
    """Text lines in a dark box at the top left, sized with the frame."""
    font = _font(frame.shape[0])
    pad, step = font.size // 3, round(font.size * 1.25)
    width = max(font.getlength(line) for line in lines)
    box = [4, 4, 4 + 2 * pad + width, 4 + 2 * pad + step * len(lines)]

    def paint(draw):
        draw.rectangle(box, fill=(0, 0, 0))
        for i, line in enumerate(lines):
            draw.text((4 + pad, 4 + pad + step * i), line, fill=(255, 255, 255), font=font)

    return _painted(frame, box, paint)


def _labels(frame: np.ndarray, model, data, camera, labels) -> np.ndarray:
    """Names written beside bodies: ``labels`` is ``[(text, body_id, offset (3,))]``, each
    drawn at the image point of the body's position plus ``offset`` [m, world] as seen by
    ``camera`` (a pinhole projection with the camera's ``fovy``)."""
    if not labels or camera in (None, -1):
        return frame
    cid = camera if isinstance(camera, int) else mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    h, w = frame.shape[:2]
    f = 0.5 * h / np.tan(np.radians(model.cam_fovy[cid]) / 2)
    R, pos = data.cam_xmat[cid].reshape(3, 3), data.cam_xpos[cid]
    font = _font(h)
    frame = frame.copy()  # the caller's frame is left as it was; the labels go on this one
    for text, bid, offset in labels:
        x, y, z = R.T @ (data.xpos[bid] + np.asarray(offset, dtype=float) - pos)
        if z >= 0:  # behind the camera
            continue
        u, v = w / 2 + f * x / -z, h / 2 - f * y / -z
        tw = font.getlength(text)
        box = [u - tw / 2 - 3, v - font.size / 2 - 2, u + tw / 2 + 3, v + font.size / 2 + 3]

        def paint(draw, box=box, at=(u - tw / 2, v - font.size / 2), text=text):
            draw.rectangle(box, fill=(255, 255, 255))
            draw.text(at, text, fill=(0, 0, 0), font=font)

        _painted(frame, box, paint, inplace=True)
    return frame


def _gauge(frame: np.ndarray, label: str, value: float, lo: float, hi: float, target: float | None) -> np.ndarray:
    """A horizontal bar gauge (bottom left) showing ``value`` on ``[lo, hi]``, sized with
    the frame."""
    font = _font(frame.shape[0])
    s = frame.shape[0] / 480
    x0, w, h = round(10 * s), round(240 * s), round(16 * s)
    y0 = frame.shape[0] - h - round(24 * s)
    frac = lambda v: float(np.clip((v - lo) / (hi - lo), 0.0, 1.0))  # noqa: E731
    text = f"{label} = {value:.3f}  [{lo:g}, {hi:g}]"

    def paint(draw):
        draw.rectangle([x0 - 2, y0 - font.size - 4, x0 + w + 2, y0 + h + 2], fill=(0, 0, 0))
        draw.rectangle([x0, y0, x0 + int(w * frac(value)), y0 + h], fill=(230, 160, 30))
        if target is not None:
            xt = x0 + int(w * frac(target))
            draw.line([xt, y0 - 3, xt, y0 + h + 3], fill=(80, 220, 80), width=max(2, round(2 * s)))
        draw.text((x0, y0 - font.size - 2), text, fill=(255, 255, 255), font=font)

    box = [x0 - 2, y0 - font.size - 4, max(x0 + w + 2, x0 + font.getlength(text)), y0 + h + 3]
    return _painted(frame, box, paint)


def _add_marker(scene, pos, rgba, size: float) -> None:
    if scene.ngeom >= scene.maxgeom:
        return
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(
        g,
        mujoco.mjtGeom.mjGEOM_SPHERE,
        np.array([size, size, size]),
        np.asarray(pos, float),
        np.eye(3).reshape(-1),
        np.asarray(rgba, np.float32),
    )
    scene.ngeom += 1


def _add_arrow(scene, start, vec, rgba, scale: float) -> None:
    n = float(np.linalg.norm(vec))
    if n < 1e-12 or scene.ngeom >= scene.maxgeom:
        return
    end = np.asarray(start) + scale * np.asarray(vec)
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(
        g, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.zeros(9), np.asarray(rgba, dtype=np.float32)
    )
    mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_ARROW, 0.01, np.asarray(start, float), end)
    scene.ngeom += 1


def render_run(
    plant,
    arrays: dict,
    path: Path,
    *,
    camera: str | None = None,
    fps: int = 30,
    width: int = 640,
    height: int = 480,
    forces=(),
    arrow_length: float = 0.3,
    gauge=None,
    trail_body: int | None = None,
    trail_every: float = 0.1,
    labels=(),
    units: dict | None = None,
    label: str = "render",
    preset: str = "draft",
) -> dict:
    """Replay ``arrays["qpos"]`` into ``path`` (mp4), at the render ``preset``
    (:data:`QUALITY`: ``"draft"`` or ``"report"``).

    The overlay (time, sigma, u) carries ``units`` (``{"sigma": ..., "u": ...}``) and is
    sized with the frame; ``labels`` names parts of the plant in the picture
    (``[(text, body_id, offset)]``, see :func:`_labels`).

    ``gauge`` is ``(label, series (N,), lo, hi, target)`` drawn as a bar (the ABS slip);
    ``trail_body`` a body whose path so far is drawn as dots every ``trail_every`` s
    (the vehicle seen from above).

    ``label`` names the progress bar.

    ``forces`` lists ``(label, body_id, point_body, direction, in_body_frame)`` of injected
    forces (a wrench: world direction; a joint force or torque: the joint axis in the body
    frame) whose value ``arrays["dist_<label>"]`` is drawn as an arrow. Returns frame count
    and size. Each arrow is ``arrow_length`` [m] at its run's peak value.
    """
    exe = ffmpeg_path()

    look = quality(preset)
    model = plant.model
    data = mujoco.MjData(model)
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    fix = "fix: install Mesa EGL (apt-get install libegl1) or OSMesa (libosmesa6)"
    from smc_mj.outputs.gl import BLOCKED, LATE

    if BLOCKED:
        raise RenderUnavailable(f"no OpenGL: {BLOCKED}")
    if LATE:
        raise RenderUnavailable(f"no OpenGL: {NOTE}")
    if BACKEND == "disable" or not hasattr(mujoco, "Renderer"):
        raise RenderUnavailable(f"no OpenGL ({NOTE or 'MUJOCO_GL=' + BACKEND}); {fix}")
    was = look.apply(model)
    try:
        renderer = mujoco.Renderer(model, height, width)
    except Exception as err:  # noqa: BLE001 - GL context creation failed
        look.restore(model, was)
        raise RenderUnavailable(
            f"no OpenGL: MUJOCO_GL={BACKEND} could not create a context ({' '.join(str(err).split())}); {fix}"
        ) from None
    t = arrays["t"]
    span = t[-1] - t[0] + (t[1] - t[0] if len(t) > 1 else 0.0)  # the run's length [s]
    n_frames = max(int(round(span * fps)), 1)
    idx = np.searchsorted(t, t[0] + np.arange(n_frames) / fps).clip(0, len(t) - 1)
    cam = (
        camera
        if camera is not None
        else (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, 0) if model.ncam else -1)
    )
    trail = []
    if trail_body is not None:  # the body's positions along the run, one per trail_every
        tdata = mujoco.MjData(model)
        for k in np.searchsorted(t, np.arange(t[0], t[-1], trail_every)).clip(0, len(t) - 1):
            tdata.qpos[:] = arrays["qpos"][k]
            mujoco.mj_kinematics(model, tdata)
            trail.append((t[k], tdata.xpos[trail_body].copy()))
    from smc_mj.outputs import progress

    peaks = {name: float(np.max(np.abs(arrays.get(f"dist_{name}", 0.0)))) or 1.0 for name, *_ in forces}
    su, uu = (units or {}).get("sigma", ""), (units or {}).get("u", "")

    def frames():
        """The rendered frames one by one, labels drawn, with their overlay's lines and
        sample (``finish`` completes each on the writer's thread; ffmpeg, a process of
        its own, encodes each while the next is rendered, instead of after the last)."""
        for k in progress.over(idx, label):
            data.qpos[:] = arrays["qpos"][k]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=cam)
            look.flags(renderer.scene)
            for tk, pos in trail:
                if tk <= t[k]:
                    _add_marker(renderer.scene, pos, (1.0, 0.9, 0.1, 1.0), 0.25)
            for name, bid, point, direction, in_body in forces:
                mag = float(np.asarray(arrays.get(f"dist_{name}", np.zeros(len(t))))[k]) / peaks[name]
                R = data.xmat[bid].reshape(3, 3)
                start = data.xpos[bid] + R @ np.asarray(point)
                vec = (R @ np.asarray(direction)) if in_body else np.asarray(direction)
                _add_arrow(renderer.scene, start, mag * vec, (0.9, 0.1, 0.1, 1), arrow_length)
            frame = _labels(renderer.render(), model, data, cam, labels)
            lines = [
                f"t = {t[k]:6.3f} s",
                f"sigma = {arrays['sigma'][k]: .4g}{' ' + su if su not in ('', '1') else ''}",
                f"u = {np.asarray(arrays['u'])[k, 0]: .4g}{' ' + uu if uu not in ('', '1') else ''}",
            ]
            yield frame, lines, k

    def finish(item):
        """The overlay and the gauge on a rendered frame (on the writer's thread)."""
        frame, lines, k = item
        frame = _overlay(frame, lines)
        if gauge is not None:
            glabel, series, lo, hi, target = gauge
            frame = _gauge(frame, glabel, float(series[k]), lo, hi, target)
        return frame

    path = Path(path)
    os.environ.setdefault("IMAGEIO_FFMPEG_EXE", exe)
    # streamed into a file beside the target, which replaces it once complete: a failure
    # midway leaves no half video
    fd, part = temp_beside(path, suffix=path.suffix)
    os.close(fd)
    try:
        _stream_video(part, frames(), finish, fps=fps, ffmpeg_args=list(look.encoder))
        os.replace(part, path)
    finally:
        renderer.close()
        look.restore(model, was)  # the plant's model as it was
        Path(part).unlink(missing_ok=True)
    return {"frames": len(idx), "width": width, "height": height, "fps": fps, "quality": preset}


def _stream_video(path, frames, finish, *, fps: int, ffmpeg_args: list[str]) -> None:
    """``mediapy.write_video`` of ``finish(item)`` for each of ``frames`` on a thread of its
    own: the overlay is drawn and the pipe to ffmpeg written while the caller's thread
    renders the next frame (its GL context is that thread's; measured on the ECP 220 at
    640x480, interleaved: 88-104 -> 114-127 frames/s end to end). An error on either side
    is raised here once the writer has stopped (a producer's first, the writer's after)."""
    import queue
    import threading

    import mediapy

    q: queue.Queue = queue.Queue(maxsize=4)
    done = object()
    failed: list[BaseException] = []
    ended = threading.Event()  # the writer has taken the last frame

    def taken():
        while (f := q.get()) is not done:
            yield finish(f)
        ended.set()

    def write():
        try:
            mediapy.write_video(path, taken(), fps=fps, ffmpeg_args=ffmpeg_args)
        except BaseException as err:  # noqa: BLE001 - raised in the caller's thread
            failed.append(err)
            while not ended.is_set() and q.get() is not done:  # the producer never blocks
                pass

    th = threading.Thread(target=write, daemon=True)
    th.start()
    frames = iter(frames)
    try:
        while not failed:  # checked before the next frame is made: none made for nothing
            f = next(frames, done)
            if f is done:
                break
            q.put(f)
    finally:
        q.put(done)
        th.join()
    if failed:
        raise failed[0]


def read_video_info(path: Path) -> dict:
    """Decode an mp4 with imageio-ffmpeg's reader: frame count and size."""
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    n = sum(1 for _ in reader)
    w, h = meta["size"]
    return {"frames": n, "width": w, "height": h, "fps": meta.get("fps")}


def force_arrows(plant, channels) -> list[tuple]:
    """Arrow specifications for :func:`render_run` from disturbance channels."""
    out = []
    for ch in channels:
        if hasattr(ch, "body"):
            out.append((ch.label, plant.body_id(ch.body), ch.point, ch.force, False))
        elif hasattr(ch, "joint"):
            j = plant.joint_id(ch.joint)
            out.append(
                (
                    ch.label,
                    int(plant.model.jnt_bodyid[j]),
                    plant.model.jnt_pos[j].copy(),
                    plant.model.jnt_axis[j].copy(),
                    True,
                )
            )
    return out
