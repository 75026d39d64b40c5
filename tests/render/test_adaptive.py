"""Adaptive sampling: samples where the noise is, the same frame for the same seed, the error it promises."""

import json

import numpy as np
import pytest

from conftest import ROOT, job_of, run_module


@pytest.fixture(scope="module")
def matched():
    """The bench's point-light scene (one point light, a constant grey environment) at 64x64."""
    from shakehead.bench.adaptive import matched_scene
    from shakehead.scene.parse import load_scene

    scene = matched_scene(load_scene(ROOT / "scenes" / "shakehead.toml", {"render.size": [64, 64]}))
    job = job_of(scene)
    return scene, job.mesh, job.track, job.choice


def _renderer(matched, **render):
    from shakehead.render.renderer import Renderer
    from shakehead.scene.parse import derive

    scene, mesh, _, choice = matched
    over = {f"render.{k}": list(v) if isinstance(v, tuple) else v for k, v in render.items()}
    return Renderer(job_of(derive(scene, over), mesh, choice))


def _relrmse(x, ref):
    from shakehead.bench.quality import relrmse

    return relrmse(x[..., :3], ref[..., :3])


@pytest.fixture(scope="module")
def reference(matched):
    """The converged picture of frame 0: 2048 spp of the fixed sampler."""
    _, _, track, _ = matched
    r = _renderer(matched, spp=256, sampler="independent")
    return np.mean([r.render(track.matrix[0], 100 + k) for k in range(8)], axis=0)


def test_same_seed_same_frame_bit_for_bit(matched):
    _, _, track, _ = matched
    a = _renderer(matched, adaptive=True)
    b = _renderer(matched, adaptive=True)
    first = a.render(track.matrix[3], 7)
    map_a = a.spp_map.copy()
    assert np.array_equal(first, b.render(track.matrix[3], 7)) and np.array_equal(map_a, b.spp_map)
    assert np.array_equal(first, a.render(track.matrix[3], 7))  # and again in the same renderer
    assert not np.array_equal(first, a.render(track.matrix[3], 8))  # another seed, other samples


def test_samples_go_where_the_noise_is(matched):
    """The constant environment seen directly has no noise: those pixels keep the first pass's samples, the
    head's get more; every pixel has at least min_spp and at most max_spp."""
    _, _, track, _ = matched
    r = _renderer(matched, adaptive=True, min_spp=4, max_spp=200, noise_threshold=0.01)
    stack = r.render(track.matrix[0], 5)
    spp = r.spp_map
    assert spp.shape == stack.shape[:2] and spp.min() == 4 and spp.max() <= 200
    background = np.all(np.abs(stack[..., :3] - 1.0) < 1e-6, axis=-1)  # the grey environment (radiance 1)
    assert 0.3 < background.mean() < 0.9
    inner = background.copy()  # background away from the silhouette (the 5x5 neighbourhood reaches 2 pixels)
    for dy in range(-3, 4):
        for dx in range(-3, 4):
            inner &= np.roll(background, (dy, dx), axis=(0, 1))
    assert np.all(spp[inner] == 4)
    assert spp[~background].mean() > 4 * 4


def test_more_accurate_than_fixed_spp_at_the_same_samples(matched, reference):
    """At the same mean samples per pixel, adaptive sampling's error against the converged picture is lower;
    and a lower threshold gives a lower error."""
    _, _, track, _ = matched
    m = track.matrix[0]
    errors = {}
    for t in (0.02, 0.01):
        r = _renderer(matched, adaptive=True, noise_threshold=t)
        errors[t] = np.mean([_relrmse(r.render(m, 20 + k), reference) for k in range(3)])
        mean_spp = float(r.spp_map.mean())
    fixed = _renderer(matched, spp=max(1, round(mean_spp)), sampler="independent")
    fixed_error = np.mean([_relrmse(fixed.render(m, 20 + k), reference) for k in range(3)])
    assert errors[0.01] < errors[0.02]
    assert errors[0.01] < 0.8 * fixed_error, (errors, fixed_error, mean_spp)


def test_converges_to_the_fixed_picture_with_alpha_and_aovs(matched, reference):
    """Unbiased: at a low threshold the adaptive picture is the converged one; alpha and an AOV (albedo)
    are averaged over each pixel's samples like the colour."""
    _, _, track, _ = matched
    m = track.matrix[0]
    r = _renderer(matched, adaptive=True, noise_threshold=0.004, max_spp=1024, alpha=True, passes=("albedo",))
    stack = r.render(m, 3)
    fixed = _renderer(matched, spp=256, alpha=True, passes=("albedo",)).render(m, 3)
    assert stack.shape == fixed.shape == (64, 64, 7)
    assert _relrmse(stack, fixed) < 0.02
    assert np.abs(stack[..., 3] - fixed[..., 3]).mean() < 0.01 and 0 <= stack[..., 3].min() <= stack[..., 3].max() <= 1
    assert np.abs(stack[..., 4:] - fixed[..., 4:]).mean() < 0.01


