import json

import numpy as np
import pytest
from scipy.interpolate import CubicSpline as Oracle

from shakehead.motion.io import write_track
from shakehead.motion.track import build_track
from shakehead.scene import ORIGINAL_KEYFRAMES, parse_scene


def track(**anim):
    s = parse_scene({"animation": anim})
    return build_track("t", s.animation, scene_seed=5)


def test_looping_frame_count_and_seam():
    t = track(frames_per_key=80)
    assert len(t) == 4 * 80  # 4 keys x 80, the closing frame is frame 0 of the next loop
    np.testing.assert_allclose(t.euler[::80], np.array(ORIGINAL_KEYFRAMES), atol=1e-12)
    np.testing.assert_allclose(t.time, np.arange(320) / 30.0)
    # periodic: the step from the last frame into frame 0 is like any other step
    steps = np.diff(np.vstack([t.euler, t.euler[:1]]), axis=0)
    second = np.diff(steps, axis=0, append=steps[:1])
    assert np.max(np.abs(second[-1])) < 2 * np.max(np.abs(second[:-1]))


def test_loops_repeat_the_poses_with_fresh_seeds():
    t = track(frames_per_key=5, loops=3)
    assert len(t) == 60
    np.testing.assert_array_equal(t.matrix[:20], t.matrix[20:40])
    assert len(set(t.seed.tolist())) == 60
    np.testing.assert_allclose(t.time[-1], 59 / 30.0)


def test_open_track():
    t = track(frames_per_key=10, loop=False)
    assert len(t) == 31
    np.testing.assert_allclose(t.euler[[0, 10, 20, 30]], np.array(ORIGINAL_KEYFRAMES), atol=1e-12)


@pytest.mark.parametrize("loop, boundary",
                         [(True, "periodic"), (True, "natural"), (False, "natural"), (False, "clamped")])
def test_euler_channels_match_scipy(loop, boundary):
    t = track(frames_per_key=7, loop=loop, boundary=boundary, fps=24)
    keys = np.array(ORIGINAL_KEYFRAMES)
    if loop:
        keys = np.vstack([keys, keys[:1]])
    x = np.arange(len(keys)) * 7 / 24
    assert t.animation.boundary == boundary and t.header()["boundary"] == boundary
    # scipy's names mean the same: clamped with zero end slopes (the scene's default end_slopes)
    assert not t.animation.end_slopes.any()
    np.testing.assert_allclose(t.euler, Oracle(x, keys, bc_type=boundary)(t.time), atol=1e-9)


def test_transforms_are_consistent_and_read_only():
    t = track(frames_per_key=9)
    np.testing.assert_allclose(np.linalg.norm(t.quaternion, axis=1), 1.0, atol=1e-12)
    assert np.all(np.sum(t.quaternion[1:] * t.quaternion[:-1], axis=1) > 0)
    r = t.matrix[:, :3, :3]
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-12)
    assert np.all(t.matrix[:, 3] == [0, 0, 0, 1])
    for a in (t.euler, t.quaternion, t.matrix, t.seed, t.time):
        assert not a.flags.writeable


def test_written_files(tmp_path):
    t = track(frames_per_key=4)
    write_track(t, tmp_path)
    doc = json.loads((tmp_path / "transforms.json").read_text())
    assert doc["format"] == "shakehead.transforms" and doc["version"] == 1
    assert doc["timing"]["frame_count"] == 16 and doc["euler_order"] == "xyz" and doc["boundary"] == "periodic"
    assert doc["content_hash"] == t.content_hash and len(doc["content_hash"]) == 64
    f3 = doc["frames"][3]
    assert {"index", "time", "euler", "quaternion", "matrix", "seed"} <= set(f3)
    assert {"angular_speed", "angular_acceleration", "gimbal_distance"} <= set(f3)
    np.testing.assert_allclose(f3["matrix"], t.matrix[3])
    rows = (tmp_path / "euler.csv").read_text().splitlines()
    assert rows[0] == "frame,time,alpha,beta,gamma" and len(rows) == 17
    np.testing.assert_allclose([float(v) for v in rows[4].split(",")[2:]], t.euler[3], atol=1e-8)
    png = (tmp_path / "euler.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000
    # the hash follows the content
    assert track(frames_per_key=5).content_hash != t.content_hash
