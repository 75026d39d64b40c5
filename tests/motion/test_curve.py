"""Motion beyond the original: unwrapping, rotation splines, timing per key, turntable, checks."""

import dataclasses
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, RotationSpline

from conftest import run_module
from shakehead.motion import checks, curve, rotation, rotspline
from shakehead.motion.track import build_track
from shakehead.scene import parse_scene

D = math.radians
RNG = np.random.default_rng(11)


def track(**anim):
    return build_track("t", parse_scene({"animation": anim}).animation)


def test_keys_170_and_minus_170_take_the_short_way():
    t = track(keyframes=[[0, D(170), 0], [0, D(-170), 0]], loop=False, frames_per_key=20)
    beta = np.degrees(t.euler[:, 1])
    assert beta[0] == pytest.approx(170) and beta[-1] == pytest.approx(190)
    assert np.ptp(beta) == pytest.approx(20)


def test_written_spin_is_kept():
    t = track(keyframes=[[0, 0, 0], [D(360), 0, 0], [D(720), 0, 0]], loop=False, frames_per_key=12)
    assert np.degrees(t.euler[-1, 0]) == pytest.approx(720)
    turned = np.sum(t.angular_speed[:-1]) / t.animation.fps  # the angle travelled
    assert turned == pytest.approx(4 * math.pi, rel=1e-3)


def test_spinning_loop_is_seamless():
    t = track(keyframes=[[0, 0, 0], [0, D(120), 0], [0, D(240), 0]], frames_per_key=10)
    assert np.ptp(t.angular_speed) < 1e-6 * t.angular_speed.max() + 1e-9  # even steps, seam included
    assert all(c.c0 < 1e-9 and c.c1 < 1e-9 and c.c2 < 1e-6 for c in t.continuity)


@pytest.mark.parametrize("n", [2, 3, 6])
def test_quaternion_open_track_matches_scipy_rotation_spline(n):
    keys = RNG.uniform(-1.5, 1.5, size=(n, 3))
    frames = [0, 7, 19, 30, 44, 61][:n]  # non-uniform key times
    t = track(keyframes=[{"euler": k.tolist(), "frame": f} for k, f in zip(keys, frames, strict=True)], loop=False,
              rotation="quaternion", fps=24)
    oracle = RotationSpline(np.array(frames) / 24, Rotation.from_euler("xyz", keys))
    np.testing.assert_allclose(t.matrix[:, :3, :3], oracle(t.time).as_matrix(), atol=1e-9)
    assert np.all(np.sum(t.quaternion[1:] * t.quaternion[:-1], axis=1) > 0)  # sign continuous
    np.testing.assert_allclose(np.linalg.norm(t.quaternion, axis=1), 1.0, atol=1e-12)


def test_quaternion_loop_is_c2_at_every_key_and_the_seam():
    t = track(rotation="quaternion", frames_per_key=40)
    assert len(t.continuity) == 4 and t.continuity[-1].seam
    for c in t.continuity:
        assert c.c0 < 1e-9 and c.c1 < 1e-9 and c.c2 < 1e-7, c
    # and it is a real spline, not the Euler one in disguise
    e = track(frames_per_key=40)
    assert np.max(np.abs(t.matrix - e.matrix)) > 1e-3


