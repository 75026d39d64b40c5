"""Environment lighting, the shadow catcher and the composited background, through the real Mitsuba."""

from __future__ import annotations

import numpy as np
import pytest

import shakehead
from conftest import ROOT, run_module
from shakehead.job import plan as planning
from shakehead.output import frames
from shakehead.render import composite, environment as env
from shakehead.render.passes import GeometryPasses
from shakehead.render.pipeline import FramePipeline
from shakehead.render.renderer import Renderer
from shakehead.scene.camera import pinhole

HEAD = str(ROOT / "scenes" / "head.ply")


def pattern(h=64, w=128) -> np.ndarray:
    """A smooth lat-long test map: colour varies with both angles, brightest towards +X."""
    d = env.directions(h, w)
    return np.stack([1.0 + 0.8 * d[..., 0], 1.0 + 0.5 * d[..., 1], 1.0 - 0.6 * d[..., 2]], -1).astype(np.float32)


def write_map(path, img):
    frames.write_exr(path, img, {})
    return path


def renderer_for(scene):
    """(job, frame pipeline) of ``scene``."""
    p = planning.plan(scene, ROOT, make_output=False)
    return p, FramePipeline(Renderer(p))


@pytest.mark.parametrize("rotation", [0.0, 90.0])
def test_the_background_is_mitsubas_own_view_of_the_map(tmp_path, rotation):
    """Where the camera misses the object, the composited background equals what Mitsuba shows of the
    envmap itself: the lat-long convention and the rotation's sense agree."""
    import mitsuba as mi

    user = write_map(tmp_path / "pattern.exr", pattern())
    scene = shakehead.load_scene(None, mesh=HEAD, size=[48, 32], spp=64, variant="llvm_ad_rgb",
                                 overrides={"environment.file": str(user), "environment.rotation": rotation,
                                            "environment.background": "environment", "camera.fov": 60.0})
    p, r = renderer_for(scene)
    sensor = r.renderer.mi_scene.sensors()[0]
    plain = mi.load_dict({"type": "scene", "integrator": {"type": "path", "max_depth": 1}, "sensor": sensor,
                          "env": {"type": "envmap", "filename": str(user),
                                  "to_world": mi.ScalarTransform4f().rotate([0, 1, 0], rotation)}})
    ref = np.array(mi.render(plain, spp=64), np.float32)[..., :3]
    ours = composite.Background(scene, pinhole(scene)).image()
    rel = np.abs(ours - ref) / ref
    assert np.median(rel) < 0.01 and rel.max() < 0.05
    if rotation:  # and the other sense would be wrong
        wrong = composite.Background(scene, pinhole(scene)).image(np.radians(-2 * rotation))
        assert np.median(np.abs(wrong - ref) / ref) > 0.05


def test_the_map_lights_the_matching_side_and_turns_with_rotation(tmp_path):
    """A map bright on +X (the image's right) lights the head's right side; turned 180 degrees, its left."""
    h, w = 64, 128
    d = env.directions(h, w)
    img = (0.05 + 20.0 * np.clip(d[..., 0], 0, None) ** 8)[..., None] * np.ones(3, np.float32)
    user = write_map(tmp_path / "side.exr", img.astype(np.float32))
    sides = []
    for rot in (0.0, 180.0):
        scene = shakehead.load_scene(None, mesh=HEAD, size=[48, 48], spp=16,
                                     overrides={"environment.file": str(user), "environment.rotation": rot,
                                                "environment.color": [0.0, 0.0, 0.0]})
        _, r = renderer_for(scene)
        rgb = r.picture(np.eye(4), 7)
        lum = rgb.mean(axis=2)
        sides.append((lum[:, :24].mean(), lum[:, 24:].mean()))
    (l0, r0), (l1, r1) = sides
    assert r0 > 2 * l0 and l1 > 2 * r1


