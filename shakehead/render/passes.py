"""The exact geometry passes: depth, the object's mask, and optical flow from the transform list.

Mitsuba's aov integrator averages its values over a pixel's samples, which
at a silhouette mixes the object with the background; these passes are
exact instead. Rays through pixel centres find the visible surface point p
(depth Z = its camera-space z, OpenCV axes); the mask is the fraction of a
4x4 grid of rays per pixel that hit the object (not a light's rectangle).

Optical flow is computed, not estimated: p is carried to frame t+1 by the
rigid motion M_{t+1} M_t^-1 and projected with the camera; the flow is that
position minus the pixel centre, in pixels (u right, v down). A carried
point that leaves the frame, or that a ray from the camera at frame t+1 does
not reach first (it is hidden there), is invalid: NaN, never a guess.
Backward flow does the same towards frame t-1.
"""

from __future__ import annotations

import numpy as np

from ..scene.camera import PinholeCamera

GRID = 4  # mask rays per pixel side


def _pixel_positions(width: int, height: int, offsets: np.ndarray) -> np.ndarray:
    """(N, 2) film positions in [0, 1]^2 of each pixel's ``offsets`` (K, 2) in pixel units, pixel-major."""
    j, i = np.mgrid[0:height, 0:width]
    pos = np.stack([i.ravel(), j.ravel()], axis=1)[:, None, :] + offsets[None, :, :]
    return (pos / np.array([width, height])).reshape(-1, 2)


class GeometryPasses:
    """Casts the rays of the exact passes through a Mitsuba scene (the object in its current pose)."""

    def __init__(self, mi, mi_scene, camera: PinholeCamera):
        self.mi, self.scene, self.camera = mi, mi_scene, camera
        # the ground (a shadow catcher or a floor) is not the object
        self._ground = [mi.ShapePtr(s) for s in mi_scene.shapes() if s.id() == "ground"]
        w, h = camera.width, camera.height
        grid = (np.stack(np.meshgrid(np.arange(GRID), np.arange(GRID)), -1).reshape(-1, 2) + 0.5) / GRID
        self._centre = self._camera_rays(_pixel_positions(w, h, np.array([[0.5, 0.5]])))
        self._grid = self._camera_rays(_pixel_positions(w, h, grid))

    def _camera_rays(self, pos: np.ndarray):
        mi = self.mi
        sensor = self.scene.sensors()[0]
        ray, _ = sensor.sample_ray(0.0, 0.5, mi.Point2f(pos[:, 0].astype(np.float32), pos[:, 1].astype(np.float32)),
                                   mi.Point2f(0.5, 0.5))
        return ray

    def _hit(self, ray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(object hit (N,) bool, hit points (N, 3), distances (N,)) of the rays."""
        import drjit as dr

        si = self.scene.ray_intersect(ray)
        obj, p, t = si.is_valid() & ~si.shape.is_emitter(), si.p, si.t
        for g in self._ground:
            obj &= si.shape != g
        dr.eval(obj, p, t)  # one kernel for all three
        return np.array(obj, dtype=bool), np.array(p, dtype=np.float64).T, np.array(t, np.float64)

    def surface(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(H, W) object hit at the pixel centre, (H, W, 3) its world point, (H, W) mask coverage in [0, 1]."""
        w, h = self.camera.width, self.camera.height
        hit, p, _ = self._hit(self._centre)
        grid, _, _ = self._hit(self._grid)
        mask = grid.reshape(h * w, GRID * GRID).mean(axis=1).reshape(h, w).astype(np.float32)
        return hit.reshape(h, w), p.reshape(h, w, 3), mask

    def visible(self, points: np.ndarray) -> np.ndarray:
        """(N,) whether each world point (N, 3) is the first thing a ray from the camera meets."""
        mi = self.mi
        o = self.camera.origin
        d = points - o
        dist = np.linalg.norm(d, axis=1)
        d = d / np.where(dist > 0, dist, 1.0)[:, None]
        ray = mi.Ray3f(mi.Point3f(*[np.full(len(points), x, np.float32) for x in o]),
                       mi.Vector3f(*[d[:, k].astype(np.float32) for k in range(3)]))
        hit, _, t = self._hit(ray)
        return hit & (t >= dist * (1 - 1e-4) - 1e-5)


def depth(camera: PinholeCamera, hit: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(H, W) camera-space z of the visible object point, +inf where a pixel centre misses the object."""
    z = camera.to_camera(points)[..., 2]
    return np.where(hit, z, np.inf).astype(np.float32)


def carry(camera: PinholeCamera, hit: np.ndarray, points: np.ndarray, m_from: np.ndarray, m_to: np.ndarray):
    """Flow of the visible points from the pose ``m_from`` to ``m_to`` ((4, 4) to-world matrices).

    Returns ((H, W, 2) flow in pixels, NaN where not defined yet; (N,) index of the pixels whose
    carried point lands in the frame; (N, 3) those carried points) — the caller tests their
    visibility and marks the hidden ones invalid.
    """
    h, w = hit.shape
    rel = m_to @ np.linalg.inv(m_from)
    q = points.reshape(-1, 3) @ rel[:3, :3].T + rel[:3, 3]
    uv, z = camera.project(q)
    j, i = np.mgrid[0:h, 0:w]
    centre = np.stack([i.ravel() + 0.5, j.ravel() + 0.5], axis=1)
    flow = np.full((h * w, 2), np.nan)
    inside = hit.ravel() & (z > 0) & (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
    idx = np.flatnonzero(inside)
    flow[idx] = uv[idx] - centre[idx]
    return flow, idx, q[idx]


def finish_flow(flow: np.ndarray, idx: np.ndarray, visible: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Mark the carried points hidden at the target pose invalid; (H, W, 2) float32."""
    flow[idx[~visible]] = np.nan
    return flow.reshape(shape[0], shape[1], 2).astype(np.float32)
