"""Several jobs on one output folder: claims, leases, take-over, refusal of other settings."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import ROOT, tiny_text
from shakehead.errors import RenderError
from shakehead.job import claims, liveness, plan as planning
from shakehead.output import frames
from shakehead.output.video import count_frames
from shakehead.scene.parse import load_scene


def start(scene, out, *args):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, "-m", "shakehead.render", str(scene), "--out", str(out),
                             "--no-progress", *args], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def finish(proc, timeout=300):
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err


def rendered(stdout: str) -> int:
    """Frames this run rendered, from its summary line ``shakehead: N frames in ...``."""
    line = [s for s in stdout.splitlines() if " frames in " in s][-1]
    return int(line.split()[1])


def wait_for(cond, timeout=120.0):
    deadline = time.time() + timeout
    while time.time() < deadline:
        if cond():
            return
        time.sleep(0.02)
    raise AssertionError("timed out")


def job_records(out):
    return list((out / ".shakehead" / "jobs").glob("*.json"))


def leftovers(out):
    """Hidden partial files, claims and job records still in the folder."""
    hidden = [p.name for d in (out, out / "frames") for p in d.glob(".*.partial-*")]
    return hidden + [p.name for p in (out / ".shakehead").glob("*/*.json")]


def same_pixels(a, b, n):
    for i in range(n):
        x, _ = frames.read_exr(a / "frames" / f"{i:04d}.exr")
        y, _ = frames.read_exr(b / "frames" / f"{i:04d}.exr")
        assert np.array_equal(x, y), f"frame {i} differs"


def plain_render(tmp, name: str, fpk: int, w: int, h: int, spp: int):
    """Write the head's scene ``name`` (fpk frames a key, w x h, spp) in ``tmp`` and render it plainly:
    (scene, output folder, stderr lines), for bit-for-bit comparisons."""
    scene = tmp / f"{name}.toml"
    scene.write_text(tiny_text(name, fpk, w, h)
                     .replace("spp = 4", f"spp = {spp}"))
    code, _, err = finish(start(scene, tmp / "ref", "--no-video"))
    assert code == 0, err
    return scene, tmp / "ref", err.splitlines()


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """A plain render of the 24-frame job."""
    scene, out, _ = plain_render(tmp_path_factory.mktemp("ref"), "farm", fpk=6, w=64, h=48, spp=8)
    return scene, out


N = 24


@pytest.mark.parametrize("big_first", [True, False], ids=["big-job-first", "small-job-first"])
def test_disjoint_only_jobs_give_one_complete_folder(reference, tmp_path, big_first):
    scene, ref = reference
    out = tmp_path / "o"
    ranges = ["1-23", "0"] if big_first else ["0", "1-23"]
    a = start(scene, out, "--only", ranges[0])
    wait_for(lambda: (out / ".shakehead" / "jobs").is_dir() and job_records(out))  # A has joined
    b = start(scene, out, "--only", ranges[1])
    (ca, oa, ea), (cb, ob, eb) = finish(a), finish(b)
    assert ca == 0 and cb == 0, ea + eb
    assert rendered(oa) + rendered(ob) == N  # every frame rendered once
    assert "Traceback" not in ea + eb
    same_pixels(out, ref, N)
    assert count_frames(out / "farm.mp4")[0] == N  # the job that completed the set wrote the video
    rep = json.loads((out / "report.json").read_text())
    assert rep["frames_on_disk"] == N and rep["outputs"]["video"] == "farm.mp4"
    assert (out / "review.html").is_file()
    assert leftovers(out) == []


def test_two_whole_jobs_at_once_split_the_frames(reference, tmp_path):
    scene, ref = reference
    out = tmp_path / "o"
    a = start(scene, out)
    wait_for(lambda: (out / ".shakehead" / "jobs").is_dir() and job_records(out))
    b = start(scene, out)
    (ca, oa, ea), (cb, ob, eb) = finish(a), finish(b)
    assert ca == 0 and cb == 0, ea + eb
    assert rendered(oa) + rendered(ob) == N  # no frame rendered twice
    same_pixels(out, ref, N)
    assert count_frames(out / "farm.mp4")[0] == N
    assert leftovers(out) == []


def test_a_live_job_of_other_settings_is_refused_in_one_line(reference, tmp_path):
    scene, _ = reference
    out = tmp_path / "o"
    a = start(scene, out, "--no-video")
    wait_for(lambda: (out / ".shakehead" / "jobs").is_dir() and job_records(out))
    pid = a.pid
    b = start(scene, out, "--spp", "16")
    cb, ob, eb = finish(b)
    ca, _, ea = finish(a)
    assert ca == 0, ea
    assert cb == 2
    lines = eb.splitlines()
    assert len(lines) == 1, eb
    assert lines[0].startswith(f"shakehead: error: {out}: job ") and f":{pid} (started " in lines[0]
    assert "render.spp: 16 here, 8 there" in lines[0] and "--force" in lines[0]
    # and once A is done, the frames on disk refuse it the same way
    code, _, err = finish(start(scene, out, "--spp", "16", "--only", "3"))
    assert code == 2 and err.splitlines() == [
        f"shakehead: error: {out}: frames on disk (0000.exr ...) were rendered with other settings "
        "(render.spp: 16 here, 8 there); use --force to replace them, or another --out"]
    code, stdout, err = finish(start(scene, out, "--spp", "16", "--only", "3", "--force", "--no-video"))
    assert code == 0 and rendered(stdout) == 1, err
    assert frames.read_attrs(out / "frames" / "0003.exr")["spp"] == 16


def test_a_killed_jobs_claims_are_taken_over(reference, tmp_path):
    scene, ref = reference
    out = tmp_path / "o"
    a = start(scene, out, "--spp", "8")
    wait_for(lambda: len(list((out / "frames").glob("*.exr"))) >= 3 if (out / "frames").is_dir() else False)
    a.send_signal(signal.SIGKILL)
    a.wait()
    a.stdout.close()
    a.stderr.close()
    held = [json.loads(p.read_text()) for p in (out / ".shakehead" / "claims").glob("*.json")]
    assert held and all(c["pid"] == a.pid for c in held)  # the dead job's claims are still there
    assert [json.loads(r.read_text())["pid"] for r in job_records(out)] == [a.pid]
    names = {f.name for f in (out / "frames").iterdir()}
    whole = sum(1 for n in names if n.endswith(".exr") and n[:-4] + ".png" in names)  # EXR and PNG written
    code, stdout, err = finish(start(scene, out))
    assert code == 0, err
    assert rendered(stdout) == N - whole and whole >= 2
    same_pixels(out, ref, N)
    assert leftovers(out) == []


# -- the folder's rules without rendering ------------------------------------------------------


@pytest.fixture
def folder_plan(tiny_scene, tmp_path):
    scene = load_scene(tiny_scene(fpk=1))
    return planning.plan(scene, tmp_path / "o")


def sleeper():
    return subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])


def write_record(p, host, pid, start=None, key=None, machine="here", beat=0):
    """A job's record: of this machine (its pid tells) when ``machine`` is "here", else of another."""
    rec = claims.JobRecord(host, pid, start, time.time(), key or p.key, p.track.content_hash, p.settings,
                           p.scene.to_dict()["animation"], token=f"t{pid}",
                           machine=liveness.machine_id() if machine == "here" else machine, beat=beat)
    path = p.out_dir / ".shakehead" / "jobs" / f"{rec.name}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(rec.to_json()))
    return path


