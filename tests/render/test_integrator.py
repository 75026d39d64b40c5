"""The ``lights`` integrator: unbiased (it converges to Mitsuba's ``path``), bit-identical, one compile."""

import numpy as np
import pytest

from conftest import ROOT, job_of, pipeline_of


@pytest.fixture(scope="module")
def setup():
    from shakehead.scene.parse import load_scene

    scene = load_scene(ROOT / "scenes" / "shakehead.toml", {"render.size": [24, 18], "render.max_depth": 3,
                                                           "render.sampler": "independent"})
    job = job_of(scene)
    return scene, job.mesh, job.track, job.choice


def _renderer(setup, **render):
    from shakehead.scene.parse import derive

    scene, mesh, _, choice = setup
    return pipeline_of(derive(scene, {f"render.{k}": v for k, v in render.items()}), mesh, choice)


def test_lights_converges_to_path(setup):
    """Per pixel and over the image, the two means agree within their Monte Carlo error."""
    _, _, track, _ = setup
    batches = 16
    m = track.matrix[7]
    mean_l, var_l = _renderer(setup, integrator="lights", spp=256).golden(m, 11, batches)
    mean_p, var_p = _renderer(setup, integrator="path", spp=512).golden(m, 12, batches)
    sigma2 = (var_l + var_p) / batches  # variance of the difference of the two means
    z = (mean_l - mean_p) / np.sqrt(np.maximum(sigma2, 1e-12))
    covered = sigma2 > 1e-10
    assert np.mean(np.abs(z[covered]) > 4.0) < 0.005
    # the whole image: the sum of the differences against its own standard error
    z_all = np.sum(mean_l - mean_p) / np.sqrt(np.sum(sigma2))
    assert abs(z_all) < 4.0, z_all
    # and lights is the less noisy of the two, per sample
    assert np.mean(var_l[covered]) * 256 < np.mean(var_p[covered]) * 512


@pytest.mark.parametrize("sampler", ["multijitter", "ldsampler"])
def test_lights_reruns_bit_identical_one_compile(setup, sampler):
    _, _, track, _ = setup
    r = _renderer(setup, integrator="lights", spp=4, sampler=sampler)
    results = list(r.frames([0, 5, 0, 5]))
    assert np.array_equal(results[0].rgb, results[2].rgb) and np.array_equal(results[1].rgb, results[3].rgb)
    assert not np.array_equal(results[0].rgb, results[1].rgb)
    assert [x.kernels_compiled for x in results[1:]] == [0, 0, 0]
    again = _renderer(setup, integrator="lights", spp=4, sampler=sampler).renderer
    again = again.render(track.matrix[5], int(track.seed[5]))
    assert np.array_equal(again, results[1].rgb)


def test_lights_converges_to_path_with_delta_lights():
    """Point and directional lights (delta: no MIS) and a constant environment, on a diffuse head."""
    from shakehead.scene.parse import parse_scene

    raw = {"lights": [{"type": "point", "position": [2, 2, 4], "radiance": 20},
                      {"type": "directional", "direction": [-1, -0.3, -1], "radiance": 1.5},
                      {"type": "constant", "radiance": 0.1}],
           "material": {"type": "diffuse"}, "render": {"size": [24, 18], "sampler": "independent", "max_depth": 3}}
    scene = parse_scene(raw)
    job = job_of(scene)
    mesh, track, choice = job.mesh, job.track, job.choice
    means = []
    for integ, seed in (("lights", 5), ("path", 6)):
        r = _renderer((scene, mesh, track, choice), integrator=integ, spp=256)
        means.append(r.golden(track.matrix[3], seed, 8))
    (ml, vl), (mp, vp) = means
    z_all = np.sum(ml - mp) / np.sqrt(np.sum((vl + vp) / 8))
    assert abs(z_all) < 4.0, z_all


