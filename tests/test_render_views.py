"""What the videos show: the ECP 220 drawn as a test-bed (base, shafts, pulleys, belts,
named assemblies) without touching its physics, and an overlay that scales with the
frame and carries units."""

import numpy as np
import pytest

from smc_mj.plants.models import ECP220

BELTS = ("drive_belt_upper", "drive_belt_lower", "load_belt_upper", "load_belt_lower")


def test_the_ecp220_belts_pulleys_and_base_are_visual_only():
    plant = ECP220(control_period=0.01)
    m = plant.model
    for name in (
        *BELTS,
        "base",
        "drive_pinion",
        "sr_pulley_72",
        "sr_pulley_18",
        "load_pulley_72",
        "drive_shaft",
        "drive_motor_housing",
    ):
        g = plant.geom_id(name)
        assert m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0, name
    # the reflected inertia is still the thesis' J_r = 4.633e-4 kg m^2 (Table 6.1): the
    # visual geoms add no mass
    J = m.body_inertia[[plant.body_id(b) for b in ("drive_disk", "sr_pulley", "load_disk")], 2]
    loads = sum(m.body_mass[plant.body_id(f"weight_{i}")] * 0.1**2 + 0.00015625 for i in range(1, 5))
    Jr = J[0] + J[1] / 6**2 + (J[2] + loads) / 24**2
    assert Jr == pytest.approx(4.633e-4, rel=2e-3)


def test_the_belts_join_the_pulleys_at_their_rims():
    """Each strand runs from one pulley's rim to the next (ratio 6:1 drive -> SR, 4:1 SR ->
    load, as the equality constraints), at the pulleys' height."""
    plant = ECP220(control_period=0.01)
    m, d = plant.model, plant.data
    import mujoco

    mujoco.mj_forward(m, d)

    def rim(geom):
        g = plant.geom_id(geom)
        return d.geom_xpos[g], m.geom_size[g, 0]

    for belt, a, b in (("drive_belt", "drive_pinion", "sr_pulley_72"), ("load_belt", "sr_pulley_18", "load_pulley_72")):
        (pa, ra), (pb, rb) = rim(a), rim(b)
        for side, sign in (("upper", 1), ("lower", -1)):
            g = plant.geom_id(f"{belt}_{side}")
            half = m.geom_size[g, 1]
            axis = d.geom_xmat[g].reshape(3, 3)[:, 2]
            ends = d.geom_xpos[g] + np.outer([-1, 1], axis * half)
            ends = ends[np.argsort(ends[:, 0])]
            assert ends[0] == pytest.approx(pa + [0, sign * ra, 0], abs=1e-9)
            assert ends[1] == pytest.approx(pb + [0, sign * rb, 0], abs=1e-9)
        assert rb / ra == pytest.approx(6.0 if belt == "drive_belt" else 4.0)


def test_labels_name_the_assemblies_where_they_are_seen():
    import mujoco

    from smc_mj.outputs.render import _labels

    plant = ECP220(control_period=0.01)
    opts = plant.render_options({})
    assert [t for t, _, _ in opts["labels"]] == ["drive (motor)", "SR (belts 6:1, 4:1)", "load"]
    m, d = plant.model, plant.data
    mujoco.mj_forward(m, d)
    blank = np.zeros((480, 640, 3), np.uint8)
    drawn = _labels(blank, m, d, opts["camera"], opts["labels"])
    ys, xs = np.nonzero(drawn.any(axis=2))
    assert xs.min() > 0 and xs.max() < 639 and ys.min() > 0 and ys.max() < 479  # all in frame
    assert xs.size > 3 * 500  # three boxes of text drawn
    # each label's box sits on the projection of its body (+ offset): the drive's left of the load's
    one = _labels(blank, m, d, opts["camera"], opts["labels"][:1])
    load = _labels(blank, m, d, opts["camera"], opts["labels"][2:])
    assert np.nonzero(one.any(axis=2))[1].mean() < np.nonzero(load.any(axis=2))[1].mean() - 150