def test_the_shadow_catcher_darkens_under_the_object_and_nowhere_else(tmp_path):
    base = {"environment.preset": "studio", "ground.mode": "shadow", "environment.color": [0.3, 0.2, 0.1]}
    scene = shakehead.load_scene(None, mesh=HEAD, size=[64, 64], spp=16, overrides=base)
    p, r = renderer_for(scene)
    results = list(r.frames([0]))
    rgb = results[0].rgb
    top = rgb[:4].reshape(-1, 3)  # the sky behind, far from the object and its shadow: the colour, exactly
    assert np.allclose(top, [0.3, 0.2, 0.1], atol=1e-6)
    rr = r.renderer
    _, _, mask = GeometryPasses(rr.mi, rr.mi_scene, rr.camera).surface()  # the object alone, not the ground
    below = (mask == 0) & (np.arange(64)[:, None] > 40) & (np.abs(np.arange(64)[None, :] - 32) < 10)
    assert below.sum() > 10
    assert rgb[below].mean(axis=0)[0] < 0.9 * 0.3  # the contact shadow under the chin
    # transparent: the shadow lives in alpha, the colour there is black (premultiplied)
    t = shakehead.load_scene(scene, overrides={"environment.background": "transparent"})
    _, rt = renderer_for(t)
    res = list(rt.frames([0]))[0]
    assert res.alpha is not None
    assert np.all(res.alpha[:4] == 0.0) and np.all(res.rgb[:4] == 0.0)
    assert res.alpha[below].mean() > 0.1 and np.all(res.rgb[below] < 1e-6)


def test_follow_object_turns_the_lighting_with_the_object():
    over = {"environment.preset": "forest", "environment.background": "environment"}
    kernels = {}
    backgrounds = {}
    for follow in ("camera", "object"):
        scene = shakehead.load_scene(None, mesh=HEAD, size=[32, 32], spp=4, frames=8, turntable=True,
                                     overrides={**over, "environment.follow": follow})
        p, r = renderer_for(scene)
        res = list(r.frames([0, 2, 4]))
        kernels[follow] = sum(x.kernels_compiled for x in res[1:])
        backgrounds[follow] = [x.rgb[:3, :3].copy() for x in res]
    assert np.array_equal(backgrounds["camera"][0], backgrounds["camera"][2])  # a fixed world behind
    assert not np.allclose(backgrounds["object"][0], backgrounds["object"][1], rtol=0.05)  # it turns
    assert kernels == {"camera": 0, "object": 0}  # the map's rotation is no literal in the kernel


@pytest.mark.parametrize("content,needle", [(None, "not found"), (b"not an image", "cannot read the environment")])
def test_a_missing_or_unreadable_map_is_one_line(tmp_path, content, needle):
    f = tmp_path / "sky.hdr"
    if content is not None:
        f.write_bytes(content)
    r = run_module("shakehead.render", "--mesh", HEAD, "--env", str(f), "--out", str(tmp_path / "o"),
                   "--no-progress", "--frames", "2", "--size", "16x16", "--spp", "1")
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert needle in lines[-1] and lines[-1].startswith("shakehead: error: ") and "Traceback" not in r.stderr
    assert not (tmp_path / "o" / "frames").exists() or not list((tmp_path / "o" / "frames").iterdir())


def test_lowest_point_puts_the_ground_under_every_pose():
    scene = shakehead.load_scene(None, mesh=HEAD, size=[16, 16], spp=1, overrides={"ground.mode": "shadow"})
    p, r = renderer_for(scene)
    ys = [(p.mesh.vertices @ m[:3, :3].T + m[:3, 3])[:, 1].min() for m in p.track.matrix]
    assert r.renderer.ground_height == pytest.approx(min(ys))


