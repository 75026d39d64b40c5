"""Environment maps: the bundled presets and a user's file as lat-long arrays, in Mitsuba's convention.

A map is (H, W, 3) float32 linear RGB, read-only. Mitsuba's ``envmap`` maps
a world direction d (Y up) to u = atan2(d.x, -d.z) / 2pi (wrapped to
[0, 1)) and v = acos(d.y) / pi, v = 0 the top row; :func:`directions` and
:func:`lookup` use the same convention in numpy (the background behind the
object is composited from it), and a test checks them against Mitsuba's own
render of a map.

Presets:
- ``studio``, ``product``: soft boxes on a gradient, made by code (broad
  boxes, so that 16 spp stay quiet); ``flat``: even white light;
- ``outdoor``: Mitsuba's ``sunsky`` sky baked to a map with a sun disc
  (``python -m shakehead.render.environment --bake-outdoor`` makes the file);
- ``forest``, ``city``, ``courtyard``, ``sunset``: CC0 photographs by Greg
  Zaal, from Blender's studio lights (shakehead/data/environments/LICENSE).
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np

from ..errors import RenderError
from ..files import atomic_path

DATA = Path(__file__).resolve().parent.parent / "data" / "environments"
FILES = {"outdoor": "outdoor.exr", "forest": "forest.exr", "city": "city.exr", "courtyard": "courtyard.exr",
         "sunset": "sunset.exr"}
SIZE = (512, 1024)  # (H, W) of the procedural maps


def directions(h: int, w: int) -> np.ndarray:
    """(h, w, 3) unit world directions of the pixel centres of a lat-long map."""
    u = (np.arange(w) + 0.5) / w
    v = (np.arange(h) + 0.5) / h
    phi, theta = np.meshgrid(2 * np.pi * u, np.pi * v)
    s = np.sin(theta)
    return np.stack([np.sin(phi) * s, np.cos(theta), -np.cos(phi) * s], axis=-1)


def lookup(image: np.ndarray, d: np.ndarray, yaw: float = 0.0) -> np.ndarray:
    """Bilinear lookup of the map ``image`` in world directions ``d`` (..., 3), the map turned by ``yaw``
    radians about +Y (as the envmap's ``to_world``); (..., 3) float32."""
    h, w = image.shape[:2]
    c, s = math.cos(yaw), math.sin(yaw)
    x = c * d[..., 0] - s * d[..., 2]  # the inverse rotation takes world directions to the map's
    z = s * d[..., 0] + c * d[..., 2]
    u = (np.arctan2(x, -z) / (2 * np.pi)) % 1.0
    v = np.arccos(np.clip(d[..., 1], -1.0, 1.0)) / np.pi
    fx, fy = u * w - 0.5, np.clip(v * h - 0.5, 0.0, h - 1.0)
    x0, y0 = np.floor(fx).astype(int), np.floor(fy).astype(int)
    ax, ay = (fx - x0)[..., None], (fy - y0)[..., None]
    x0, x1 = x0 % w, (x0 + 1) % w
    y1 = np.minimum(y0 + 1, h - 1)
    top = image[y0, x0] * (1 - ax) + image[y0, x1] * ax
    bottom = image[y1, x0] * (1 - ax) + image[y1, x1] * ax
    return (top * (1 - ay) + bottom * ay).astype(np.float32)


#: the procedural maps' soft boxes: (direction of the centre, half-sizes in the gnomonic plane, radiance,
#: colour); intensities: a white (0.8) surface facing the camera gets an irradiance of about 2.8 (studio) and
#: 3.2 (product), as under the default rig, so that albedo reads as albedo through the view transform
BOXES = {
    "studio": (((-0.8, 0.7, 1.0), (0.55, 0.75), 3.3, (1.0, 0.98, 0.95)),  # key, fill, rim
               ((1.0, 0.2, 0.6), (0.5, 0.9), 1.0, (0.95, 0.97, 1.0)),
               ((0.3, 0.9, -1.0), (0.9, 0.35), 2.2, (1.0, 1.0, 1.0))),
    "product": (((-0.7, 0.8, 0.9), (0.8, 0.9), 2.0, (1.0, 1.0, 1.0)),  # two large boxes
                ((0.9, 0.5, 0.4), (0.7, 0.9), 1.25, (1.0, 1.0, 1.0))),
}
SOFT = 0.15  # a box's edges are softened over this fraction of its half-sizes


def _gradient(name: str, up: np.ndarray) -> np.ndarray:
    """The room behind the boxes, by the up component of the direction: (..., 3)."""
    if name == "studio":  # a dim grey room, darker below
        return np.where(up > 0, 0.055 + 0.065 * up, 0.035 + 0.015 * up) * np.ones(3)
    return np.where(up > 0, 0.28 + 0.17 * up, 0.22 + 0.05 * up) * np.ones(3)  # product: a bright sweep


def _frame(centre) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(c, t, b): a box's unit centre direction and the gnomonic plane's axes (t level, b up the box)."""
    c = np.asarray(centre, float) / np.linalg.norm(centre)
    t = np.cross([0.0, 1.0, 0.0], c)
    t = t / np.linalg.norm(t) if np.linalg.norm(t) > 1e-6 else np.array([1.0, 0.0, 0.0])
    return c, t, np.cross(c, t)


def _box(d: np.ndarray, centre, size: tuple[float, float], soft: float = SOFT) -> np.ndarray:
    """(H, W) weight of a rectangular soft box facing the origin from direction ``centre``: half-sizes
    ``size`` in the gnomonic plane (tan of the half angles), edges softened over ``soft`` of them."""
    c, t, b = _frame(centre)
    dc = d @ c
    with np.errstate(divide="ignore", invalid="ignore"):
        x, y = (d @ t) / dc, (d @ b) / dc
    return np.where(dc > 0, _weight(x, y, size, soft), 0.0)


def _weight(x: np.ndarray, y: np.ndarray, size: tuple[float, float], soft: float = SOFT) -> np.ndarray:
    def edge(q, half):
        return np.clip((half - np.abs(q)) / (soft * half), 0.0, 1.0)

    w = edge(x, size[0]) * edge(y, size[1])
    return w * w * (3 - 2 * w)  # smoothstep


def procedural(name: str) -> np.ndarray:
    """The ``studio``, ``product`` or ``flat`` map, (512, 1024, 3) float32: the gradient and its boxes."""
    h, w = SIZE
    if name == "flat":
        return np.ones((h, w, 3), np.float32)
    d = directions(h, w)
    img = _gradient(name, d[..., 1:2])
    for centre, size, power, colour in BOXES[name]:
        img = img + _box(d, centre, size)[..., None] * power * np.asarray(colour)
    return img.astype(np.float32)


@functools.lru_cache(maxsize=4)
def gradient_map(name: str) -> np.ndarray:
    """The ``studio`` or ``product`` map without its boxes, (256, 512, 3) float32, read-only: what is
    left in the environment where the boxes are rectangle lights (:func:`soft_boxes`); smooth, so smaller."""
    h, w = SIZE[0] // 2, SIZE[1] // 2
    img = _gradient(name, directions(h, w)[..., 1:2]).astype(np.float32)
    img.setflags(write=False)
    return img


@functools.lru_cache(maxsize=4)
def soft_boxes(name: str) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray, tuple[float, float], np.ndarray], ...]:
    """The boxes of the ``studio`` or ``product`` map as hard-edged rectangles of even radiance: per box
    (c, t, b, half-sizes, radiance RGB), the frame of :func:`_frame`. Each rectangle's edge lies halfway
    down the soft edge, and its radiance is set so that it sends the soft box's light (its radiance
    integrated over solid angle) plus the gradient's behind it, which it hides."""
    out = []
    n = 801
    for centre, size, power, colour in BOXES[name]:
        c, t, b = _frame(centre)
        x, y = np.meshgrid(np.linspace(-size[0], size[0], n), np.linspace(-size[1], size[1], n))
        solid = 1.0 / (1.0 + x * x + y * y) ** 1.5  # dOmega / (dx dy) on the gnomonic plane
        half = (size[0] * (1 - SOFT / 2), size[1] * (1 - SOFT / 2))
        inside = (np.abs(x) <= half[0]) & (np.abs(y) <= half[1])
        d = c * 1.0 + x[..., None] * t + y[..., None] * b
        up = (d[..., 1] / np.linalg.norm(d, axis=-1))[..., None]
        light = ((_weight(x, y, size)[..., None] * power * np.asarray(colour)
                  + inside[..., None] * _gradient(name, up)) * solid[..., None]).sum(axis=(0, 1))
        radiance = light / float((inside * solid).sum())
        out.append((c, t, b, half, radiance))
    return tuple(out)


