"""The camera as numbers: where it is, where it looks, and the pinhole model of its pixels. Pure numpy.

The render stage builds Mitsuba's sensor from the same values; transforms.json
carries them so that each frame's object pose relative to the camera can be
recovered. Conventions (OpenCV's, as most datasets use):

- camera space: +x right, +y down, +z forward (into the picture), scene units;
- ``world_to_camera``: (4, 4) row-major, p_cam = world_to_camera @ [p_world, 1];
- pixels: (u, v) with u to the right, v down, the origin at the top-left
  corner of the top-left pixel, so that pixel (i, j)'s centre is (i + 0.5, j + 0.5);
- ``K``: [[fx, 0, cx], [0, fy, cy], [0, 0, 1]], [u, v, 1] ~ K @ p_cam / z.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .model import Scene


def camera_distance(fov_deg: float, margin: float) -> float:
    """Distance at which a sphere of radius ``margin`` just fills ``fov_deg``."""
    return margin / math.sin(math.radians(fov_deg) / 2.0)


def eye_position(scene: Scene) -> list[float]:
    """The camera's centre in world (normalized) units; it looks at the origin."""
    c = scene.camera
    dist = camera_distance(c.fov, c.margin)
    el, az = math.radians(c.elevation), math.radians(c.azimuth)
    return [dist * math.cos(el) * math.sin(az), dist * math.sin(el), dist * math.cos(el) * math.cos(az)]


def look_at_up(origin, target) -> list[float]:
    """The up vector given to look-at: +y unless the view is (nearly) vertical, then +z."""
    d = np.asarray(target, float) - np.asarray(origin, float)
    return [0.0, 1.0, 0.0] if abs(d[1]) < 0.999 * np.linalg.norm(d) else [0.0, 0.0, 1.0]


#: the ground's half side (a horizontal square about the origin, in normalized units: the object is in the unit
#: sphere), where the scene has one (``ground.mode`` other than ``none``)
GROUND_HALF_SIZE = 200.0
#: the near clip distance with a ground: the camera sees it down to the frame's lower edge
GROUND_NEAR = 1e-2


def clip_range(scene: Scene) -> tuple[float, float]:
    """(near, far) clip distances: the normalized mesh's sphere, with room, in front of the camera; with a
    ground, from just in front of the camera to past the ground's farthest corner (the sphere's range cut
    the ground off in a straight line across the frame's lower part, and the contact shadow's penumbra with
    it)."""
    c = scene.camera
    dist = camera_distance(c.fov, c.margin)
    if scene.ground.mode != "none":
        return GROUND_NEAR, dist + math.sqrt(2.0) * GROUND_HALF_SIZE + 1.0
    return max(dist - 1.5 * c.margin, 1e-3), dist + 100.0


@dataclass(frozen=True, eq=False)
class PinholeCamera:
    """Intrinsics and extrinsics of the scene's camera (see the module docstring for conventions)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    world_to_camera: np.ndarray  # (4, 4) float64, OpenCV camera axes
    near: float
    far: float

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def origin(self) -> np.ndarray:
        """(3,) the camera centre in world units."""
        r, t = self.world_to_camera[:3, :3], self.world_to_camera[:3, 3]
        return -r.T @ t

    def to_camera(self, p_world: np.ndarray) -> np.ndarray:
        """(..., 3) world points -> (..., 3) camera-space points."""
        r, t = self.world_to_camera[:3, :3], self.world_to_camera[:3, 3]
        return p_world @ r.T + t

    def project(self, p_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(..., 3) world points -> ((..., 2) pixel coordinates (u, v), (...,) camera-space depth z)."""
        pc = self.to_camera(p_world)
        z = pc[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = np.stack([self.fx * pc[..., 0] / z + self.cx, self.fy * pc[..., 1] / z + self.cy], axis=-1)
        return uv, z

    def to_json(self) -> dict:
        return {"model": "pinhole", "convention": "opencv: x right, y down, z forward; pixel centres at +0.5",
                "width": self.width, "height": self.height, "fx": self.fx, "fy": self.fy, "cx": self.cx,
                "cy": self.cy, "K": self.K.tolist(), "world_to_camera": self.world_to_camera.tolist(),
                "near": self.near, "far": self.far}


def pinhole(scene: Scene) -> PinholeCamera:
    """The scene's camera: Mitsuba's ``perspective`` sensor with ``fov_axis = "smaller"``, looking at the origin."""
    w, h = scene.render.width, scene.render.height
    f = 0.5 * min(w, h) / math.tan(math.radians(scene.camera.fov) / 2.0)
    eye = np.asarray(eye_position(scene))
    forward = -eye / np.linalg.norm(eye)
    up = np.asarray(look_at_up(eye, [0.0, 0.0, 0.0]))
    left = np.cross(up, forward)
    left /= np.linalg.norm(left)
    down = -np.cross(forward, left)  # Mitsuba's camera up is cross(dir, left); OpenCV's y is its opposite
    rot = np.stack([-left, down, forward])  # rows: camera axes in world coordinates
    w2c = np.eye(4)
    w2c[:3, :3] = rot
    w2c[:3, 3] = -rot @ eye
    near, far = clip_range(scene)
    return PinholeCamera(w, h, f, f, w / 2.0, h / 2.0, w2c, near, far)
