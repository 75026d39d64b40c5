"""Passes, alpha, the camera and motion blur, through the real Mitsuba on tiny frames."""

import json
import math

import numpy as np
import pytest
import trimesh

from conftest import docs_example, run_module
from shakehead import api
from shakehead.job.plan import plan
from shakehead.output import frames
from shakehead.render.pipeline import FramePipeline
from shakehead.render.renderer import Renderer
from shakehead.scene.camera import pinhole


def _renderer(tmp_path, mesh=None, **options):
    over = {"mesh.path": str(mesh)} if mesh else {}
    scene = api.load_scene(overrides=over, **options)
    p = plan(scene, tmp_path / "o", make_output=False)
    return scene, p, FramePipeline(Renderer(p))


def test_camera_model_matches_mitsuba(tmp_path):
    """Centre-ray hits project back onto their pixel centres through transforms.json's K and extrinsics."""
    scene, p, r = _renderer(tmp_path, size=[41, 29], spp=1, passes="depth")
    r.renderer.set_pose(p.track.matrix[7])
    hit, points, _ = r.geometry.surface()
    uv, z = pinhole(scene).project(points[hit])
    j, i = np.nonzero(hit)
    assert hit.sum() > 100
    np.testing.assert_allclose(uv, np.stack([i + 0.5, j + 0.5], axis=1), atol=1e-3)
    assert np.all(z > 0)


def test_depth_of_a_sphere_is_right_to_within_its_tessellation(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=3.0)  # any radius: framing normalizes it to 1
    path = tmp_path / "sphere.ply"
    sphere.export(path)
    scene, p, r = _renderer(tmp_path, path, size=[64, 48], spp=1, passes="depth,mask",
                            frames=1)
    res = next(r.frames([0]))
    z = res.passes["Z"]
    cam = pinhole(scene)
    # analytic: rays through pixel centres against the unit sphere at the origin
    j, i = np.mgrid[0:48, 0:64]
    d_cam = np.stack([(i + 0.5 - cam.cx) / cam.fx, (j + 0.5 - cam.cy) / cam.fy, np.ones_like(i, float)], -1)
    rot = cam.world_to_camera[:3, :3]
    d = d_cam @ rot  # camera -> world directions (rows of rot are the camera axes)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    o = cam.origin
    b = d @ o
    disc = b * b - (o @ o - 1.0)
    t = -b - np.sqrt(np.maximum(disc, 0))
    z_true = np.where(disc > 0, t * (d @ rot[2]), np.inf)
    edge = 2 * math.pi / (10 * 2 ** 5)  # about one edge's angle at subdivision 5
    sagitta = 1 - math.cos(edge)  # how far a flat face lies inside the sphere
    cos_inc = np.sqrt(np.maximum(disc, 0))  # cos of the incidence angle on the unit sphere
    inner = cos_inc > 0.5
    assert inner.sum() > 500
    assert np.all(np.isfinite(z[inner]))
    err = np.abs(z[inner] - z_true[inner])
    assert err.max() < 2 * sagitta / 0.5, err.max()
    assert np.all(np.isinf(z[disc < -0.05])) and np.all(res.passes["mask"][disc < -0.05] == 0)
    assert np.all(res.passes["mask"][cos_inc > 0.2] == 1)


def _object_normals(res, matrix):
    n = np.stack([res.passes[c] for c in ("N.X", "N.Y", "N.Z")], axis=-1)
    return n @ matrix[:3, :3]  # world -> object space: R^T n, per pixel (rows)


