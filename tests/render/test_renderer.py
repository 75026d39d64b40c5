"""End to end through the real Mitsuba: tiny frames, real EXR, real PNG, real MP4."""

import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT, require, run_module, tiny_text
from shakehead.output import frames
from shakehead.output.video import count_frames


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """Render a tiny 4-keyframe loop (8 frames, 33x25, odd on purpose) once for the module."""

    base = tmp_path_factory.mktemp("e2e")
    scene = base / "tiny.toml"
    scene.write_text(tiny_text("tiny", 2, 33, 25))
    out = base / "out"
    r = run_module("shakehead.render", str(scene), "--out", str(out), "--no-progress")
    assert r.returncode == 0, r.stderr
    return scene, out, r


def test_every_output_is_there(rendered):
    _, out, r = rendered
    names = sorted(p.name for p in (out / "frames").iterdir())
    assert names == [f"{i:04d}.{ext}" for i in range(8) for ext in ("exr", "png")]
    for name in ("transforms.json", "euler.csv", "euler.png", "tiny.mp4", "report.json"):
        assert (out / name).stat().st_size > 0, name
    assert not [p for p in out.rglob(".*") if p.name != ".shakehead"]  # no temporary left behind
    # the folder's coordination (.shakehead/): its lock file, no claim or job record left
    assert sorted(p.name for p in (out / ".shakehead").rglob("*") if p.is_file()) == ["lock"]
    assert "8 frames in" in r.stdout and "fps" in r.stdout and "tiny.mp4" in r.stdout
    assert re.search(r"^shakehead: variant (cuda_ad_rgb|llvm_ad_rgb|scalar_rgb) ", r.stderr, re.M), r.stderr


def test_video_has_every_frame(rendered):
    _, out, _ = rendered
    n, w, h, pix, fps = count_frames(out / "tiny.mp4")
    assert (n, w, h, pix, fps) == (8, 34, 26, "yuv420p", 30.0)


def test_exr_header_matches_transforms(rendered):
    _, out, _ = rendered
    doc = json.loads((out / "transforms.json").read_text())
    assert len(doc["frames"]) == 8
    for rec in doc["frames"]:
        rgb, attrs = frames.read_exr(out / "frames" / f"{rec['index']:04d}.exr")
        assert rgb.shape == (25, 33, 3) and np.all(np.isfinite(rgb)) and rgb.max() > 0
        assert attrs["frame"] == rec["index"] and attrs["seed"] == rec["seed"] and attrs["spp"] == 4
        assert attrs["time"] == rec["time"] and attrs["euler"] == rec["euler"] and attrs["matrix"] == rec["matrix"]
        assert attrs["variant"] in ("llvm_ad_rgb", "scalar_rgb", "cuda_ad_rgb")
        # the PNG is the sRGB encoding of the EXR
        import OpenImageIO as oiio

        png = oiio.ImageBuf(str(out / "frames" / f"{rec['index']:04d}.png")).get_pixels(oiio.UINT8)
        np.testing.assert_array_equal(png, frames.to_srgb8(rgb))


def test_report(rendered):
    _, out, _ = rendered
    rep = json.loads((out / "report.json").read_text())
    assert rep["frame_count"] == 8 and len(rep["frames"]) == 8
    assert all(f["render_seconds"] > 0 for f in rep["frames"])
    assert rep["total_seconds"] > 0 and rep["fps"] > 0 and rep["variant"] and rep["variant_reason"]
    assert rep["versions"]["mitsuba"] != "not installed" and rep["settings"]["render"]["size"] == [33, 25]
    assert rep["spp"] == 4


def test_motion_is_visible(rendered):
    _, out, _ = rendered
    f0, _ = frames.read_exr(out / "frames" / "0000.exr")
    f2, _ = frames.read_exr(out / "frames" / "0002.exr")  # keyframe 1: turned
    assert np.mean(np.abs(f0 - f2)) > 0.005


