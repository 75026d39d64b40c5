"""A render farm's failure modes: a kill between a frame's files, lost signals, waits, huge ranges."""

import errno
import fcntl
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, run_module
from killer import KillOnRename
from shakehead.output import frames

ENV = dict(os.environ, PYTHONPATH=str(ROOT))


def _cmd(scene, out, *args):
    return [sys.executable, "-m", "shakehead.render", str(scene), "--out", str(out), "--no-progress", *args]


def _render(scene, out, *args):
    r = run_module("shakehead.render", str(scene), "--out", str(out), "--no-progress", *args)
    assert r.returncode == 0, r.stderr
    return json.loads((out / "report.json").read_text())


def _pictures(out):
    return {p.name: frames.read_png(p) for p in sorted((out / "frames").glob("*.png"))}


def test_a_kill_between_a_frames_exr_and_png_never_leaves_a_stale_png(tiny_scene, tmp_path):
    """--frames 2 into a folder, then --frames 3 killed (SIGKILL) the moment frames/0003.exr is renamed in:
    the PNG beside it is still the first run's. The rerun must render frame 3 again, not take it as done.
    The job kills itself there (the ``kill_after`` fault): a watcher in this process, woken by inotify,
    can come after the PNG on a loaded machine (the PNG of a 48x48 frame follows in milliseconds)."""
    scene = tiny_scene(w=48, h=48)
    out = tmp_path / "o"
    _render(scene, out, "--frames", "2")
    proc = subprocess.run(_cmd(scene, out, "--frames", "3"), env=dict(ENV, SHAKEHEAD_TEST_FAULTS="kill_after=0003.exr"),
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=300)
    assert proc.returncode == -signal.SIGKILL
    stale = frames.read_attrs(out / "frames" / "0003.png")
    assert stale.get("frame_hash") != frames.read_attrs(out / "frames" / "0003.exr")["frame_hash"]
    rep = _render(scene, out, "--frames", "3")
    assert rep["frames_reused"] == 3 and rep["frame_count"] == 9  # 0-2 kept; 3 rendered again, once
    clean = tmp_path / "clean"
    _render(scene, clean, "--frames", "3")
    got, want = _pictures(out), _pictures(clean)
    assert sorted(got) == sorted(want) and len(got) == 12
    for name in want:
        np.testing.assert_array_equal(got[name], want[name], err_msg=name)
        assert frames.read_attrs(out / "frames" / name)["frame_hash"] == \
            frames.read_attrs(clean / "frames" / name.replace(".png", ".exr"))["frame_hash"]


def _wait_for(path, timeout=120.0):
    deadline = time.time() + timeout
    while time.time() < deadline:
        if path.exists():
            return
        time.sleep(0.02)
    raise AssertionError(f"{path} never appeared")


@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143), (signal.SIGHUP, 129)],
                         ids=["SIGINT", "SIGTERM", "SIGHUP"])
