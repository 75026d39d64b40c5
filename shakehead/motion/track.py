"""The spline stage: keyframes + timing -> :class:`Track`, the per-frame transform list.

The Track is the renderer's only input about motion and what a distributed
worker receives; ``transforms.json`` is its serialized form (format version
1) and ``euler.csv`` its spreadsheet view. Pure numpy.

Timing (fixed semantics): keyframe k sits at frame k * frames_per_key, and
frame f at time f / fps seconds. An open track of K keys has
(K - 1) * frames_per_key + 1 frames. A looping track closes on keyframe 0 at
frame K * frames_per_key and emits frames 0 .. K * frames_per_key - 1,
``loops`` times over.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np

from ..files import json_digest
from . import checks, curve as curves, rotation
from .checks import Continuity

if TYPE_CHECKING:
    from ..scene.model import Animation

FORMAT = "shakehead.transforms"
FORMAT_VERSION = 1


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


def frame_seeds(scene_seed: int, index: np.ndarray) -> np.ndarray:
    """(F,) frame indices -> (F,) uint32 seeds, a splitmix64 hash of (scene seed, frame)."""
    with np.errstate(over="ignore"):
        z = (np.uint64(scene_seed) << np.uint64(32)) + index.astype(np.uint64) + np.uint64(0x9E3779B97F4A7C15)
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
    return (z & np.uint64(0xFFFFFFFF)).astype(np.uint32)


@dataclass(frozen=True, eq=False)
class Track:
    """The per-frame transform list of one job. Arrays are read-only, shapes and finiteness are
    checked when it is built; two tracks are equal when their content hashes are.

    Attributes
    ----------
    scene : str
        The scene's name.
    animation : Animation
        The keyframes and timing that made it.
    knot_times : (n+1,) float64
        Spline knots in seconds (a looping track has K + 1, the last closing on key 0).
    index : (F,) int64
        Frame numbers, 0 .. F-1.
    time : (F,) float64
        Seconds, index / fps.
    euler : (F, 3) float64
        Euler angles in radians, in ``animation.euler_order``.
    quaternion : (F, 4) float64
        Unit quaternions, w first, sign continuous from frame to frame.
    matrix : (F, 4, 4) float64
        Row-major to-world transform of the normalized mesh.
    seed : (F,) uint32
        Per-frame sampler seeds, derived from the scene seed.
    angular_speed, angular_acceleration : (F,) float64
        From the matrices: rad/s and rad/s^2.
    gimbal_distance : (F,) float64 or None
        Radians from gimbal lock (Euler tracks).
    continuity : tuple of Continuity
        Per knot (and the loop seam): c0, c1, c2 jumps (see :func:`shakehead.motion.checks.continuity`).
    """

    scene: str
    animation: Animation
    scene_seed: int
    knot_times: np.ndarray
    index: np.ndarray
    time: np.ndarray
    euler: np.ndarray
    quaternion: np.ndarray
    matrix: np.ndarray
    seed: np.ndarray
    angular_speed: np.ndarray | None = None  # (F,) rad/s
    angular_acceleration: np.ndarray | None = None  # (F,) rad/s^2
    gimbal_distance: np.ndarray | None = None  # (F,) radians from gimbal lock; Euler tracks only
    continuity: tuple[Continuity, ...] = ()  # per knot and seam: jumps in value, rate, acceleration

    def __post_init__(self) -> None:
        n = len(self.index)
        shapes = {"knot_times": (-1,), "index": (n,), "time": (n,), "euler": (n, 3), "quaternion": (n, 4),
                  "matrix": (n, 4, 4), "seed": (n,), "angular_speed": (n,), "angular_acceleration": (n,),
                  "gimbal_distance": (n,)}
        for name, shape in shapes.items():
            a = getattr(self, name)
            if a is None:
                if name in ("angular_speed", "angular_acceleration", "gimbal_distance"):
                    continue
                raise ValueError(f"Track.{name} is required")
            a = np.asarray(a)
            if a.ndim != len(shape) or any(want not in (-1, got) for want, got in zip(shape, a.shape, strict=True)):
                raise ValueError(f"Track.{name}: need shape {shape}, got {a.shape}")
            if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
                raise ValueError(f"Track.{name}: values must be finite")
            object.__setattr__(self, name, _readonly(a))
        if not np.allclose(np.linalg.norm(self.quaternion, axis=1), 1.0, atol=1e-9):
            raise ValueError("Track.quaternion: quaternions must be unit length")
        if not all(isinstance(c, Continuity) for c in self.continuity):
            raise ValueError("Track.continuity: need Continuity records")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Track):
            return NotImplemented
        return self.content_hash == other.content_hash

    def __hash__(self) -> int:
        return hash(self.content_hash)

    def __len__(self) -> int:
        return len(self.index)

    @property
    def period(self) -> int:
        """Frames in one pass over the keys (one loop or turntable pass, or the whole open track)."""
        a = self.animation
        if a.turntable:
            return a.frames_per_key * a.turns
        return int(round(a.closing_time() * a.fps)) if a.loop else len(self.index)

    def header(self) -> dict[str, Any]:
        a = self.animation
        return {
            "format": FORMAT,
            "version": FORMAT_VERSION,
            "scene": self.scene,
            "keyframes": a.keyframes.tolist(),
            "keyframe_times": self.knot_times.tolist(),
            "timing": {"fps": a.fps, "frames_per_key": a.frames_per_key, "loop": a.loop,
                       "loops": a.loops, "frame_count": len(self)},
            "boundary": a.boundary,
            "euler_order": a.euler_order,
            "rotation": "turntable" if a.turntable else a.rotation,
            "interpolation": list(a.interpolation),
            "ease": a.ease,
            "continuity": [c.to_json() for c in self.continuity],
            "end_slopes": a.end_slopes.tolist() if a.boundary == "clamped" else None,
            "scene_seed": self.scene_seed,
        }

    def frame_record(self, i: int) -> dict[str, Any]:
        """One frame's entry of transforms.json."""
        return {
            "index": int(self.index[i]),
            "time": float(self.time[i]),
            "euler": self.euler[i].tolist(),
            "quaternion": self.quaternion[i].tolist(),
            "matrix": self.matrix[i].tolist(),
            "seed": int(self.seed[i]),
            "angular_speed": float(self.angular_speed[i]),
            "angular_acceleration": float(self.angular_acceleration[i]),
            "gimbal_distance": None if self.gimbal_distance is None else float(self.gimbal_distance[i]),
        }

    def _body(self) -> tuple[dict[str, Any], list[dict[str, Any]]]:
        return self.header(), [self.frame_record(i) for i in range(len(self))]

    @cached_property
    def content_hash(self) -> str:
        """sha256 (hex) over the header and every frame record (computed once)."""
        head, frames = self._body()
        return json_digest({"header": head, "frames": frames})

    def to_json(self) -> dict[str, Any]:
        """The transforms.json document."""
        head, frames = self._body()
        return {**head, "content_hash": self.content_hash, "frames": frames}