def test_rotation_spline_periodic_derivatives_by_finite_differences():
    keys = rotation.continuous_sign(rotation.euler_to_quaternion(RNG.normal(size=(5, 3))))
    s = rotspline.fit(np.arange(6.0), np.vstack([keys, keys[:1]]), periodic=True)
    # inside the segments: the rate is the derivative of the pose, the acceleration that of the rate
    t, h = np.array([0.3, 1.7, 2.5, 3.05, 4.9]), 1e-5
    rate, accel = s.angular_rate(t), s.angular_acceleration(t)
    np.testing.assert_allclose(rate, rotation.relative_rotvec(s(t - h), s(t + h)) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(accel, (s.angular_rate(t + h) - s.angular_rate(t - h)) / (2 * h), atol=1e-6)
    assert np.abs(accel).max() > 0.1  # a real acceleration, not a constant-rate curve
    # at every key and at the seam (5 -> 0): both one-sided limits agree, rate and acceleration
    for k in range(1, 6):
        before, after = np.array([float(k)]), np.array([float(k % 5)])
        for derivative in (s.angular_rate, s.angular_acceleration):
            left = derivative(before, segment=np.array([k - 1]))
            right = derivative(after, segment=np.array([k % 5]))
            np.testing.assert_allclose(left, right, atol=1e-7, err_msg=f"{derivative.__name__} at key {k}")


def test_key_frames_times_and_interpolation_modes():
    keys = [{"euler": [0, 0, 0], "frame": 0, "interpolation": "constant"},
            {"euler": [0, 1, 0], "time": 0.5, "interpolation": "linear"},
            {"euler": [0, 2, 0], "frame": 30}]
    t = track(keyframes=keys, loop=False, fps=30)
    assert len(t) == 31
    beta = t.euler[:, 1]
    assert np.all(beta[:15] == 0.0) and beta[15] == pytest.approx(1.0)  # held, then the key at 0.5 s
    np.testing.assert_allclose(np.diff(beta[15:]), 1 / 15, atol=1e-12)  # linear to frame 30


def test_ease_in_and_out():
    t = track(keyframes=[[0, 0, 0], [0, 1, 0], [0, 0.5, 0]], loop=False, ease="both", frames_per_key=30)
    first_step, last_step = abs(t.euler[1, 1] - t.euler[0, 1]), abs(t.euler[-1, 1] - t.euler[-2, 1])
    natural = track(keyframes=[[0, 0, 0], [0, 1, 0], [0, 0.5, 0]], loop=False, frames_per_key=30)
    assert first_step < 0.1 * abs(natural.euler[1, 1] - natural.euler[0, 1])
    assert last_step < 0.1 * abs(natural.euler[-1, 1] - natural.euler[-2, 1])


def test_turntable_even_steps_seamless():
    t = track(turntable=True, frames_per_key=36, turns=2)
    assert len(t) == 72
    np.testing.assert_allclose(t.angular_speed, 2 * math.pi / 36 * 30, rtol=1e-9)  # seam included
    axis = rotation.quaternion_to_rotvec(rotation.quaternion_multiply(
        rotation.quaternion_conjugate(t.quaternion[:1]), t.quaternion[1:2]))[0]
    r0 = t.matrix[0, :3, :3]
    world_axis = r0 @ axis / np.linalg.norm(axis)
    np.testing.assert_allclose(np.abs(world_axis), [0, 1, 0], atol=1e-9)  # about the vertical


def test_check_finds_flips_jumps_and_gimbal_lock():
    assert checks.check(track()) == []  # the default scene is clean
    t = track(frames_per_key=10)
    q = np.array(t.quaternion)
    q[7] *= -1
    e = np.array(t.euler)
    e[12:, 0] += 2 * math.pi
    bad = dataclasses.replace(t, quaternion=q, euler=e)
    found = {(p.frame, p.what.split(" ")[0]) for p in checks.check(bad)}
    assert (7, "quaternion") in found and (12, "Euler") in found
    lock = track(keyframes=[[0, 0, 0], [0, D(88), 0], [0, 0, 0]], loop=False)
    probs = checks.check(lock)
    assert len(probs) == 1 and probs[0].frame == 50 and "gimbal lock" in probs[0].what
    step = track(keyframes=[{"euler": [0, 0, 0], "interpolation": "constant"}, [0, 1, 0]], loop=False)
    assert any("discontinuous" in p.what for p in checks.check(step))


def test_spline_check_cli(tmp_path):
    assert run_module("shakehead.spline", "--check").returncode == 0
    scene = tmp_path / "lock.toml"
    scene.write_text("[animation]\nloop = false\nkeyframes = [[0, 0, 0], [0, 1.5533, 0], [0, 0, 0]]\n")
    r = run_module("shakehead.spline", str(scene), "--check")
    assert r.returncode == 1 and "frame 50" in r.stdout and "gimbal lock" in r.stdout
    r = run_module("shakehead.spline", str(scene), "--check", "--gimbal-threshold", "1")
    assert r.returncode == 0


def test_turntable_cli_renders_a_loop(tiny_scene, tmp_path):
    out = tmp_path / "tt"
    r = run_module("shakehead.render", str(tiny_scene()), "--turntable", "--frames", "6", "--out", str(out),
                   "--no-progress")
    assert r.returncode == 0, r.stderr
    import json

    doc = json.loads((out / "transforms.json").read_text())
    assert doc["rotation"] == "turntable" and len(doc["frames"]) == 6
    assert (out / "motion.png").stat().st_size > 0
    rep = json.loads((out / "report.json").read_text())
    assert rep["motion"]["problems"] == [] and "angular_speed" in rep["frames"][0]


def test_spinning_loop_keeps_turning_over_several_loops():
    t = track(keyframes=[[0, 0, 0], [0, D(120), 0], [0, D(240), 0]], frames_per_key=10, loops=2)
    assert len(t) == 60 and np.all(np.diff(t.euler[:, 1]) > 0)  # no fall back by a turn at frame 30
    assert not [p for p in checks.check(t) if "wraps" in p.what]


def test_seam_is_named_by_its_frame_with_key_times():
    keys = [{"euler": [0, 0, 0], "time": 0}, {"euler": [0, 1, 0], "time": 1},
            {"euler": [0, 0.5, 0], "time": 3, "interpolation": "constant"}]
    t = track(keyframes=keys, frames_per_key=60)
    assert len(t) == t.period == 150
    assert [p.frame for p in checks.check(t)] == [0]  # the hold's step back to key 0, at the seam


@pytest.mark.parametrize("loop", [False, True])
def test_curve_third_derivative_and_no_fourth(loop):
    """Curve.euler(t, nu=3) is the jerk (it once returned the acceleration), nu=4 is refused."""
    from scipy.interpolate import CubicSpline as Oracle

    a = parse_scene({"animation": {"frames_per_key": 9, "loop": loop}}).animation
    c = curve.build_curve(a)
    mid = (c.knots[:-1] + c.knots[1:]) / 2
    h = 1e-4
    jerk = c.euler(mid, 3)
    np.testing.assert_allclose(jerk, (c.euler(mid + h, 2) - c.euler(mid - h, 2)) / (2 * h), rtol=1e-6, atol=1e-6)
    keys = np.asarray(a.keyframes)
    keys = np.vstack([keys, keys[:1]]) if loop else keys
    oracle = Oracle(c.knots, keys, bc_type="periodic" if loop else "natural")
    np.testing.assert_allclose(jerk, oracle(mid, 3), rtol=1e-9, atol=1e-9)
    assert np.abs(jerk).max() > 0.1 and not np.allclose(jerk, c.euler(mid, 2))
    with pytest.raises(ValueError, match="derivative order must be 0..3"):
        c.euler(mid, 4)