def test_lights_converges_to_path_under_an_environment_map(setup):
    """With an environment map sampled ENV_SAMPLES times a vertex (multi-sample MIS), lights is still
    unbiased: it converges to path (ground none: path has no shadow catcher), and it is less noisy."""
    from shakehead.scene.parse import parse_scene

    scene, mesh, track, choice = setup
    raw = scene.to_dict()
    raw.pop("lights")
    raw["environment"] = {"preset": "studio", "background": "environment"}
    raw["render"].update(size=[24, 18], max_depth=3, sampler="independent")
    for k in raw["animation"]["keyframes"]:
        del k["time"]
    env_scene = parse_scene(raw, source=scene.source)
    env = (env_scene, mesh, track, choice)
    batches, m = 16, track.matrix[7]
    mean_l, var_l = _renderer(env, integrator="lights", spp=128).golden(m, 11, batches)
    mean_p, var_p = _renderer(env, integrator="path", spp=512).golden(m, 12, batches)
    mean_l, mean_p = mean_l[..., :3], mean_p[..., :3]  # the light reaching the camera (the map itself hidden)
    sigma2 = (var_l + var_p) / batches
    covered = sigma2 > 1e-10
    z = (mean_l - mean_p) / np.sqrt(np.maximum(sigma2, 1e-12))
    assert np.mean(np.abs(z[covered]) > 4.0) < 0.01
    z_all = np.sum(mean_l - mean_p) / np.sqrt(np.sum(sigma2))
    assert abs(z_all) < 4.0, z_all
    assert np.mean(var_l[covered]) * 128 < np.mean(var_p[covered]) * 512


def _point_scene(size=(24, 18)):
    """The point-light scene of bench --cycles (one point light and a constant sky of 1, the head in diffuse
    0.5), from the default scene."""
    from shakehead.bench.adaptive import matched_scene
    from shakehead.scene.parse import load_scene

    return matched_scene(load_scene(ROOT / "scenes" / "shakehead.toml", {"render.size": list(size),
                                                                         "render.sampler": "independent"}))


def test_a_sky_split_at_the_camera_vertex_keeps_the_picture_and_lowers_its_noise(monkeypatch):
    """Where a constant sky is all the light but for point lights, the camera ray's vertex takes SKY_SPLIT more
    BSDF samples of it: the same converged picture (against the build without them), less noise per sample."""
    from shakehead.render import integrator

    scene = _point_scene((96, 72))  # pixels small enough that their noise is the light's, not the pixel's area
    assert integrator.sky_split(scene) == integrator.SKY_SPLIT > 0
    job = job_of(scene)
    mesh, track, choice = job.mesh, job.track, job.choice
    m, batches = track.matrix[0], 16
    mean_s, var_s = _renderer((scene, mesh, track, choice), spp=16).golden(m, 5, batches)
    mean_s = mean_s[..., :3]
    monkeypatch.setattr(integrator, "SKY_SPLIT", 0)
    assert integrator.sky_split(scene) == 0
    mean_n, var_n = _renderer((scene, mesh, track, choice), spp=16).golden(m, 6, batches)
    mean_n = mean_n[..., :3]
    sigma2 = (var_s + var_n) / batches
    z_all = np.sum(mean_s - mean_n) / np.sqrt(np.sum(sigma2))
    assert abs(z_all) < 4.0, z_all
    # the bench's measure (relative: the sky's noise is in the crevices it half reaches): 0.78x measured
    assert np.mean(var_s / (mean_s ** 2 + 1e-2)) < 0.88 * np.mean(var_n / (mean_n ** 2 + 1e-2))


def test_a_photographs_sun_as_a_light_of_its_own_lowers_the_noise():
    """The head under the city map alone (bench --scenes hdri, smaller): with the map's sun a disc light of its
    own, sampled at every vertex, and the sky left warped with its mean (render.mitsuba_scene.analytic_sun),
    the noise per sample is under 0.6x that of the map with its sun in it (the same picture: follow = "object"
    keeps the sun in the map; tests/render/test_environment.py compares the two)."""
    from shakehead.bench.adaptive import hdri_scene
    from shakehead.render.mitsuba_scene import analytic_sun
    from shakehead.scene.parse import derive, load_scene

    split = hdri_scene(load_scene(ROOT / "scenes" / "shakehead.toml", {"render.size": [64, 64]}))
    whole = derive(split, {"environment.follow": "object"})
    assert analytic_sun(split) and not analytic_sun(whole)
    rel = []
    for scene in (split, whole):
        job = job_of(scene)
        mean, var = pipeline_of(scene, job.mesh, job.choice).golden(job.track.matrix[0], 5, 12)
        lit = mean[..., :3].mean(axis=2) > 0.05
        lit[1:-1, 1:-1] &= lit[:-2, 1:-1] & lit[2:, 1:-1] & lit[1:-1, :-2] & lit[1:-1, 2:]  # not its outline
        assert lit.mean() > 0.2
        rel.append(np.mean((var / (mean[..., :3] ** 2 + 1e-2))[lit]))
    assert rel[0] < 0.6 * rel[1], rel


