"""Frame subsets, resume after a crash, --force: jobs that survive."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import ROOT, run_module
from shakehead.output import frames
from shakehead.output.video import count_frames


def render(scene, out, *args):
    r = run_module("shakehead.render", str(scene), "--out", str(out), "--no-progress", *args)
    assert r.returncode == 0, r.stderr
    return json.loads((out / "report.json").read_text())


def frame_names(out):
    return sorted(p.name for p in (out / "frames").iterdir())


def test_only_renders_just_those_frames_then_resume_completes(tiny_scene, tmp_path):
    scene = tiny_scene(fpk=3)  # 12 frames
    out = tmp_path / "o"
    rep = render(scene, out, "--only", "0-2,7,10-11")
    assert rep["frame_count"] == 6
    assert frame_names(out) == [f"{i:04d}.{e}" for i in (0, 1, 2, 7, 10, 11) for e in ("exr", "png")]
    assert rep["outputs"]["video"] is None and not (out / "tiny.mp4").exists()
    first = (out / "frames" / "0007.exr").read_bytes()
    rep = render(scene, out)  # resume: only the missing frames
    assert rep["frame_count"] == 6 and rep["frames_reused"] == 6
    assert sorted(f["index"] for f in rep["frames"] if not f.get("reused")) == [3, 4, 5, 6, 8, 9]
    assert (out / "frames" / "0007.exr").read_bytes() == first
    assert count_frames(out / "tiny.mp4")[0] == 12  # the video is rebuilt from the frames on disk
    rep = render(scene, out)
    assert rep["frame_count"] == 0 and rep["frames_reused"] == 12
    rep = render(scene, out, "--force", "--no-video")
    assert rep["frame_count"] == 12


def test_changed_settings_rerender(tiny_scene, tmp_path):
    scene = tiny_scene(fpk=1)
    out = tmp_path / "o"
    render(scene, out, "--no-video")
    rep = render(scene, out, "--no-video", "--seed", "3")  # other seeds: other records
    assert rep["frame_count"] == 4 and rep["frames_reused"] == 0


def test_only_outside_the_job_is_an_error(tiny_scene, tmp_path):
    r = run_module("shakehead.render", str(tiny_scene()), "--out", str(tmp_path / "o"), "--only", "5-99")
    assert r.returncode == 2 and "--only" in r.stderr and "Traceback" not in r.stderr


def test_a_huge_only_range_is_an_error_at_once_in_little_memory(tiny_scene, tmp_path):
    """--only 0-999999999 is checked against the job's 8 frames before it is expanded (a set of a
    billion frames needs tens of GB): under a 2.5 GiB address-space limit it is still the one-line error."""
    import resource

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (5 << 29, 5 << 29))

    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "shakehead.render", str(tiny_scene()), "--out", str(tmp_path / "o"),
                        "--only", "3,0-999999999", "--no-progress"], env=dict(os.environ, PYTHONPATH=str(ROOT)),
                       capture_output=True, text=True, timeout=120, preexec_fn=limit)
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip().splitlines()[-1] == \
        "shakehead: error: argument --only: frame 8 is outside this job's frames 0-7"
    assert "Traceback" not in r.stderr and time.monotonic() - t0 < 60
    assert not list((tmp_path / "o" / "frames").glob("*.exr"))


def test_only_is_checked_range_by_range():
    import pytest

    from shakehead.errors import UsageError
    from shakehead.ranges import format_ranges, parse_frames, parse_ranges

    assert parse_ranges("0-2, 5 ,7-7") == [(0, 2), (5, 5), (7, 7)]
    assert format_ranges(parse_frames("0-2, 5 ,7-7")) == "0-2,5,7"
    assert parse_frames("5,0-2,2", count=8) == [0, 1, 2, 5]
    with pytest.raises(UsageError, match=r"frame 8 is outside this job's frames 0-7"):
        parse_frames("9,3-999999999999", count=8)
    with pytest.raises(UsageError, match=r"frame 12 is outside this job's frames 0-7"):
        parse_frames("1,12-20", count=8)


def test_sigkill_leaves_no_truncated_frame_and_resume_finishes(tiny_scene, tmp_path):
    scene = tiny_scene(fpk=15, w=96, h=72)  # 60 frames, slow enough to be killed mid-way
    out = tmp_path / "o"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "shakehead.render", str(scene), "--out", str(out),
                             "--no-progress", "--spp", "16"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline:
        if len(list((out / "frames").glob("*.exr"))) >= 6 if (out / "frames").is_dir() else False:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    names = frame_names(out)
    real = [n for n in names if not n.startswith(".")]
    assert 6 <= len([n for n in real if n.endswith(".exr")]) < 60
    for n in real:  # every file under a real name is complete and readable
        if n.endswith(".exr"):
            rgb, attrs = frames.read_exr(out / "frames" / n)
            assert rgb.shape == (72, 96, 3) and attrs["frame"] == int(n[:4])
        else:
            assert frames.read_png(out / "frames" / n).shape == (72, 96, 3)
    done_before = {n for n in real if n.endswith(".exr") and (out / "frames" / n.replace(".exr", ".png")).exists()}
    rep = render(scene, out, "--spp", "16")
    assert rep["frames_reused"] == len(done_before)
    assert rep["frame_count"] == 60 - len(done_before)
    assert not [n for n in frame_names(out) if n.startswith(".")]  # partials cleaned up
    assert count_frames(out / "tiny.mp4")[0] == 60


def test_video_and_report_never_mix_in_frames_of_other_settings(tiny_scene, tmp_path):
    scene = tiny_scene(fpk=1)  # 4 frames
    out = tmp_path / "o"
    render(scene, out, "--no-video")
    before = {n: (out / "frames" / n).read_bytes() for n in frame_names(out)}
    # other settings for the same track: refused at once, one line, nothing touched
    r = run_module("shakehead.render", str(scene), "--out", str(out), "--no-progress", "--spp", "8", "--only", "0-1")
    assert r.returncode == 2, r.stderr
    assert r.stderr.splitlines() == [
        f"shakehead: error: {out}: frames on disk (0000.exr ...) were rendered with other settings "
        "(render.spp: 8 here, 4 there); use --force to replace them, or another --out"]
    assert {n: (out / "frames" / n).read_bytes() for n in frame_names(out)} == before
    rep = render(scene, out, "--spp", "8", "--only", "0-1", "--force")  # other settings, half the frames
    assert rep["frames_reused"] == 0 and rep["outputs"]["video"] is None
    assert not (out / "tiny.mp4").exists()
    rep = render(scene, out, "--no-video", "--seed", "5")  # another track (seeds): no refusal, rendered anew
    assert rep["frame_count"] == 4 and rep["frames_reused"] == 0


KEYS = "[animation]\nkeyframes = [[3.141592653589793, 0, 0], [3.141592653589793, 0.9, 0.5], " \
       "[3.141592653589793, {k2}, 0], [3.141592653589793, -0.9, -0.5]]\n"


def _key_scene(scene, k2):
    """Make ``scene`` (tiny, a keyframe a frame: a 4-frame loop) have these keyframes, keyframe 2's beta ``k2``."""
    import re

    text = re.sub(r"keyframes = \[.*\]\n", "", scene.read_text())
    scene.write_text(text.replace("[animation]\n", KEYS.format(k2=k2)))