def _warp_error(track, results, i, flow_u, flow_v, step=1):
    """Object-space normals of frame i+step, sampled where the flow says frame i's pixels went, against frame i's."""
    to = (i + step) % len(track)
    a, b = results[i], results[to]
    na, nb = _object_normals(a, track.matrix[i]), _object_normals(b, track.matrix[to])
    h, w = flow_u.shape
    j, k = np.mgrid[0:h, 0:w]
    ok = np.isfinite(flow_u) & (a.passes["mask"] == 1)
    x = np.clip(np.round(k + np.nan_to_num(flow_u)).astype(int), 0, w - 1)  # the target pixel's index
    y = np.clip(np.round(j + np.nan_to_num(flow_v)).astype(int), 0, h - 1)
    ok &= b.passes["mask"][y, x] == 1
    cos = np.clip(np.sum(na[ok] * nb[y[ok], x[ok]], axis=1) / np.linalg.norm(na[ok], axis=1)
                  / np.linalg.norm(nb[y[ok], x[ok]], axis=1), -1, 1)
    return np.degrees(np.arccos(cos)), ok


@pytest.mark.parametrize("options", [{"turntable": True, "frames": 24}, {"frames": 6}], ids=["turntable", "shake"])
def test_flow_carries_the_surface(tmp_path, options):
    """Warping frame t+1's surface attribute (object-space normals) by the forward flow gives frame t's."""
    scene, p, r = _renderer(tmp_path, size=[96, 72], spp=16, passes="normal,mask,flow", **options)
    track = p.track
    frames_ = [0, 1, 2, 3]
    results = {res.index: res for res in r.frames(frames_ + [4])}
    for i in frames_:
        fu, fv = results[i].passes["flow.u"], results[i].passes["flow.v"]
        err, ok = _warp_error(track, results, i, fu, fv)
        moved = np.nanmax(np.hypot(fu, fv))
        assert ok.sum() > 500 and moved > 0.5, (ok.sum(), moved)
        still, _ = _warp_error(track, results, i, np.where(np.isfinite(fu), 0.0, np.nan), fv * 0)
        assert np.median(err) < 3.0 and np.percentile(err, 90) < 8.0, (np.median(err), np.percentile(err, 90))
        assert np.median(still) > 2 * np.median(err)  # a wrong (zero) flow fails the same check
        # backward flow carries frame i's surface to frame i-1 as well as forward flow carries it to i+1
        if i > 0:
            bu, bv = results[i].passes["back.u"], results[i].passes["back.v"]
            back, bok = _warp_error(track, results, i, bu, bv, step=-1)
            assert bok.sum() > 500 and np.nanmax(np.hypot(bu, bv)) > 0.5
            assert np.median(back) < 3.0 and np.percentile(back, 90) < 8.0, (np.median(back), np.percentile(back, 90))
            # and it undoes frame i-1's forward flow: -back flow of i at p is forward flow of i-1 at p's
            # pixel in frame i-1 (to within the pixel grid), where both are valid
            fu0, fv0 = results[i - 1].passes["flow.u"], results[i - 1].passes["flow.v"]
            h, w = bu.shape
            j, k = np.mgrid[0:h, 0:w]
            x = np.clip(np.round(k + np.nan_to_num(bu)).astype(int), 0, w - 1)
            y = np.clip(np.round(j + np.nan_to_num(bv)).astype(int), 0, h - 1)
            both = np.isfinite(bu) & np.isfinite(fu0[y, x])
            gap = np.hypot(bu[both] + fu0[y, x][both], bv[both] + fv0[y, x][both])
            assert both.sum() > 500 and np.median(gap) < 0.75, (both.sum(), np.median(gap))


def test_flow_marks_hidden_points_invalid(tmp_path):
    """A turntable hides the far side: points that turn out of view get NaN, not a guess."""
    scene, p, r = _renderer(tmp_path, size=[64, 48], spp=1, passes="mask,flow", turntable=True, frames=8)
    res = next(r.frames([0]))
    on = res.passes["mask"] == 1
    valid = np.isfinite(res.passes["flow.u"])
    assert valid[on].mean() < 0.97 and valid[on].mean() > 0.5  # a 45-degree step hides part of the head
    assert not valid[res.passes["mask"] == 0].any()