def test_the_sky_is_split_only_where_it_is_the_noise():
    """The rule (render.integrator.sky_split): not under area lights (the default rig, whose frames keep their
    keys) nor under a map; under the flat look's constant environment, and not for Mitsuba's path."""
    from shakehead.render.integrator import SKY_SPLIT, sky_split
    from shakehead.scene.parse import derive, load_scene, under_look

    default = load_scene(ROOT / "scenes" / "shakehead.toml")
    assert sky_split(default) == 0
    assert sky_split(under_look(default, "flat")) == SKY_SPLIT
    assert sky_split(under_look(default, "studio")) == 0
    point = _point_scene()
    assert sky_split(point) == SKY_SPLIT
    assert sky_split(derive(point, {"render.integrator": "path"})) == 0
    two = derive(point, {"lights": [{"type": "constant", "radiance": [1, 1, 1]},
                                    {"type": "area", "position": [0, 2, 4], "radiance": [5, 5, 5]}]})
    assert sky_split(two) == 0


def test_the_indirect_split_is_all_but_the_camera_rays_light_samples_and_keeps_the_picture():
    """render.denoise = "indirect": the integrator's indirect channels hold what the camera ray's surface gathered
    along its BSDF sample (the bounces, and what the sample met of a light); the rest is its light samples,
    which do not depend on how deep the path goes. The picture itself is the unsplit render's, bit for bit."""
    from shakehead import api

    def stack(depth, denoise="indirect", spp=256):
        scene = api.load_scene(overrides={"render.max_depth": depth}, size=[24, 18], spp=spp, frames=1,
                               denoise=denoise, look="studio")
        r = pipeline_of(scene).renderer
        parts = r.layout.split(r.render(r.job.track.matrix[0], 5))
        return parts

    split, plain = stack(4), stack(4, "none")
    np.testing.assert_array_equal(split.rgb, plain.rgb)
    assert plain.indirect is None and split.indirect.shape == split.rgb.shape
    assert np.all(split.indirect >= -1e-6) and np.all(split.indirect <= split.rgb + 1e-5)
    hit = split.alpha > 0.999
    assert hit.mean() > 0.2 and split.indirect[hit].mean() > 0.05 * split.rgb[hit].mean()
    assert np.all(split.indirect[split.alpha == 0.0] == 0.0)  # what met nothing gathered nothing
    # one bounce more adds to the indirect part only: the light samples' part is the same picture
    shallow = stack(2)
    direct4, direct2 = (split.rgb - split.indirect)[hit], (shallow.rgb - shallow.indirect)[hit]
    assert split.rgb[hit].mean() > 1.02 * shallow.rgb[hit].mean()  # the bounce is there to be split off
    assert direct4.mean() == pytest.approx(direct2.mean(), rel=0.01)
    assert split.indirect[hit].mean() > 1.1 * shallow.indirect[hit].mean()
    # without a bounce, the indirect part is what the BSDF sample met of the boxes and the map (MIS-weighted)
    assert shallow.indirect[hit].mean() > 0.02 * shallow.rgb[hit].mean()
    # the denoiser's guides, from the picture's own samples: the object's albedo and unit normals where the
    # camera saw it whole (and the ground's under the catcher), nothing where it saw no surface
    albedo, normal = split.guides
    whole = hit & (split.catcher[..., 0] == 0.0)
    assert whole.mean() > 0.1 and np.all(albedo[whole] > 0.0) and np.all(albedo <= 1.0)
    length = np.linalg.norm(normal[whole], axis=-1)  # of the mean of a pixel's unit normals (a curved surface)
    assert np.all(length <= 1.0 + 1e-5) and np.all(length > 0.8) and length.mean() > 0.97
    assert np.all(albedo[split.alpha == 0.0] == 0.0) and np.all(normal[split.alpha == 0.0] == 0.0)


def _shadow_ratios(scene, seeds, spp=None):
    """(len(seeds), H, W) the shadow catcher's S / U (the mean of R, G, B) of frame 0 per seed (at ``spp``, or the
    scene's), and its coverage (H, W) of the first."""
    from shakehead.render.composite import shadow_of

    job = job_of(scene)
    r = pipeline_of(scene, job.mesh, job.choice).renderer
    out, cov = [], None
    for s in seeds:
        c = r.layout.split(r.render(job.track.matrix[0], int(s), spp=spp)).catcher
        cov = c[..., 0] if cov is None else cov
        out.append(shadow_of(c).mean(axis=2))
    return np.array(out), cov


