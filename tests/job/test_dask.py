"""Dask: a real LocalCluster renders the same frames as one process, survives a dying worker."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT, require, require_module, run_module
from shakehead.output import frames
from shakehead.output.video import count_frames


@pytest.fixture(autouse=True)
def _distributed():
    require_module("distributed")


def test_local_cluster_is_bit_identical_to_one_process(tiny_scene, tmp_path):
    scene = tiny_scene(fpk=3)  # 12 frames
    one, two = tmp_path / "one", tmp_path / "two"
    r = run_module("shakehead.render", str(scene), "--out", str(one), "--no-progress")
    assert r.returncode == 0, r.stderr
    r = run_module("shakehead.render", str(scene), "--out", str(two), "--no-progress", "--workers", "2", "--chunk", "4")
    assert r.returncode == 0, r.stderr
    rep = json.loads((two / "report.json").read_text())
    assert len({f["worker"] for f in rep["frames"]}) == 2  # both workers took part
    for i in range(12):
        a, _ = frames.read_exr(one / "frames" / f"{i:04d}.exr")
        b, _ = frames.read_exr(two / "frames" / f"{i:04d}.exr")
        np.testing.assert_array_equal(a, b)
    assert count_frames(two / "tiny.mp4")[0] == 12


def test_dead_worker_is_replaced_and_its_frames_retried(tiny_scene, tmp_path):
    scene = tiny_scene(fpk=2)  # 8 frames
    out = tmp_path / "o"
    marker = tmp_path / "died"
    env = dict(os.environ, PYTHONPATH=str(ROOT), SHAKEHEAD_TEST_FAULTS=f"worker_exit=5:{marker}")
    r = subprocess.run([sys.executable, "-m", "shakehead.render", str(scene), "--out", str(out), "--no-progress",
                        "--workers", "2", "--chunk", "2", "--retries", "2"],
                       env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert marker.exists()  # a worker did die at frame 5
    rep = json.loads((out / "report.json").read_text())
    assert rep["failed_frames"] == [] and sorted(f["index"] for f in rep["frames"]) == list(range(8))
    assert count_frames(out / "tiny.mp4")[0] == 8


def test_failures_beyond_retries_are_reported_by_frame(tiny_scene, tmp_path):
    scene = tiny_scene(fpk=2)
    out = tmp_path / "o"
    marker = tmp_path / "died"
    env = dict(os.environ, PYTHONPATH=str(ROOT), SHAKEHEAD_TEST_FAULTS=f"worker_exit=5:{marker}")
    r = subprocess.run([sys.executable, "-m", "shakehead.render", str(scene), "--out", str(out), "--no-progress",
                        "--workers", "1", "--chunk", "2", "--retries", "0", "--no-video"],
                       env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 1
    assert "frame 4 failed" in r.stderr and "frame 5 failed" in r.stderr
    rep = json.loads((out / "report.json").read_text())
    failed = {f["index"] for f in rep["failed_frames"]}
    assert {4, 5} <= failed  # and any chunk that was queued on the dead worker
    assert all("KilledWorker" in f["error"] for f in rep["failed_frames"])
    assert failed | {f["index"] for f in rep["frames"]} == set(range(8))


def test_without_dask_the_flags_say_how_to_install(tiny_scene, tmp_path):
    code = ("import sys; sys.modules['distributed'] = None; sys.modules['dask'] = None\n"
            "from shakehead.render.__main__ import main\n"
            f"sys.exit(main([{str(tiny_scene())!r}, '--out', {str(tmp_path / 'o')!r}, '--workers', '2']))\n")
    r = subprocess.run([sys.executable, "-c", code], env=dict(os.environ, PYTHONPATH=str(ROOT)),
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "pip install 'shakehead[dask]'" in r.stderr and "Traceback" not in r.stderr


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def isolated_cluster(tmp_path):
    """A Dask scheduler, and one worker in its own mount namespace with an empty tmpfs over ``tmp_path``:
    the worker sees neither the client's mesh nor its output folder (a cluster without a shared disk)."""
    import shutil

    require(os.geteuid() == 0 and shutil.which("unshare") is not None,
            "needs root and unshare(1) for a private mount namespace")
    port = _free_port()
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    logs = tmp_path.parent / f"{tmp_path.name}-logs"
    logs.mkdir()
    sched = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                              "--port", str(port), "--no-dashboard"], env=env,
                             stdout=open(logs / "scheduler.log", "w"), stderr=subprocess.STDOUT)
    hide = f"mount -t tmpfs shakehead-test-empty {tmp_path}"
    worker = subprocess.Popen(["unshare", "-m", "--propagation", "private", "sh", "-c",
                               f"{hide} && exec {sys.executable} -m distributed.cli.dask_worker "
                               f"tcp://127.0.0.1:{port} --nthreads 1 --nworkers 1 --no-dashboard"],
                              env=env, stdout=open(logs / "worker.log", "w"), stderr=subprocess.STDOUT)
    from distributed import Client

    try:
        client = Client(f"tcp://127.0.0.1:{port}", timeout="30s")
        client.wait_for_workers(1, timeout=60)
        yield f"tcp://127.0.0.1:{port}", client
        client.close()
    finally:
        for p in (worker, sched):
            p.terminate()
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def test_workers_without_a_shared_disk(tiny_scene, tmp_path, isolated_cluster):
    address, client = isolated_cluster
    scene = tiny_scene(fpk=2)  # 8 frames; the scene and its mesh copy live under tmp_path
    mesh = tmp_path / "assets" / "head.ply"
    mesh.parent.mkdir()
    mesh.write_bytes((ROOT / "scenes" / "head.ply").read_bytes())
    scene.write_text(scene.read_text().replace((ROOT / "scenes" / "head.ply").as_posix(), mesh.as_posix()))
    # the worker really cannot see the client's folders
    assert client.run(os.path.exists, str(mesh)) == {w: False for w in client.scheduler_info()["workers"]}
    out, local = tmp_path / "remote", tmp_path / "local"
    r = run_module("shakehead.render", str(scene), "--out", str(out), "--no-progress", "--scheduler", address)
    assert r.returncode == 0, r.stderr
    rep = json.loads((out / "report.json").read_text())
    assert rep["failed_frames"] == [] and rep["frame_count"] == 8 and rep["shared_output"] is False
    assert count_frames(out / "tiny.mp4")[0] == 8
    r = run_module("shakehead.render", str(scene), "--out", str(local), "--no-progress", "--no-video")
    assert r.returncode == 0, r.stderr
    for i in range(8):  # the frames the client wrote from the worker's pixels are the local ones
        a, attrs = frames.read_exr(out / "frames" / f"{i:04d}.exr")
        b, _ = frames.read_exr(local / "frames" / f"{i:04d}.exr")
        np.testing.assert_array_equal(a, b)
        assert attrs["frame"] == i
    # --shared-output asks the worker to write into a folder it cannot see: every frame fails, by number
    shared = tmp_path / "shared"
    r = run_module("shakehead.render", str(scene), "--out", str(shared), "--no-progress", "--no-video",
                   "--scheduler", address, "--shared-output", "--retries", "0")
    assert r.returncode == 1
    assert all(f"frame {i} failed" in r.stderr for i in range(8)), r.stderr