def test_a_signal_mid_job_stops_it_cleanly_and_a_rerun_resumes(tiny_scene, tmp_path, signum, code):
    """SIGHUP (a closed terminal) is SIGTERM's twin: the frames rendered are kept, nothing is left behind."""
    scene = tiny_scene(fpk=6, w=48, h=48)  # 24 frames
    out = tmp_path / "o"
    (out / "frames").mkdir(parents=True)
    with KillOnRename(out / "frames", "0004.png", signum) as kill:
        proc = subprocess.Popen(_cmd(scene, out), env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        kill.start(proc.pid)
        _, err = proc.communicate(timeout=300)
    assert kill.fired.is_set()
    assert proc.returncode == code, err
    assert err.strip().splitlines()[-1].startswith("shakehead: interrupted"), err
    assert "Traceback" not in err
    left = [p.name for p in (out / ".shakehead" / "jobs").glob("*")] if (out / ".shakehead").exists() else []
    assert left == [] and not list(out.glob(".*.partial-*")) and not list((out / "frames").glob(".*"))
    rep = _render(scene, out)
    assert rep["frames_reused"] >= 5 and rep["frames_reused"] + rep["frame_count"] == 24


def _catches(pid: int, signum: int) -> bool:
    """The process has a handler of its own for ``signum`` (its SigCgt mask in /proc)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    mask = next((int(line.split()[1], 16) for line in status.splitlines() if line.startswith("SigCgt:")), 0)
    return bool(mask >> (signum - 1) & 1)


@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("delay", [0.05, 0.3, 0.6, 0.9, 1.2])
def test_a_signal_during_start_up_is_never_lost(tiny_scene, tmp_path, signum, code, delay):
    """From shakehead's first statement to the first frame (imports, trimesh's, which swallow a
    KeyboardInterrupt, included) a signal ends the job: no traceback, no numpy 'broken install' message,
    never exit 0. The delay counts from the moment the job catches SIGTERM (``signals.defer``, its first
    statement): before it, the interpreter itself is starting, and on a loaded machine that alone can take
    longer than the shortest delay."""
    # frames enough to outlast the longest delay after start-up (16 frames of 16 spp took 0.15 s on a fast
    # machine, and the job ended before the signal came)
    scene = tiny_scene(fpk=10, w=32, h=24)
    proc = subprocess.Popen(_cmd(scene, tmp_path / "o", "--spp", "256"), env=ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while not _catches(proc.pid, signal.SIGTERM) and proc.poll() is None and time.time() < deadline:
        time.sleep(0.001)
    time.sleep(delay)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == code, (proc.returncode, err)
    assert "Traceback" not in err and "numpy" not in err.lower(), err
    assert err.strip().splitlines()[-1].startswith("shakehead: interrupted"), err


def test_a_job_waiting_for_the_folders_lock_says_so_and_stays_interruptible(tiny_scene, tmp_path):
    import fcntl
    import threading

    scene = tiny_scene(w=32, h=24)
    out = tmp_path / "o"
    (out / ".shakehead").mkdir(parents=True)
    lines: list[str] = []
    with open(out / ".shakehead" / "lock", "a+b") as held:
        fcntl.flock(held, fcntl.LOCK_EX)  # another process (here: this one) holds the folder's lock
        proc = subprocess.Popen(_cmd(scene, out), env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                text=True)
        reader = threading.Thread(target=lambda: lines.extend(proc.stderr), daemon=True)
        reader.start()
        deadline = time.time() + 120
        while time.time() < deadline and not any("waiting for" in x for x in lines):
            time.sleep(0.1)
        assert any("waiting for the folder's lock" in x for x in lines), lines
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            raise AssertionError("the wait ignored SIGINT") from None
        reader.join(timeout=10)
    assert proc.returncode == 130, lines
    assert not any("Traceback" in x for x in lines) and lines[-1].startswith("shakehead: interrupted"), lines


def test_diff_only_with_a_huge_range_is_an_error_at_once(tmp_path):
    """shakehead diff --only 0-99999999999: checked against the folders' frames, never expanded first."""
    from shakehead import api

    a = tmp_path / "a"
    api.render_job(frames=1, size=[16, 12], spp=1, out=a, video=False, review=False)
    r = run_module("shakehead.diff", str(a), str(a), "--only", "0-99999999999", timeout=120)
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip().splitlines() == [
        "shakehead: error: argument --only: frame 4 is outside this job's frames 0-3"], r.stderr


