"""View transforms: scene-linear RGB -> display sRGB, the one step between an EXR frame and its 8-bit pictures.

``render.view`` names the transform and ``render.exposure`` (EV) scales the
linear light by 2**EV before it. EXR frames stay scene-linear; the PNG
frames, the video, the review page's orientation views and contact sheets go
through :func:`display8`. Pure numpy (float32 inside, vectorized), no
OpenColorIO: its built-in configs have ACES but no AgX, so the curves are
implemented here from their published formulas.

Views (input: linear Rec.709/sRGB primaries, output: display-referred sRGB):

``standard``
    Clip to [0, 1] and the sRGB transfer curve (IEC 61966-2-1): what shakehead
    always wrote; bit for bit the same at exposure 0.
``agx``
    Troy Sobotka's AgX, as in Blender 4 and three.js ``AgXToneMapping``
    (r162+, src/renderers/shaders/ShaderChunk/tonemapping_pars_fragment.glsl.js):
    sRGB -> Rec.2020, the AgX inset matrix, log2 encoding between -12.47393 and
    4.026069 EV (-10 and +6.5 stops around 0.18 grey), the sigmoid's 6th-order
    polynomial fit from Benjamin Wrensch's "Minimal AgX implementation"
    (iolite-engine.com/blog_posts/minimal_agx_implementation), the outset
    matrix, the 2.2 power, Rec.2020 -> sRGB, clip, sRGB transfer. No look
    (Blender's "Base").
``filmic``
    The ACES fitted curve by Stephen Hill (github.com/TheRealMJP/BakingLab,
    ACES.hlsl), as three.js ``ACESFilmicToneMapping``: its 1/0.6 exposure
    bias, the sRGB -> ACES AP1 (with RRT saturation) input matrix, the
    RRT + ODT rational fit, the output matrix, clip, sRGB transfer. Not
    Blender's Filmic, which needs its LUTs (not shipped).
``neutral``
    The Khronos PBR Neutral tone mapper (github.com/KhronosGroup/ToneMapping,
    PBR_Neutral): base colours under ~0.76 come through unchanged but for a
    small toe offset; highlights are compressed towards white and desaturated.
    Then the sRGB transfer.

NaN becomes 0 and -inf 0, as before; +inf becomes white (the brightest value
each curve reaches); negative values are clipped to 0 before the curve.
"""

from __future__ import annotations

import math

import numpy as np

from .. import srgb

VIEWS = ("standard", "agx", "filmic", "neutral")
EXPOSURE_RANGE = (-10.0, 10.0)  # EV; the scene file's render.exposure and --exposure

_HUGE = 65504.0  # +inf stands for this (half float's largest): every curve is at its white there

# Matrices act on column vectors (rgb_out = M @ rgb_in) and are written row by row here; three.js lists
# the same numbers column by column (GLSL mat3 constructors).
_SRGB_TO_REC2020 = np.array([[0.6274, 0.3293, 0.0433],
                             [0.0691, 0.9195, 0.0113],
                             [0.0164, 0.0880, 0.8956]])
_REC2020_TO_SRGB = np.array([[1.6605, -0.5876, -0.0728],
                             [-0.1246, 1.1329, -0.0083],
                             [-0.0182, -0.1006, 1.1187]])
_AGX_INSET = np.array([[0.856627153315983, 0.0951212405381588, 0.0482516061458583],
                       [0.137318972929847, 0.761241990602591, 0.101439036467562],
                       [0.11189821299995, 0.0767994186031903, 0.811302368396859]])
_AGX_OUTSET = np.array([[1.1271005818144368, -0.11060664309660323, -0.016493938717834573],
                        [-0.1413297634984383, 1.157823702216272, -0.016493938717834257],
                        [-0.14132976349843826, -0.11060664309660294, 1.2519364065950405]])
_AGX_MIN_EV = -12.47393  # log2(2**-10 * 0.18)
_AGX_MAX_EV = 4.026069  # log2(2**6.5 * 0.18)
_AGX_POLY = (15.5, -40.14, 31.96, -6.868, 0.4298, 0.1191, -0.00232)  # x^6 .. x^0 (Wrensch's fit)
_ACES_IN = np.array([[0.59719, 0.35458, 0.04823],
                     [0.07600, 0.90834, 0.01566],
                     [0.02840, 0.13383, 0.83777]])
_ACES_OUT = np.array([[1.60475, -0.53108, -0.07367],
                      [-0.10208, 1.10813, -0.00605],
                      [-0.00327, -0.07276, 1.07602]])
_ACES_BIAS = 1.0 / 0.6  # three.js' exposure bias: its ACES at exposure 1 as bright as the original's
_NEUTRAL_START = 0.8 - 0.04  # Khronos: where highlight compression starts
_NEUTRAL_DESAT = 0.15