def test_the_overlay_scales_with_the_frame():
    from smc_mj.outputs.render import _font, _overlay

    assert _font(480).size == 17 and _font(960).size == 34 and _font(120).size == 11
    small = _overlay(np.zeros((480, 640, 3), np.uint8), ["u =  1.5 V"])
    big = _overlay(np.zeros((960, 1280, 3), np.uint8), ["u =  1.5 V"])
    ink = lambda f: int((f > 128).any(axis=2).sum())  # noqa: E731 - white text pixels
    assert 3.0 < ink(big) / ink(small) < 5.0  # text area ~ scale^2 = 4


def _still(plant, n: int, dt: float) -> dict:
    """A recorded run's arrays for ``render_run``: ``n`` samples ``dt`` [s] apart, the plant at rest."""
    return {
        "t": np.arange(n) * dt,
        "qpos": np.tile(plant.data.qpos, (n, 1)),
        "sigma": np.zeros(n),
        "u": np.zeros((n, 1)),
    }


def test_render_presets_draft_is_the_default_and_report_adds_shadows(tmp_path):
    """``--render-quality``: draft (no shadows, reflection or anti-aliasing) by default,
    report with all three; the plant's model is left as it was."""
    from smc_mj.errors import ConfigError
    from smc_mj.outputs.render import QUALITY, quality, read_video_info, render_run
    from smc_mj.plants.models import CartPole

    assert QUALITY["draft"].samples == 0 and not QUALITY["draft"].shadows
    assert QUALITY["report"].shadows and QUALITY["report"].reflection
    with pytest.raises(ConfigError, match="--render-quality: unknown 'best'; valid: draft, report"):
        quality("best")
    plant = CartPole(control_period=0.01)
    before = int(plant.model.vis.quality.offsamples)
    arrays = _still(plant, 10, 0.01)
    frames = {}
    for preset in ("draft", "report"):
        path = tmp_path / f"{preset}.mp4"
        info = render_run(plant, arrays, path, preset=preset, units={"u": "N"})
        assert info["quality"] == preset and read_video_info(path)["frames"] == info["frames"] == 3
        import imageio_ffmpeg

        reader = imageio_ffmpeg.read_frames(str(path))
        w, h = next(reader)["size"]
        frames[preset] = np.frombuffer(next(reader), np.uint8).reshape(h, w, 3).astype(float)
    assert plant.model.vis.quality.offsamples == before
    changed = (np.abs(frames["draft"] - frames["report"]).max(axis=2) > 20).mean()
    assert changed > 0.01, changed  # shadows and reflection move over 1 % of the pixels