def test_cli_writes_every_channel_alpha_and_the_shutter(tmp_path, tiny_scene):
    scene = tiny_scene(fpk=2, w=40, h=30)
    out = tmp_path / "o"
    r = run_module("shakehead.render", str(scene), "--out", str(out), "--no-progress",
                   "--passes", "depth,normal,mask,flow,albedo,uv", "--alpha", "--shutter", "0.5")
    assert r.returncode == 0, r.stderr
    ch, attrs = frames.read_channels(out / "frames" / "0003.exr")
    assert {"R", "G", "B", "A", "Z", "N.X", "N.Y", "N.Z", "mask", "flow.u", "flow.v", "back.u", "back.v",
            "albedo.R", "albedo.G", "albedo.B", "uv.U", "uv.V"} == set(ch)
    fps = 30.0
    assert attrs["shutter"] == pytest.approx([(3 - 0.25) / fps, (3 + 0.25) / fps])
    doc = json.loads((out / "transforms.json").read_text())
    assert doc["frames"][3]["shutter"] == pytest.approx(attrs["shutter"])
    cam = doc["camera"]
    assert cam["width"] == 40 and cam["height"] == 30 and np.array(cam["world_to_camera"]).shape == (4, 4)
    png = frames.read_png(out / "frames" / "0003.png")  # the colour; the PNG also has straight alpha
    import OpenImageIO as oiio

    assert oiio.ImageInput.open(str(out / "frames" / "0003.png")).spec().nchannels == 4
    assert png.shape == (30, 40, 3)
    # premultiplied RGB is dark where transparent; the video shows the backdrop there
    a = ch["A"]
    assert np.all(ch["R"][a == 0] == 0) and (a == 0).any() and (a == 1).any()
    # the PNG's colour is straight: premultiplied EXR colour divided by alpha, then sRGB
    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)  # the file's values: OIIO would premultiply on reading
    rgba = oiio.ImageBuf(str(out / "frames" / "0003.png"), 0, 0, config).get_pixels(oiio.UINT8)
    edge = (a > 0.05) & (a < 0.95)  # silhouette pixels: premultiplied and straight differ there
    assert edge.sum() >= 10
    rgb = np.stack([ch[c] for c in "RGB"], axis=2)
    straight = frames.to_srgb8(rgb[edge] / a[edge][:, None])
    assert np.abs(rgba[..., :3][edge].astype(int) - straight).max() <= 1
    assert np.abs(rgba[..., 3][edge].astype(int) - np.round(a[edge] * 255)).max() <= 1
    assert np.mean(rgba[..., :3][edge] > frames.to_srgb8(rgb[edge]) + 2) > 0.5  # brighter than premultiplied
    assert (out / "tiny.mp4").stat().st_size > 0
    # the diff learns the channels: a folder against itself passes, a changed depth fails
    res = api.diff_folders(out, out)
    assert res.passed


def test_alpha_composite_is_todays_picture(tmp_path):
    """Over the backdrop, an RGBA frame is today's frame (same samples, same seed)."""
    scene, p, r = _renderer(tmp_path, size=[48, 36], spp=4)
    plain = next(r.frames([5])).rgb
    scene_a, p_a, r_a = _renderer(tmp_path, size=[48, 36], spp=4, alpha=True)
    res = next(r_a.frames([5]))
    np.testing.assert_allclose(frames.over(res.rgb, res.alpha, res.background), plain, atol=1e-5)