def _apply(m: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(3, 3) matrix times each pixel of (..., 3) ``c``, in float32."""
    return c @ m.T.astype(np.float32)


def _agx(c: np.ndarray) -> np.ndarray:
    x = _apply(_AGX_INSET @ _SRGB_TO_REC2020, c)
    x = np.log2(np.maximum(x, np.float32(1e-10)))
    x = np.clip((x - _AGX_MIN_EV) / (_AGX_MAX_EV - _AGX_MIN_EV), 0.0, 1.0)
    y = np.full_like(x, _AGX_POLY[0])
    for k in _AGX_POLY[1:]:  # Horner
        y = y * x + k
    y = np.power(np.maximum(_apply(_AGX_OUTSET, y), 0.0), np.float32(2.2))
    return _apply(_REC2020_TO_SRGB, y)


def _filmic(c: np.ndarray) -> np.ndarray:
    v = _apply(_ACES_IN * _ACES_BIAS, c)
    v = (v * (v + 0.0245786) - 0.000090537) / (v * (0.983729 * v + 0.4329510) + 0.238081)
    return _apply(_ACES_OUT, v)


def _neutral(c: np.ndarray) -> np.ndarray:
    x = np.minimum(np.minimum(c[..., 0], c[..., 1]), c[..., 2])[..., None]
    c = c - np.where(x < 0.08, x - 6.25 * x * x, np.float32(0.04))
    peak = np.maximum(np.maximum(c[..., 0], c[..., 1]), c[..., 2])[..., None]
    hot = peak >= _NEUTRAL_START
    if not hot.any():
        return c
    d = 1.0 - _NEUTRAL_START
    p = np.where(hot, peak, np.float32(1.0))  # no division by a dark pixel's peak (0 at black)
    new_peak = 1.0 - d * d / (p + d - _NEUTRAL_START)
    g = 1.0 - 1.0 / (_NEUTRAL_DESAT * (p - new_peak) + 1.0)
    # per pixel: scaled to the new peak, then mixed towards white by g; dark pixels (scale 1, add 0) unchanged
    scale = np.where(hot, new_peak / p * (1.0 - g), np.float32(1.0))
    return c * scale + np.where(hot, new_peak * g, np.float32(0.0))


_CURVES = {"agx": _agx, "filmic": _filmic, "neutral": _neutral}


def check(view: str, exposure: float) -> None:
    """Raise ValueError unless ``view`` is one of :data:`VIEWS` and ``exposure`` finite within the range."""
    if view not in VIEWS:
        raise ValueError(f"unknown view {view!r}; valid: {', '.join(VIEWS)}")
    lo, hi = EXPOSURE_RANGE
    if not (isinstance(exposure, (int, float)) and math.isfinite(exposure) and lo <= exposure <= hi):
        raise ValueError(f"exposure {exposure!r}: must be a finite number of EV from {lo:g} to {hi:g}")


def display(rgb: np.ndarray, view: str = "standard", exposure: float = 0.0) -> np.ndarray:
    """(..., 3) scene-linear RGB -> (..., 3) display-linear values in [0, 1], before the sRGB curve.

    float32 for the tone curves; ``standard`` keeps the input's float precision.

    ``exposure`` in EV: the linear values are scaled by 2**exposure first.

    Raises
    ------
    ValueError
        On an unknown view or an exposure outside :data:`EXPOSURE_RANGE`.
    """
    check(view, exposure)
    c = np.asarray(rgb)
    if exposure:
        c = c * 2.0**exposure  # a Python float: float32 stays float32
    if view == "standard":  # in the input's precision, as it always was
        return np.clip(np.nan_to_num(c, nan=0.0, posinf=1.0, neginf=0.0), 0.0, 1.0)
    c = np.clip(np.nan_to_num(c.astype(np.float32, copy=False), nan=0.0, posinf=_HUGE, neginf=0.0), 0.0, _HUGE)
    return np.clip(_CURVES[view](c), 0.0, 1.0)


def display8(rgb: np.ndarray, view: str = "standard", exposure: float = 0.0) -> np.ndarray:
    """(H, W, 3) scene-linear float -> (H, W, 3) uint8 display sRGB through ``view`` at ``exposure`` EV.

    ``standard`` at exposure 0 is the clip and sRGB curve shakehead always used, bit for bit.

    Raises
    ------
    ValueError
        On an unknown view or an exposure outside :data:`EXPOSURE_RANGE`.
    """
    return (srgb.from_linear(display(rgb, view, exposure)) * 255.0 + 0.5).astype(np.uint8)
