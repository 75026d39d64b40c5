"""--view and --exposure end to end, through the real Mitsuba: the PNGs, the video and the review page go
through the view transform, the EXRs stay linear and bit-identical, stale PNGs are never kept."""

import base64
import json

import numpy as np
import pytest

from conftest import run_module, tiny_text
from shakehead.output import frames, view

FRAMES = 4  # tiny_scene(fpk=1): 4 keys on a loop


def _render(scene, out, *flags):
    return run_module("shakehead.render", str(scene), "--out", str(out), "--no-progress", *flags)


def _luma_psnr(a, b):
    luma = np.array([0.299, 0.587, 0.114])
    mse = float(np.mean((a.astype(np.float64) @ luma - b.astype(np.float64) @ luma) ** 2))
    return 10 * np.log10(255.0**2 / mse) if mse > 0 else float("inf")


def _pngs(out):
    return [frames.read_png(out / "frames" / f"{i:04d}.png") for i in range(FRAMES)]


def _exrs(out):
    return [frames.read_exr(out / "frames" / f"{i:04d}.exr")[0] for i in range(FRAMES)]


def _agx_pngs_match_exrs(out):
    for png, exr in zip(_pngs(out), _exrs(out), strict=True):
        diff = np.abs(png.astype(int) - view.display8(exr, "agx", 1.0).astype(int))
        if diff.max() > 1:
            return False
    return True


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """One tiny job rendered with --view standard and the same with --view agx --exposure 1."""

    tmp = tmp_path_factory.mktemp("view")
    scene = tmp / "tiny.toml"
    scene.write_text(tiny_text("tiny", 1, 32, 24))
    std, agx = tmp / "standard", tmp / "agx"
    r = _render(scene, std, "--view", "standard")
    assert r.returncode == 0, r.stderr
    r = _render(scene, agx, "--view", "agx", "--exposure", "1")
    assert r.returncode == 0, r.stderr
    return scene, std, agx


def test_pngs_are_the_view_of_the_exrs_and_the_exrs_unchanged(runs):
    _, std, agx = runs
    for a, s in zip(_exrs(agx), _exrs(std), strict=True):
        np.testing.assert_array_equal(a, s)  # linear, bit for bit: the view acts on the pictures only
    assert _agx_pngs_match_exrs(agx)
    for png, exr in zip(_pngs(std), _exrs(std), strict=True):
        np.testing.assert_array_equal(png, frames.to_srgb8(exr))
    assert any(np.any(a != s) for a, s in zip(_pngs(agx), _pngs(std), strict=True))


def test_video_shows_the_view(runs):
    import av

    _, std, agx = runs
    with av.open(str(agx / "tiny.mp4")) as c:
        video = [f.to_ndarray(format="rgb24") for f in c.decode(c.streams.video[0])]
    assert len(video) == FRAMES
    for v, png_agx, png_std in zip(video, _pngs(agx), _pngs(std), strict=True):
        close, other = _luma_psnr(v, png_agx), _luma_psnr(v, png_std)
        assert close > 30 and close > other + 3, (close, other)


def test_review_page_and_report_name_the_view(runs):
    _, std, agx = runs
    settings = json.loads((agx / "report.json").read_text())["settings"]["render"]
    assert settings["view"] == "agx" and settings["exposure"] == 1.0
    page = (agx / "review.html").read_text()
    assert "view transform <b>agx</b>, exposure +1 EV" in page
    assert "view transform <b>standard</b>, exposure +0 EV" in (std / "review.html").read_text()
    # the contact sheet shows the PNG frames as they are (small frames are not scaled)
    assert base64.b64encode((agx / "frames" / "0000.png").read_bytes()).decode() in page
    # the orientation views: the same renders (same seed) through the job's view
    a = frames.read_png(agx / "review" / "view_front.png")
    s = frames.read_png(std / "review" / "view_front.png")
    assert a.shape == s.shape and np.mean(np.abs(a.astype(int) - s.astype(int))) > 2