@pytest.mark.parametrize("mode", ["shadow", "visible"])
def test_the_camera_sees_the_ground_down_to_the_frames_lower_edge(tmp_path, mode):
    """A flat slab's ground lies close under the camera's height: the camera's clip range, once the object's
    sphere's, cut it off in a straight line across the frame's lower part (the contact shadow's penumbra
    ended there, on the milk truck as on this slab). Every pixel of the lower rows now sees the ground, and
    with no ground the clip range is the object's, as before."""
    import trimesh

    from shakehead.scene.camera import camera_distance, clip_range

    slab = tmp_path / "slab.ply"
    trimesh.creation.box(extents=(2.0, 0.6, 1.2)).export(slab)
    scene = shakehead.load_scene(None, mesh=str(slab), size=[64, 48], spp=4, turntable=True, frames=4,
                                 overrides={"look": "studio", "ground.mode": mode})
    p, r = renderer_for(scene)
    ground = r.renderer.ground_height
    assert -0.4 < ground < -0.1, ground  # the slab's lowest point, close under the camera (at y = 0)
    hit, points, _ = GeometryPasses(r.renderer.mi, r.renderer.mi_scene, r.renderer.camera).surface()
    lower = np.zeros(hit.shape, bool)
    lower[36:] = True  # the frame's lowest quarter: the ground in front of the slab
    with np.errstate(invalid="ignore"):
        on_ground = ~hit & (np.abs(points[..., 1] - ground) < 1e-3)  # a miss's point is not on the plane
    assert on_ground[lower].all(), f"{(~on_ground[lower]).sum()} of the lowest rows' pixels see no ground"
    if mode == "shadow":
        cov = r.renderer.layout.split(r.renderer.render(p.track.matrix[0], 1)).catcher[..., 0]
        assert (cov[lower] == 1.0).all(), cov[lower].mean()
    bare = shakehead.load_scene(None, mesh=str(slab), size=[64, 48], overrides={"ground.mode": "none"})
    c = bare.camera
    dist = camera_distance(c.fov, c.margin)
    assert clip_range(bare) == (max(dist - 1.5 * c.margin, 1e-3), dist + 100.0)


def test_a_look_job_writes_its_look_and_the_look_sheet(tmp_path):
    """--look studio through the command line: the look's settings in report.json and review.html, the look
    sheet (frame 0 under every look), the frames through the look's view."""
    import json

    from shakehead.output import view
    from shakehead.scene.look import LOOKS

    out = tmp_path / "o"
    r = run_module("shakehead.render", "--mesh", HEAD, "--look", "studio", "--turntable", "--frames", "4",
                   "--size", "40x32", "--spp", "4", "--out", str(out), "--no-progress")
    assert r.returncode == 0, r.stderr
    rep = json.loads((out / "report.json").read_text())
    s = rep["settings"]
    assert s["look"] == "studio" and s["environment"]["preset"] == "studio" and s["ground"]["mode"] == "shadow"
    assert s["render"]["view"] == "neutral" and s["lights"] == []
    page = (out / "review.html").read_text()
    assert "<h2>Look</h2>" in page and page.count("alt='look ") == len(LOOKS)
    for name in LOOKS:
        assert frames.read_png(out / "review" / f"look_{name}.png").shape == (128, 160, 3)  # 160 px wide
    rgb, _ = frames.read_exr(out / "frames" / "0000.exr")
    png = frames.read_png(out / "frames" / "0000.png")
    assert np.abs(png.astype(int) - view.display8(rgb, "neutral", 0.0)).max() <= 1
    assert np.allclose(rgb[0, 0], [0.045, 0.045, 0.05], atol=1e-6)  # the look's background colour, in the corner