def _rerendered(rep):
    return sorted(f["index"] for f in rep["frames"] if not f.get("reused"))


def _same_frame(a, b, i):
    ca, _ = frames.read_channels(a / "frames" / f"{i:04d}.exr")
    cb, _ = frames.read_channels(b / "frames" / f"{i:04d}.exr")
    assert set(ca) == set(cb)
    for c in ca:
        assert np.array_equal(ca[c], cb[c], equal_nan=True), (i, c)


@pytest.mark.parametrize("flags, kept", [(("--passes", "flow"), [0]), (("--shutter", "0.5", "--passes", "flow"), [])])
def test_a_keyframe_edit_rerenders_the_frames_whose_motion_changed(tiny_scene, tmp_path, flags, kept):
    """Keyframe 2 moves: frame 2's own pose changes; the flow of frames 1 and 3 (its neighbours) and every
    blurred frame (the spline's sub-frame poses all move, as may the pose count) change too. Exactly
    those are rendered again, and the kept ones equal a fresh render of the edited scene bit for bit."""
    out, fresh = tmp_path / "o", tmp_path / "fresh"
    scene = tiny_scene(fpk=1)
    _key_scene(scene, 0.3)
    render(scene, out, "--no-video", *flags)
    again = render(scene, out, "--no-video", *flags)  # nothing changed: nothing to render
    assert _rerendered(again) == [] and again["frames_reused"] == 4
    _key_scene(scene, -0.2)  # the edit
    rep = render(scene, out, "--no-video", *flags)
    assert _rerendered(rep) == sorted(set(range(4)) - set(kept)) and rep["frames_reused"] == len(kept)
    render(scene, fresh, "--no-video", *flags)
    for i in range(4):
        _same_frame(out, fresh, i)
