"""Motion blur: a frame integrates the motion over its shutter interval, as sub-frame poses.

Mitsuba 3 has no animated transforms, so a blurred frame is the average of
renders at ``n`` poses evenly spaced over the shutter interval, centred on
the frame's time: [f - s/2, f + s/2] frames for ``render.shutter = s`` (0.5 is
a 180-degree film shutter). The poses come from the spline at sub-frame times
(loops wrap across the seam, so a looping video stays seamless). ``n`` is
chosen once per job from the fastest frame: enough poses that no point of
the object (inside the unit sphere) moves more than about a pixel between two
of them, so no ghost shows; the frame's samples are split among them, so a
blurred frame takes about the samples of a sharp one plus ``n`` pose updates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..motion.track import Track, matrix_sampler
from ..scene.camera import PinholeCamera, camera_distance, pinhole
from ..scene.model import Animation, Scene
from .samples import taken_spp

MAX_POSES = 64
_ARC_STEPS = 8  # pieces of the shutter interval over which the swept angle is summed


def swept_angles(sample, frames: np.ndarray, shutter: float) -> np.ndarray:
    """(F,) radians the object turns during each frame's shutter (summed over short pieces)."""
    steps = np.linspace(-shutter / 2, shutter / 2, _ARC_STEPS + 1)
    mats = np.stack([sample(frames + s)[:, :3, :3] for s in steps])  # (S+1, F, 3, 3)
    rel = np.einsum("sfji,sfjk->sfik", mats[:-1], mats[1:])  # R_a^T R_b
    cos = np.clip((np.trace(rel, axis1=2, axis2=3) - 1) / 2, -1.0, 1.0)
    return np.arccos(cos).sum(axis=0)


def pose_count(sample, frames: np.ndarray, shutter: float, camera: PinholeCamera, fov: float, margin: float,
               spp: int, sampler: str) -> int:
    """Sub-frame poses per frame for the job (1: no blur)."""
    if shutter <= 0 or len(frames) == 0:
        return 1
    nearest = max(camera_distance(fov, margin) - 1.0, 0.1)  # the closest any surface point comes
    pixels = float(np.max(swept_angles(sample, frames, shutter))) * max(camera.fx, camera.fy) / nearest
    n = max(1, min(math.ceil(pixels), MAX_POSES, spp))
    if sampler == "ldsampler":  # each pose's samples a power of 4, at least 4, as that sampler wants
        up = 1
        while up < n:
            up *= 4
        cap = 1
        while cap * 4 <= spp // 4:
            cap *= 4
        n = min(up, cap)
    return n


@dataclass(frozen=True, eq=False)
class SubFrames:
    """Motion blur's poses of a job: ``n`` sub-frame poses a frame, spread over the ``shutter``'s open
    time (a fraction of a frame), on ``animation``'s motion. Numpy only and picklable (it travels to the
    Dask workers inside the job value): the pose sampler is made again where it is first used."""

    n: int
    shutter: float
    animation: Animation

    def matrices(self, index: int) -> np.ndarray:
        """(n, 4, 4) row-major to-world matrices of frame ``index``'s sub-frame poses."""
        sample = self.__dict__.get("_sample")
        if sample is None:
            sample = matrix_sampler(self.animation)
            object.__setattr__(self, "_sample", sample)
        return sample(index + offsets(self.n, self.shutter))

    def __getstate__(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if k != "_sample"}  # a closure: made again on use


def sub_frames(scene: Scene, track: Track) -> SubFrames:
    """The job's :class:`SubFrames`: how many poses a frame needs, chosen from the whole track (numpy
    only; the plan makes it once, and the frame hash and the renderer read it).

    The spp that bounds ``n`` is what the scene's sampler takes for ``render.spp`` (:mod:`.samples`).
    """
    r, c = scene.render, scene.camera
    sample = matrix_sampler(track.animation)
    n = pose_count(sample, track.index.astype(np.float64), r.shutter, pinhole(scene), c.fov, c.margin,
                   taken_spp(r.sampler, r.spp), r.sampler)
    return SubFrames(n, r.shutter, track.animation)


def pose_spp(n: int, spp: int, sampler: str) -> list[int]:
    """Samples per pixel for each of ``n`` poses, each a count that ``sampler`` takes as it is.

    ``spp`` is split as evenly as whole numbers go (the first ``spp % n`` poses one more), then each
    share is what the sampler makes of it (:func:`.samples.taken_spp`): ``independent`` takes exactly
    ``spp`` in all; the others round each share up, and the frame records the sum.
    """
    return [taken_spp(sampler, spp // n + (k < spp % n)) for k in range(n)]


def offsets(n: int, shutter: float) -> np.ndarray:
    """(n,) frame offsets of the sub-frame poses: the centres of n even pieces of the interval."""
    return ((np.arange(n) + 0.5) / n - 0.5) * shutter


def interval(index: int, fps: float, shutter: float) -> tuple[float, float]:
    """The (open, close) times in seconds of frame ``index``'s shutter."""
    return ((index - shutter / 2) / fps, (index + shutter / 2) / fps)