def above_horizon(image: np.ndarray, drop: float) -> np.ndarray:
    """A copy of the lat-long map ``image`` black in every row that no lookup at ``drop`` radians below the
    horizon or above reads (Mitsuba's bilinear lookup reads the two rows about a direction): what a ground
    hides from everything above it, so that the map's light samples land where they can."""
    h = image.shape[0]
    v = math.acos(-math.sin(drop)) / math.pi  # the lowest direction kept, as the map's v
    first = int(math.floor(v * h - 0.5)) + 2  # the first row no kept direction reads
    out = np.array(image, dtype=np.float32)
    out[max(first, 0):] = 0.0
    return out


#: the bundled maps' suns, as :func:`bake_outdoor` made them: (elevation, azimuth, disc radius), degrees
SUNS = {"outdoor": (35.0, -40.0, 1.0)}


def sun_direction(elevation: float, azimuth: float) -> np.ndarray:
    """The unit direction towards a sun ``elevation`` degrees up, ``azimuth`` degrees from +Z (the camera)
    towards +X (negative: the camera's left)."""
    el, az = math.radians(elevation), math.radians(azimuth)
    return np.array([math.sin(az) * math.cos(el), math.sin(el), math.cos(az) * math.cos(el)])


#: a photographic map's sun: its brightest compact part, a disc light of its own where it sends at least this
#: share of the map's light (the bundled city map's sends 0.23; forest's 0.05 and sunset's 0.03 stay in the map)
SUN_SHARE = 0.1
#: the largest radius in degrees of a sun that :func:`find_sun` takes out of a map
SUN_MAX_RADIUS = 5.0


