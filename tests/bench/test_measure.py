"""The benchmark's plumbing, without its long runs: child processes and the records built from them."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT
from shakehead.bench import __main__ as bench_main, measure
from shakehead.bench.measure import memory_record

#: a sitecustomize that makes every Python started with it write 200 KB to stderr first
SPEW = "import sys\nsys.stderr.write('x' * 200_000 + '\\n')\nsys.stderr.flush()\n"

CHILD = """
import json, sys
from pathlib import Path
from shakehead.bench.measure import child_report
rep, rss = child_report(sys.argv[2:], Path(sys.argv[1]))
print(json.dumps([rep["frame_count"], rss]))
"""


def test_child_report_survives_a_child_that_writes_much_to_stderr(tmp_path):
    """A child stderr read only after the child ends must not be a pipe: 64 KiB fill it and the child blocks."""
    site = tmp_path / "site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(SPEW)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), str(site)]))
    args = ["--frames", "1", "--only", "0", "--size", "8x8", "--spp", "1", "--no-video"]
    try:
        r = subprocess.run([sys.executable, "-c", CHILD, str(tmp_path / "out"), *args], env=env,
                           capture_output=True, text=True, timeout=120)
    except subprocess.TimeoutExpired:
        pytest.fail("child_report hung on a child that wrote 200 KB to stderr")
    assert r.returncode == 0, r.stderr[-2000:]
    frames, rss = json.loads(r.stdout.strip().splitlines()[-1])
    assert frames == 1 and rss > 10_000  # KiB: a Python with numpy and Mitsuba loaded


def test_child_report_names_the_childs_error(tmp_path):
    from shakehead.bench.measure import child_report

    with pytest.raises(RuntimeError, match="child render failed: .*--frames"):
        child_report(["--frames", "0"], tmp_path / "out")


def test_memory_record_takes_each_runs_frames_from_its_report():
    short = ({"track_frames": 35, "frame_count": 35}, 200 * 1024)
    long = ({"track_frames": 700, "frame_count": 700}, 250 * 1024)
    assert memory_record(short, long) == {"short_frames": 35, "short": 200.0, "long_frames": 700, "long": 250.0}


def _fake_result(label):
    s = {"first": 1.0, "median": 0.1, "p10": 0.09, "p90": 0.11, "total": 1.0}
    return {"mesh": label, "faces": 5120, "limit": s, "naive": s, "shakehead": s, "shakehead_standard": s,
            "shakehead_over_limit": 1.0, "shakehead_over_limit_total": 1.0, "shakehead_standard_over_limit": 1.0,
            "naive_over_shakehead": 1.0, "kernels_compiled_after_first_frame": 0,
            "write_cpu_seconds_per_frame": 0.001, "update_ms": {"standard": 1.0, "fast": 0.5}, "rounds": 3,
            "shakehead_standard_over_limit_total": 1.0, "writer_wait_ms": {"mean": 0.1, "max": 1.0},
            "write_ms": {"cpu": 20.0, "wall": 15.0},
            "instance_update": {"path": "fast", "reason": "self-check passed in 100 ms"}}


def test_bench_writes_the_memory_runs_real_frame_counts(tmp_path, monkeypatch, capsys):
    """A scene whose track is not 4 keys long: the record follows the reports, not 20 and 400."""
    def child_report(args, out, env=None):  # 7 frames per --frames, as a 7-key loop would have
        n = int(args[args.index("--frames") + 1])
        return {"startup_seconds": 0.5, "track_frames": 7 * n, "frame_count": 7 * n}, 1024 * (100 + n)

    monkeypatch.setattr(bench_main, "child_report", child_report)
    monkeypatch.setattr(measure, "child_report", child_report)
    monkeypatch.setattr(bench_main, "bench_mesh", lambda label, *a, **k: _fake_result(label))
    out = tmp_path / "bench.json"
    assert bench_main.main(["--meshes", "small", "--no-dask", "--no-clean", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["peak_rss_mib"] == {"short_frames": 35, "short": 105.0, "long_frames": 700, "long": 200.0}
    assert "peak RSS: 35 frames 105 MiB, 700 frames 200 MiB" in capsys.readouterr().out


def test_startup_is_measured_cold_then_warm_in_one_new_kernel_cache(tmp_path, monkeypatch, capsys):
    """Cold: a kernel cache folder of its own, still empty; warm: the same folder after the cold run."""
    runs = []

    def child_report(args, out, env=None):
        if env:
            cache = Path(env["DRJIT_CACHE_DIR"])
            runs.append((out.name, cache, cache.exists()))
            cache.mkdir(exist_ok=True)  # what the child's Dr.Jit does
        return {"startup_seconds": 3.0 if len(runs) == 1 else 1.5, "track_frames": 4, "frame_count": 4}, 1024

    monkeypatch.setattr(measure, "child_report", child_report)
    assert measure.startup_record(["--frames", "1"], tmp_path) == {"cold": 3.0, "warm": 1.5}
    assert [(name, existed) for name, _, existed in runs] == [("startup-cold", False), ("startup-warm", True)]
    assert runs[0][1] == runs[1][1] and runs[0][1].is_relative_to(tmp_path)
    monkeypatch.setattr(bench_main, "child_report", child_report)
    monkeypatch.setattr(bench_main, "bench_mesh", lambda label, *a, **k: _fake_result(label))
    runs.clear()
    assert bench_main.main(["--meshes", "small", "--no-dask", "--no-clean"]) == 0
    assert "3.00 s cold (an empty kernel cache" in capsys.readouterr().out