def test_same_seed_is_bit_identical_other_seed_is_not(rendered, tmp_path):
    scene, out, _ = rendered
    again = tmp_path / "again"
    r = run_module("shakehead.render", str(scene), "--out", str(again), "--no-progress", "--no-video")
    assert r.returncode == 0, r.stderr
    other = tmp_path / "other"
    r = run_module("shakehead.render", str(scene), "--out", str(other), "--no-progress", "--no-video", "--seed", "9")
    assert r.returncode == 0, r.stderr
    assert not (again / "tiny.mp4").exists()
    for i in range(8):
        a, _ = frames.read_exr(out / "frames" / f"{i:04d}.exr")
        b, _ = frames.read_exr(again / "frames" / f"{i:04d}.exr")
        c, _ = frames.read_exr(other / "frames" / f"{i:04d}.exr")
        np.testing.assert_array_equal(a, b)
        assert not np.array_equal(a, c)
        for ext in ("exr", "png"):  # the files too, byte for byte
            name = f"frames/{i:04d}.{ext}"
            assert (out / name).read_bytes() == (again / name).read_bytes(), name


def test_frame_zero_is_upright_and_front_on():
    """The default scene's first frame: the head's silhouette is left-right symmetric."""
    from conftest import ROOT, job_of
    from shakehead.render.renderer import Renderer
    from shakehead.scene import load_scene

    scene = load_scene(ROOT / "scenes" / "shakehead.toml", {"render.size": [48, 48], "render.spp": 4})
    job = job_of(scene)
    track = job.track
    r = Renderer(job)

    def silhouette(i):
        img = r.render(track.matrix[i], int(track.seed[i]))
        return np.abs(img.mean(axis=2) - 0.04) > 0.01  # background is the 0.04 backdrop

    def symmetry(m):
        return np.sum(m & m[:, ::-1]) / np.sum(m | m[:, ::-1])

    front, turned = silhouette(0), silhouette(50)
    assert symmetry(front) > 0.9 > symmetry(turned)
    rows = np.flatnonzero(front.any(axis=1))
    cols = np.flatnonzero(front.any(axis=0))
    assert len(rows) > len(cols)  # taller than wide: upright, not on its side


def test_scene_loads_shapes_and_lights_in_a_fixed_order():
    """The order of emitters decides which light a random number picks: it must not vary."""
    from conftest import ROOT, job_of
    from shakehead.render.renderer import Renderer
    from shakehead.scene import load_scene

    scene = load_scene(ROOT / "scenes" / "shakehead.toml", {"render.size": [8, 8], "render.spp": 1})
    job = job_of(scene)
    for _ in range(6):
        r = Renderer(job)
        assert [s.id() for s in r.mi_scene.shapes()] == ["object", "light_0", "light_1", "light_2"]


def test_no_kernel_compiled_after_frame_zero(rendered):
    _, out, _ = rendered
    rep = json.loads((out / "report.json").read_text())
    # scalar_rgb compiles no kernels: only a JIT variant (libLLVM, as CI has) can test this
    require(rep["variant"] != "scalar_rgb", "scalar_rgb compiles no kernels; needs a usable libLLVM")
    assert rep["kernels_compiled_after_first_frame"] == 0


