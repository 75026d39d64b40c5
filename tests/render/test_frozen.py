"""The frozen render call: recorded once, replayed with the moved object and each frame's seed."""

import json

import numpy as np
import pytest

from conftest import run_module
from shakehead.output import frames
from shakehead.render import frozen


def test_long_jobs_freeze_short_ones_and_scalar_do_not(monkeypatch):
    monkeypatch.delenv(frozen.ENV, raising=False)
    assert frozen.enabled("llvm_ad_rgb", frozen.MIN_FRAMES) and not frozen.enabled("llvm_ad_rgb", 8)
    assert not frozen.enabled("scalar_rgb", 10_000)
    monkeypatch.setenv(frozen.ENV, "1")
    assert frozen.enabled("llvm_ad_rgb", 8) and not frozen.enabled("scalar_rgb", 8)
    monkeypatch.setenv(frozen.ENV, "0")
    assert not frozen.enabled("llvm_ad_rgb", 10_000)


@pytest.mark.parametrize("integrator, extra", [("lights", []), ("path", ["--alpha", "--passes", "albedo,normal"])])
def test_a_frozen_job_is_the_traced_job_bit_for_bit(tmp_path, tiny_scene, integrator, extra):
    """Every frame (every channel) of a frozen job equals the job traced frame by frame; nothing compiles
    after frame 0."""
    scene = tiny_scene(w=40, h=30)
    out = {}
    for mode in ("1", "0"):
        out[mode] = tmp_path / f"freeze-{mode}"
        r = run_module("shakehead.render", str(scene), "--integrator", integrator, *extra, "--out", str(out[mode]),
                       "--no-progress", "--no-video", env={frozen.ENV: mode})
        assert r.returncode == 0, r.stderr
    report = json.loads((out["1"] / "report.json").read_text())
    assert [f["kernels_compiled"] for f in report["frames"]][1:] == [0] * 7
    for i in range(8):
        a, _ = frames.read_channels(out["1"] / "frames" / f"{i:04d}.exr")
        b, _ = frames.read_channels(out["0"] / "frames" / f"{i:04d}.exr")
        assert sorted(a) == sorted(b) and all(np.array_equal(a[c], b[c]) for c in a), i
    first, second = (frames.read_exr(out["1"] / "frames" / f"{i:04d}.exr")[0] for i in (0, 1))
    assert not np.array_equal(first, second)  # each frame its own pose and seed, not a replay of frame 0
