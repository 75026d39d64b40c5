"""``render.denoise``: Intel Open Image Denoise on the CPU (PyPI ``pyoidn``).

``oidn`` denoises the whole picture. ``indirect`` denoises only what the
camera ray's surface gathered by its BSDF sample: the bounce light, and
what that sample met of a light or the map (the ``lights`` integrator
renders it as AOVs of its own, :data:`~.integrator.INDIRECT_CHANNELS`), and
adds it to the surface's light samples as rendered: the direct light holds the
picture's detail (texture, highlights, shadow edges), which OIDN at a few
samples per pixel smooths away, and the bounce light is smooth by nature but
noisy (it is one path per sample). What the BSDF sample met of a light or
the map goes with the bounces: the two are one hemisphere's light split by
what the sample happened to meet, so that each alone is noisier than their
sum (measured: with the lights' part left raw, the milk truck under
``outdoor`` was worse denoised than raw). On scalar variants (Mitsuba's
``path`` integrator, no split) ``indirect`` denoises the whole picture.
Measured in ``docs/pages/quality.md``.

OIDN's ``RT`` filter takes the linear HDR colour and two auxiliary images,
the albedo and the shading normals. For ``oidn`` they come from a separate,
cheap ``aov`` pass (``AUX_SPP`` samples per pixel, about a tenth of a 16-spp
frame's cost), which denoises as well as carrying them in Mitsuba's ``aov``
integrator around the main pass (that doubles the main render); it takes
its own seed, derived from the frame's, so reruns stay bit-identical. For
``indirect`` the ``lights`` integrator renders them itself, at the camera
ray's vertex of every sample (six AOVs more, no second pass): the same
error on the duck and the milk truck under the looks (256x192, against
1024 spp), less time.

The denoised picture is laid over the raw render by the guides' coverage
(the length of its mean shading normal: 1 where every sample met a
surface, 0 where none did). What the camera rays saw of no surface (a
constant backdrop) is exact in the raw render and stays so, where OIDN left
low ripples over it (docs/pages/quality.md has the figures). Under a look
(a picture with coverage), what no camera ray met of the object stays as
rendered too, so OIDN runs on the object's box alone (:func:`region`).
"""

from __future__ import annotations

import numpy as np

from ..errors import RenderError

AUX_SPP = 4
#: the margin (pixels) of the frame around the object's box that the denoiser sees, and the grid the box's edges
#: snap out to: outside the object the picture stays as rendered (see pipeline.composite), so OIDN need not run
#: there. At 256x192 this took OIDN's time from 48 to 20 ms a frame on trimesh's milk truck under studio and from
#: 50 to 25 ms on its duck under product; on the truck and the duck under studio (frame 5, 4 seeds) relRMSE was the
#: same to four digits, FLIP67 within 0.0001 (the truck 0.0070 -> 0.0071)
MARGIN, ALIGN = 16, 16
_AUX_SEED_SALT = 0x9E3779B9  # the aux pass's seed: the frame's, xor this (never the main pass's stream)


def available() -> bool:
    try:
        import pyoidn  # noqa: F401
    except ImportError:
        return False
    return True


class Denoiser:
    """Denoise frames of one Mitsuba scene: ``Denoiser(mi, quality)(mi_scene, rgb, seed)``.

    Parameters
    ----------
    mi : module
        mitsuba, with the scene's variant set.
    quality : str
        OIDN's preset: ``fast``, ``balanced`` or ``high``.

    Raises
    ------
    RenderError
        If pyoidn is not installed.
    """

    def __init__(self, mi, quality: str):
        try:
            import pyoidn
        except ImportError as err:
            raise RenderError("render.denoise (oidn, indirect) needs Intel Open Image Denoise, a dependency of "
                              "shakehead: pip install pyoidn") from err
        self._oidn = pyoidn
        self.mi = mi
        self.quality = quality
        self._aov = mi.load_dict({"type": "aov", "aovs": "albedo:albedo,nn:sh_normal"})

    def aux(self, mi_scene, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """(albedo, normal): two (H, W, 3) float32 images from the aux pass."""
        seed = (int(seed) ^ _AUX_SEED_SALT) & 0xFFFFFFFF
        img = np.array(self.mi.render(mi_scene, integrator=self._aov, spp=AUX_SPP, seed=seed), dtype=np.float32)
        albedo = np.ascontiguousarray(np.clip(img[..., 0:3], 0.0, 1.0))
        normal = np.ascontiguousarray(np.clip(img[..., 3:6], -1.0, 1.0))
        return albedo, normal

    def __call__(self, mi_scene, rgb: np.ndarray, seed: int, indirect: np.ndarray | None = None,
                 guides: tuple[np.ndarray, np.ndarray] | None = None,
                 box: tuple[slice, slice] | None = None) -> np.ndarray:
        """The denoised (H, W, 3) float32 linear RGB of the raw render ``rgb`` of ``mi_scene``; with
        ``indirect`` (the part of ``rgb`` the BSDF samples gathered) only that part is denoised; ``guides``
        (albedo, normal) from the render itself, else from the aux pass; ``box`` (:func:`region`): the part
        of the frame denoised, the rest as rendered (None: the whole frame)."""
        albedo, normal = self.aux(mi_scene, seed) if guides is None else guides
        part = rgb if indirect is None else indirect
        color = np.maximum(np.nan_to_num(part, nan=0.0, posinf=0.0), 0.0).astype(np.float32)
        box = box or (slice(None), slice(None))
        c = np.ascontiguousarray(color[box])
        a = np.ascontiguousarray(np.clip(albedo[box], 0.0, 1.0), dtype=np.float32)
        n = np.ascontiguousarray(np.clip(normal[box], -1.0, 1.0), dtype=np.float32)
        out = color.copy()
        out[box] = blend(np.asarray(self._oidn.denoise(c, albedo=a, normal=n, hdr=True, quality=self.quality),
                                    dtype=np.float32), c, n)
        if indirect is None:
            return out
        return np.maximum(rgb - indirect, 0.0).astype(np.float32) + out


def region(seen: np.ndarray) -> tuple[slice, slice] | None:
    """The part of an (H, W) frame that the denoiser takes where ``seen`` > 0 is what it changes (the object's
    coverage): the box of those pixels widened by :data:`MARGIN` (OIDN's context) and out to the
    :data:`ALIGN` grid, within the frame; None where no pixel is seen."""
    hit = np.asarray(seen) > 0
    rows, cols = np.flatnonzero(hit.any(axis=1)), np.flatnonzero(hit.any(axis=0))
    if len(rows) == 0:
        return None
    h, w = seen.shape

    def span(lo: int, hi: int, size: int) -> slice:
        start, stop = (lo - MARGIN) // ALIGN * ALIGN, -(-(hi + 1 + MARGIN) // ALIGN) * ALIGN  # out to the grid
        return slice(int(max(start, 0)), int(min(stop, size)))

    return span(rows[0], rows[-1], h), span(cols[0], cols[-1], w)


def blend(denoised: np.ndarray, raw: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """``denoised`` where the aux pass met a surface, ``raw`` where it met none, weighted by the length of its
    mean shading ``normal`` (its coverage of the pixel, for a surface smooth within it)."""
    w = np.clip(np.linalg.norm(normal, axis=-1), 0.0, 1.0)[..., None]
    return (w * denoised + (1.0 - w) * raw).astype(np.float32)