def test_other_view_into_a_folder_of_standard_frames_keeps_no_stale_png(runs, tmp_path):
    import shutil

    scene, std, _ = runs
    folder = tmp_path / "f"
    shutil.copytree(std, folder)
    r = _render(scene, folder, "--view", "agx", "--exposure", "1", "--no-video")
    if r.returncode == 2:  # refused: other render settings for the same track, and it says which
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and "render.view" in lines[0], r.stderr
        r = _render(scene, folder, "--view", "agx", "--exposure", "1", "--no-video", "--force")
    assert r.returncode == 0, r.stderr
    assert "kept from an earlier run" not in r.stdout
    assert _agx_pngs_match_exrs(folder)


def test_bad_view_flag_is_one_line():
    r = run_module("shakehead.render", "--view", "agxx", "--no-video")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "--view" in lines[0] and "Traceback" not in r.stderr
    assert all(name in lines[0] for name in view.VIEWS), lines[0]


def test_agx_keeps_a_white_body_from_clipping_where_standard_clips(tmp_path):
    """A white diffuse head under the default key light at +1 EV: standard clips its lit side to a flat
    255, agx keeps it below white, in the real render's PNGs."""

    scene = tmp_path / "white.toml"
    scene.write_text(tiny_text("white", 1, 32, 24)
                     + '[material]\nsource = "scene"\ntype = "diffuse"\ncolor = [0.9, 0.9, 0.9]\n')
    for name in ("standard", "agx"):
        r = _render(scene, tmp_path / name, "--view", name, "--exposure", "1", "--no-video", "--only", "0")
        assert r.returncode == 0, r.stderr
    exr, _ = frames.read_exr(tmp_path / "agx" / "frames" / "0000.exr")
    std = frames.read_png(tmp_path / "standard" / "frames" / "0000.png")
    agx = frames.read_png(tmp_path / "agx" / "frames" / "0000.png")
    body = (exr * 2).min(axis=2) > 1.0  # brighter than display white in every channel
    assert body.sum() > 20
    assert np.all(std[body] == 255)
    assert agx.max() < 255 and np.all(agx[body] < 250)


def test_alpha_frames_through_the_view(tmp_path):
    """--alpha --view agx: the RGBA PNG's colour is the EXR's straight colour through agx, alpha as rendered;
    the video (over the backdrop) goes through agx too."""
    import av


    scene = tmp_path / "a.toml"
    scene.write_text(tiny_text("a", 1, 32, 24))
    out = tmp_path / "o"
    r = _render(scene, out, "--alpha", "--view", "agx", "--exposure", "1")
    assert r.returncode == 0, r.stderr
    import OpenImageIO as oiio

    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)
    png = np.asarray(oiio.ImageBuf(str(out / "frames" / "0000.png"), 0, 0, config).get_pixels(oiio.UINT8))
    ch, _ = frames.read_channels(out / "frames" / "0000.exr")
    a = ch["A"]
    seen = a > 0.05
    straight = np.stack([ch[c] for c in "RGB"], axis=2)[seen] / a[seen][:, None]
    assert png.shape[2] == 4 and seen.sum() > 50
    assert np.abs(png[..., :3][seen].astype(int) - view.display8(straight[None], "agx", 1.0)[0]).max() <= 1
    assert np.abs(png[..., 3].astype(int) - (np.clip(a, 0, 1) * 255 + 0.5).astype(int)).max() <= 1
    with av.open(str(out / "a.mp4")) as c:
        first = next(iter(c.decode(c.streams.video[0]))).to_ndarray(format="rgb24")
    rgb = np.stack([ch[c] for c in "RGB"], axis=2)
    backdrop = (0.04, 0.04, 0.04)  # the default lights' constant backdrop
    want = view.display8(frames.over(rgb, a, backdrop), "agx", 1.0)
    assert _luma_psnr(first, want) > 30 and _luma_psnr(first, want) > _luma_psnr(first, frames.to_srgb8(
        frames.over(rgb, a, backdrop))) + 3
