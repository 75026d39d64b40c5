"""The test suite's fault injection (SHAKEHEAD_TEST_FAULTS): parsed defensively, harmless when malformed."""

import os
import subprocess
import sys

from conftest import ROOT
from shakehead import _faults
from shakehead.output import frames

MALFORMED = "worker_exit=five:/tmp/x, bogus, fastpath_mismatch=yes, =, worker_exit"


def test_known_faults_are_read(monkeypatch):
    monkeypatch.setenv(_faults.ENV, "fastpath_mismatch, worker_exit=5:/tmp/m:x")
    assert _faults.fault("fastpath_mismatch") == "" and _faults.fault("worker_exit") == "5:/tmp/m:x"
    monkeypatch.delenv(_faults.ENV)
    assert _faults.fault("fastpath_mismatch") is None and _faults.fault("worker_exit") is None


def test_malformed_items_are_ignored_with_one_line(monkeypatch, capsys):
    monkeypatch.setenv(_faults.ENV, MALFORMED + ",fastpath_mismatch")
    assert _faults.fault("worker_exit") is None and _faults.fault("fastpath_mismatch") == ""
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "ignoring malformed SHAKEHEAD_TEST_FAULTS" in err[0] and "'bogus'" in err[0]


def test_a_malformed_value_does_not_break_a_render(tiny_scene, tmp_path):
    out = tmp_path / "o"
    env = dict(os.environ, PYTHONPATH=str(ROOT), **{_faults.ENV: MALFORMED})
    r = subprocess.run([sys.executable, "-m", "shakehead.render", str(tiny_scene(fpk=1)), "--out", str(out),
                        "--no-progress", "--no-video"], env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr and "ignoring malformed SHAKEHEAD_TEST_FAULTS" in r.stderr
    assert sorted(p.name for p in (out / "frames").glob("*.exr")) == [f"{i:04d}.exr" for i in range(4)]
    rgb, _ = frames.read_exr(out / "frames" / "0000.exr")
    assert rgb.mean() > 0