def _euler_view(quat: np.ndarray, order: str, first: np.ndarray) -> np.ndarray:
    """Continuous Euler angles of a quaternion sequence, shifted by whole turns to start near ``first``."""
    e = np.unwrap(rotation.quaternion_to_euler(quat, order), axis=0)
    return e + np.round((first - e[0]) / curves.TWO_PI) * curves.TWO_PI


def _period(a: Animation) -> int:
    """Frames in one pass over the keys (turntable or loop); an open track's frame count."""
    if a.turntable:
        return a.frames_per_key * a.turns
    if a.loop:
        return int(round(a.closing_time() * a.fps))
    return int(round(a.times()[-1] * a.fps)) + 1


def _rotations(a: Animation, curve, f: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """(quaternions (not yet sign-continuous), Euler angles or None) at frame positions ``f`` (float,
    any value: loops repeat, spins go on turning, open tracks hold their ends)."""
    keys = np.asarray(a.keyframes, dtype=np.float64)
    period = _period(a)
    if a.turntable:  # even steps about the vertical axis from key 0's pose: a seamless loop
        theta = 2.0 * np.pi * np.mod(f, period) / a.frames_per_key
        turn = np.zeros((len(f), 4))
        turn[:, 0], turn[:, 2] = np.cos(theta / 2), np.sin(theta / 2)
        return rotation.quaternion_multiply(turn, rotation.euler_to_quaternion(keys[:1], a.euler_order)), None
    local = np.mod(f, period) if a.loop else np.clip(f, 0, period - 1)
    t = local / a.fps
    if a.rotation == "quaternion":
        return curve.quaternion(t), None
    # a spinning loop goes on turning: each pass adds the curve's whole turns
    euler = curve.euler(t) + curve.ramp * ((f - local) // period)[:, None]  # (open tracks: no ramp)
    return rotation.euler_to_quaternion(euler, a.euler_order), euler


def matrix_sampler(animation: Animation):
    """A function: (T,) frame positions (floats: sub-frame times for motion blur) -> (T, 4, 4) matrices.

    The same motion as :func:`build_track` gives at whole frames; loops wrap (a
    shutter around frame 0 reaches back into the loop's end), open tracks hold
    their first and last pose.
    """
    curve = None if animation.turntable else curves.build_curve(animation)

    def sample(frames: np.ndarray) -> np.ndarray:
        quat, _ = _rotations(animation, curve, np.asarray(frames, dtype=np.float64))
        return rotation.to_homogeneous(rotation.quaternion_to_matrix(quat))

    return sample


def build_track(name: str, animation: Animation, scene_seed: int = 0) -> Track:
    """Interpolate the keyframes into one transform per frame (see module docstring)."""
    a = animation
    keys = np.asarray(a.keyframes, dtype=np.float64)
    continuity: list[Continuity] = []
    period = _period(a)
    index = np.arange(period * a.loops if (a.loop or a.turntable) else period, dtype=np.int64)
    curve = None
    if a.turntable:
        knot_times = np.array([0.0, period / a.fps])
    else:
        curve = curves.build_curve(a)
        knot_times = curve.knots
        continuity = checks.continuity(curve)
    quat, euler = _rotations(a, curve, index.astype(np.float64))
    quat = rotation.continuous_sign(quat)
    if euler is None:
        euler = _euler_view(quat, a.euler_order, keys[0])
    matrix = rotation.to_homogeneous(rotation.quaternion_to_matrix(quat))
    speed, accel = checks.angular_motion(quat, a.fps, a.loop or a.turntable)
    gimbal = None
    if a.rotation == "euler" and not a.turntable:
        gimbal = _readonly(checks.gimbal_distance(euler, a.euler_order))
    return Track(
        scene=name, animation=a, scene_seed=scene_seed,
        knot_times=_readonly(knot_times), index=_readonly(index), time=_readonly(index / a.fps),
        euler=_readonly(euler), quaternion=_readonly(quat), matrix=_readonly(matrix),
        seed=_readonly(frame_seeds(scene_seed, index)),
        angular_speed=_readonly(speed), angular_acceleration=_readonly(accel), gimbal_distance=gimbal,
        continuity=tuple(continuity),
    )