def solid_angles(h: int, w: int) -> np.ndarray:
    """(h, w) float64 solid angle of each pixel of a lat-long map."""
    return ((2 * np.pi / w) * (np.pi / h) * np.sin(np.pi * (np.arange(h) + 0.5) / h))[:, None] * np.ones(w)


def find_sun(image: np.ndarray) -> tuple[np.ndarray, float, float] | None:
    """A photographic map's sun: (its unit direction, the radius in degrees of the part of the map taken out,
    the radius of the even disc that sends its light), or None where the map has no small bright part that
    sends :data:`SUN_SHARE` of its light.

    The centre is the light-weighted mean direction within 2 degrees of the brightest pixel (then of that
    mean, three times); the sky about it is the median of the ring from :data:`SUN_MAX_RADIUS` to twice that;
    the part taken out reaches half a pixel past the farthest pixel inside that radius brighter than ten
    times the sky (the sun and its glow). The even
    disc has the light's spread as the envmap's bilinear lookup sends it (its mean squared angle from the
    centre, a disc's R^2 / 2, plus the lookup's tent of a pixel, p^2 / 6 along each axis): shadows keep
    their penumbra, where a disc of the whole part taken out would soften them."""
    h, w = image.shape[:2]
    d = directions(h, w)
    lum = image.mean(axis=2, dtype=np.float64)
    solid = solid_angles(h, w)
    power = lum * solid
    total = float(power.sum())
    if total <= 0.0:
        return None
    centre = d[np.unravel_index(int(np.argmax(lum)), lum.shape)]
    for _ in range(3):  # the brightest pixel may lie at the sun's edge: the window moves to the light
        near = d @ centre > math.cos(math.radians(2.0))
        centre = (d[near] * power[near][:, None]).sum(axis=0)
        centre /= np.linalg.norm(centre)
    angle = np.degrees(np.arccos(np.clip(d @ centre, -1.0, 1.0)))
    sky = float(np.median(lum[(angle >= SUN_MAX_RADIUS) & (angle < 2 * SUN_MAX_RADIUS)]))
    bright = (lum > 10.0 * sky) & (angle < SUN_MAX_RADIUS)
    if not bright.any():
        return None
    radius = float(angle[bright].max()) + 90.0 / h
    disc = angle < radius
    above = float(power[disc].sum()) - sky * float(solid[disc].sum())
    if above < SUN_SHARE * total:
        return None
    spread = float((power[disc] * angle[disc] ** 2).sum() / power[disc].sum()) + (180.0 / h) ** 2 / 3.0
    return centre, radius, min(math.sqrt(2.0 * spread), radius)


