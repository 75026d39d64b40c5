"""Motion curves: from keys and timing to a pose at any time. Pure numpy.

A :class:`Curve` is piecewise over the key times. ``rotation = "euler"``: a
cubic per Euler channel (the seed's spline, its segments replaced by a line
or a step where a key asks for linear or constant interpolation), keys
unwrapped so that neighbours more than 180 and less than 360 degrees apart
take the short way, while written spins (0, 360, 720 degrees) are kept.
``rotation = "quaternion"``: the C2 rotation spline of :mod:`shakehead.rotspline`
(slerp for linear segments, a hold for constant ones).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from . import cubic, rotation, rotspline

if TYPE_CHECKING:
    from ..scene.model import Animation

TWO_PI = 2.0 * math.pi


def unwrap_keys(keys: np.ndarray) -> np.ndarray:
    """Shift keys by whole turns so that steps of 180..360 degrees take the short way.

    A step of 360 degrees or more is a written spin and is kept as it is.
    """
    out = np.array(keys, dtype=np.float64)
    for k in range(1, len(out)):
        d = keys[k] - keys[k - 1]
        short = (np.abs(d) > math.pi) & (np.abs(d) < TWO_PI)
        out[k] = out[k - 1] + np.where(short, d - TWO_PI * np.sign(d), d)
    return out


@dataclass(frozen=True, eq=False)
class Curve:
    """The rotation of the object over one pass of the keys.

    Attributes
    ----------
    animation : Animation
    knots : (n+1,) float64
        Segment boundaries in seconds; for a loop the last is the closing time.
    modes : tuple of str
        Interpolation of each of the n segments.
    poly : (n, 4, 3) float64 or None
        Euler tracks: per segment a + b u + c u^2 + d u^3 (u = t - knot), radians.
    ramp : (3,) float64
        Euler loops that spin: whole turns gained over one pass (added linearly).
    spline : RotationSpline or None
        Quaternion tracks.
    """

    animation: Animation
    knots: np.ndarray
    modes: tuple[str, ...]
    poly: np.ndarray | None = None
    ramp: np.ndarray = field(default_factory=lambda: np.zeros(3))
    spline: rotspline.RotationSpline | None = None

    def euler(self, t: np.ndarray, nu: int = 0, segment: np.ndarray | None = None) -> np.ndarray:
        """(T, 3) Euler angles (or their nu-th time derivative, 0..3) of an Euler track.

        ``segment`` forces the segment of each time (one-sided limits at a knot).
        """
        t = np.asarray(t, dtype=np.float64)
        i = cubic.segment_index(self.knots, t) if segment is None else np.asarray(segment)
        out = cubic.evaluate(self.poly[i], t - self.knots[i], nu)
        span = self.knots[-1] - self.knots[0]
        if nu == 0:
            out = out + self.ramp * ((t[:, None] - self.knots[0]) / span)
        elif nu == 1:
            out = out + self.ramp / span
        if segment is None and not self.animation.loop and self.modes[-1] == "constant":
            end = t >= self.knots[-1] - 0.5 / self.animation.fps  # the last key on its own frame
            out[end] = self._end_value() if nu == 0 else 0.0
        return out

    def _end_value(self) -> np.ndarray:
        """An open Euler track's last key, unwrapped as the curve's keys are."""
        return unwrap_keys(np.asarray(self.animation.keyframes, dtype=np.float64))[-1]

    def quaternion(self, t: np.ndarray) -> np.ndarray:
        """(T, 4) unit quaternions, w first (not yet sign-continuous)."""
        t = np.asarray(t, dtype=np.float64)
        if self.spline is not None:
            q = self.spline(t)
            if not self.animation.loop and self.modes[-1] == "constant":
                q[t >= self.knots[-1] - 0.5 / self.animation.fps] = self.spline.keys[-1]  # the last key
            return q
        return rotation.euler_to_quaternion(self.euler(t), self.animation.euler_order)


def _knots(a: Animation) -> tuple[np.ndarray, np.ndarray]:
    """(knot times, key Euler values with the loop's closing key)."""
    keys, times = np.asarray(a.keyframes, dtype=np.float64), a.times()
    if a.loop:
        return np.append(times, a.closing_time()), np.vstack([keys, keys[:1]])
    return times, keys


def _euler_curve(a: Animation, x: np.ndarray, y: np.ndarray, modes: tuple[str, ...]) -> Curve:
    y = unwrap_keys(y)
    ramp = np.zeros(3)
    if a.loop:
        ramp = np.round((y[-1] - y[0]) / TWO_PI) * TWO_PI  # whole turns of a spinning loop
    span = x[-1] - x[0]
    z = y - ramp * ((x[:, None] - x[0]) / span)
    if a.boundary == "periodic":
        z[-1] = z[0]
        boundary = "periodic"
    elif a.ease != "none" and a.boundary == "natural":
        boundary = ("clamped" if a.ease in ("in", "both") else "natural",
                    "clamped" if a.ease in ("out", "both") else "natural")
    else:
        boundary = a.boundary
    poly = cubic.fit(x, z, boundary, None if a.boundary != "clamped" else a.end_slopes).coefficients()
    h = np.diff(x)[:, None]
    for k, mode in enumerate(modes):
        if mode != "cubic":  # a line or a step through the ramped keys
            slope = (z[k + 1] - z[k]) / h[k] if mode == "linear" else np.zeros(3)
            if mode == "constant":
                slope = -ramp / span  # hold the key: cancel the ramp too
            poly[k] = np.stack([z[k], slope, np.zeros(3), np.zeros(3)])
    return Curve(a, x, modes, poly=poly, ramp=ramp)


def _quaternion_curve(a: Animation, x: np.ndarray, y: np.ndarray, modes: tuple[str, ...]) -> Curve:
    keys = rotation.continuous_sign(rotation.euler_to_quaternion(y, a.euler_order))
    s = rotspline.fit(x, keys, periodic=a.loop and a.boundary == "periodic")
    coeff = s.coeff.copy()
    rel = rotation.relative_rotvec(keys[:-1], keys[1:])
    for k, mode in enumerate(modes):
        if mode != "cubic":
            coeff[:, k] = 0.0
            if mode == "linear":  # slerp: a constant rate along the shortest arc
                coeff[2, k] = rel[k] / (x[k + 1] - x[k])
    return Curve(a, x, modes, spline=rotspline.RotationSpline(s.times, s.keys, coeff))


def build_curve(a: Animation) -> Curve:
    """The rotation curve of one pass over the keys (see the module docstring)."""
    x, y = _knots(a)
    modes = tuple(a.interpolation[k] if k < len(a.interpolation) else "cubic" for k in range(len(x) - 1))
    if a.rotation == "quaternion":
        return _quaternion_curve(a, x, y, modes)
    return _euler_curve(a, x, y, modes)