def test_export_mitsuba_renders_the_same_frame_with_mitsuba_alone(rendered, tmp_path):
    scene, out, _ = rendered
    xml = tmp_path / "exp" / "frame0.xml"
    r = run_module("shakehead.render", str(scene), "--export-mitsuba", str(xml))
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "exp" / "frame0.ply").stat().st_size > 0
    code = (
        "import sys, re, numpy as np, mitsuba as mi\n"
        "from shakehead.render import variant\n"
        "mi = variant.activate(variant.choose('auto'))\n"
        "p = sys.argv[1]; seed = int(re.search(r'seed=(\\d+)', open(p).read()).group(1))\n"
        "img = np.array(mi.render(mi.load_file(p, parallel=False, optimize=False), seed=seed))\n"
        "np.save(sys.argv[2], img)\n"
        "from shakehead.render import integrator\n"
        "integrator.register(mi)\n"
        "text = open(p).read().replace('type=\"path\"', 'type=\"lights\"')\n"
        "open(p, 'w').write(text)\n"
        "img = np.array(mi.render(mi.load_file(p, parallel=False, optimize=False), seed=seed))\n"
        "np.save(sys.argv[3], img)\n"
    )
    from conftest import ROOT

    env = dict(os.environ, PYTHONPATH=str(ROOT))
    res = subprocess.run([sys.executable, "-c", code, str(xml), str(tmp_path / "img.npy"),
                          str(tmp_path / "lights.npy")], capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 0, res.stderr
    # as written, the XML names Mitsuba's own path integrator: the same picture, other noise
    assert "shakehead renders this with its 'lights' integrator" in xml.read_text()
    img = np.load(tmp_path / "img.npy")
    ref, _ = frames.read_exr(out / "frames" / "0000.exr")
    assert img.shape == ref.shape
    assert abs(img.mean() / ref.mean() - 1) < 0.05
    # with shakehead's integrator registered, Mitsuba renders shakehead's frame itself
    assert np.max(np.abs(np.load(tmp_path / "lights.npy") - ref)) < 1e-4


def test_scalar_rgb_renders_end_to_end(tiny_scene, tmp_path):
    """scalar_rgb takes the mesh's vertices as its own buffer types (mi.Float is a plain float there)."""
    scene = tiny_scene(fpk=1, w=16, h=12)
    runs = {}
    for name in ("scalar_rgb", "auto"):
        out = tmp_path / name
        r = run_module("shakehead.render", str(scene), "--out", str(out), "--variant", name, "--spp", "4",
                       "--only", "0-1", "--no-video", "--no-progress")
        assert r.returncode == 0, r.stderr
        runs[name] = [frames.read_exr(out / "frames" / f"{i:04d}.exr") for i in (0, 1)]
    for (img, attrs), (ref, ref_attrs) in zip(runs["scalar_rgb"], runs["auto"], strict=True):
        assert attrs["variant"] == "scalar_rgb" and attrs["frame"] == ref_attrs["frame"]
        assert img.shape == (12, 16, 3) and np.all(np.isfinite(img)) and np.all(img >= 0)
        assert 0.02 < img.mean() < 0.5  # the lit head over the dim backdrop, not black, not blown out
        # the same picture as the other variant's, up to noise: same brightness, same shape
        assert abs(img.mean() / ref.mean() - 1) < 0.2
        assert np.corrcoef(img.mean(axis=2).ravel(), ref.mean(axis=2).ravel())[0, 1] > 0.6
    (f0, _), (f1, _) = runs["scalar_rgb"]
    assert np.mean(np.abs(f0 - f1)) > 0.005  # frame 1 is turned: the pose reached the scalar scene


def _psnr(a: np.ndarray, b: np.ndarray) -> float:
    """PSNR (dB) of the luma (BT.601) of two uint8 RGB pictures: yuv420p keeps luma at full resolution
    and halves chroma, which on these tiny noisy frames would dominate an RGB figure."""
    luma = np.array([0.299, 0.587, 0.114])
    mse = float(np.mean((a.astype(np.float64) @ luma - b.astype(np.float64) @ luma) ** 2))
    return 10 * np.log10(255.0**2 / mse) if mse > 0 else float("inf")


def test_video_pictures_are_the_pngs(tiny_scene, tmp_path):
    """Decoded with PyAV, frame k of the MP4 is PNG k: luma PSNR over 35 dB (H.264 at the default CRF 18),
    and well below that against the neighbouring frames' PNGs (the pictures, in order)."""
    import av

    out = tmp_path / "o"
    r = run_module("shakehead.render", str(tiny_scene(fpk=1, w=64, h=48)), "--spp", "16", "--out", str(out),
                   "--no-progress")
    assert r.returncode == 0, r.stderr
    pngs = [frames.read_png(out / "frames" / f"{i:04d}.png") for i in range(4)]
    with av.open(str(out / "tiny.mp4")) as c:
        video = [f.to_ndarray(format="rgb24") for f in c.decode(c.streams.video[0])]
    assert len(video) == 4 and video[0].shape == (48, 64, 3)
    for k, v in enumerate(video):
        psnr = [_psnr(v, png) for png in pngs]
        print(f"frame {k}: luma PSNR against each PNG", " ".join(f"{x:.1f}" for x in psnr))
        assert psnr[k] > 35, (k, psnr)
        # the keyframes 0 and 2 of the default scene are near mirror poses: the neighbours differ for sure
        assert max(psnr[(k - 1) % 4], psnr[(k + 1) % 4]) < psnr[k] - 6, (k, psnr)


def _tiny_job(tmp_path):
    from shakehead import api
    from shakehead.job.plan import plan

    scene = api.load_scene(size=[16, 12], spp=2, frames=1)
    return scene, plan(scene, tmp_path / "o", make_output=False)


def test_a_renderer_of_another_variant_leaves_the_first_working(tmp_path):
    """Mitsuba holds one variant per process: a scalar_rgb Renderer built after the job's one switched it
    (the first then failed in Mitsuba with a bare AssertionError); each Renderer now renders its own."""
    from dataclasses import replace

    from shakehead.render import variant
    from shakehead.render.pipeline import FramePipeline
    from shakehead.render.renderer import Renderer

    scene, p = _tiny_job(tmp_path)
    if p.choice.variant == "scalar_rgb":
        pytest.skip("needs a JIT variant beside scalar_rgb")
    first = Renderer(p)
    before = next(FramePipeline(first).frames([1])).rgb
    second = Renderer(replace(p, choice=variant.Choice("scalar_rgb", "test")))
    sharp = second.render(p.track.matrix[1], int(p.track.seed[1]))
    after = next(FramePipeline(first).frames([1])).rgb
    np.testing.assert_array_equal(after, before)
    np.testing.assert_array_equal(second.render(p.track.matrix[1], int(p.track.seed[1])), sharp)
    assert first.render(p.track.matrix[1], int(p.track.seed[1])).shape == (12, 16, 3)


def test_kernel_history_is_left_as_found(tmp_path):
    """Dr.Jit's KernelHistory is on only while a frame renders (its compiles are still counted)."""
    import drjit as dr

    from shakehead.render.pipeline import FramePipeline
    from shakehead.render.renderer import Renderer

    scene, p = _tiny_job(tmp_path)
    dr.set_flag(dr.JitFlag.KernelHistory, False)
    r = FramePipeline(Renderer(p))
    assert dr.flag(dr.JitFlag.KernelHistory) is False
    res = next(r.frames([0]))
    assert dr.flag(dr.JitFlag.KernelHistory) is False
    if p.choice.variant != "scalar_rgb":
        assert res.index == 0 and next(r.frames([1])).kernels_compiled == 0


def test_a_library_users_mitsuba_log_is_left_as_found(tmp_path):
    """In a program of one's own (the Python API, no command line), Mitsuba's logger keeps its appenders and
    level: shakehead routes Mitsuba's lines only in its own process."""
    script = tmp_path / "host.py"
    script.write_text(
        "import mitsuba as mi\n"
        "mi.set_variant('scalar_rgb')  # the host's own Mitsuba set-up, before shakehead's\n"
        "import shakehead\n"
        "scene = shakehead.load_scene(size=[16, 12], spp=2, frames=1, variant='scalar_rgb')\n"
        "logger = mi.logger() if hasattr(mi, 'logger') else mi.Thread.thread().logger()\n"
        "seen = []\n"
        "class Mine(mi.Appender):\n"
        "    def append(self, level, text): seen.append(text)\n"
        "    def log_progress(self, *a, **k): pass\n"
        "mine = Mine()\n"
        "logger.add_appender(mine)\n"
        "before = logger.appender_count(), logger.log_level()\n"
        "img = shakehead.render_pose(scene, frame=0)\n"
        "after = logger.appender_count(), logger.log_level()\n"
        "assert before == after, (before, after)\n"
        "assert any(logger.appender(i) is mine for i in range(logger.appender_count()))\n"
        "mi.Log(mi.LogLevel.Warn, 'host warning')\n"
        "assert any('host warning' in t for t in seen), seen\n"
        "print('ok', img.shape)\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0 and "ok (12, 16, 3)" in r.stdout, r.stdout + r.stderr


def test_a_plain_material_is_built_once_and_a_textured_one_each_time():
    """Mitsuba's roughplastic takes about 20 ms to build; a job builds a scene for its frames, views and
    looks, a library one per asset: a material of the same content is the same object again."""
    from shakehead.render import variant
    from shakehead.render.mitsuba_scene import load_bsdf

    mi = variant.activate(variant.choose("auto"))
    plain = {"type": "roughplastic", "distribution": "ggx", "alpha": 0.35,
             "diffuse_reflectance": {"type": "rgb", "value": [0.8, 0.5, 0.4]}}
    assert load_bsdf(mi, plain) is load_bsdf(mi, json.loads(json.dumps(plain)))
    assert load_bsdf(mi, {**plain, "alpha": 0.3}) is not load_bsdf(mi, plain)
    texture = {"type": "diffuse", "reflectance": {"type": "bitmap", "bitmap": mi.Bitmap(np.full((2, 2, 3), 0.5,
                                                                                          dtype=np.float32))}}
    assert load_bsdf(mi, texture) is not load_bsdf(mi, texture)  # holds a loaded object: never shared