def test_a_job_records_the_spp_map(tmp_path, tiny_scene):
    """--adaptive: the EXR header and report.json hold the per-pixel spp's min, mean and max; --passes spp
    writes the map; zero kernels compiled after frame 0; a rerun keeps every frame, another threshold
    is another render."""
    from shakehead.output import frames

    scene = tiny_scene(w=40, h=30)
    out = tmp_path / "out"
    args = [str(scene), "--adaptive", "--passes", "spp", "--out", str(out), "--no-progress", "--no-video"]
    r = run_module("shakehead.render", *args)
    assert r.returncode == 0, r.stderr
    report = json.loads((out / "report.json").read_text())
    assert [f["kernels_compiled"] for f in report["frames"]][1:] == [0] * 7
    means = []
    for f in report["frames"]:
        channels, attrs = frames.read_channels(out / "frames" / f"{f['index']:04d}.exr")
        spp = channels["spp"]
        stats = {"min": int(spp.min()), "mean": round(float(spp.mean()), 3), "max": int(spp.max())}
        assert attrs["spp_stats"] == f["spp_stats"] == stats and stats["min"] == 4 and stats["max"] > 4
        assert attrs["spp"] == round(float(spp.mean()))
        means.append(stats["mean"])
    assert report["spp_stats"]["mean"] == round(sum(means) / len(means), 3)
    again = run_module("shakehead.render", *args)
    assert again.returncode == 0 and "8 kept from an earlier run" in again.stdout, again.stdout + again.stderr
    other = run_module("shakehead.render", *args, "--noise-threshold", "0.05")
    assert other.returncode == 2 and "noise_threshold" in other.stderr, other.stderr


