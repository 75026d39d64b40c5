"""render.denoise = "oidn": denoised frames, the raw render kept in the EXR, the diff reading RGB as before."""

import numpy as np
import pytest

from conftest import require_module, run_module
from shakehead.output import frames


@pytest.fixture(autouse=True)
def _pyoidn():
    require_module("pyoidn")


def test_denoised_frames_keep_the_raw_render(tiny_scene, tmp_path):
    scene = tiny_scene(fpk=1, w=40, h=30)
    out = tmp_path / "dn"
    r = run_module("shakehead.render", str(scene), "--denoise", "oidn", "--frames", "1", "--no-video",
                   "--no-progress", "--out", str(out))
    assert r.returncode == 0, r.stderr
    exr = out / "frames" / "0000.exr"
    rgb, attrs = frames.read_exr(exr)
    raw = frames.read_raw(exr)
    assert rgb.shape == raw.shape == (30, 40, 3) and np.all(np.isfinite(rgb))
    assert not np.array_equal(rgb, raw)
    # the raw channels are the un-denoised frame, bit for bit
    plain = tmp_path / "plain"
    r = run_module("shakehead.render", str(scene), "--frames", "1", "--no-video", "--no-progress", "--out", str(plain))
    assert r.returncode == 0, r.stderr
    ref, _ = frames.read_exr(plain / "frames" / "0000.exr")
    assert np.array_equal(raw, ref) and frames.read_raw(plain / "frames" / "0000.exr") is None
    # denoising keeps the picture: the mean within a few percent
    assert abs(rgb.mean() / raw.mean() - 1) < 0.05
    # the diff reads a denoised folder's RGB as before (the raw channels are not extra channels) ...
    d = run_module("shakehead.diff", str(out), str(out))
    assert d.returncode == 0 and "4 of 4 frames pass" in d.stdout, d.stdout + d.stderr
    # ... and against a plain render (other settings: denoising is in the frame hash) it needs a golden
    # reference to judge the noise, as for any change of settings: a usage error (exit 2), one line
    d = run_module("shakehead.diff", str(plain), str(out))
    assert d.returncode == 2 and "has no variance" in d.stderr and "--golden" in d.stderr, d.stdout + d.stderr
    assert len(d.stderr.strip().splitlines()) == 1 and "Traceback" not in d.stderr


def test_denoised_reruns_are_bit_identical(tiny_scene, tmp_path):
    scene = tiny_scene(fpk=1, w=24, h=18)
    pics = []
    for k in range(2):
        out = tmp_path / f"r{k}"
        r = run_module("shakehead.render", str(scene), "--denoise", "oidn", "--frames", "1", "--no-video",
                       "--no-progress", "--only", "0-1", "--out", str(out))
        assert r.returncode == 0, r.stderr
        pics.append([frames.read_exr(out / "frames" / f"000{i}.exr")[0] for i in (0, 1)])
    assert all(np.array_equal(a, b) for a, b in zip(*pics, strict=True))


def test_the_picture_is_denoised_as_the_frames_are(tmp_path):
    """FramePipeline.picture (the bench's and the review's picture) goes through the denoiser like a frame."""
    from conftest import pipeline_of
    from shakehead import api

    scene = api.load_scene(size=[32, 32], spp=4, frames=1, denoise="oidn")
    r = pipeline_of(scene)
    p = r.job
    frame = next(r.frames([0]))
    np.testing.assert_array_equal(r.picture(p.track.matrix[0], int(p.track.seed[0])), frame.rgb)
    assert not np.array_equal(frame.rgb, frame.raw)


def test_what_no_camera_ray_met_stays_exact_under_the_denoiser():
    """The rig's constant backdrop is exact in the raw render: the denoised frame keeps it bit for bit (OIDN
    alone leaves low ripples over it), and denoises the head."""
    from conftest import pipeline_of
    from shakehead import api

    scene = api.load_scene(size=[64, 48], spp=4, frames=1, denoise="oidn")
    frame = next(pipeline_of(scene).frames([0]))
    from scipy import ndimage

    # the constant light seen by every sample, a pixel away from the head (the aux pass's own samples)
    backdrop = ndimage.binary_erosion(np.all(frame.raw == np.float32(0.04), axis=-1))
    assert 0.3 < backdrop.mean() < 0.9
    np.testing.assert_array_equal(frame.rgb[backdrop], frame.raw[backdrop])
    head = frame.raw.mean(axis=-1) > 0.1
    assert head.mean() > 0.05 and np.mean(frame.rgb[head] != frame.raw[head]) > 0.9


