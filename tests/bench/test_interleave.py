"""The bench's limit frames inside the real loop: each beside a loop frame, timed alone, files all written."""

import numpy as np

from shakehead.api import load_scene
from shakehead.bench import interleave
from shakehead.job import loop
from shakehead.job.plan import plan as make_plan
from shakehead.output import frames as frames_io
from shakehead.output.video import count_frames
from shakehead.render.renderer import Renderer


def test_interleaved_limit_pairs_every_loop_frame_and_leaves_the_loop_unchanged(tiny_scene, tmp_path):
    scene = load_scene(tiny_scene(fpk=2))  # 8 frames
    p = make_plan(scene, tmp_path / "o")
    still = Renderer(p.scene, p.mesh, p.choice)
    walls, limit, waited, rep = interleave.run(p, still)
    assert len(walls) == len(limit) == len(waited) == len(p.track) == 8
    assert min(limit) > 0 and min(walls) > 0 and min(waited) >= 0
    # the loop's frame time excludes the limit frame beside it: the walls the report gives are longer
    assert all(w < r["wall_seconds"] for w, r in zip(walls[:-1], rep["frames"][:-1], strict=True))
    assert rep["kernels_compiled_after_first_frame"] == 0  # the limit's kernels are not counted as the loop's
    assert count_frames(p.video_path)[0] == 8
    # the frames are the loop's own: the same as a plain run of the same plan
    plain = make_plan(scene, tmp_path / "plain")
    loop.run(plain, progress=False, log=lambda s: None, review=False)
    for i in range(8):
        a, _ = frames_io.read_channels(p.stem(i).with_suffix(".exr"))
        b, _ = frames_io.read_channels(plain.stem(i).with_suffix(".exr"))
        assert all(np.array_equal(a[c], b[c]) for c in "RGB")


def test_recorded_writers_restores_the_loops_writer():
    base = loop.FrameWriter
    with interleave.recorded_writers() as made:
        assert loop.FrameWriter is not base and made == []
    assert loop.FrameWriter is base


def test_writer_drain_returns_once_every_queued_frame_is_on_disk(tiny_scene, tmp_path):
    from shakehead.job.writer import FrameWriter

    p = make_plan(load_scene(tiny_scene(fpk=1)), tmp_path / "o")
    results = list(Renderer(p.scene, p.mesh, p.choice).render_frames(p.track, range(4)))
    w = FrameWriter(p)
    for r in results:
        w.put(r)
    w.drain()
    assert all(p.stem(i).with_suffix(s).is_file() for i in range(4) for s in (".exr", ".png"))
    w.finish()
