"""Interrupts and error exits: the exit code, nothing half-written, one line and nothing more."""

from __future__ import annotations

import random
import re
import signal
import subprocess
import threading
from pathlib import Path

import numpy as np
import pytest
from test_farm import finish, leftovers, plain_render, start, wait_for

from conftest import require
from shakehead.job import loop, plan as planning
from shakehead.job.local import LocalBackend
from shakehead.output import frames
from shakehead.scene.parse import load_scene

N = 60


@pytest.fixture(scope="module")
def slow(tmp_path_factory):
    """The 60-frame job's scene, its plain render and that render's stderr lines."""
    return plain_render(tmp_path_factory.mktemp("slow"), "slow", fpk=15, w=96, h=72, spp=16)


def complete_frames(out: Path) -> int:
    names = {p.name for p in (out / "frames").iterdir()}
    return sum(1 for n in names if n.endswith(".exr") and not n.startswith(".") and n[:-4] + ".png" in names)


def assert_same_as(out: Path, ref: Path) -> None:
    for i in range(N):
        a, _ = frames.read_exr(out / "frames" / f"{i:04d}.exr")
        b, _ = frames.read_exr(ref / "frames" / f"{i:04d}.exr")
        assert np.array_equal(a, b), f"frame {i} differs from a plain render"


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["SIGINT", "SIGTERM"])
def test_a_signal_at_a_random_frame_stops_cleanly_and_resume_is_exact(slow, tmp_path, sig, code):
    scene, ref, ref_err = slow
    out = tmp_path / "o"
    at = random.Random().randrange(0, 30)
    proc = start(scene, out)
    wait_for(lambda: (out / "frames").is_dir() and len(list((out / "frames").glob("*.exr"))) >= at)
    proc.send_signal(sig)
    rc, _, err = finish(proc)
    kept = complete_frames(out)
    assert rc == code, f"signal at frame {at}: {err}"
    assert err.splitlines() == ref_err + [
        f"shakehead: interrupted: {kept} of {N} frames written; run again to resume"], f"signal at frame {at}"
    assert kept < N
    assert leftovers(out) == []  # no partial file, claim or job record
    assert not (out / "slow.mp4").exists() and not list(out.glob(".*partial*"))  # no video, whole or half
    rc, stdout, err = finish(start(scene, out))
    assert rc == 0, err
    if kept:
        assert f"{kept} frames already rendered with these settings, {N - kept} to go" in err
    else:  # stopped before its first frame: the rerun is a fresh job and says nothing of frames on disk
        assert "already rendered" not in err, err
    assert f"shakehead: {N - kept} frames in " in stdout
    assert_same_as(out, ref)


def test_ctrl_c_during_start_up_is_one_line_and_130(slow, tmp_path):
    scene, _, _ = slow
    out = tmp_path / "o"
    proc = start(scene, out)
    wait_for(lambda: (out / "transforms.json").exists())  # the job has begun, no frame yet
    proc.send_signal(signal.SIGINT)
    rc, _, err = finish(proc)
    assert rc == 130, err
    assert err.splitlines()[-1].startswith("shakehead: interrupted") and "Traceback" not in err
    assert leftovers(out) == []


def test_a_full_disk_is_one_line_and_the_rerun_resumes_exactly(slow, tmp_path):
    scene, ref, ref_err = slow
    mnt = tmp_path / "small"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=600k", "shakehead-test-full", str(mnt)],
                       capture_output=True, text=True)
    require(r.returncode == 0, f"mounting a small tmpfs was refused: {r.stderr.strip()}")  # CI runs as root
    try:
        out = mnt / "o"
        rc, _, err = finish(start(scene, out, "--no-video"))
        lines = err.splitlines()
        assert rc == 2, err
        assert lines[:-1] == ref_err and len(lines) == len(ref_err) + 1, err  # nothing after the error line
        assert re.match(r"shakehead: error: .*(disk full|No space left)", lines[-1]), lines[-1]
        assert 0 < complete_frames(out) < N
        assert leftovers(out) == []
        subprocess.run(["mount", "-o", "remount,size=64m", str(mnt)], check=True)
        rc, _, err = finish(start(scene, out, "--no-video"))
        assert rc == 0, err
        assert_same_as(out, ref)
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


class _Breaks(LocalBackend):
    """The real backend, failing after two frames."""

    def frames(self, plan, todo):
        for n, item in enumerate(super().frames(plan, todo)):
            if n == 2:
                raise RuntimeError("the backend broke")
            yield item


def test_a_failing_backend_leaves_no_thread_claim_or_partial(tiny_scene, tmp_path):
    p = planning.plan(load_scene(tiny_scene(fpk=2)), tmp_path / "o")
    for _ in range(3):
        with pytest.raises(RuntimeError, match="the backend broke"):
            loop.run(p, backend=_Breaks(), progress=False, log=lambda s: None, review=False)
    names = [t.name for t in threading.enumerate()]
    assert "shakehead-writer" not in names and "shakehead-lease" not in names
    assert leftovers(p.out_dir) == []
    assert not (p.out_dir / "tiny.mp4").exists()
    kept = [i for i in range(len(p.track)) if p.is_done(i)]  # whole frames of this job, or none
    assert 2 <= len(kept) == complete_frames(p.out_dir) <= 6