def test_a_truncated_hdr_is_one_line(tmp_path):
    bad = tmp_path / "cut.hdr"
    bad.write_bytes(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 8 +X 16\nabc")
    r = run_module("shakehead.render", "--mesh", str(HEAD), "--env", str(bad), "--frames", "1", "--size", "16x16",
                   "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    lines = r.stderr.strip().splitlines()
    assert "cannot read the environment map" in lines[-1] and lines[-1].endswith("need a lat-long .exr or .hdr")
    assert not any(line.startswith("Read error") for line in lines), r.stderr


def _studio(**over):
    return shakehead.load_scene(None, mesh=HEAD, size=[32, 24], look="studio", variant="llvm_ad_rgb",
                                overrides={"render.sampler": "independent", **over})


def test_the_soft_boxes_are_rectangle_lights_that_light_as_the_map_does():
    """studio's boxes are rectangle lights (the map keeps its gradient) where the map is fixed to the
    camera, and the picture converges to that of the map with its boxes (follow = "object", still)."""
    means, shapes = {}, {}
    for follow in ("camera", "object"):
        _, r = renderer_for(_studio(**{"environment.follow": follow, "ground.mode": "none"}))
        shapes[follow] = sorted(s.id() for s in r.renderer.mi_scene.shapes() if s.id().startswith("look_"))
        mean, _ = r.golden(np.eye(4), 5, 8)
        means[follow] = mean[..., :3]
    assert shapes == {"camera": ["look_box_0", "look_box_1", "look_box_2"], "object": []}
    a, b = means["camera"], means["object"]
    lit = b.mean(axis=2) > 0.02  # the head
    assert lit.mean() > 0.2
    assert abs(a[lit].mean() / b[lit].mean() - 1.0) < 0.02
    assert np.median(np.abs(a[lit] - b[lit]) / b[lit]) < 0.06  # pixel by pixel too: the same picture


@pytest.mark.parametrize(("look", "preset"), [("outdoor", "outdoor"), ("studio", "city")])
def test_a_sun_is_a_disc_light_that_lights_as_the_map_does(look, preset):
    """outdoor's sun, and the sun of a photograph (the city map), is a disc light (the map keeps its sky) of
    the map's sun's light, where the map is fixed to the camera; the picture converges to that of the map with
    its sun (follow = "object", still), pixel by pixel."""
    img = env.load(preset, None)
    irradiance, _ = env.floor_light(img)
    sky, sun, radius, radiance = env.sun_split(preset)
    sun_on_floor = radiance.mean() * 2 * np.pi * (1 - np.cos(np.radians(radius))) * sun[1]
    assert env.floor_light(sky)[0] + sun_on_floor == pytest.approx(irradiance, rel=2e-3)  # no light lost
    assert sky.max() < 0.01 * img.max() and radiance.min() > 1000  # the sun left the map
    means, shapes = {}, {}
    for follow in ("camera", "object"):
        scene = shakehead.load_scene(None, mesh=HEAD, size=[32, 24], look=look, variant="llvm_ad_rgb",
                                     overrides={"render.sampler": "independent", "environment.follow": follow,
                                                "environment.preset": preset, "ground.mode": "none"})
        _, r = renderer_for(scene)
        shapes[follow] = sorted(s.id() for s in r.renderer.mi_scene.shapes() if s.id().startswith("look_"))
        mean, _ = r.golden(np.eye(4), 5, 8)
        means[follow] = mean[..., :3]
    assert shapes == {"camera": ["look_sun"], "object": []}
    a, b = means["camera"], means["object"]
    lit = b.mean(axis=2) > 0.02
    assert lit.mean() > 0.2
    assert abs(a[lit].mean() / b[lit].mean() - 1.0) < 0.02
    assert np.median(np.abs(a[lit] - b[lit]) / b[lit]) < 0.06


def test_a_photographs_sun_is_found_where_it_is_and_only_where_one_is():
    """find_sun takes out a small bright disc that sends a tenth of a map's light, at its place and of its
    spread (a synthetic sky with a sun of 1.5 degrees), and the bundled city map's sun (a quarter of its
    light); not the broad light of forest, courtyard, sunset (a weak sun low down) or the soft boxes."""
    h, w = 256, 512
    d = env.directions(h, w)
    true = np.array([0.3, 0.6, -0.5])
    true /= np.linalg.norm(true)
    sky = np.ones((h, w, 3), np.float32) * np.float32(0.5 + 0.5 * np.clip(d[..., 1:2], 0, 1))
    disc = d @ true > np.cos(np.radians(1.5))
    sunny = sky.copy()
    sunny[disc] += 2000.0
    found = env.find_sun(sunny)
    assert found is not None
    centre, taken, radius = found
    assert np.degrees(np.arccos(centre @ true)) < 0.2
    assert taken >= 1.5 and 1.2 < radius < 1.9  # all of the disc taken out, an even disc of its spread
    assert env.find_sun(sky) is None  # no sun
    weak = sky.copy()
    weak[disc] += 20.0  # a sun that sends 3% of the light
    assert env.find_sun(weak) is None
    c, _, r = env.find_sun(env.load("city", None))
    assert 0.3 < r < 1.0 and c[1] > 0.5  # high in the sky, a degree across
    for name in ("forest", "courtyard", "sunset", "studio", "product"):
        assert env.sun_split(name) is None, name


def test_a_camera_ray_that_meets_a_soft_box_sees_the_background():
    """A box in view (the rim box, behind the head, at a 90-degree field of view) is not a black hole in
    the frame: the camera sees the background there, exactly."""
    import mitsuba as mi

    from shakehead.render.mitsuba_scene import look_light_dicts
    from shakehead.scene.camera import pinhole

    scene = _studio(**{"camera.fov": 90.0, "render.spp": 4})
    _, r = renderer_for(scene)
    rim = np.array(look_light_dicts(mi, scene)["look_box_2"]["to_world"].matrix)[:3, 3]
    (u, v), z = pinhole(scene).project(rim)
    assert z > 0 and 0 <= u < 32 and 0 <= v < 24, (u, v, z)
    rgb = next(r.frames([0])).rgb
    np.testing.assert_array_equal(rgb[int(v), int(u)], np.float32(scene.environment.color))


def test_the_catcher_traces_only_rays_that_can_meet_the_object():
    """Catcher samples whose rays miss the sphere the object never leaves take no shadow ray: where only
    the object can shadow the catcher (a point light and an even sky, nothing else in the scene), the frame
    is the one that traces every ray, bit for bit."""
    from unittest import mock

    from shakehead.render import renderer as renderer_mod

    scene = shakehead.load_scene({"mesh": {"path": HEAD}, "ground": {"mode": "shadow"},
                                  "lights": [{"type": "point", "position": [-1.0, 3.0, 1.5], "radiance": 15.0},
                                             {"type": "constant", "radiance": 0.3}],
                                  "render": {"size": [32, 24], "spp": 8, "alpha": True}})
    frames_ = {}
    for name, reach in (("culled", renderer_mod.reach), ("every ray", lambda mesh, track: 0.0)):
        with mock.patch.object(renderer_mod, "reach", reach):
            _, r = renderer_for(scene)
            frames_[name] = next(r.frames([0]))
    culled, every = frames_["culled"], frames_["every ray"]
    np.testing.assert_array_equal(culled.rgb, every.rgb)
    np.testing.assert_array_equal(culled.alpha, every.alpha)
    assert culled.alpha[12:].max() > 0.05  # the shadow lives in alpha: it is there to agree on


def test_the_catcher_reflects_as_bright_as_the_floor_is_shown():
    """In the object's reflections and bounce light the shadow catcher is a floor of the brightness the
    picture shows: a dark backdrop gives a dark floor, a light one a light floor; a visible floor keeps
    ground.color."""
    import mitsuba as mi

    from shakehead.render.mitsuba_scene import catcher_albedo, ground_dict

    studio, product = (shakehead.load_scene(None, mesh=HEAD, look=name) for name in ("studio", "product"))
    irradiance, _ = env.floor_light(env.load("studio", None))
    a = catcher_albedo(studio)
    assert a[0] == pytest.approx(np.pi * np.mean(studio.environment.color) / irradiance) and a[0] < 0.1
    assert catcher_albedo(product)[0] > 0.5
    assert ground_dict(mi, studio, -1.0)["bsdf"]["reflectance"]["value"] == list(a)
    visible = shakehead.load_scene(studio, overrides={"ground.mode": "visible", "ground.color": [0.3, 0.3, 0.3]})
    assert ground_dict(mi, visible, -1.0)["bsdf"]["reflectance"]["value"] == [0.3, 0.3, 0.3]
    clear = shakehead.load_scene(studio, overrides={"environment.background": "transparent"})
    assert catcher_albedo(clear) == clear.ground.color


def test_the_denoiser_leaves_the_background_exact():
    """With a look, the render is denoised before the background is laid in: far from the object and its
    shadow the frame is the background colour exactly, and the raw frame beside it is not denoised."""
    scene = _studio(**{"render.denoise": "oidn", "render.spp": 4})
    _, r = renderer_for(scene)
    res = next(r.frames([0]))
    np.testing.assert_array_equal(res.rgb[:2], np.broadcast_to(np.float32(scene.environment.color), (2, 32, 3)))
    assert not np.array_equal(res.rgb, res.raw)


@pytest.mark.parametrize(("over", "samples"), [
    ({"environment.preset": "forest"}, "ENV_SAMPLES"),  # a photograph with no sun to take out
    ({"environment.preset": "city", "environment.follow": "object"}, "ENV_SAMPLES"),  # its sun stays in it
    ({"environment.preset": "city"}, "PHOTO_SKY_SAMPLES"),  # the sun is a light: the sky left
    ({"environment.preset": "studio", "environment.follow": "object"}, "LIGHTS_IN_MAP_SAMPLES"),  # boxes in the map
    ({"environment.preset": "outdoor", "environment.follow": "object"}, "LIGHTS_IN_MAP_SAMPLES"),  # its sun too
    ({"environment.preset": "studio"}, None),  # the boxes are lights: the gradient by BSDF samples (0)
    ({"environment.preset": "outdoor"}, "SKY_SAMPLES"),  # the sun is a light: the sky left
])
def test_each_map_takes_the_light_samples_measured_for_its_kind(over, samples):
    from shakehead.render import integrator as lights

    _, r = renderer_for(shakehead.load_scene(None, mesh=HEAD, size=[16, 16], overrides=over))
    assert r.renderer.mi_scene.integrator().env_samples == (0 if samples is None else getattr(lights, samples))
    # else the cases above could not tell them apart
    assert len({lights.ENV_SAMPLES, lights.LIGHTS_IN_MAP_SAMPLES, lights.PHOTO_SKY_SAMPLES, lights.SKY_SAMPLES}) == 4


def test_a_sky_without_its_sun_is_warped_with_its_mean_and_a_key_given_wins():
    """Once its sun is a light of its own, a sky is smooth: its envmap warp keeps the map's mean (no MIS
    compensation, measured by bench --looks and --scenes hdri), where a photograph with its sun in it (or none
    to take out) takes it out; "auto" is the default, and true or false given wins."""
    import mitsuba as mi

    from shakehead.render.mitsuba_scene import environment_dict
    from shakehead.scene.parse import under_look

    base = shakehead.load_scene(None, mesh=HEAD, size=[16, 16])

    def env(**over):
        return shakehead.load_scene(None, mesh=HEAD, size=[16, 16],
                                    overrides={f"environment.{k}": v for k, v in over.items()})

    renderer_for(base)  # the variant set
    assert base.environment.mis_compensation == "auto"
    assert environment_dict(mi, under_look(base, "outdoor"))["mis_compensation"] is False
    assert environment_dict(mi, env(preset="city"))["mis_compensation"] is False  # its sun taken out
    assert environment_dict(mi, env(preset="city", follow="object"))["mis_compensation"] is True  # left in
    assert environment_dict(mi, env(preset="forest"))["mis_compensation"] is True  # no sun to take out
    given = under_look(base, "outdoor", environment={"mis_compensation": True})
    assert environment_dict(mi, given)["mis_compensation"] is True
    assert environment_dict(mi, env(preset="city", mis_compensation=True))["mis_compensation"] is True
    assert environment_dict(mi, env(preset="forest", mis_compensation=False))["mis_compensation"] is False