def test_the_catchers_light_samples_are_a_stratified_set_keeping_the_shadow(monkeypatch):
    """The shadow catcher's CATCHER_SAMPLES light samples of an emitter lie in strips of their sample square:
    against a 1024-spp shadow, each 16-spp frame's error is lower than with samples that each cover the whole
    square (the build before), and their mean is that shadow within the noise."""
    from shakehead.render import integrator
    from shakehead.scene.parse import load_scene, under_look

    scene = under_look(load_scene(ROOT / "scenes" / "shakehead.toml", {"render.size": [64, 48]}), "product")
    assert scene.ground.mode == "shadow" and scene.render.spp == 16
    assert integrator.CATCHER_STRIPS and integrator.CATCHER_SAMPLES > 1
    ref, cov = _shadow_ratios(scene, [999], spp=1024)
    ref = ref[0]
    seeds = range(12)
    strips, _ = _shadow_ratios(scene, seeds)
    monkeypatch.setattr(integrator, "CATCHER_STRIPS", False)
    whole, _ = _shadow_ratios(scene, [100 + s for s in seeds])
    shade = (cov > 0.999) & (ref < 0.95)  # the ground in the head's shadow
    assert shade.sum() > 50, shade.sum()
    err = [np.mean((x[:, shade] - ref[shade]) ** 2) for x in (strips, whole)]
    assert err[0] < 0.9 * err[1], err  # 0.82 measured
    diff = strips[:, shade].mean(axis=0) - ref[shade]
    sigma = np.sqrt(strips[:, shade].var(axis=0, ddof=1) / len(seeds))
    assert abs(diff.sum()) < 4.0 * np.sqrt(np.sum(sigma ** 2)), (diff.sum(), np.sqrt(np.sum(sigma ** 2)))


def test_a_polygons_projected_solid_angle_is_lamberts_formula_clipped_to_the_horizon(setup):
    """The soft boxes' control variate's integral (integrator.projected_solid_angle) against a numpy Monte
    Carlo one, for a rectangle seen whole, seen cut by the horizon, and below the horizon."""
    from shakehead.render import integrator

    _renderer(setup)  # registers the integrator: integrator.mi is the variant's
    mi = integrator.mi
    rng = np.random.default_rng(3)
    corners = np.array([[-1.0, -0.5, 4.0], [1.5, -0.5, 4.0], [1.5, 1.0, 3.0], [-1.0, 1.0, 3.0]])  # a tilted rectangle
    p = rng.normal(size=(12, 3)) * 0.3
    n = rng.normal(size=(12, 3))
    n[:4] = [0.0, 0.0, 1.0]  # facing it: whole
    n[4:8] = [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.2], [0.0, -1.0, 0.2]]  # edge on: cut by the horizon
    n[8] = [0.0, 0.0, -1.0]  # facing away: nothing
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    got = np.array(integrator.projected_solid_angle(mi.Point3f(*p.T), mi.Vector3f(*n.T), corners.tolist()))
    # points uniform on the rectangle: the integral of max(0, n . w) dw is area x mean(cos * cos_l / r^2)
    u, v = rng.random((2, 400_000, 1))
    q = corners[0] + u * (corners[1] - corners[0]) + v * (corners[3] - corners[0])
    normal = np.cross(corners[1] - corners[0], corners[3] - corners[0])
    area = np.linalg.norm(normal)
    normal /= area
    want = []
    for k in range(len(p)):
        d = q - p[k]
        r = np.linalg.norm(d, axis=1)
        d /= r[:, None]
        want.append(area * np.mean(np.maximum(d @ n[k], 0.0) * np.abs(d @ normal) / r ** 2))
    want = np.array(want)
    assert np.all(want[4:8] > 0.01) and np.all(want[4:8] < 0.9 * want[:4].min())  # the cut ones are cut
    assert want[8] == 0.0 and got[8] == 0.0
    np.testing.assert_allclose(got, want, rtol=0.01, atol=1e-4)


def _direct_parts(scene, seeds, spp):
    """(len(seeds), H, W) the camera ray's vertex's light samples (the picture less its indirect part, the mean
    of R, G, B) of frame 0 per seed, and where the camera saw the object (H, W)."""
    job = job_of(scene)
    r = pipeline_of(scene, job.mesh, job.choice).renderer
    out, seen = [], None
    for s in seeds:
        parts = r.layout.split(r.render(job.track.matrix[0], int(s), spp=spp))
        out.append((parts.rgb - parts.indirect).mean(axis=2))
        seen = (parts.alpha - parts.catcher[..., 0]) > 0.999 if seen is None else seen
    return np.array(out), seen


