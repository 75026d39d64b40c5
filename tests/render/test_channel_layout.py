"""The channel layout of a render: one object cuts every stack, and the passes are right under every ground."""

import numpy as np
import pytest

import shakehead
from assets import textured_plane_glb
from shakehead.errors import RenderError
from shakehead.output import frames as frames_io
from shakehead.render.channels import CATCHER_CHANNELS, INDIRECT_CHANNELS, ChannelLayout

PASSES = "albedo,normal,uv,depth,mask"
COMPARED = ("albedo.R", "albedo.G", "albedo.B", "N.X", "N.Y", "N.Z", "uv.U", "uv.V", "Z")


def test_split_finds_each_part_in_either_film_width():
    layout = ChannelLayout(alpha=True, catcher=True, aovs=("normal", "uv"))
    h, w = 2, 3
    rgba = [np.full((h, w), v, np.float32) for v in (0.1, 0.2, 0.3, 0.9)]
    catcher = [np.full((h, w), 10 + k, np.float32) for k in range(len(CATCHER_CHANNELS))]
    aovs = [np.full((h, w), 100 + k, np.float32) for k in range(5)]
    for stack in (np.stack(rgba + catcher + aovs, -1), np.stack(rgba + catcher + catcher + aovs, -1)):
        parts = layout.split(stack)
        assert parts.rgb[0, 0].tolist() == pytest.approx([0.1, 0.2, 0.3])
        assert parts.alpha[0, 0] == pytest.approx(0.9)
        assert parts.catcher[0, 0].tolist() == list(range(10, 17))
        assert {c: float(v[0, 0]) for c, v in parts.aovs.items()} == {
            "N.X": 100, "N.Y": 101, "N.Z": 102, "uv.U": 103, "uv.V": 104}
    with pytest.raises(RenderError, match="returned 12 channels"):
        layout.split(np.zeros((h, w, 12), np.float32))


def test_split_finds_the_indirect_light_after_the_catchers_channels_in_either_film_width():
    layout = ChannelLayout(alpha=True, catcher=True, aovs=("uv",), indirect=True)
    h, w = 2, 3
    rgba = [np.full((h, w), v, np.float32) for v in (0.1, 0.2, 0.3, 0.9)]
    inner = [np.full((h, w), 10 + k, np.float32) for k in range(len(CATCHER_CHANNELS) + len(INDIRECT_CHANNELS))]
    aovs = [np.full((h, w), 100 + k, np.float32) for k in range(2)]
    for stack in (np.stack(rgba + inner + aovs, -1), np.stack(rgba + inner + inner + aovs, -1)):
        parts = layout.split(stack)
        assert parts.catcher[0, 0].tolist() == list(range(10, 17))
        assert parts.indirect[0, 0].tolist() == [17, 18, 19]
        assert [g[0, 0].tolist() for g in parts.guides] == [[20, 21, 22], [23, 24, 25]]  # albedo, normal
        assert {c: float(v[0, 0]) for c, v in parts.aovs.items()} == {"uv.U": 100, "uv.V": 101}
    plain = ChannelLayout(alpha=False, catcher=False).split(np.zeros((h, w, 3), np.float32))
    assert plain.indirect is None and plain.guides is None


def _object_passes(tmp_path, ground, **extra):
    asset = textured_plane_glb(tmp_path / "plane.glb")
    shakehead.render_job(None, mesh=asset, turntable=True, frames=8, only=[1], size=[40, 40], spp=4,
                         passes=PASSES, ground=ground, out=tmp_path / ground, video=False, review=False, **extra)
    channels, _ = frames_io.read_channels(tmp_path / ground / "frames" / "0001.exr")
    return channels


@pytest.mark.parametrize("extra", [{}, {"adaptive": True, "max_spp": 16}], ids=["fixed", "adaptive"])
def test_the_objects_passes_agree_under_every_ground(tmp_path, extra):
    runs = {g: _object_passes(tmp_path, g, **extra) for g in ("shadow", "visible", "none")}
    # the object's inner pixels in every run: silhouettes mix in what lies behind (the ground's own albedo)
    inner = np.logical_and.reduce([r["mask"] >= 0.999 for r in runs.values()])
    inner[1:-1, 1:-1] &= inner[:-2, 1:-1] & inner[2:, 1:-1] & inner[1:-1, :-2] & inner[1:-1, 2:]
    assert inner.sum() > 100, "the plane should fill much of the frame"
    for c in COMPARED:
        means = {g: float(r[c][inner].mean()) for g, r in runs.items()}
        assert means["shadow"] == pytest.approx(means["none"], abs=0.02), (c, means)
        assert means["visible"] == pytest.approx(means["none"], abs=0.02), (c, means)
    assert float(runs["none"]["N.Z"][inner].mean()) > 0.5  # the plane faces the camera