def test_a_video_is_encoded_as_it_is_rendered_and_a_failure_leaves_none(tmp_path):
    """The frames stream into ffmpeg (a file beside the target, renamed once complete):
    a render that fails midway leaves neither the video nor its part, and the model's
    off-screen samples and tessellation are as they were (draft tessellates at 16
    slices while it renders)."""
    from smc_mj.outputs.render import QUALITY, read_video_info, render_run
    from smc_mj.plants.models import CartPole

    assert QUALITY["draft"].slices == 16 and QUALITY["report"].slices is None
    plant = CartPole(control_period=0.01)
    q = plant.model.vis.quality
    before = (int(q.offsamples), int(q.numslices), int(q.numstacks))
    n = 40
    arrays = _still(plant, n, 0.05)
    broken = {**arrays, "u": np.zeros((n // 2, 1))}  # runs out halfway through the frames
    path = tmp_path / "v.mp4"
    with pytest.raises(IndexError):
        render_run(plant, broken, path)
    assert list(tmp_path.iterdir()) == []  # no video, no part file
    assert (int(q.offsamples), int(q.numslices), int(q.numstacks)) == before
    info = render_run(plant, arrays, path)
    assert read_video_info(path)["frames"] == info["frames"] == 60  # 2 s at 30 frames/s
    assert [p.name for p in tmp_path.iterdir()] == ["v.mp4"]
    assert (int(q.offsamples), int(q.numslices), int(q.numstacks)) == before


def test_an_overlay_that_fails_on_the_writers_thread_is_raised_and_leaves_no_video(tmp_path):
    """The overlay and the gauge are drawn on the writer's thread: an error there reaches
    the caller as it is, and no video or part file is left."""
    from smc_mj.outputs.render import render_run
    from smc_mj.plants.models import CartPole

    plant = CartPole(control_period=0.01)
    n = 40
    arrays = _still(plant, n, 0.05)
    short = ("slip", np.zeros(n // 2), 0.0, 1.0, 0.2)  # the gauge's series runs out halfway
    with pytest.raises(IndexError):
        render_run(plant, arrays, tmp_path / "v.mp4", gauge=short)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("taken", [1, None], ids=["fails-at-the-first-frame", "fails-after-the-last"])
def test_the_writer_failing_early_or_late_never_blocks_the_renderer(taken, monkeypatch):
    """ffmpeg failing at the first frame (the renderer still has frames to hand over) or
    after the last (a non-zero exit on close) is raised in the caller's thread, and
    neither side waits for the other forever; every frame the renderer made was taken."""
    import itertools
    import threading

    import mediapy

    from smc_mj.outputs.render import _stream_video

    made = []

    def frames():
        for k in range(50):  # more than the queue holds
            made.append(k)
            yield k

    def ffmpeg(path, items, **kw):
        list(itertools.islice(items, taken))  # None: all of them
        raise RuntimeError("ffmpeg exited with 1")

    monkeypatch.setattr(mediapy, "write_video", ffmpeg)
    raised = []

    def call():
        try:
            _stream_video("v.mp4", frames(), lambda k: k, fps=30, ffmpeg_args=[])
        except RuntimeError as err:
            raised.append(err)

    th = threading.Thread(target=call, daemon=True)
    th.start()
    th.join(timeout=20)
    assert not th.is_alive(), "blocked"
    assert [str(e) for e in raised] == ["ffmpeg exited with 1"]
    # the producer stops once it sees the failure: the frame taken, the queue's 4, the one it held
    assert len(made) <= (50 if taken is None else 1 + 4 + 1)


@pytest.mark.parametrize("corner", [(4.0, 4.0), (300.3, 200.7), (600.5, 460.2), (-3.0, -2.5)])
def test_painting_a_region_gives_the_pixels_of_painting_the_whole_frame(corner):
    """``_painted`` draws through PIL on the box's region alone: the pixels are those of
    the same drawing on the whole frame (fractional positions, text, a box reaching past
    the frame's edge), and the caller's frame is left as it was."""
    from PIL import Image, ImageDraw

    from smc_mj.outputs.render import _font, _painted

    rng = np.random.default_rng(7)
    frame = rng.integers(0, 255, (480, 640, 3), dtype=np.uint8)
    before = frame.copy()
    font = _font(480)
    x, y = corner
    text = "sigma = -0.0765 rad/s"
    box = [x, y, x + font.getlength(text) + 8, y + font.size + 8]

    def paint(draw):  # in the frame's coordinates, on the region or on the whole frame
        draw.rectangle(box, fill=(0, 0, 0))
        draw.line([x + 2, y + 2, x + 2, box[3] - 2], fill=(80, 220, 80), width=2)
        draw.text((x + 4, y + 4), text, fill=(255, 255, 255), font=font)

    whole = Image.fromarray(frame)
    paint(ImageDraw.Draw(whole))
    got = _painted(frame, box, paint)
    assert np.array_equal(got, np.asarray(whole))
    assert not np.array_equal(got, frame) and np.array_equal(frame, before)
