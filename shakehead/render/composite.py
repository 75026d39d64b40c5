"""The background behind the object, and the shadow catcher's shadow, laid in after the render.

With an environment (or a shadow-catching ground) the render leaves out what
the camera sees directly of the lights (``hide_emitters``), so that the
background can be any of: a colour, the map itself, the map blurred, or
nothing (alpha). Per pixel, from the film's channels:

- ``A``: the fraction of camera rays that hit something (the object or the ground);
- ``catcher.cov``: the fraction that hit the shadow catcher, and ``catcher.S`` /
  ``catcher.U``: the mean of its light samples with and without the object's occlusion.

The shadow is S / U (1 where nothing is occluded), the object's coverage
A - cov, and the picture L + B (1 - A + cov S/U) over a background B; with a
transparent background the colour is L (premultiplied) and the alpha the
object's coverage plus cov (1 - S/U): the shadow lives in alpha, as
compositors expect. Pure numpy.
"""

from __future__ import annotations

import numpy as np

from ..scene.camera import PinholeCamera
from ..scene.model import Scene
from . import environment as env
from .channels import Channels
from .mitsuba_scene import environment_to_world


def pixel_directions(camera: PinholeCamera, supersample: int = 2) -> np.ndarray:
    """(H, W, S*S, 3) unit world directions of camera rays through an S x S grid in each pixel."""
    w, h, s = camera.width, camera.height, supersample
    off = (np.arange(s) + 0.5) / s
    j, i = np.mgrid[0:h, 0:w]
    ox, oy = np.meshgrid(off, off)
    u = i[..., None] + ox.ravel()
    v = j[..., None] + oy.ravel()
    d = np.stack([(u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, np.ones_like(u)], axis=-1)
    d = d @ camera.world_to_camera[:3, :3]  # camera -> world: the rotation's transpose, on row vectors
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


class Background:
    """What the camera sees behind the object, per frame: (H, W, 3) float32 linear, or None (transparent)."""

    def __init__(self, scene: Scene, camera: PinholeCamera):
        self.mode = scene.background
        e = scene.environment
        self._color = np.asarray(scene.backdrop(), np.float32)
        self._rotation = 0.0 if e is None else np.radians(e.rotation)
        self._image = None
        self._last: tuple[float, np.ndarray] | None = None  # the last frame's (yaw, background)
        if self.mode in ("environment", "blurred"):
            img = env.load(e.preset, None if e.file is None else str(e.file))
            self._image = env.blurred(img) if self.mode == "blurred" else img
            self._strength = e.strength
            self._dirs = pixel_directions(camera)

    def image(self, yaw: float = 0.0) -> np.ndarray | None:
        """The background with the map turned by the frame's extra ``yaw`` (radians; follow = object)."""
        if self.mode == "transparent":
            return None
        if self._image is None:
            return np.broadcast_to(self._color, (1, 1, 3))
        if self._last is not None and self._last[0] == yaw:  # a still map, or the same frame asked again
            return self._last[1]
        out = env.lookup(self._image, self._dirs, self._rotation + yaw).mean(axis=2) * self._strength
        self._last = (yaw, out)
        return out


class Compositor:
    """A job's look at render time: turns the map with the object (follow = "object") and lays the
    background (and the catcher's shadow) into each rendered frame."""

    def __init__(self, mi, mi_scene, scene: Scene, camera: PinholeCamera, first: np.ndarray):
        self.scene, self.background = scene, Background(scene, camera)
        e = scene.environment
        self._follow = None  # the envmap's parameters, the first pose and the to_world maker
        if e is not None and e.follow == "object" and e.preset != "flat":  # flat: nothing to turn
            self._follow = (mi.traverse(mi_scene.environment()), np.asarray(first, np.float64),
                            lambda yaw: environment_to_world(mi, e.rotation, yaw))

    def yaw(self, matrix: np.ndarray) -> float:
        return 0.0 if self._follow is None else env.object_yaw(np.asarray(matrix, np.float64), self._follow[1])

    def turn(self, matrix: np.ndarray) -> None:
        """Before a render at ``matrix``: the lighting turns with the object (its warp is not rebuilt)."""
        if self._follow is not None:
            params, _, to_world = self._follow
            params["to_world"] = to_world(self.yaw(matrix))
            params.update()

    def shadow_level(self, matrix: np.ndarray):
        """How bright the catcher's shadow shows behind each pixel at ``matrix``: the background's mean over
        R, G, B, (H, W) or (1, 1); 1 where the shadow lives in alpha (transparent, or ``render.alpha``)."""
        bg = self.background.image(self.yaw(matrix))
        return 1.0 if bg is None or self.scene.render.alpha else bg.mean(axis=-1)

    def compose(self, parts: Channels, matrix) -> tuple[np.ndarray, np.ndarray | None]:
        """(rgb, alpha or None) of a frame rendered at ``matrix``, from its stack's :class:`Channels`."""
        return compose(parts.rgb, parts.alpha, parts.catcher, self.background.image(self.yaw(matrix)),
                       self.scene.render.alpha)


def shadow_of(catcher: np.ndarray) -> np.ndarray:
    """(H, W, 3) the shadow catcher's shadow S / U from its channels (H, W, 7): 1 where its unshadowed light U is
    0 (nothing to occlude), within [0, 1]."""
    s, u = catcher[..., 1:4], catcher[..., 4:7]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(u > 0, np.clip(s / u, 0.0, 1.0), 1.0)


def compose(rgb: np.ndarray, alpha: np.ndarray, catcher: np.ndarray | None, background: np.ndarray | None,
            keep_alpha: bool) -> tuple[np.ndarray, np.ndarray | None]:
    """(rgb, alpha or None) of a frame from the render's premultiplied ``rgb`` (H, W, 3), its coverage
    ``alpha`` (H, W), the catcher's channels (H, W, 7) or None, over ``background`` (None: transparent).
    ``keep_alpha`` (render.alpha): RGBA frames even over a background colour."""
    cov = np.zeros_like(alpha) if catcher is None else catcher[..., 0]
    shadow = np.ones_like(rgb) if catcher is None else shadow_of(catcher)
    obj = np.clip(alpha - cov, 0.0, 1.0)
    if background is None or keep_alpha:
        a = np.clip(obj + cov * (1.0 - shadow.mean(axis=2)), 0.0, 1.0)
        return rgb.astype(np.float32), a.astype(np.float32)
    behind = (1.0 - alpha)[..., None] + cov[..., None] * shadow
    return (rgb + background * behind).astype(np.float32), None