def test_the_soft_boxes_control_variate_keeps_the_picture_and_lowers_its_noise(monkeypatch):
    """BOX_CONTROL: the soft boxes' light samples at the camera ray's vertex estimate only what their light
    differs from its unshadowed diffuse part, which is added in closed form. On the head under the studio
    look, the light samples' part of the picture has less variance from seed to seed than the plain
    estimate's, and its mean is the plain estimate's converged picture within the noise."""
    from shakehead.render import integrator
    from shakehead.scene.parse import load_scene, under_look

    scene = under_look(load_scene(ROOT / "scenes" / "shakehead.toml", {"render.size": [64, 48]}), "studio",
                       render={"denoise": "indirect"})  # the file names none: the look's own, for its split
    assert integrator.BOX_CONTROL
    seeds = range(12)
    cv, seen = _direct_parts(scene, seeds, spp=4)
    monkeypatch.setattr(integrator, "BOX_CONTROL", False)
    plain, _ = _direct_parts(scene, [100 + s for s in seeds], spp=4)
    ref = _direct_parts(scene, [999], spp=1024)[0][0]
    assert seen.sum() > 300, seen.sum()
    var = [x[:, seen].var(axis=0, ddof=1).mean() for x in (cv, plain)]
    assert var[0] < 0.8 * var[1], var  # 0.59 measured (1.00 without the control)
    for x in (cv, plain):
        diff = x[:, seen].mean(axis=0) - ref[seen]
        sigma = np.sqrt(x[:, seen].var(axis=0, ddof=1) / len(seeds))
        assert abs(diff.sum()) < 4.0 * np.sqrt(np.sum(sigma ** 2)), (diff.sum(), np.sqrt(np.sum(sigma ** 2)))


def _stacks(scene, seeds, spp):
    """(len(seeds), H, W, C) raw renders of frame 0 of ``scene``, one per seed, and their renderer."""
    job = job_of(scene)
    r = pipeline_of(scene, job.mesh, job.choice).renderer
    return np.array([r.render(job.track.matrix[0], int(s), spp=spp) for s in seeds]), r


def _less_noise_same_picture(x, y, want, most: float):
    """x, y: (seeds, N) per-pixel values of two builds' renders, seed by seed: x has under ``most`` of y's
    variance from seed to seed, and each mean is ``want`` (N,) within 4 sigma over the N pixels."""
    var = [z.var(axis=0, ddof=1).mean() for z in (x, y)]
    assert var[0] < most * var[1], var
    for z in (x, y):
        diff = z.mean(axis=0) - want
        sigma = np.sqrt(z.var(axis=0, ddof=1) / len(z))
        assert abs(diff.sum()) < 4.0 * np.sqrt(np.sum(sigma ** 2)), (diff.sum(), np.sqrt(np.sum(sigma ** 2)))


