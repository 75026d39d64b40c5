"""Motion checks: per frame, angular speed and acceleration and the distance to gimbal lock;
per knot (and the loop's seam) the jumps in value, first and second derivative; and the
problems ``python -m shakehead.spline --check`` reports. Pure numpy.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from . import rotation
from .curve import Curve

if TYPE_CHECKING:
    from .track import Track


@dataclass(frozen=True)
class Continuity:
    """The jumps where two segments meet (a knot, or a loop's seam), worst channel.

    ``c0`` in pose (radians), ``c1`` in rate (rad/s), ``c2`` in acceleration
    (rad/s^2); ``smooth`` tells whether the knot joins two cubic segments
    (where C2 is promised).
    """

    knot: int
    time: float
    seam: bool
    smooth: bool
    c0: float
    c1: float
    c2: float

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def angular_motion(quat: np.ndarray, fps: float, loop: bool) -> tuple[np.ndarray, np.ndarray]:
    """Per frame angular speed (rad/s) and angular acceleration (rad/s^2) from (F, 4) quaternions.

    Velocity: the body-frame rotation vector from frame k to k+1 times fps (a
    loop wraps to frame 0; an open track's last frame repeats its previous
    one); acceleration: its change from frame k-1 to k times fps.
    """
    if len(quat) < 2:
        return np.zeros(len(quat)), np.zeros(len(quat))
    nxt = np.roll(quat, -1, axis=0) if loop else np.concatenate([quat[1:], quat[-1:]])
    w = rotation.relative_rotvec(quat, nxt) * fps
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


def continuity(curve: Curve) -> list[Continuity]:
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
                v_l = curve.euler(np.array([t_l]), nu, segment=np.array([left]))[0]
                v_r = curve.euler(np.array([t_r]), nu, segment=np.array([right]))[0]
                if nu == 0 and right == 0:
                    v_l = v_l - curve.ramp  # the seam: one pass gained the ramp's whole turns
                vals.append(float(np.max(np.abs(v_l - v_r))))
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
        out.append(Continuity(knot=right if right else n, time=float(t_l), seam=right == 0,
                              smooth=modes[left] == "cubic" and modes[right] == "cubic",
                              c0=vals[0], c1=vals[1], c2=vals[2]))
    if not a.loop and modes[-1] == "constant":  # an open track's last key after a hold: a step
        held = curve.quaternion(np.array([x[-2]]))  # the held pose, just before the last key
        last = rotation.euler_to_quaternion(np.asarray(a.keyframes[-1:], dtype=np.float64), a.euler_order)
        c0 = 2 * math.acos(min(1.0, abs(float(np.sum(held * last)))))
        out.append(Continuity(knot=n, time=float(x[-1]), seam=False, smooth=False, c0=c0, c1=0.0, c2=0.0))
    return out


@dataclass(frozen=True)
class Problem:
    frame: int
    what: str

    def __str__(self) -> str:
        return f"frame {self.frame}: {self.what}"


def check(track: Track, gimbal_threshold: float = math.radians(10.0), tol_c0: float = 1e-6,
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
        frame = int(round(c.time * fps)) % max(track.period, 1)
        where = "the loop seam" if c.seam else f"key {c.knot}"
        if c.c0 > tol_c0:
            out.append(Problem(frame, f"discontinuous at {where}: jumps by {c.c0:.3g} rad"))
        if c.smooth and c.c1 > tol_c1:
            out.append(Problem(frame, f"rate jumps at {where} by {c.c1:.3g} rad/s (not C1)"))
        if c.smooth and c.c2 > tol_c2 * accel_scale:
            out.append(Problem(frame, f"acceleration jumps at {where} by {c.c2:.3g} rad/s^2 (not C2)"))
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


def summary(track: Track, problems: list[Problem] | None = None) -> dict[str, Any]:
    """The motion figures for report.json (``problems`` from :func:`check`, run here if not given)."""
    cont = list(track.continuity)
    return {
        "max_angular_speed": float(np.max(track.angular_speed)),
        "max_angular_acceleration": float(np.max(track.angular_acceleration)),
        "min_gimbal_distance": None if track.gimbal_distance is None else float(np.min(track.gimbal_distance)),
        "max_c0": max((c.c0 for c in cont), default=0.0),
        "max_c1_smooth": max((c.c1 for c in cont if c.smooth), default=0.0),
        "max_c2_smooth": max((c.c2 for c in cont if c.smooth), default=0.0),
        "problems": [str(p) for p in (check(track) if problems is None else problems)],
    }
