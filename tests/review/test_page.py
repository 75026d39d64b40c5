"""review.html: written by every render, rebuilt from disk by python -m shakehead.review, played in Chromium."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from assets import write_figure
from conftest import ROOT, chromium_page, run_module
from shakehead.ranges import format_ranges
from shakehead.review.page import build_page, sheet_frames
from shakehead.scene.look import LOOKS


@pytest.fixture(scope="module")
def turntable(tmp_path_factory):
    """A 24-frame turntable of the figure (glTF), video and review page."""
    base = tmp_path_factory.mktemp("review")
    mesh = write_figure(base / "figure.glb")
    out = base / "out"
    r = run_module("shakehead.render", "--mesh", str(mesh), "--turntable", "--frames", "24", "--size", "48x48",
                   "--spp", "4", "--no-progress", "--out", str(out))
    assert r.returncode == 0, r.stderr
    return out


def test_ranges_and_sheet_frames():
    ranges = format_ranges
    assert ranges([0, 1, 2, 5, 7, 8], sep=", ") == "0-2, 5, 7-8" and ranges([]) == "none"
    assert sheet_frames(list(range(24)), 24, 24) == list(range(0, 24, 2))  # 12 angles, 30 degrees apart
    assert sheet_frames([0, 1, 9], 16, 16) == [0, 1, 9]


def test_every_render_writes_a_self_contained_page(turntable):
    page = (turntable / "review.html").read_text()
    assert "src='figure.mp4'" in page  # the one outside file, beside the page
    # contact sheet, six views, the look sheet (a bare mesh gets the studio look), two plots
    assert page.count("data:image/png;base64,") == 12 + 6 + len(LOOKS) + 2
    for needle in ("watertight", "boundary edges", "non-manifold edges", "degenerate faces", "bounds (file units)",
                   "glTF is +Y up", "start-up", "llvm_ad_rgb" if "llvm" in page else "variant"):
        assert needle in page, needle
    assert len(list((turntable / "review").glob("view_*.png"))) == 6
    assert json.loads((turntable / "report.json").read_text())["outputs"]["review"] == "review.html"


def test_rebuild_from_disk_for_an_only_folder(turntable, tmp_path):
    part = tmp_path / "part"
    shutil.copytree(turntable, part)
    (part / "figure.mp4").unlink()
    for f in (part / "frames").glob("*"):
        if int(f.stem) not in (0, 1, 2, 7):
            f.unlink()
    (part / "review.html").unlink()
    r = run_module("shakehead.review", str(part))
    assert r.returncode == 0, r.stderr
    page = (part / "review.html").read_text()
    assert "0-2, 7</span> (4 of 24)" in page and "no video yet" in page
    bad = run_module("shakehead.review", str(tmp_path / "nothing"))
    assert bad.returncode == 2 and "no report.json" in bad.stderr and "Traceback" not in bad.stderr


def test_page_builds_without_the_views(turntable, tmp_path):
    copy = tmp_path / "c"
    shutil.copytree(turntable, copy, ignore=shutil.ignore_patterns("review"))
    assert "not rendered" in build_page(copy)


def test_in_chromium_the_video_plays_and_steps_to_the_right_frame(turntable):
    # file://: http.server has no Range requests
    with chromium_page((turntable / "review.html").as_uri()) as (page, errors):
        page.wait_for_function("document.getElementById('video').readyState >= 2", timeout=20000)
        page.wait_for_function("document.getElementById('video').currentTime > 0.05", timeout=20000)  # plays
        assert page.evaluate("document.getElementById('video').loop")
        page.evaluate("() => { const e = document.getElementById('video'); e.pause(); e.currentTime = 0.5 / 30; }")
        page.wait_for_function("document.getElementById('readout').dataset.frame === '0'")
        for _ in range(5):
            page.keyboard.press(".")
        page.keyboard.press("ArrowRight")
        page.keyboard.press(",")
        page.wait_for_timeout(200)
        frame, t = page.evaluate("[document.getElementById('readout').dataset.frame, "
                                 "document.getElementById('video').currentTime]")
        assert frame == "5" and abs(t - 5.5 / 30) < 1e-3
        assert "frame 5 / 23" in page.text_content("#readout") and "75.0\u00b0 from frame 0" in \
            page.text_content("#readout")  # a turntable of 24 frames: 15 degrees a frame
        page.keyboard.press("ArrowLeft")
        page.wait_for_timeout(100)
        assert page.evaluate("document.getElementById('readout').dataset.frame") == "4"
        loaded = page.evaluate("Array.from(document.images).map(i => i.complete && i.naturalWidth > 0)")
        assert len(loaded) == 12 + 6 + len(LOOKS) + 2 and all(loaded)
        assert "watertight" in page.text_content("#stats") and "24" in page.text_content("#stats")
        shot = ROOT / "out" / "review-test" / "review.png"
        shot.parent.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(shot), full_page=True)
    assert errors == []


def _png_channels(path: Path) -> int:
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    assert inp is not None, oiio.geterror()
    try:
        return inp.spec().nchannels
    finally:
        inp.close()


def test_views_are_rgb_whatever_the_jobs_passes_and_alpha(tiny_scene, tmp_path):
    """The six views are the same RGB pictures for a plain job, one with passes and one with alpha."""
    from shakehead.output.frames import read_png

    scene = tiny_scene()
    views = {}
    for name, extra in (("plain", ()), ("passes", ("--passes", "normal,albedo")), ("alpha", ("--alpha",))):
        out = tmp_path / name
        r = run_module("shakehead.render", str(scene), "--out", str(out), "--only", "0", "--no-progress",
                       "--no-video", *extra)
        assert r.returncode == 0, r.stderr
        assert "orientation views not rendered" not in r.stderr, r.stderr
        paths = sorted((out / "review").glob("view_*.png"))
        assert len(paths) == 6, name
        assert [_png_channels(p) for p in paths] == [3] * 6, name
        views[name] = [read_png(p) for p in paths]
    for name in ("passes", "alpha"):
        for a, b in zip(views["plain"], views[name], strict=True):
            np.testing.assert_array_equal(a, b)
    assert max(np.ptp(v) for v in views["plain"]) > 50  # the head is there, not a flat picture


def test_the_video_link_is_url_encoded(tmp_path):
    """A scene name with URL characters (take#2 50%?) still links its video: the src is percent-encoded."""
    import shakehead

    out = tmp_path / "o"
    shakehead.render_job(overrides={"name": "take#2 50%?"}, frames=1, size=[16, 12], spp=1, out=out)
    page = (out / "review.html").read_text()
    assert (out / "take#2 50%?.mp4").is_file()
    assert "src='take%232%2050%25%3F.mp4'" in page


def test_the_look_sheet_renders_at_the_jobs_quality_settings():
    """The look sheet is small, but never grainier than the frames: each look keeps the job's integrator,
    sampler, spp, adaptive sampling and denoiser (it once took 16 spp of the independent sampler, undenoised,
    whatever the job asked for); only its size, passes, alpha and shutter are its own."""
    from shakehead.review.looks import LOOK_SIZE, look_scene
    from shakehead.scene.parse import load_scene

    scene = load_scene(ROOT / "scenes" / "shakehead.toml", {
        "look": "studio", "render.size": [480, 360], "render.spp": 48, "render.sampler": "ldsampler",
        "render.denoise": "oidn", "render.denoise_quality": "high", "render.adaptive": True,
        "render.noise_threshold": 0.02, "render.passes": ["depth"], "render.alpha": True})
    for name in LOOKS:
        r = look_scene(scene, name).render
        assert (r.width, r.height) == (LOOK_SIZE, 120) and r.passes == () and not r.alpha
        assert (r.spp, r.sampler, r.denoise, r.denoise_quality, r.adaptive, r.noise_threshold, r.integrator) == (
            48, "ldsampler", "oidn", "high", True, 0.02, "lights"), name