def test_the_soft_boxes_stop_at_the_floor_and_keep_the_picture_with_less_noise(monkeypatch):
    """mitsuba_scene.CLIP_BOXES: with a ground, each soft box is cut to its part above the floor's plane (the
    floor hides the rest from every point above it). On the head under the studio look, the boxes' corners are
    all at or above the floor, the fill box is cut at it, the picture (the object's light and the shadow
    catcher's) has less variance from seed to seed than with whole boxes, and its mean is the whole boxes'
    converged picture within the noise."""
    from shakehead.render import integrator, mitsuba_scene
    from shakehead.scene.parse import load_scene, under_look

    # the part of a box above a plane, in numpy: cut, whole, none
    c = np.array([0.8, 0.2, 0.6]) / np.linalg.norm([0.8, 0.2, 0.6])
    t = np.cross([0.0, 1.0, 0.0], c)
    t /= np.linalg.norm(t)
    b = np.cross(c, t)
    shift, half = mitsuba_scene.above_floor(c, b, (0.5, 0.9), -0.9, r=50.0)
    low, high = (50.0 * (c + (shift + s * half[1]) * b)[1] for s in (-1.0, 1.0))
    assert abs(low - -0.9) < 1e-9 and abs(high - 50.0 * (c + 0.9 * b)[1]) < 1e-9 and half[0] == 0.5
    assert mitsuba_scene.above_floor(c, b, (0.5, 0.1), -0.9, r=50.0) == (0.0, (0.5, 0.1))
    assert mitsuba_scene.above_floor(c, b, (0.5, 0.9), 60.0, r=50.0) is None

    scene = under_look(load_scene(ROOT / "scenes" / "shakehead.toml", {"render.size": [64, 48]}), "studio")
    assert mitsuba_scene.CLIP_BOXES and scene.ground.mode == "shadow"

    def lowest_corners(r):  # each soft box's lowest corner's y, in the renderer's Mitsuba scene
        return [min(y for _, y, _ in integrator._rectangle(x)[0]) for x in r.mi_scene.shapes()
                if x.id().startswith(integrator.LOOK_BOX)]

    seeds = range(12)
    cut, r = _stacks(scene, seeds, 4)
    lows = lowest_corners(r)
    assert len(lows) == 3 and min(lows) > r.ground_height - 1e-4, (lows, r.ground_height)
    assert abs(min(lows) - r.ground_height) < 1e-4  # the fill box reaches below the horizon: it is cut there
    monkeypatch.setattr(mitsuba_scene, "CLIP_BOXES", False)
    whole, r = _stacks(scene, [100 + s for s in seeds], 4)
    assert min(lowest_corners(r)) < r.ground_height - 1.0
    ref = _stacks(scene, [999], 1024)[0][0]
    parts = r.layout.split(ref)
    seen = (parts.alpha - parts.catcher[..., 0]) > 0.999
    ground = parts.catcher[..., 0] > 0.999
    assert seen.sum() > 300 and ground.sum() > 300, (seen.sum(), ground.sum())
    shadowed, unshadowed = r.layout.shadow_light  # the catcher's S and U, R, G, B each
    for where, channels, most in ((seen, [0, 1, 2], 0.8), (ground, list(shadowed), 0.9),
                                  (ground, list(unshadowed), 0.9)):
        x, y = (z[:, where][..., channels].mean(axis=-1) for z in (cut, whole))  # a pixel's R, G, B move together
        _less_noise_same_picture(x, y, ref[where][..., channels].mean(axis=-1), most)  # 0.30 (object), 0.82 (S, U)


def test_the_map_below_the_floor_is_black_and_the_picture_stays_with_less_noise(monkeypatch):
    """mitsuba_scene.CUT_MAP: with a ground, the map is black below the directions the ground hides from every
    point of the object (environment.above_horizon, mitsuba_scene.hidden_below). Every direction kept reads
    the map as before; on the head under the outdoor look (its sky sends 40% of its light from below the
    horizon) the picture has less variance from seed to seed and its mean is the whole map's converged picture
    within the noise."""
    from shakehead.render import environment, mitsuba_scene
    from shakehead.scene.parse import load_scene, under_look

    sky = environment.sun_split("outdoor", None)[0]
    drop = mitsuba_scene.hidden_below(-0.95, 1.01)
    assert 0.005 < drop < 0.02, drop  # about 0.6 degrees: a ray from 2 units up meets the floor inside its square
    cut = environment.above_horizon(sky, drop)
    e = np.linspace(-drop, np.pi / 2, 200)
    d = np.stack([np.cos(e) * 0.6, np.sin(e), np.cos(e) * 0.8], axis=-1)
    np.testing.assert_array_equal(environment.lookup(cut, d), environment.lookup(sky, d))
    below = environment.directions(*sky.shape[:2])[..., 1] < -np.sin(drop + 2 * np.pi / sky.shape[0])
    assert np.all(cut[below] == 0.0) and sky[below].mean() > 0.01

    scene = under_look(load_scene(ROOT / "scenes" / "shakehead.toml", {"render.size": [64, 48]}), "outdoor",
                       render={"denoise": "none"})
    assert mitsuba_scene.CUT_MAP and scene.ground.mode == "shadow"

    seeds = range(12)
    kept, _ = _stacks(scene, seeds, 4)
    monkeypatch.setattr(mitsuba_scene, "CUT_MAP", False)
    whole, r = _stacks(scene, [100 + s for s in seeds], 4)
    ref = _stacks(scene, [999], 1024)[0][0]
    parts = r.layout.split(ref)
    seen = (parts.alpha - parts.catcher[..., 0]) > 0.999
    assert seen.sum() > 300, seen.sum()
    x, y = (z[:, seen][..., :3].mean(axis=-1) for z in (kept, whole))
    _less_noise_same_picture(x, y, ref[seen][..., :3].mean(axis=-1), 0.9)  # 0.58 measured (0.99 with the whole map)
