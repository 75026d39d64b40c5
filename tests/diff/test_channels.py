"""The diff of a frame's extra channels on a real render: a changed depth, mask or flow fails its frame."""

import shutil

import numpy as np
import pytest

from conftest import run_module, tiny_text
from shakehead import api
from shakehead.output import frames


@pytest.fixture(scope="module")
def passes(tmp_path_factory):
    base = tmp_path_factory.mktemp("channels")
    scene = base / "tiny.toml"
    scene.write_text(tiny_text("tiny", 1, 32, 24))
    out = base / "o"
    r = run_module("shakehead.render", str(scene), "--out", str(out), "--no-progress", "--no-video",
                   "--passes", "depth,mask,flow,normal")
    assert r.returncode == 0, r.stderr
    return out


def _changed(src, dst, channel, change):
    """A copy of ``src`` whose frame 1 has ``change`` applied to ``channel`` (the colour untouched)."""
    shutil.copytree(src, dst)
    path = dst / "frames" / "0001.exr"
    ch, attrs = frames.read_channels(path)
    rgb = np.stack([ch.pop(c) for c in "RGB"], axis=2)
    ch[channel] = change(ch[channel].copy())
    frames.write_exr(path, rgb, attrs, extra=ch)
    return dst


def test_a_folder_against_itself_passes(passes):
    assert api.diff_folders(passes, passes).passed


@pytest.mark.parametrize("channel, change", [
    ("Z", lambda z: np.where(np.isfinite(z), z * 1.001, z)),  # the object 0.1% further away
    ("mask", lambda m: np.where(m == 1, np.float32(0.75), m)),  # covered pixels only partly covered
    ("flow.u", lambda u: u + np.float32(0.5)),  # the motion half a pixel off
    ("back.v", lambda v: -v),  # backward flow pointing forward
], ids=["depth", "mask", "flow", "back"])
def test_a_changed_geometry_pass_fails_that_frame(passes, tmp_path, channel, change):
    test = _changed(passes, tmp_path / "t", channel, change)
    res = api.diff_folders(passes, test)
    assert res.failed_frames == [1]
    bad = next(d for d in res.frames if d.index == 1)
    assert any(f.startswith(f"channel {channel}:") and "must match exactly" in f for f in bad.failures), bad.failures
    r = run_module("shakehead.diff", str(passes), str(test))
    assert r.returncode == 1 and f"channel {channel}" in r.stdout


def test_a_missing_channel_fails(passes, tmp_path):
    test = tmp_path / "t"
    shutil.copytree(passes, test)
    path = test / "frames" / "0002.exr"
    ch, attrs = frames.read_channels(path)
    rgb = np.stack([ch.pop(c) for c in "RGB"], axis=2)
    del ch["mask"]
    frames.write_exr(path, rgb, attrs, extra=ch)
    res = api.diff_folders(passes, test)
    assert res.failed_frames == [2]
    assert any("only in GOLDEN ['mask']" in f for d in res.frames for f in d.failures)