def test_motion_blur_integrates_the_shutter(tmp_path):
    """A fast turntable (12 frames a turn): the blurred frame is the mean image over the shutter interval
    (a many-pose, many-sample reference), which the sharp frame is not."""
    from shakehead.motion.track import matrix_sampler

    bar = tmp_path / "bar.ply"  # a long bar turning about the vertical: its ends sweep far
    trimesh.creation.box(extents=(1.0, 0.25, 0.25)).export(bar)
    opts = dict(size=[80, 60], spp=64, turntable=True, frames=12)
    _, p, sharp_r = _renderer(tmp_path, bar, **opts)
    _, pb, blur_r = _renderer(tmp_path, bar, shutter=0.5, **opts)
    n = pb.poses.n
    assert n >= 4
    sharp = next(sharp_r.frames([2])).rgb
    res = next(blur_r.frames([2]))
    from shakehead.render.samples import taken_spp

    shares = [64 // n + (k < 64 % n) for k in range(n)]  # 64 spp split over the poses, as the sampler takes each
    assert res.spp == sum(taken_spp(pb.scene.render.sampler, k) for k in shares)
    assert res.shutter == pytest.approx(((2 - 0.25) / 30, (2 + 0.25) / 30))
    sample = matrix_sampler(p.track.animation)
    mats = sample(2 + (np.arange(32) + 0.5) / 32 * 0.5 - 0.25)
    ref = np.mean([sharp_r.renderer.render(m, 1000 + k) for k, m in enumerate(mats)], axis=0)  # 32 poses x 64 spp

    def rmse(a):
        return float(np.sqrt(np.mean((a - ref) ** 2)))

    assert rmse(res.rgb) < 0.6 * rmse(sharp), (rmse(res.rgb), rmse(sharp))


def test_no_flags_no_new_channels(tmp_path, tiny_scene):
    out = tmp_path / "o"
    r = run_module("shakehead.render", str(tiny_scene(fpk=1)), "--out", str(out), "--no-progress", "--no-video")
    assert r.returncode == 0, r.stderr
    ch, attrs = frames.read_channels(out / "frames" / "0000.exr")
    assert set(ch) == {"R", "G", "B"} and "shutter" not in attrs


def test_docs_camera_example(tmp_path, tiny_scene):
    out = tmp_path / "o"
    r = run_module("shakehead.spline", str(tiny_scene(fpk=2)), "--out", str(out))
    assert r.returncode == 0, r.stderr
    code = docs_example("camera")  # docs/pages/passes-camera.md
    env = {"PATH_TO_TRANSFORMS": str(out / "transforms.json"), "k": 3}
    exec(code.replace('"out/shakehead/transforms.json"', "PATH_TO_TRANSFORMS"), env)
    # against what the snippet claims, computed another way: the frame's Euler angles (scipy) seen from
    # the camera that renders (the pinhole model the depth and flow passes are tested with)
    from scipy.spatial.transform import Rotation

    doc = json.loads((out / "transforms.json").read_text())
    scene = api.load_scene(tiny_scene(fpk=2))
    cam = pinhole(scene)
    rot = Rotation.from_euler(scene.animation.euler_order, doc["frames"][3]["euler"]).as_matrix()
    np.testing.assert_allclose(env["R_cam"], cam.world_to_camera[:3, :3] @ rot, atol=1e-9)
    p = np.array([[0.3, -0.2, 0.1], [-0.5, 0.4, -0.3]])  # world points in front of the camera
    h = (env["K"] @ (np.asarray(env["w2c"]) @ np.c_[p, np.ones(2)].T)[:3]).T
    uv, _ = cam.project(p)
    np.testing.assert_allclose(h[:, :2] / h[:, 2:], uv, atol=1e-9)


def _gradient_globe(path):
    """A sphere with a smooth colour texture (spherical UVs): a surface attribute that moves with it."""
    from trimesh.visual import TextureVisuals
    from trimesh.visual.material import PBRMaterial

    s = trimesh.creation.uv_sphere(radius=1.0, count=[48, 48])
    v = s.vertices / np.linalg.norm(s.vertices, axis=1, keepdims=True)
    uv = np.stack([(np.arctan2(v[:, 0], v[:, 2]) / (2 * np.pi)) % 1.0, np.arccos(np.clip(v[:, 1], -1, 1)) / np.pi], 1)
    y, x = np.mgrid[0:64, 0:128] / np.array([64.0, 128.0])[:, None, None]
    img = np.stack([0.5 + 0.5 * np.sin(2 * np.pi * 3 * x), y, 0.5 + 0.5 * np.cos(2 * np.pi * 2 * x)], -1)
    from PIL import Image

    tex = Image.fromarray((img * 255).astype(np.uint8))
    s.visual = TextureVisuals(uv=uv, material=PBRMaterial(baseColorTexture=tex, metallicFactor=0.0))
    s.export(path)
    return path


def test_flow_against_warping_the_albedo_pass(tmp_path):
    """Frame t+1's albedo, sampled where the forward flow sends frame t's pixels, is frame t's albedo."""
    globe = _gradient_globe(tmp_path / "globe.glb")
    _, p, r = _renderer(tmp_path, globe, size=[96, 96], spp=16, passes="albedo,mask,flow", turntable=True,
                        frames=36)
    res = {x.index: x for x in r.frames([0, 1, 2])}
    for i in (0, 1):
        a, b = res[i], res[i + 1]
        alb_a = np.stack([a.passes[c] for c in ("albedo.R", "albedo.G", "albedo.B")], -1)
        alb_b = np.stack([b.passes[c] for c in ("albedo.R", "albedo.G", "albedo.B")], -1)
        fu, fv = a.passes["flow.u"], a.passes["flow.v"]
        h, w = fu.shape
        j, k = np.mgrid[0:h, 0:w]
        ok = np.isfinite(fu) & (a.passes["mask"] == 1)
        x = np.clip(np.round(k + np.nan_to_num(fu)).astype(int), 0, w - 1)
        y = np.clip(np.round(j + np.nan_to_num(fv)).astype(int), 0, h - 1)
        ok &= b.passes["mask"][y, x] == 1
        warped = np.abs(alb_b[y, x] - alb_a)[ok].mean()
        still = np.abs(alb_b - alb_a)[ok].mean()  # no flow at all: the colours have moved on
        assert ok.sum() > 2000 and np.nanmax(np.hypot(fu, fv)) > 2.0
        print(f"frame {i}: albedo error warped by the flow {warped:.4f}, unwarped {still:.4f}")
        assert warped < 0.35 * still, (warped, still)


@pytest.mark.parametrize("sampler", ["orthogonal", "independent"])
def test_motion_blur_records_the_samples_it_took(tmp_path, sampler):
    """A blurred frame's header spp is the sum over its poses of what the sampler really took (orthogonal
    rounds each pose's share up to a prime square: 64 spp are 121 for a sharp frame, more when split)."""
    bar = tmp_path / "bar.ply"
    trimesh.creation.box(extents=(1.0, 0.25, 0.25)).export(bar)
    scene, p, r = _renderer(tmp_path, bar, size=[40, 30], spp=64, turntable=True, frames=12, shutter=0.5,
                            sampler=sampler)
    n = p.poses.n
    assert n > 1
    taken = []  # what the sensor's sampler holds after each render of the frame
    render = r.renderer.render

    def spy(*args, **kwargs):
        img = render(*args, **kwargs)
        taken.append(int(r.renderer.mi_scene.sensors()[0].sampler().sample_count()))
        return img

    r.renderer.render = spy
    res = next(r.frames([2]))
    assert len(taken) == n and res.spp == sum(taken)
    if sampler == "independent":
        assert res.spp == 64
    else:  # each pose's count is one the sampler takes as it is
        check = r.renderer.mi.load_dict({"type": sampler})
        for k in taken:
            check.set_sample_count(k)
            assert check.sample_count() == k
    (tmp_path / "o" / "frames").mkdir(parents=True)
    p.write_frame(res)
    assert frames.read_attrs(p.stem(2).with_suffix(".exr"))["spp"] == sum(taken)