def write_claim(p, i, host, pid):
    path = p.out_dir / ".shakehead" / "claims" / f"{i:06d}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"job": f"{host}-{pid}-t{pid}", "host": host, "pid": pid, "time": time.time()}))


def test_a_live_jobs_claim_is_respected_and_a_dead_ones_taken_over(folder_plan):
    p = folder_plan
    other = sleeper()
    try:
        write_record(p, claims.host_name(), other.pid, claims.pid_start(other.pid))
        write_claim(p, 2, claims.host_name(), other.pid)
        f = claims.SharedFolder(p)
        f.join()
        assert not f.claim(2, lambda i: False)  # held by a live process
        assert f.claim(1, lambda i: False) and not f.claim(0, lambda i: True)  # free; done on disk
        other.kill()
        other.wait()
        assert f.claim(2, lambda i: False)  # its owner is gone: taken over
        assert f.leave() == []
    finally:
        other.kill()
        other.wait()
    assert leftovers(p.out_dir) == [f"{claims.host_name()}-{other.pid}-t{other.pid}.json"]  # cleared at
    f = claims.SharedFolder(p)  # the next join
    f.join()
    f.leave()
    assert leftovers(p.out_dir) == []


def test_a_reused_pid_is_not_the_job_that_claimed(folder_plan):
    p = folder_plan
    write_record(p, claims.host_name(), os.getppid(), start="1")  # a live pid, started at another time
    write_claim(p, 0, claims.host_name(), os.getppid())
    f = claims.SharedFolder(p)
    f.join()
    assert f.claim(0, lambda i: False)
    f.leave()