def test_denoising_what_the_bsdf_sample_gathered_keeps_the_detail_that_oidn_smooths():
    """render.denoise = "indirect" against "oidn" and the raw render, each against a converged render of the same
    look (the default head under product, whose sweep and bright floor send much light by a bounce): the split
    lowers relRMSE below both and keeps the raw render's FLIP, where OIDN on the whole picture raises FLIP (its
    smoothing of the direct light's detail costs more than its lower noise gains). Measured here (96x72, 3
    seeds): relRMSE 0.0215 against 0.0350 raw and 0.0258 oidn, FLIP67 0.0118 against 0.0116 and 0.0141."""
    look = "product"
    from conftest import pipeline_of
    from shakehead import api
    from shakehead.bench.quality import flip, relrmse

    def pipe(denoise):
        return pipeline_of(api.load_scene(size=[96, 72], spp=16, frames=1, denoise=denoise, look=look))

    base = pipe("none")
    m = base.job.track.matrix[0]
    # converged: the mean of four 256-spp stacks (every channel a mean, the catcher's shadow their ratio)
    ref = base.composite(np.mean([base.renderer.render(m, 900 + k, spp=256) for k in range(4)], axis=0), m)[0]
    scores = {}
    for name in ("none", "oidn", "indirect"):
        p = base if name == "none" else pipe(name)
        pics = [p.picture(m, 10 + k) for k in range(3)]
        scores[name] = (np.mean([relrmse(x, ref) for x in pics]), np.mean([flip(x, ref, 67) for x in pics]))
    (e_raw, f_raw), (e_oidn, f_oidn), (e_ind, f_ind) = scores["none"], scores["oidn"], scores["indirect"]
    assert e_ind < 0.7 * e_raw and e_ind < 0.9 * e_oidn, scores
    assert f_ind < 1.03 * f_raw and f_ind < 0.9 * f_oidn, scores


def test_the_denoisers_region_is_the_objects_box_widened_to_the_grid():
    """denoise.region: the box of the pixels seen, MARGIN wider on each side and out to the ALIGN grid, within
    the frame; None where nothing is seen."""
    from shakehead.render.denoise import ALIGN, MARGIN, region

    seen = np.zeros((192, 256), np.float32)
    assert region(seen) is None
    seen[50:60, 100:141] = 0.25
    ys, xs = region(seen)
    assert ys.start <= 50 - MARGIN and ys.stop >= 60 + MARGIN and xs.start <= 100 - MARGIN and xs.stop >= 141 + MARGIN
    assert ys.start % ALIGN == xs.start % ALIGN == ys.stop % ALIGN == xs.stop % ALIGN == 0
    assert ys.start > 50 - MARGIN - ALIGN and xs.stop < 141 + MARGIN + ALIGN
    seen[0, 0] = seen[-1, -1] = 1.0  # the frame's corners: the whole frame, no further
    assert region(seen) == (slice(0, 192), slice(0, 256))


@pytest.mark.parametrize("mode", ["indirect", "oidn"])
def test_oidn_sees_the_objects_box_and_the_rest_stays_as_rendered(monkeypatch, mode):
    """Under a look (the head small in a wide frame) OIDN runs on the object's box alone (denoise.region), not
    the frame; outside the box the picture is the raw render's, bit for bit, and inside it is denoised."""
    import pyoidn

    from conftest import pipeline_of
    from shakehead import api
    from shakehead.render.denoise import region

    shapes = []
    denoise = pyoidn.denoise

    def seen_by_oidn(color, **kw):
        shapes.append(color.shape)
        return denoise(color, **kw)

    monkeypatch.setattr(pyoidn, "denoise", seen_by_oidn)
    scene = api.load_scene(size=[160, 60], spp=4, frames=1, look="studio", denoise=mode)
    p = pipeline_of(scene)
    r = p.renderer
    m, seed = p.job.track.matrix[0], int(p.job.track.seed[0])
    parts = r.layout.split(r.render(m, seed))
    seen = parts.alpha - parts.catcher[..., 0]
    box = region(seen)
    frame = next(p.frames([0]))
    h, w = box[0].stop - box[0].start, box[1].stop - box[1].start
    assert shapes == [(h, w, 3)] and h * w < 0.75 * 160 * 60, (shapes, box)
    outside = np.ones(seen.shape, bool)
    outside[box] = False
    assert outside.mean() > 0.25
    np.testing.assert_array_equal(frame.rgb[outside], frame.raw[outside])
    inside = seen > 0.999
    assert inside.mean() > 0.05 and np.mean(np.any(frame.rgb[inside] != frame.raw[inside], axis=-1)) > 0.9