def disc_split(image: np.ndarray, sun: np.ndarray, taken: float, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """The map ``image`` split into a sky and a sun about the unit direction ``sun``: (the map with its pixels
    within ``taken`` degrees of it black, read-only; the radiance RGB of an even disc of ``radius`` degrees
    that sends all the light those pixels send). Together they send the map's light: nothing is lost or
    counted twice (the disc light hides the sky behind it, and the sky is black there)."""
    h, w = image.shape[:2]
    disc = directions(h, w) @ sun > math.cos(math.radians(taken))
    light = (image[disc].astype(np.float64) * solid_angles(h, w)[disc][:, None]).sum(axis=0)
    radiance = light / (2 * np.pi * (1 - math.cos(math.radians(radius))))
    out = np.array(image, np.float32)
    out[disc] = 0.0
    out.setflags(write=False)
    return out, radiance


@functools.lru_cache(maxsize=4)
def sun_split(preset: str | None, file: str | None = None
              ) -> tuple[np.ndarray, np.ndarray, float, np.ndarray] | None:
    """The map of ``preset`` or ``file`` split into its sky and its sun (:func:`disc_split`): (the sky, the
    sun's unit direction, its radius in degrees, the disc's radiance RGB), or None where the map has no sun
    to take out. A preset of :data:`SUNS` has its sun where it was baked; a photographic map has its sun
    where :func:`find_sun` finds one; the procedural maps' soft boxes are no sun."""
    if file is None and preset in SUNS:
        elevation, azimuth, radius = SUNS[preset]
        sun, taken = sun_direction(elevation, azimuth), radius
    elif file is None and preset not in FILES:
        return None
    else:
        found = find_sun(load(preset, file))
        if found is None:
            return None
        sun, taken, radius = found
    sky, radiance = disc_split(load(preset, file), sun, taken, radius)
    return sky, sun, radius, radiance


def floor_light(image: np.ndarray) -> tuple[float, float]:
    """(irradiance on a level floor from the map's upper half, the map's mean radiance below the horizon),
    each the mean over R, G, B, at a strength of 1."""
    h, w = image.shape[:2]
    d = directions(h, w)
    solid = solid_angles(h, w)
    lum = image.mean(axis=2)
    below = (d[..., 1] < 0) * solid
    return float((lum * np.clip(d[..., 1], 0.0, None) * solid).sum()), float((lum * below).sum() / below.sum())


def read_map(path: Path) -> np.ndarray:
    """A lat-long .exr or .hdr as (H, W, 3) float32; a bad file is one RenderError line."""
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(str(path))
    px = None if buf.has_error else buf.get_pixels(oiio.FLOAT)
    if px is None or buf.has_error or px.ndim != 3 or px.shape[2] < 3:
        lines = (buf.geterror() or "not an RGB image").splitlines()  # OIIO's, often one line twice
        why = "; ".join(dict.fromkeys(s.strip() for s in lines if s.strip()))
        raise RenderError(f"{path}: cannot read the environment map ({why}); need a lat-long .exr or .hdr")
    h, w = px.shape[:2]
    if not 1.9 <= w / h <= 2.1:
        raise RenderError(f"{path}: the environment map is {w}x{h}; a lat-long map is twice as wide as high")
    img = np.ascontiguousarray(px[..., :3], dtype=np.float32)
    if not np.all(np.isfinite(img)) or img.min() < 0:
        img = np.clip(np.nan_to_num(img, nan=0.0, posinf=0.0), 0.0, None)
    return img


@functools.lru_cache(maxsize=4)
def load(preset: str | None, file: str | None) -> np.ndarray:
    """The map of an :class:`~shakehead.scene.model.Environment` (``preset`` or ``file``), read or made
    once per process; read-only."""
    if file is not None:
        img = read_map(Path(file))
    elif preset in FILES:
        img = read_map(DATA / FILES[preset])
    else:
        img = procedural(preset)
    img.setflags(write=False)
    return img


def blurred(image: np.ndarray, sigma_degrees: float = 6.0) -> np.ndarray:
    """The map blurred (a Gaussian of ``sigma_degrees`` along both axes, wrapping in u), at 256 x 128."""
    h, w = 128, 256
    small = lookup(image, directions(h, w))
    sigma = sigma_degrees / 180.0 * h
    k = np.exp(-0.5 * (np.arange(-3 * int(sigma + 1), 3 * int(sigma + 1) + 1) / sigma) ** 2)
    k /= k.sum()
    r = len(k) // 2
    wide = np.concatenate([small[:, -r:], small, small[:, :r]], axis=1)
    rows = sum(k[i] * wide[:, i:i + w] for i in range(len(k)))
    tall = np.concatenate([np.repeat(rows[:1], r, 0), rows, np.repeat(rows[-1:], r, 0)], axis=0)
    return sum(k[i] * tall[i:i + h] for i in range(len(k))).astype(np.float32)


def object_yaw(matrix: np.ndarray, first: np.ndarray) -> float:
    """Radians the object has turned about +Y from the pose ``first`` to ``matrix`` ((4, 4) each): the yaw
    of the relative rotation (its heading, for a track that is not a pure turn)."""
    rel = matrix[:3, :3] @ first[:3, :3].T
    return float(math.atan2(rel[0, 2], rel[2, 2]))


def bake_outdoor(path: Path, elevation: float = 35.0, azimuth: float = -40.0, sun_ratio: float = 3.0) -> None:
    """Bake Mitsuba's sunsky sky (turbidity 3) to a (512, 1024) map at ``path`` with a sun disc of 1 degree
    radius at ``elevation`` / ``azimuth`` degrees (azimuth 0 = towards +Z, the camera; negative = its left),
    whose irradiance is ``sun_ratio`` times the sky's on a level ground. Needs a Mitsuba variant."""
    import mitsuba as mi

    sun = sun_direction(elevation, azimuth)
    to_local = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # Y up -> sunsky's Z up
    emitter = mi.load_dict({"type": "sunsky", "sun_scale": 0.0, "turbidity": 3.0,
                            "sun_direction": (to_local @ sun).tolist()})
    h, w = SIZE
    d = directions(h, w).reshape(-1, 3) @ to_local.T
    si = mi.SurfaceInteraction3f()
    si.wi = mi.Vector3f(*[-d[:, k].astype(np.float32) for k in range(3)])
    sky = np.array(emitter.eval(si), dtype=np.float64).T.reshape(h, w, 3)
    sky = np.nan_to_num(np.clip(sky, 0, None))
    sky = sky / max(float(sky[: h // 2].mean()), 1e-6) * 0.23  # normalized: the upper half averages 0.23
    dirs = directions(h, w)
    solid = solid_angles(h, w)
    e_sky = float((sky.mean(axis=2) * np.clip(dirs[..., 1], 0, None) * solid).sum())  # on a level ground
    cos = dirs @ sun
    disc = cos > math.cos(math.radians(1.0))
    e_unit = float((disc * solid).sum()) * float(sun[1])  # a unit-radiance disc's irradiance on the ground
    img = sky.copy()
    img[disc] += sun_ratio * e_sky / e_unit * np.array([1.0, 0.93, 0.82]) / 0.917
    # below the horizon the model is black: a sunlit ground of albedo 0.25 (a lambertian's radiance E a / pi)
    below = dirs[..., 1] < 0
    img[below] = (1 + sun_ratio) * e_sky * 0.25 / np.pi * np.array([0.95, 0.9, 0.8])
    _write_half(path, img)


def _write_half(path: Path, img: np.ndarray) -> None:
    """A half-float zip EXR (the sun's 6e3 fits; a sixth of float32's bytes), written atomically."""
    import OpenImageIO as oiio


    spec = oiio.ImageSpec(img.shape[1], img.shape[0], 3, "half")
    spec.attribute("compression", "zip")
    with atomic_path(path) as tmp:
        out = oiio.ImageOutput.create("exr")
        if out is None or not out.open(str(tmp), spec) or not out.write_image(img.astype(np.float32)):
            raise RenderError(f"{path}: cannot write: {oiio.geterror()}")
        out.close()


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(prog="python -m shakehead.render.environment")
    ap.add_argument("--bake-outdoor", type=Path, metavar="PATH", default=DATA / FILES["outdoor"])
    args = ap.parse_args()
    from . import variant

    variant.activate(variant.choose("auto"), 0)
    bake_outdoor(args.bake_outdoor)
    print(f"wrote {args.bake_outdoor}")