def test_another_machines_job_lives_by_its_heartbeat_on_our_own_clock(folder_plan):
    p = folder_plan
    path = write_record(p, "farm-node-7", 4242, machine="elsewhere")
    write_claim(p, 0, "farm-node-7", 4242)
    now = [1000.0]
    f = claims.SharedFolder(p, monotonic=lambda: now[0], clock=lambda: time.time() + 1e6)  # a wild wall clock
    f.join()
    assert not f.claim(0, lambda i: False)  # first seen: alive
    now[0] += claims.LEASE_SECONDS - 5
    write_record(p, "farm-node-7", 4242, machine="elsewhere", beat=1)  # it renewed: its counter moved
    assert not f.claim(0, lambda i: False)
    now[0] += claims.LEASE_SECONDS - 5  # counted from the new beat: still within the lease
    assert not f.claim(0, lambda i: False)
    old = time.time() - 1e6
    os.utime(path, (old, old))  # a file's times (another host's clock) count for nothing
    assert not f.claim(0, lambda i: False)
    now[0] += 10  # the counter stood still for the lease, on our clock: dead
    assert f.claim(0, lambda i: False)
    f.leave()


def test_another_hosts_job_of_other_settings_is_refused(folder_plan):
    p = folder_plan
    settings = json.loads(json.dumps(p.settings))
    settings["render"]["spp"] = 99
    rec = claims.JobRecord("farm-node-7", 4242, None, time.time(), "other", p.track.content_hash, settings,
                           p.scene.to_dict()["animation"])
    (p.out_dir / ".shakehead" / "jobs").mkdir(parents=True)
    (p.out_dir / ".shakehead" / "jobs" / f"{rec.name}.json").write_text(json.dumps(rec.to_json()))
    with pytest.raises(RenderError, match=r"job farm-node-7:4242 .*render\.spp: 4 here, 99 there"):
        claims.SharedFolder(p).join()
    assert [r.name for r in job_records(p.out_dir)] == ["farm-node-7-4242.json"]  # nothing of ours written
    f = claims.SharedFolder(p)
    f.join(force=True)
    assert [r.name for r in f.leave()] == ["farm-node-7-4242"]


def test_partial_files_are_removed_only_when_their_writer_is_gone(folder_plan):
    """A partial file names its job by token (never by host: containers share one): a live job's is kept,
    a dead job's removed at once, one of no job in the folder (a Dask worker's, an older version's) only
    when older than the lease."""
    p = folder_plan
    other = sleeper()
    try:
        host = claims.host_name()
        write_record(p, host, other.pid, liveness.pid_start(other.pid))  # a live job of this machine
        write_record(p, host, 2**22 + 17, start="1")  # a dead one (its pid runs no more)
        live = p.out_dir / "frames" / f".0001.exr.partial-{host}-{other.pid}-t{other.pid}"
        dead = p.out_dir / "frames" / f".0002.exr.partial-{host}-{2**22 + 17}-t{2**22 + 17}"
        fresh_remote = p.out_dir / "frames" / ".0003.exr.partial-farm-node-7-99-abc"
        old_remote = p.out_dir / "frames" / ".0004.exr.partial-farm-node-7-98-abd"
        same_host_other_job = p.out_dir / "frames" / f".0005.exr.partial-{host}-{other.pid}-other"
        for f in (live, dead, fresh_remote, old_remote, same_host_other_job):
            f.write_bytes(b"x")
        old = time.time() - claims.LEASE_SECONDS - 5
        os.utime(old_remote, (old, old))
        f = claims.SharedFolder(p)
        f.join()  # clears what dead jobs left
        f.leave()
        assert live.exists() and fresh_remote.exists() and same_host_other_job.exists()
        assert not dead.exists() and not old_remote.exists()
    finally:
        other.kill()
        other.wait()


def test_a_record_of_a_live_pid_without_its_start_time_lives_by_its_heartbeat(folder_plan):
    """Without the pid's start time the pid proves nothing (it may be another process's now): such a
    record is judged by its heartbeat, as another machine's, and is not alive forever."""
    p = folder_plan
    write_record(p, claims.host_name(), os.getppid(), start=None)
    write_claim(p, 0, claims.host_name(), os.getppid())
    now = [0.0]
    f = claims.SharedFolder(p, monotonic=lambda: now[0])
    f.join()
    assert not f.claim(0, lambda i: False)
    now[0] += claims.LEASE_SECONDS + 1  # its counter never moved
    assert f.claim(0, lambda i: False)
    f.leave()
