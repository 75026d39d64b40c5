"""Motion curves and their checks: from keys and timing to a pose at any time. Pure numpy.

A :class:`Curve` is piecewise over the key times. ``rotation = "euler"``: a
cubic per Euler channel (the seed's spline, its segments replaced by a line
or a step where a key asks for linear or constant interpolation), keys
unwrapped so that neighbours more than 180 and less than 360 degrees apart
take the short way, while written spins (0, 360, 720 degrees) are kept.
``rotation = "quaternion"``: the C2 rotation spline of :mod:`shakehead.rotspline`
(slerp for linear segments, a hold for constant ones).

The checks: per frame, angular speed and acceleration (from the matrices)
and, for Euler tracks, the distance to gimbal lock; per knot (and the loop's
seam) the jumps in value, first and second derivative.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import cubic, rotation, rotspline
from .scene import Animation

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


@dataclass(frozen=True)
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

    def _segments(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        i = np.clip(np.searchsorted(self.knots, t, side="right") - 1, 0, len(self.knots) - 2)
        return i, t - self.knots[i]

    def euler(self, t: np.ndarray, nu: int = 0, segment: np.ndarray | None = None) -> np.ndarray:
        """(T, 3) Euler angles (or their nu-th time derivative) of an Euler track."""
        t = np.asarray(t, dtype=np.float64)
        i, u = self._segments(t)
        if segment is not None:
            i, u = segment, t - self.knots[segment]
        a, b, c, d = (self.poly[i, j] for j in range(4))
        u = u[:, None]
        span = self.knots[-1] - self.knots[0]
        if nu == 0:
            out = a + u * (b + u * (c + u * d)) + self.ramp * ((t[:, None] - self.knots[0]) / span)
        elif nu == 1:
            out = b + u * (2 * c + 3 * d * u) + self.ramp / span
        else:
            out = 2 * c + 6 * d * u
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
    rel = rotation.quaternion_to_rotvec(rotation.quaternion_multiply(rotation.quaternion_conjugate(keys[:-1]),
                                                                     keys[1:]))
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


# --------------------------------------------------------------------------
# checks

def angular_motion(quat: np.ndarray, fps: float, loop: bool) -> tuple[np.ndarray, np.ndarray]:
    """Per frame angular speed (rad/s) and angular acceleration (rad/s^2) from (F, 4) quaternions.

    Velocity: the body-frame rotation vector from frame k to k+1 times fps (a
    loop wraps to frame 0; an open track's last frame repeats its previous
    one); acceleration: its change from frame k-1 to k times fps.
    """
    if len(quat) < 2:
        return np.zeros(len(quat)), np.zeros(len(quat))
    nxt = np.roll(quat, -1, axis=0) if loop else np.concatenate([quat[1:], quat[-1:]])
    w = rotation.quaternion_to_rotvec(rotation.quaternion_multiply(rotation.quaternion_conjugate(quat), nxt)) * fps
    if not loop:
        w[-1] = w[-2]
    prev = np.roll(w, 1, axis=0) if loop else np.concatenate([w[:1], w[:-1]])
    acc = np.linalg.norm(w - prev, axis=1) * fps
    if not loop:
        acc[0] = acc[1]
    return np.linalg.norm(w, axis=1), acc


def gimbal_distance(euler: np.ndarray, order: str) -> np.ndarray:
    """(F,) radians from gimbal lock: the middle angle's distance to +-90 degrees
    (Tait-Bryan orders such as xyz) or to 0 and 180 degrees (proper Euler, such as zxz)."""
    beta = euler[:, 1]
    proper = order[0].lower() == order[2].lower()
    return np.arcsin(np.clip(np.abs(np.sin(beta) if proper else np.cos(beta)), 0.0, 1.0))


def continuity(curve: Curve) -> list[dict[str, Any]]:
    """Jumps at each knot (and the loop seam): c0 (rad), c1 (rad/s), c2 (rad/s^2), worst channel.

    ``smooth`` tells whether the knot joins two cubic segments (where C2 is promised).
    """
    x, modes, a = curve.knots, curve.modes, curve.animation
    n = len(x) - 1
    pairs = [(k - 1, k) for k in range(1, n)] + ([(n - 1, 0)] if a.loop else [])
    out = []
    for left, right in pairs:
        t_l, t_r = x[left + 1], x[right]
        if curve.spline is None:
            vals = []
            for nu in range(3):
                l = curve.euler(np.array([t_l]), nu, segment=np.array([left]))[0]
                r = curve.euler(np.array([t_r]), nu, segment=np.array([right]))[0]
                if nu == 0 and right == 0:
                    l = l - curve.ramp  # the seam: one pass gained the ramp's whole turns
                vals.append(float(np.max(np.abs(l - r))))
        else:
            sp = curve.spline
            seg = np.array([left])
            q_l = sp(np.array([t_l]), segment=seg)
            c0 = 2 * math.acos(min(1.0, abs(float(np.sum(q_l * sp.keys[right])))))
            w_l = sp.angular_rate(np.array([t_l]), segment=seg)[0]
            a_l = sp.angular_acceleration(np.array([t_l]), segment=seg)[0]
            w_r = sp.angular_rate(np.array([t_r]), segment=np.array([right]))[0]
            a_r = sp.angular_acceleration(np.array([t_r]), segment=np.array([right]))[0]
            vals = [c0, float(np.max(np.abs(w_l - w_r))), float(np.max(np.abs(a_l - a_r)))]
        out.append({"knot": right if right else n, "time": float(t_l), "seam": right == 0,
                    "smooth": modes[left] == "cubic" and modes[right] == "cubic",
                    "c0": vals[0], "c1": vals[1], "c2": vals[2]})
    if not a.loop and modes[-1] == "constant":  # an open track's last key after a hold: a step
        held = curve.quaternion(np.array([x[-2]]))  # the held pose, just before the last key
        last = rotation.euler_to_quaternion(np.asarray(a.keyframes[-1:], dtype=np.float64), a.euler_order)
        c0 = 2 * math.acos(min(1.0, abs(float(np.sum(held * last)))))
        out.append({"knot": n, "time": float(x[-1]), "seam": False, "smooth": False,
                    "c0": c0, "c1": 0.0, "c2": 0.0})
    return out


@dataclass(frozen=True)
class Problem:
    frame: int
    what: str

    def __str__(self) -> str:
        return f"frame {self.frame}: {self.what}"


def check(track, gimbal_threshold: float = math.radians(10.0), tol_c0: float = 1e-6,
          tol_c1: float = 1e-5, tol_c2: float = 1e-3) -> list[Problem]:
    """Discontinuities, flips and poses near gimbal lock of a Track, by frame (empty: clean).

    C0 is required at every knot (a constant key's step is reported too), C1
    and C2 where two cubic segments meet.
    """
    a = track.animation
    fps = a.fps
    accel_scale = max(1.0, float(np.max(track.angular_acceleration)))
    out: list[Problem] = []
    for c in track.continuity:
        frame = int(round(c["time"] * fps)) % max(track.period, 1)
        where = "the loop seam" if c["seam"] else f"key {c['knot']}"
        if c["c0"] > tol_c0:
            out.append(Problem(frame, f"discontinuous at {where}: jumps by {c['c0']:.3g} rad"))
        if c["smooth"] and c["c1"] > tol_c1:
            out.append(Problem(frame, f"rate jumps at {where} by {c['c1']:.3g} rad/s (not C1)"))
        if c["smooth"] and c["c2"] > tol_c2 * accel_scale:
            out.append(Problem(frame, f"acceleration jumps at {where} by {c['c2']:.3g} rad/s^2 (not C2)"))
    e = track.euler
    jumps = np.flatnonzero(np.any(np.abs(np.diff(e, axis=0)) > math.pi, axis=1))
    out += [Problem(int(track.index[k + 1]), "Euler angle wraps (a jump of more than 180 degrees)") for k in jumps]
    q = track.quaternion
    flips = np.flatnonzero(np.sum(q[1:] * q[:-1], axis=1) < 0)
    out += [Problem(int(track.index[k + 1]), "quaternion sign flips") for k in flips]
    if track.gimbal_distance is not None:
        near = np.flatnonzero(track.gimbal_distance < gimbal_threshold)
        if len(near):
            k = int(near[np.argmin(track.gimbal_distance[near])])
            out.append(Problem(int(track.index[k]), f"{math.degrees(track.gimbal_distance[k]):.2f} degrees from "
                                                    f"gimbal lock ({len(near)} frames within "
                                                    f"{math.degrees(gimbal_threshold):g})"))
    return sorted(out, key=lambda p: p.frame)


def summary(track, problems: list[Problem] | None = None) -> dict[str, Any]:
    """The motion figures for report.json (``problems`` from :func:`check`, run here if not given)."""
    cont = list(track.continuity)
    return {
        "max_angular_speed": float(np.max(track.angular_speed)),
        "max_angular_acceleration": float(np.max(track.angular_acceleration)),
        "min_gimbal_distance": None if track.gimbal_distance is None else float(np.min(track.gimbal_distance)),
        "max_c0": max((c["c0"] for c in cont), default=0.0),
        "max_c1_smooth": max((c["c1"] for c in cont if c["smooth"]), default=0.0),
        "max_c2_smooth": max((c["c2"] for c in cont if c["smooth"]), default=0.0),
        "problems": [str(p) for p in (check(track) if problems is None else problems)],
    }