def test_ctrl_c_to_the_process_group_of_a_workers_job_stops_it_and_a_rerun_resumes(tiny_scene, tmp_path):
    """A terminal's Ctrl-C reaches the job and its local Dask workers alike: the job stops between frames
    (exit 130, one line), the workers do not die with a traceback, the job never hangs."""
    scene = tiny_scene(fpk=5, w=32, h=24)  # 20 frames
    out = tmp_path / "o"
    (out / "frames").mkdir(parents=True)
    with KillOnRename(out / "frames", "0005.png", signal.SIGINT, group=True) as kill:
        proc = subprocess.Popen(_cmd(scene, out, "--workers", "1", "--chunk", "2"), env=ENV,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
        kill.start(proc.pid)
        try:
            _, err = proc.communicate(timeout=240)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            raise AssertionError("the job hung after Ctrl-C to its process group") from None
    assert kill.fired.is_set() and proc.returncode == 130, err
    assert "Traceback" not in err and err.strip().splitlines()[-1].startswith("shakehead: interrupted"), err
    rep = _render(scene, out, "--workers", "1")
    assert rep["frames_reused"] >= 6 and rep["frames_reused"] + rep["frame_count"] == 20


def _rendered(stderr_and_stdout: str) -> int:
    line = [s for s in stderr_and_stdout.splitlines() if " frames in " in s][-1]
    return int(line.split("shakehead: ")[1].split()[0])


def _in_namespace(hostname, scene, out, *args, env=None):
    """A job in PID and UTS namespaces of its own (root): ``hostname`` as its host, pid 1 as its pid."""
    script = ('hostname "$0"; py="$1"; scene="$2"; out="$3"; shift 3; '
              'exec "$py" -m shakehead.render "$scene" --out "$out" --no-progress "$@"')
    return subprocess.Popen(["unshare", "-upf", "--mount-proc", "sh", "-c", script, hostname, sys.executable,
                             str(scene), str(out), *args], env=env or ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _two_jobs_share_the_folder(tiny_scene, tmp_path, hostnames, envs):
    import shutil

    from conftest import require

    require(shutil.which("unshare") is not None and os.geteuid() == 0, "needs root and unshare (util-linux)")
    scene = tiny_scene(fpk=8, w=40, h=30)  # 32 frames
    out = tmp_path / "o"
    procs = [_in_namespace(h, scene, out, env=e) for h, e in zip(hostnames, envs, strict=True)]
    results = [p.communicate(timeout=600) for p in procs]
    for p, (_, e) in zip(procs, results, strict=True):
        assert p.returncode == 0, e
        assert "Traceback" not in e, e
    assert sum(_rendered(o) for o, _ in results) == 32  # every frame rendered once, by one of them
    assert (out / "tiny.mp4").is_file() and len(json.loads((out / "report.json").read_text())["frames"]) == 32
    clean = tmp_path / "clean"
    _render(scene, clean)
    got, want = _pictures(out), _pictures(clean)
    assert sorted(got) == sorted(want) and len(want) == 32
    for name in want:
        np.testing.assert_array_equal(got[name], want[name], err_msg=name)
    assert not [p.name for p in (out / ".shakehead").glob("*/*.json")]  # no record, no claim left


def test_two_machines_with_one_hostname_and_pid_share_a_folder(tiny_scene, tmp_path):
    """Containers of a farm: one hostname, each job pid 1 in its own PID namespace."""
    _two_jobs_share_the_folder(tiny_scene, tmp_path, ["farm", "farm"], [ENV, ENV])


def test_a_clock_minutes_ahead_takes_no_live_job_for_dead(tiny_scene, tmp_path):
    """Two machines, one with its wall clock 130 s ahead: liveness never compares wall clocks."""
    site = tmp_path / "skew"
    site.mkdir()
    (site / "sitecustomize.py").write_text("import time\n_t = time.time\ntime.time = lambda: _t() + 130.0\n")
    ahead = dict(ENV, PYTHONPATH=f"{site}{os.pathsep}{ENV['PYTHONPATH']}",
                 SHAKEHEAD_TEST_FAULTS="renew_seconds=0.5")
    _two_jobs_share_the_folder(tiny_scene, tmp_path, ["node-a", "node-b"],
                               [dict(ENV, SHAKEHEAD_TEST_FAULTS="renew_seconds=0.5"), ahead])


def test_a_job_whose_record_vanished_writes_it_again(tiny_scene, tmp_path):
    """A record removed (by hand, or by a job with a broken view) is written again by its live job, and a
    second job then leaves that job's frames to it: every frame rendered once."""
    scene = tiny_scene(fpk=10, w=48, h=36)  # 40 frames
    out = tmp_path / "o"
    env = dict(ENV, SHAKEHEAD_TEST_FAULTS="renew_seconds=0.3")
    # frames slow enough that the job outlives a heartbeat after the record goes: at 16 spp its last 36 frames took
    # about 0.3 s on a fast machine, and its leaving wrote the record before the heartbeat found it gone
    a = subprocess.Popen(_cmd(scene, out, "--spp", "256"), env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    jobs = out / ".shakehead" / "jobs"
    _wait_for(out / "frames" / "0003.png")
    (record,) = list(jobs.glob("*.json"))
    with open(out / ".shakehead" / "lock", "a+b") as lock:  # as a job removes it: under the folder's lock,
        fcntl.flock(lock, fcntl.LOCK_EX)  # never between the heartbeat's look for it and its rewrite
        record.unlink()
    _wait_for(record, timeout=30)  # written again within a heartbeat
    b = subprocess.Popen(_cmd(scene, out, "--spp", "256"), env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    (oa, ea), (ob, eb) = a.communicate(timeout=600), b.communicate(timeout=600)
    assert a.returncode == 0 and b.returncode == 0, ea + eb
    assert "record" in ea and "written again" in ea, ea
    assert _rendered(oa) + _rendered(ob) == 40, (oa, ob)
    assert len(json.loads((out / "report.json").read_text())["frames"]) == 40


def _one_line_exit_2(r, needle):
    assert r.returncode == 2, r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("shakehead: error: ") and needle in lines[0], r.stderr
    assert "Traceback" not in r.stderr


def test_errors_a_farm_manager_reads_are_one_line_and_exit_2(tiny_scene, tmp_path):
    scene = tiny_scene(fpk=1, w=16, h=12)
    # a number beyond the range: named as given, not printed as 309 digits
    r = run_module("shakehead.render", str(scene), "--env-rotation", "1e308", "--out", str(tmp_path / "a"))
    _one_line_exit_2(r, "--env-rotation 1e+308 (environment.rotation): must be a finite number")
    # the folder's lock is a folder
    (tmp_path / "b" / ".shakehead" / "lock").mkdir(parents=True)
    r = run_module("shakehead.render", str(scene), "--out", str(tmp_path / "b"), "--no-progress")
    _one_line_exit_2(r, "cannot open the folder's lock (Is a directory)")
    # the diff's outputs: a folder is refused; a device is written in place, never replaced; a link followed
    a = tmp_path / "frames-a"
    assert run_module("shakehead.render", str(scene), "--out", str(a), "--no-progress", "--no-video").returncode == 0
    r = run_module("shakehead.diff", str(a), str(a), "--junit", str(tmp_path))
    _one_line_exit_2(r, f"--junit {tmp_path}: is a folder")
    r = run_module("shakehead.diff", str(a), str(a), "--json", "/dev/full")
    _one_line_exit_2(r, "--json /dev/full: cannot write (No space left on device)")
    assert Path("/dev/full").is_char_device()
    link = tmp_path / "link.xml"
    link.symlink_to(tmp_path / "real.xml")
    assert run_module("shakehead.diff", str(a), str(a), "--junit", str(link)).returncode == 0
    assert link.is_symlink() and "<testsuite" in (tmp_path / "real.xml").read_text()


def test_the_state_folder_removed_mid_run_is_made_again(tiny_scene, tmp_path):
    import shutil

    scene = tiny_scene(fpk=6, w=48, h=36)  # 24 frames
    out = tmp_path / "o"
    proc = subprocess.Popen(_cmd(scene, out, "--spp", "16"), env=ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    _wait_for(out / "frames" / "0003.png")
    for _ in range(100):  # the job writes claims while the tree goes: remove until it is gone
        try:
            shutil.rmtree(out / ".shakehead")
        except FileNotFoundError:
            pass
        except OSError as e:
            if e.errno != errno.ENOTEMPTY:
                raise
        if not (out / ".shakehead").exists():
            break
    else:
        pytest.fail("could not remove .shakehead/ while the job ran")
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0 and "Traceback" not in err, err
    assert len(list((out / "frames").glob("*.png"))) == 24 and (out / "tiny.mp4").is_file()


def test_a_job_started_during_anothers_final_phase_leaves_the_folder_to_it(tiny_scene, tmp_path):
    """The last job keeps its record, marked finishing, while it writes the video, report.json and the
    review page: a job that arrives meanwhile, with nothing to render, neither encodes again nor replaces
    the report with one of its own."""
    scene = tiny_scene(fpk=2, w=32, h=24)  # 8 frames
    out = tmp_path / "o"
    a = subprocess.Popen(_cmd(scene, out), env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    jobs = out / ".shakehead" / "jobs"
    deadline = time.time() + 120
    finishing = False
    while time.time() < deadline and not finishing and a.poll() is None:
        for f in jobs.glob("*.json") if jobs.is_dir() else ():
            try:
                finishing = finishing or json.loads(f.read_text()).get("finishing") is True
            except (OSError, ValueError):
                pass
        time.sleep(0.01)
    assert finishing, "the last job's record was never marked finishing"
    import fcntl

    with open(out / ".shakehead" / "lock", "a+b") as lock:  # past its leave (it takes the lock next in done())
        fcntl.flock(lock, fcntl.LOCK_EX)
        a.send_signal(signal.SIGSTOP)  # held in its final phase while the second job comes and goes
    try:
        r = run_module("shakehead.render", str(scene), "--out", str(out), "--no-progress", timeout=120)
    finally:
        a.send_signal(signal.SIGCONT)
    oa, ea = a.communicate(timeout=120)
    assert a.returncode == 0 and r.returncode == 0, ea + r.stderr
    assert "is finishing this folder" in r.stderr, r.stderr
    assert json.loads((out / "report.json").read_text())["frame_count"] == 8  # the job that rendered them
    assert not list(jobs.glob("*.json"))


def test_a_video_not_written_says_which_frames_and_why(tiny_scene, tmp_path):
    scene = tiny_scene(fpk=2, w=32, h=24)  # 8 frames
    out = tmp_path / "o"
    _render(scene, out, "--only", "0-3", "--spp", "8")
    r = run_module("shakehead.render", str(scene), "--out", str(out), "--no-progress", "--force", "--only", "4-7")
    assert r.returncode == 0, r.stderr
    assert ("video not written: frames 0-3 on disk were rendered with other settings (render them again with "
            "these: --force --only 0-3)") in r.stderr, r.stderr


@pytest.mark.parametrize("size, needles", [("24k", ("cannot write transforms.json and the plots (No space left",)),
                                           # mid-frames the disk fills at a frame (the writer thread) or at the
                                           # next frame's claim (this thread), whichever writes first
                                           ("200k", ("(disk full?)", "cannot write (No space left on device)"))],
                         ids=["at-start", "mid-frames"])
def test_a_full_disk_at_start_or_mid_job_is_one_line_and_leaves_nothing_half_written(tiny_scene, tmp_path, size,
                                                                                      needles):
    """The output folder on a tiny tmpfs (a mount namespace of its own: root): a one-line error with exit
    code 2, and no partial file under any name."""
    import shutil

    from conftest import require

    require(shutil.which("unshare") is not None and os.geteuid() == 0, "needs root and unshare (util-linux)")
    scene = tiny_scene(w=32, h=24)
    disk = tmp_path / "disk"
    disk.mkdir()
    script = ('mount -t tmpfs -o size="$0" tmpfs "$1" || exit 99; "$2" -m shakehead.render "$3" --out "$1/o" '
              '--no-progress; code=$?; find "$1/o" -name ".*partial*"; exit $code')
    r = subprocess.run(["unshare", "-m", "sh", "-c", script, size, str(disk), sys.executable, str(scene)], env=ENV,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2, r.stdout + r.stderr
    assert r.stdout.strip() == "", f"partial files left: {r.stdout}"
    lines = r.stderr.strip().splitlines()
    assert lines[-1].startswith("shakehead: error: ") and any(n in lines[-1] for n in needles), r.stderr
    assert "Traceback" not in r.stderr


def test_frames_held_by_a_stopped_job_give_exit_code_3(tiny_scene, tmp_path):
    """A job stopped (SIGSTOP) mid-frame holds its claim: a second job renders the rest, says which frames
    nobody renders and why, and exits 3, not 0. Once the first goes on, the folder completes."""
    scene = tiny_scene(fpk=4, w=64, h=48)  # 16 frames
    out = tmp_path / "o"
    a = subprocess.Popen(_cmd(scene, out, "--spp", "64"), env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    _wait_for(out / "frames" / "0002.png")
    import fcntl

    with open(out / ".shakehead" / "lock", "a+b") as lock:  # stopped outside the lock (it holds it for a claim)
        fcntl.flock(lock, fcntl.LOCK_EX)
        a.send_signal(signal.SIGSTOP)
    try:
        r = run_module("shakehead.render", str(scene), "--out", str(out), "--no-progress", "--spp", "64", timeout=300)
    finally:
        a.send_signal(signal.SIGCONT)
    a.communicate(timeout=300)
    assert r.returncode == 3, r.stderr
    assert "which is stopped: nobody renders them until it goes on (SIGCONT) or ends" in r.stderr, r.stderr
    assert a.returncode == 0
    assert len(list((out / "frames").glob("*.png"))) == 16 and (out / "tiny.mp4").is_file()


def test_the_folder_turning_read_only_mid_job_is_one_line(tiny_scene, tmp_path):
    """The output folder's file system remounted read-only between two frames (a tmpfs in a mount namespace:
    root): one line, exit 2, no traceback (once two chained OSErrors on .shakehead/lock)."""
    import shutil

    from conftest import require

    require(shutil.which("unshare") is not None and os.geteuid() == 0, "needs root and unshare (util-linux)")
    scene = tiny_scene(fpk=8, w=32, h=24)
    disk = tmp_path / "disk"
    disk.mkdir()
    # no video: a file open for writing would keep the remount from happening ("busy")
    script = ('mount -t tmpfs -o size=50m tmpfs "$0" || exit 99; '
              '"$1" -m shakehead.render "$2" --out "$0/o" --no-progress --no-video --spp 32 & pid=$!; '
              'while [ ! -f "$0/o/frames/0003.png" ]; do sleep 0.01; done; '
              'n=0; until mount -o remount,ro "$0" 2>/dev/null; do n=$((n+1)); [ $n -gt 5000 ] && exit 98; '
              'sleep 0.002; done; wait $pid')
    r = subprocess.run(["unshare", "-m", "sh", "-c", script, str(disk), sys.executable, str(scene)], env=ENV,
                       capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert r.returncode == 2, r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert lines[-1].startswith("shakehead: error: ") and "not writable" in lines[-1], r.stderr
    assert "Traceback" not in r.stderr


def test_damaged_and_garbage_job_records_never_stop_a_job(tiny_scene, tmp_path):
    """A live record with a NaN or 1e300 start time or null settings is read as what it says it can; a file
    that is no record at all, older than the lease, is removed."""
    scene = tiny_scene(fpk=1, w=16, h=12)
    out = tmp_path / "o"
    jobs = out / ".shakehead" / "jobs"
    jobs.mkdir(parents=True)
    base = {"host": "farm-node-7", "pid": 7, "pid_start": None, "key": "k", "track_hash": "t", "token": "x",
            "machine": "elsewhere", "beat": 0}
    (jobs / "farm-node-7-7-x.json").write_text(json.dumps({**base, "started": float("nan"), "settings": None}))
    (jobs / "farm-node-7-8-y.json").write_text(json.dumps({**base, "pid": 8, "token": "y", "started": 1e300}))
    garbage = jobs / "garbage.json"
    garbage.write_text("{not json")
    old = time.time() - 10_000
    os.utime(garbage, (old, old))
    r = run_module("shakehead.render", str(scene), "--out", str(out), "--no-progress", "--force")
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
    assert "is still rendering this folder" in r.stderr  # the live records of another machine, read
    assert not garbage.exists()


def test_the_disk_check_runs_outside_the_folders_lock(folder_plan_lock):
    p = folder_plan_lock
    import fcntl

    from shakehead.job import claims

    seen = []

    def conflict():
        with open(p.out_dir / ".shakehead" / "lock", "a+b") as f:  # another process's view: free?
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
                seen.append("free")
                fcntl.flock(f, fcntl.LOCK_UN)
            except BlockingIOError:
                seen.append("held")
        return None

    f = claims.SharedFolder(p)
    f.join(conflict=conflict)
    f.leave()
    assert seen == ["free"]


@pytest.fixture
def folder_plan_lock(tiny_scene, tmp_path):
    from shakehead.job import plan as planning
    from shakehead.scene.parse import load_scene

    p = planning.plan(load_scene(tiny_scene(fpk=1)), tmp_path / "o")
    (p.out_dir / ".shakehead").mkdir(parents=True, exist_ok=True)
    return p


def test_env_errors_name_the_flag_never_the_installed_scene_file(tmp_path):
    head = str(ROOT / "scenes" / "head.ply")
    for env, needle in (("/nonexistent/sky.hdr", "--env /nonexistent/sky.hdr (environment.file): environment "
                                                 "file not found"),
                        (str(tmp_path), f"--env {tmp_path} (environment.file): must be a lat-long .exr or .hdr"),
                        ("bogus", "--env bogus: neither a preset (studio, product")):
        r = run_module("shakehead.render", "--mesh", head, "--env", env, "--out", str(tmp_path / "o"))
        _one_line_exit_2(r, needle)
        assert "data/scenes" not in r.stderr and "shakehead.toml" not in r.stderr
