"""The bench's limit frames inside the real loop: each beside a loop frame, timed alone, files all written."""

import numpy as np

from shakehead.api import load_scene
from shakehead.bench import interleave
from shakehead.job import loop
from shakehead.job.plan import plan as make_plan
from shakehead.output import frames as frames_io
from shakehead.output.video import count_frames
from shakehead.render.pipeline import FramePipeline
from shakehead.render.renderer import Renderer


class _RecordingMitsuba:
    """The still renderer's Mitsuba module, keeping every picture it renders."""

    def __init__(self, mi):
        self._mi, self.pictures = mi, []

    def __getattr__(self, name):
        return getattr(self._mi, name)

    def render(self, *args, **kwargs):
        img = self._mi.render(*args, **kwargs)
        self.pictures.append(np.array(img, dtype=np.float32))
        return img


def test_interleaved_limit_pairs_every_loop_frame_and_leaves_the_loop_unchanged(tiny_scene, tmp_path):
    scene = load_scene(tiny_scene(fpk=2))  # 8 frames
    p = make_plan(scene, tmp_path / "o")
    still = Renderer(p)
    poses = []
    set_pose = still.set_pose
    still.set_pose = lambda m: (poses.append(np.array(m)), set_pose(m))[1]
    still.mi = recorder = _RecordingMitsuba(still.mi)
    walls, limit, waited, rep = interleave.run(p, still)
    assert len(walls) == len(limit) == len(waited) == len(p.track) == 8
    assert min(limit) > 0 and min(walls) > 0 and min(waited) >= 0
    # one limit frame per loop frame, in the loop's order, at that frame's pose
    order = [f["index"] for f in rep["frames"]]
    assert sorted(order) == list(range(8)) and len(poses) == len(recorder.pictures) == 8
    for i, m in zip(order, poses, strict=True):
        np.testing.assert_array_equal(m, p.track.matrix[i])
    # the loop's frame time is its wall time less the limit beside it, never less than nothing
    assert all(0 < w <= r["wall_seconds"] for w, r in zip(walls[:-1], rep["frames"][:-1], strict=True))
    assert rep["kernels_compiled_after_first_frame"] == 0  # the limit's kernels are not counted as the loop's
    assert count_frames(p.video_path)[0] == 8
    # the frames are the loop's own: the same as a plain run of the same plan; and the limit frame is the
    # same render (pose, seed, spp) as the loop's, bit for bit
    plain = make_plan(scene, tmp_path / "plain")
    loop.run(plain, progress=False, log=lambda s: None, review=False)
    for k, i in enumerate(order):
        a, _ = frames_io.read_channels(p.stem(i).with_suffix(".exr"))
        b, _ = frames_io.read_channels(plain.stem(i).with_suffix(".exr"))
        assert all(np.array_equal(a[c], b[c]) for c in "RGB")
        np.testing.assert_array_equal(recorder.pictures[k][..., :3], np.stack([a[c] for c in "RGB"], axis=2))


def test_recorded_writers_restores_the_loops_writer():
    base = loop.FrameWriter
    with interleave.recorded_writers() as made:
        assert loop.FrameWriter is not base and made == []
    assert loop.FrameWriter is base


def test_writer_drain_returns_once_every_queued_frame_is_on_disk(tiny_scene, tmp_path):
    from shakehead.job.writer import FrameWriter

    p = make_plan(load_scene(tiny_scene(fpk=1)), tmp_path / "o")
    results = list(FramePipeline(Renderer(p)).frames(range(4)))
    w = FrameWriter(p)
    for r in results:
        w.put(r)
    w.drain()
    assert all(p.stem(i).with_suffix(s).is_file() for i in range(4) for s in (".exr", ".png"))
    w.finish()