@pytest.mark.parametrize("flags, message", [
    (["--min-spp", "1"], "--min-spp 1 (render.min_spp): must be an integer >= 2"),
    (["--min-spp", "8", "--max-spp", "4"], "--max-spp 4 (render.max_spp): must be at least render.min_spp (8)"),
    (["--noise-threshold", "2"], "--noise-threshold 2 (render.noise_threshold): must be a finite number > 0.0"),
])
def test_bad_adaptive_settings_are_one_line_errors(tmp_path, tiny_scene, flags, message):
    r = run_module("shakehead.render", str(tiny_scene()), "--adaptive", *flags, "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "o").exists()


def test_no_bias_from_stopping_where_the_first_samples_agree(matched, reference):
    """The error left after averaging several frames (the noise averages out, a bias does not), blurred over
    9x9 pixels, is no larger than fixed spp's: a pixel is not stopped on its own few samples, whose low
    variance goes with a low mean where light arrives by rare paths."""
    _, _, track, _ = matched
    m, w = track.matrix[0], 1.0 / np.sqrt(reference[..., :3] ** 2 + 1e-2)

    def structured(r, n=8):
        err = np.mean([r.render(m, 40 + k)[..., :3] for k in range(n)], axis=0) - reference[..., :3]
        blur = sum(np.roll(err, (dy, dx), axis=(0, 1)) for dy in range(-4, 5) for dx in range(-4, 5)) / 81.0
        return float(np.sqrt(np.mean((blur * w) ** 2)))

    adaptive = _renderer(matched, adaptive=True, noise_threshold=0.015)
    a = structured(adaptive)
    fixed = structured(_renderer(matched, spp=36))
    assert a < 1.5 * fixed, (a, fixed)


def test_shadow_variance_is_the_variance_of_the_ratio_the_picture_shows():
    """The catcher's picture is level * S / U: its per-sample variance by the delta method is zero where every
    sample is lit (S = U), p (1 - p) level^2 in a penumbra where a fraction p of the samples is shadowed,
    and matches the variance of the ratio estimate over many trials where S and U both vary."""
    from shakehead.render.adaptive import FLOOR, shadow_variance

    at = ((1, 2, 3), (4, 5, 6))  # the channels after R, G, B: cov, S.RGB, U.RGB (alpha-less layout)
    rng = np.random.default_rng(3)
    n_samples, trials = 64, 4000

    def sums(s, u):  # s, u: (trials, n_samples) per-sample light; the catcher covers every sample
        total = np.zeros((7, s.shape[0]))
        total[0] = s.shape[1]
        total[1:4] = s.sum(axis=1)
        total[4:7] = u.sum(axis=1)
        squares = np.stack([(s * s).sum(axis=1), (u * u).sum(axis=1), (s * u).sum(axis=1)])
        return total, squares, np.full(s.shape[0], s.shape[1])

    u = rng.uniform(0.5, 3.0, (trials, n_samples))
    lit = shadow_variance(*sums(u, u), at, 0.8)
    assert np.all(lit == 0.0)  # a noisy light, but every sample unshadowed: the picture is exact
    p = 0.3
    shadowed = u * (rng.random(u.shape) >= p)
    var = shadow_variance(*sums(shadowed, u), at, 0.8)
    ratio = shadowed.sum(axis=1) / u.sum(axis=1)
    picture = 0.8 * ratio
    # the estimate, per sample, against the spread of the ratio over the trials (times the samples taken)
    measured = np.var(picture) * n_samples / (np.mean(picture) ** 2 + FLOOR)
    assert np.median(var) == pytest.approx(measured, rel=0.15)
    const = np.full_like(u, 2.0)
    var_const = shadow_variance(*sums(const * (rng.random(u.shape) >= p), const), at, 1.0)
    assert np.median(var_const) == pytest.approx(p * (1 - p) / ((1 - p) ** 2 + FLOOR), rel=0.2)


def test_a_shadow_catcher_takes_samples_for_its_shadows_noise_not_its_lights():
    """Under a look the ground is a shadow catcher, its picture the dark background times S / U: a lit
    ground is exact, a penumbra's noise is a fraction's: the ground gets far fewer samples than the object
    (the shadowed light alone, as the estimate once was, is as noisy as any light's, and spent samples over
    the whole ground)."""
    from shakehead.render.renderer import Renderer
    from shakehead.scene.parse import load_scene

    scene = load_scene(ROOT / "scenes" / "shakehead.toml", {"render.size": [64, 48], "look": "studio",
                                                           "render.adaptive": True, "render.min_spp": 4,
                                                           "render.noise_threshold": 0.02})
    r = Renderer(job_of(scene))
    parts = r.layout.split(r.render(r.job.track.matrix[0], 5))
    cov = parts.catcher[..., 0]
    ground, obj = cov == 1.0, parts.alpha - cov > 0.99
    assert ground.mean() > 0.2 and obj.mean() > 0.1, (ground.mean(), obj.mean())
    spp = r.spp_map
    assert spp[ground].mean() < 0.4 * spp[obj].mean(), (spp[ground].mean(), spp[obj].mean())


def test_a_pixels_passes_are_one_sequence(matched):
    """Under ``lights`` each pass takes the next samples of its pixel's sequence: a pass of 4 and one of 28
    after it sum to the one pass of 32, and every frame's passes are keyed by the pixel, not by the pass."""
    _, _, track, _ = matched
    r = _renderer(matched, adaptive=True)
    a = r.adaptive
    assert a.progressive and a.sizes() == [4, 28, 96, 128]  # a pixel to 32, 128, 256 samples: whole nets
    r.set_pose(track.matrix[0])
    pixels = np.arange(64 * 64)
    one, one_sq = a._pass(pixels, 32, 11, np.zeros(len(pixels), np.int64))
    t4, q4 = a._pass(pixels, 4, 11, np.zeros(len(pixels), np.int64))
    t28, q28 = a._pass(pixels, 28, 11, np.full(len(pixels), 4))
    assert np.allclose(t4 + t28, one, rtol=1e-5, atol=1e-4) and np.allclose(q4 + q28, one_sq, rtol=1e-5, atol=1e-4)
    other, _ = a._pass(pixels, 28, 11, np.zeros(len(pixels), np.int64))  # the first 28, not samples 4 to 31
    assert not np.allclose(t4 + other, one, rtol=1e-3)
    calls, traced = [], a._pass
    a._pass = lambda px, k, seed, taken: calls.append((k, seed, taken.copy())) or traced(px, k, seed, taken)
    r.render(track.matrix[0], 5)
    assert len(calls) >= 3 and len({seed for _, seed, _ in calls}) == 1  # one key a pixel through the frame
    assert [k for k, _, _ in calls] == a.sizes()[:len(calls)]
    assert np.all(calls[0][2] == 0) and all(np.all(taken >= 4) for _, _, taken in calls[1:])  # each continues