def test_textured_asset_reaches_workers_without_a_shared_disk(tmp_path, isolated_cluster):
    """The worker gets the asset's textures with the mesh (it cannot read the .obj, .mtl or .png)."""
    from assets import textured_plane_obj

    address, _ = isolated_cluster
    mesh = textured_plane_obj(tmp_path / "asset")
    common = ["--mesh", str(mesh), "--turntable", "--frames", "4", "--size", "24x24", "--spp", "4",
              "--no-progress", "--no-video"]
    r = run_module("shakehead.render", *common, "--out", str(tmp_path / "remote"), "--scheduler", address)
    assert r.returncode == 0, r.stderr
    r = run_module("shakehead.render", *common, "--out", str(tmp_path / "local"))
    assert r.returncode == 0, r.stderr
    for i in range(4):
        a, _ = frames.read_exr(tmp_path / "remote" / "frames" / f"{i:04d}.exr")
        b, _ = frames.read_exr(tmp_path / "local" / "frames" / f"{i:04d}.exr")
        np.testing.assert_array_equal(a, b)
        if i == 0:  # facing the camera: the texture's colours, not one flat material
            assert np.ptp(a[..., 0]) > 0.1 and np.ptp(a[..., 2]) > 0.1


def test_a_worker_with_two_threads_renders_the_right_poses(tiny_scene, tmp_path, monkeypatch):
    """Two threads of one worker share its one Mitsuba scene: their frames still equal one process's
    (unserialized, the two tasks' poses interleave: wrong frames, or a crashed or hung worker)."""
    import logging

    from distributed import LocalCluster

    monkeypatch.setenv("PYTHONPATH", str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    scene = tiny_scene(fpk=3)  # 12 frames
    local, remote = tmp_path / "local", tmp_path / "remote"
    r = run_module("shakehead.render", str(scene), "--out", str(local), "--no-progress", "--no-video")
    assert r.returncode == 0, r.stderr
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster:
        try:
            r = run_module("shakehead.render", str(scene), "--out", str(remote), "--no-progress", "--no-video",
                           "--scheduler", cluster.scheduler_address, "--chunk", "1", "--retries", "0", timeout=150)
        except subprocess.TimeoutExpired:
            pytest.fail("the two-thread worker hung")
    assert r.returncode == 0, r.stderr
    rep = json.loads((remote / "report.json").read_text())
    assert rep["failed_frames"] == [] and sorted(f["index"] for f in rep["frames"]) == list(range(12))
    for i in range(12):
        a, _ = frames.read_exr(local / "frames" / f"{i:04d}.exr")
        b, _ = frames.read_exr(remote / "frames" / f"{i:04d}.exr")
        np.testing.assert_array_equal(a, b, err_msg=f"frame {i}")
