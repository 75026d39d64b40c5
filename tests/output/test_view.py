"""View transforms: the published curves' values, the standard view bit for bit as before, exposure, clipping."""

import numpy as np
import pytest

from shakehead import srgb
from shakehead.output import view


def old_to_srgb8(rgb):
    """shakehead's PNG conversion before view transforms existed, verbatim."""
    c = np.clip(np.nan_to_num(rgb, nan=0.0, posinf=1.0, neginf=0.0), 0.0, 1.0)
    return (srgb.from_linear(c) * 255.0 + 0.5).astype(np.uint8)


def grey(*values):
    return np.array([[[v, v, v] for v in values]], dtype=np.float32)


def test_standard_is_the_old_conversion_bit_for_bit():
    rng = np.random.default_rng(7)
    for dtype in (np.float32, np.float64):
        hdr = rng.lognormal(-1.0, 2.0, (40, 50, 3)).astype(dtype)
        hdr[rng.random(hdr.shape) < 0.05] *= -1
        hdr[0, 0], hdr[0, 1] = [np.nan, np.inf, -np.inf], [0.0031308, 1.0, 0.5]
        np.testing.assert_array_equal(view.display8(hdr, "standard", 0.0), old_to_srgb8(hdr))
        np.testing.assert_array_equal(view.display8(hdr), old_to_srgb8(hdr))


# Expected display-linear values (before the sRGB curve), worked out by hand from the published shader
# code in float64, its GLSL mat3 constructors read column by column:
# agx: three.js AgXToneMapping (sRGB->Rec.2020, inset, log2 in [-12.47393, 4.026069], Wrensch's polynomial,
#      outset, ^2.2, Rec.2020->sRGB, clip); filmic: three.js ACESFilmicToneMapping (x / 0.6, ACESInputMat,
#      RRTAndODTFit, ACESOutputMat, clip); neutral: Khronos PBR Neutral.
INPUTS = [[0, 0, 0], [0.18] * 3, [1] * 3, [4] * 3, [16] * 3, [1.0, 0.2, 0.05], [0.05, 0.3, 2.0]]
EXPECTED = {
    "agx": [[0, 0, 0], [0.214549, 0.214502, 0.214499], [0.590229, 0.590136, 0.590102],
            [0.861016, 0.86091, 0.860839], [0.995212, 0.995098, 0.995009], [0.655102, 0.265218, 0.137397],
            [0.201328, 0.416526, 0.838476]],
    "filmic": [[0, 0, 0], [0.213105, 0.213105, 0.213103], [0.763397, 0.763397, 0.76339],
               [0.952237, 0.952237, 0.952227], [1, 1, 1], [0.871909, 0.290495, 0.071219],
               [0.195736, 0.389924, 0.903455]],
    "neutral": [[0, 0, 0], [0.14, 0.14, 0.14], [0.869091, 0.869091, 0.869091], [0.983256, 0.983256, 0.983256],
                [0.996269, 0.996269, 0.996269], [0.870743, 0.159474, 0.026111], [0.132465, 0.238579, 0.960156]],
}


@pytest.mark.parametrize("name", ["agx", "filmic", "neutral"])
def test_published_curves(name):
    got = view.display(np.array([INPUTS], dtype=np.float32), name)[0]
    np.testing.assert_allclose(got, EXPECTED[name], atol=1e-5)
    want8 = (srgb.from_linear(np.array(EXPECTED[name])) * 255 + 0.5).astype(np.uint8)
    assert np.abs(view.display8(np.array([INPUTS], dtype=np.float32), name).astype(int)[0] - want8).max() <= 1


def test_agx_shows_middle_grey_as_half():
    assert view.display8(grey(0.18), "agx")[0, 0].tolist() == [128, 128, 128]


@pytest.mark.parametrize("name", view.VIEWS)
def test_monotonic_in_intensity(name):
    ramp = np.geomspace(1e-5, 1e4, 2000)
    d = view.display(grey(*ramp), name)[0]
    assert np.all(np.diff(d, axis=0) >= 0)
    assert np.all(np.diff(view.display8(grey(*ramp), name)[0].astype(int), axis=0) >= 0)
    # a colour brightens as a whole; in agx a channel may dip a little (0.003 at most here) far above 1
    # while the others catch up (the outset matrix on the way to white): the published curve does so too
    for colour in ([0.8, 0.56, 0.46], [0.1, 0.3, 0.9], [1.0, 0.0, 0.0]):
        c = view.display((ramp[:, None] * colour)[None].astype(np.float32), name)[0]
        luminance = c @ [0.2126, 0.7152, 0.0722]
        assert np.all(np.diff(luminance) >= -1e-6), (name, colour)


@pytest.mark.parametrize("name", ["agx", "filmic", "neutral"])
def test_a_bright_white_body_does_not_clip(name):
    white = grey(*np.linspace(1.5, 4.0, 26))
    assert np.all(view.display8(white, "standard") == 255)
    shown = view.display8(white, name)
    assert shown.max() < 255, shown.max()
    assert np.all(np.diff(shown[0, :, 0].astype(int)) >= 0) and shown[0, -1, 0] > shown[0, 0, 0]


@pytest.mark.parametrize("name", view.VIEWS)
def test_exposure_is_a_scale_of_the_linear_light(name):
    rng = np.random.default_rng(1)
    rgb = rng.lognormal(-2.0, 1.5, (16, 16, 3)).astype(np.float32)
    np.testing.assert_array_equal(view.display(rgb, name, 1.0), view.display(rgb * 2, name, 0.0))
    np.testing.assert_array_equal(view.display8(rgb, name, -2.0), view.display8(rgb / 4, name))
    assert view.display8(grey(0.18), name, 1.0).sum() > view.display8(grey(0.18), name).sum()


@pytest.mark.parametrize("name", view.VIEWS)
def test_nan_is_black_and_inf_white(name):
    px = view.display8(np.array([[[np.nan] * 3, [np.inf] * 3, [-np.inf] * 3, [-1.0] * 3]], np.float32), name)
    assert px[0, 0].tolist() == [0, 0, 0] and px[0, 2].tolist() == [0, 0, 0] and px[0, 3].tolist() == [0, 0, 0]
    assert px[0, 1].tolist() == [255, 255, 255]


def test_bad_view_or_exposure():
    with pytest.raises(ValueError, match="unknown view 'agxx'; valid: standard, agx, filmic, neutral"):
        view.display8(grey(1), "agxx")
    for ev in (float("nan"), 11.0, -10.5):
        with pytest.raises(ValueError, match="exposure"):
            view.display8(grey(1), "agx", ev)


def test_alpha_frames_show_the_straight_colour_through_the_view():
    from shakehead.output import frames

    rng = np.random.default_rng(3)
    straight = rng.lognormal(0.0, 1.0, (6, 5, 3)).astype(np.float32)
    alpha = rng.uniform(0.2, 1.0, (6, 5)).astype(np.float32)
    rgba = frames.straight_srgb8(straight * alpha[..., None], alpha, "agx", 1.0)
    assert np.abs(rgba[..., :3].astype(int) - view.display8(straight, "agx", 1.0).astype(int)).max() <= 1
    np.testing.assert_array_equal(rgba[..., 3], (alpha * 255 + 0.5).astype(np.uint8))
    np.testing.assert_array_equal(frames.straight_srgb8(straight * alpha[..., None], alpha)[..., :3],
                                  old_to_srgb8(straight * alpha[..., None] / alpha[..., None]))
