"""The scene's frozen values: what a validated scene file says, with every default filled in.

Values that hold numpy arrays compare and hash by content (``Scene == Scene``
works, an ``Animation`` can be a dict key); their arrays are read-only and
checked for shape and finiteness when the value is built. Pure Python and
numpy: nothing here imports Mitsuba.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..motion.rotation import EULER_ORDERS
from ..output.view import EXPOSURE_RANGE, VIEWS
from .look import Environment, Ground
from .values import _ByValue, frozen_array

#: The four keyframes of the original shake_head program, verbatim (radians).
ORIGINAL_KEYFRAMES = (
    (math.pi, 0.0, 0.0),
    (math.pi, 1.0472, 0.5236),
    (math.pi, 0.0, 0.0),
    (math.pi, -1.0472, -0.5236),
)
#: The same motion relative to key 0 (alpha - pi): frame 0 is the mesh as it stands. The default keys of a
#: scene that gives a mesh but neither keyframes nor mesh.orientation. With R = Rz(gamma) Ry(beta) Rx(alpha)
#: ("xyz"), R(key_k) = R(relative_k) Rx(pi): the same head shake, without the original's half turn.
RELATIVE_KEYFRAMES = tuple((a - ORIGINAL_KEYFRAMES[0][0], b, g) for a, b, g in ORIGINAL_KEYFRAMES)

BOUNDARIES = ("natural", "periodic", "clamped")
ROTATIONS = ("euler", "quaternion")
INTERPOLATIONS = ("cubic", "linear", "constant")
EASES = ("none", "in", "out", "both")
VARIANTS = ("auto", "scalar_rgb", "llvm_ad_rgb", "cuda_ad_rgb")
MATERIALS = ("diffuse", "plastic", "roughplastic", "principled")
MATERIAL_SOURCES = ("asset", "scene")  # the mesh file's own materials where it has them, or the scene's always
UP_AXES = ("auto", "+x", "-x", "+y", "-y", "+z", "-z")
LIGHT_TYPES = ("area", "point", "constant", "directional")
#: extra per-frame channels (see docs/pages/passes-camera.md), in their canonical order
PASSES = ("depth", "normal", "mask", "flow", "albedo", "uv", "spp")
SAMPLERS = ("ldsampler", "independent", "stratified", "multijitter", "orthogonal")
INTEGRATORS = ("lights", "path")  # lights: every emitter sampled at each vertex; path: Mitsuba's, one picked
#: oidn: the whole picture through Intel Open Image Denoise; indirect: only what the camera ray's surface gathered
#: by its BSDF sample (the ``lights`` integrator splits it off), its light samples stay as rendered
DENOISERS = ("none", "oidn", "indirect")
DENOISE_QUALITIES = ("fast", "balanced", "high")
#: x264's speed presets, fastest first (veryfast, the default: a third of medium's CPU, 0.1 dB PSNR less)
X264_PRESETS = ("ultrafast", "superfast", "veryfast", "faster", "fast", "medium", "slow", "slower", "veryslow")
__all__ = ["EULER_ORDERS", "EXPOSURE_RANGE", "VIEWS",
           "ORIGINAL_KEYFRAMES", "RELATIVE_KEYFRAMES", "Scene", "Animation", "MeshSettings", "Camera",
           "Light",
           "Material", "RenderSettings", "VideoSettings", "Environment", "Ground"]

#: the default scene's head mesh, package data (scenes/head.ply in a checkout is the same file)
DEFAULT_MESH = Path(__file__).resolve().parent.parent / "data" / "scenes" / "head.ply"
DEFAULT_LIGHTS = (  # key, fill, rim and a dim studio backdrop; positions in normalized units
    {"type": "area", "position": [-2.5, 2.0, 4.0], "size": 2.5, "radiance": 9.0},
    {"type": "area", "position": [4.0, 0.0, 2.0], "size": 2.5, "radiance": 2.0},
    {"type": "area", "position": [1.0, 3.5, -4.0], "size": 2.0, "radiance": 8.0},
    {"type": "constant", "radiance": 0.04},
)


@dataclass(frozen=True, eq=False)
class MeshSettings(_ByValue):
    path: Path
    orientation: np.ndarray = field(default_factory=lambda: frozen_array([0.0, 0.0, 0.0], (3,)))  # (3,) radians
    smooth: bool = True
    up: str = "auto"  # the asset's up axis: auto (by file format) or one of +x -x +y -y +z -z
    front: str | float = "auto"  # the asset's front: auto, an axis, or degrees of yaw from the default front

    def __post_init__(self) -> None:
        object.__setattr__(self, "path", Path(self.path))
        if self.up not in UP_AXES:
            raise ValueError(f"mesh.up: {self.up!r} is not one of {', '.join(UP_AXES)}")
        if isinstance(self.front, str) and self.front not in UP_AXES:
            raise ValueError(f"mesh.front: {self.front!r} is not auto, an axis or a yaw in degrees")
        if not isinstance(self.front, str) and not math.isfinite(self.front):
            raise ValueError("mesh.front: degrees must be finite")
        object.__setattr__(self, "orientation", frozen_array(self.orientation, (3,), "mesh.orientation"))


@dataclass(frozen=True, eq=False)
class Animation(_ByValue):
    """Keyframes and timing. ``interpolation`` is filled in per key (cubic) when not given.

    ``key_times`` equal to the even spacing (k * frames_per_key / fps) are stored as None, so that a
    scene and ``parse_scene(scene.to_dict())`` (which writes every key's time) are equal.
    """

    keyframes: np.ndarray  # (K, 3) float64, Euler angles in radians
    frames_per_key: int = 50
    loop: bool = True
    loops: int = 1
    boundary: str = "periodic"
    euler_order: str = "xyz"
    fps: float = 30.0
    end_slopes: np.ndarray = field(default_factory=lambda: frozen_array(np.zeros(6), (2, 3)))  # (2, 3) rad/s
    key_times: np.ndarray | None = None  # (K,) seconds, strictly increasing; None: k * frames_per_key / fps
    interpolation: tuple[str, ...] = ()  # per key, of the segment it starts: cubic | linear | constant
    rotation: str = "euler"  # euler: a spline per angle; quaternion: a C2 rotation spline
    ease: str = "none"  # open tracks: zero slope at the start (in), the end (out) or both
    turntable: bool = False  # turn about the vertical axis in even steps, frames_per_key frames a turn
    turns: int = 1

    def __post_init__(self) -> None:
        keys = frozen_array(self.keyframes, (-1, 3), "animation.keyframes")
        if len(keys) < 2:
            raise ValueError("animation.keyframes: need at least 2 keyframes")
        object.__setattr__(self, "keyframes", keys)
        object.__setattr__(self, "end_slopes", frozen_array(self.end_slopes, (2, 3), "animation.end_slopes"))
        if not (self.fps > 0 and math.isfinite(self.fps)) or self.frames_per_key < 1:
            raise ValueError("animation: fps must be > 0 and frames_per_key >= 1")
        if self.key_times is not None:
            times = frozen_array(self.key_times, (len(keys),), "animation.key_times")
            if np.any(np.diff(times) <= 0):
                raise ValueError("animation.key_times: must be strictly increasing")
            object.__setattr__(self, "key_times", None if np.array_equal(times, self._even_times()) else times)
        interp = tuple(self.interpolation) or ("cubic",) * len(keys)
        if len(interp) != len(keys) or any(m not in INTERPOLATIONS for m in interp):
            raise ValueError(f"animation.interpolation: need one of {', '.join(INTERPOLATIONS)} per key "
                             f"({len(keys)}), got {interp!r}")
        object.__setattr__(self, "interpolation", interp)
        if self.euler_order not in EULER_ORDERS:
            raise ValueError(f"animation.euler_order: {self.euler_order!r} is not one of scipy's 12 orders")

    def _even_times(self) -> np.ndarray:
        return np.arange(len(self.keyframes)) * self.frames_per_key / self.fps

    def times(self) -> np.ndarray:
        """(K,) key times in seconds."""
        if self.key_times is not None:
            return np.asarray(self.key_times)
        return self._even_times()

    def closing_time(self) -> float:
        """A loop's end, where it is back at key 0: one frames_per_key after the last key."""
        return float(self.times()[-1] + self.frames_per_key / self.fps)


@dataclass(frozen=True)
class Camera:
    fov: float = 30.0  # degrees, across the smaller image side
    margin: float = 1.1  # the normalized mesh's bounding sphere, scaled by this, just fits
    elevation: float = 0.0  # degrees above the horizon
    azimuth: float = 0.0  # degrees about the vertical axis, 0 = on +z


@dataclass(frozen=True)
class Light:
    type: str
    position: tuple[float, float, float] = (0.0, 0.0, 4.0)
    target: tuple[float, float, float] = (0.0, 0.0, 0.0)
    direction: tuple[float, float, float] = (0.0, 0.0, -1.0)
    size: float = 1.0
    radiance: tuple[float, float, float] = (1.0, 1.0, 1.0)  # radiance, intensity or irradiance by type


@dataclass(frozen=True)
class Material:
    type: str = "roughplastic"
    color: tuple[float, float, float] = (0.80, 0.56, 0.46)
    roughness: float = 0.35
    source: str = "asset"  # asset: the mesh file's own materials where it has any; scene: this one everywhere


@dataclass(frozen=True)
class RenderSettings:
    width: int = 320
    height: int = 320
    spp: int = 16  # with integrator "lights", less noise than "path" at 64 (python -m shakehead.bench --quality)
    seed: int = 0
    max_depth: int = 4
    sampler: str = "multijitter"  # Mitsuba sampler plugin; with lights, the least error per second here
    variant: str = "auto"
    threads: int = 0  # 0 = all cores
    passes: tuple[str, ...] = ()  # extra channels: depth, normal, mask, flow, albedo, uv
    alpha: bool = False  # transparent background: RGBA frames
    shutter: float = 0.0  # motion blur: the shutter's open time as a fraction of a frame interval
    integrator: str = "lights"
    denoise: str = "none"
    denoise_quality: str = "fast"  # OIDN's quality preset
    view: str = "standard"  # the view transform of the 8-bit pictures (see shakehead.output.view); EXR stays linear
    exposure: float = 0.0  # EV: linear light times 2**exposure before the view
    # adaptive sampling (shakehead.render.adaptive): min_spp in every pixel, then more where the noise is, up to
    # max_spp, until the frame's estimated relative error is noise_threshold; spp is then not used
    adaptive: bool = False
    noise_threshold: float = 0.013
    min_spp: int = 4
    max_spp: int = 256

    def __post_init__(self) -> None:
        if self.view not in VIEWS:
            raise ValueError(f"render.view: {self.view!r} is not one of {', '.join(VIEWS)}")
        lo, hi = EXPOSURE_RANGE
        if not (isinstance(self.exposure, (int, float)) and math.isfinite(self.exposure)
                and lo <= self.exposure <= hi):
            raise ValueError(f"render.exposure: {self.exposure!r} must be a finite number of EV from {lo:g} to {hi:g}")


@dataclass(frozen=True)
class VideoSettings:
    enabled: bool = True
    crf: int = 18
    preset: str = "veryfast"  # x264's speed preset (see X264_PRESETS)


@dataclass(frozen=True)
class Library:
    """``[library]``: the mesh files and folders a library scene renders (absolute), each asset with the
    scene's settings; empty for a scene of one mesh."""

    assets: tuple[Path, ...] = ()


def _plain(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, Path):
        return str(v)
    if isinstance(v, tuple):
        return [_plain(x) for x in v]
    return v


def _table(obj: Any) -> dict[str, Any]:
    return {k: _plain(v) for k, v in asdict(obj).items()}


@dataclass(frozen=True, eq=False)
class Scene(_ByValue):
    name: str
    source: Path | None
    mesh: MeshSettings
    animation: Animation
    camera: Camera
    lights: tuple[Light, ...]
    material: Material
    render: RenderSettings
    video: VideoSettings
    environment: Environment | None = None  # None: the lights alone (today's rig), no map
    ground: Ground = field(default_factory=Ground)
    look: str | None = None  # the --look preset the environment, ground and view came from
    library: Library = field(default_factory=Library)

    @property
    def composited(self) -> bool:
        """The background is laid in after the render (an environment's, or behind a shadow catcher)."""
        return self.environment is not None or self.ground.mode == "shadow"

    @property
    def background(self) -> str:
        """What the camera sees behind the object: color, environment, blurred or transparent."""
        return "color" if self.environment is None else self.environment.background

    def backdrop(self) -> tuple[float, float, float]:
        """Linear RGB the camera sees where it misses everything: the constant lights' radiance, summed
        (with an environment: its background colour)."""
        if self.environment is not None:
            return tuple(float(c) for c in self.environment.color)
        return tuple(float(sum(x.radiance[c] for x in self.lights if x.type == "constant")) for c in range(3))

    def to_dict(self) -> dict[str, Any]:
        """The resolved settings in the scene file's own layout: ``parse_scene(to_dict())`` round-trips."""
        render = _table(self.render)
        render["size"] = [render.pop("width"), render.pop("height")]
        a = self.animation
        anim = _table(a)
        anim.pop("key_times")
        anim.pop("interpolation")
        anim["keyframes"] = [{"euler": [float(x) for x in e], "time": float(t), "interpolation": m}
                             for e, t, m in zip(a.keyframes, a.times(), a.interpolation, strict=True)]
        return {"name": self.name, "mesh": _table(self.mesh), "animation": anim,
                "camera": _table(self.camera), "lights": [_table(x) for x in self.lights],
                "material": _table(self.material), "render": render, "video": _table(self.video),
                **({"look": self.look} if self.look else {}),
                **({"environment": {k: v for k, v in _table(self.environment).items() if v is not None}}
                   if self.environment is not None else {}),
                "ground": _table(self.ground),
                **({"library": _table(self.library)} if self.library.assets else {})}
