"""A C2 rotation spline: cubic in the rotation vector, per segment (scipy's RotationSpline).

Segment i runs from key rotation R_i to R_{i+1} as R(t) = R_i exp(r_i(t)),
with r_i a cubic in t - t_i, r_i(t_i) = 0 and r_i(t_{i+1}) the rotation
vector of R_i^-1 R_{i+1} (the shortest arc). The angular rates at the knots
are chosen so that the angular rate and the angular acceleration are
continuous at every knot; the acceleration's non-linear term is handled by a
few fixed-point iterations (the method of scipy.spatial.transform.
RotationSpline, which the tests use as the oracle for open tracks).

Why this and not SQUAD: SQUAD is only C1 (its angular acceleration jumps at
the keys), while this spline is C2, and it has a periodic form: for loops
the rates close on themselves, so the seam is as smooth as any other key.
Open tracks end at the rate of their first and last segments, as scipy's do.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .cubic import segment_index
from .rotation import quaternion_multiply, relative_rotvec, rotvec_to_quaternion

MAX_ITER = 10
TOL = 1e-9


def _skew(x: np.ndarray) -> np.ndarray:
    s = np.zeros((len(x), 3, 3))
    s[:, 0, 1], s[:, 0, 2] = -x[:, 2], x[:, 1]
    s[:, 1, 0], s[:, 1, 2] = x[:, 2], -x[:, 0]
    s[:, 2, 0], s[:, 2, 1] = -x[:, 1], x[:, 0]
    return s


def _series(nm: np.ndarray, exact, small) -> np.ndarray:
    """``exact(nm)`` where |r| > 1e-4, its Taylor series ``small(nm)`` below (no 0/0)."""
    big = nm > 1e-4
    safe = np.where(big, nm, 1.0)
    return np.where(big, exact(safe), small(nm))


def rate_to_rotvec_dot(r: np.ndarray) -> np.ndarray:
    """(N, 3, 3): d r / dt = M omega, for rotation vectors ``r`` and angular rates omega."""
    nm = np.linalg.norm(r, axis=1)
    k = _series(nm, lambda x: (1 - 0.5 * x / np.tan(0.5 * x)) / x ** 2, lambda x: 1 / 12 + x ** 2 / 720)
    s = _skew(r)
    return np.eye(3) + 0.5 * s + k[:, None, None] * (s @ s)


def rotvec_dot_to_rate(r: np.ndarray) -> np.ndarray:
    """(N, 3, 3): omega = M d r / dt (the inverse of :func:`rate_to_rotvec_dot`)."""
    nm = np.linalg.norm(r, axis=1)
    k1 = _series(nm, lambda x: (1 - np.cos(x)) / x ** 2, lambda x: 0.5 - x ** 2 / 24)
    k2 = _series(nm, lambda x: (x - np.sin(x)) / x ** 3, lambda x: 1 / 6 - x ** 2 / 120)
    s = _skew(r)
    return np.eye(3) - k1[:, None, None] * s + k2[:, None, None] * (s @ s)


def acceleration_nonlinear(r: np.ndarray, r_dot: np.ndarray) -> np.ndarray:
    """The part of the angular acceleration that is quadratic in d r / dt, (N, 3)."""
    nm = np.linalg.norm(r, axis=1)
    dp = np.sum(r * r_dot, axis=1)[:, None]
    cp = np.cross(r, r_dot)
    ccp, dccp = np.cross(r, cp), np.cross(r_dot, cp)
    k1 = _series(nm, lambda x: (-x * np.sin(x) - 2 * (np.cos(x) - 1)) / x ** 4, lambda x: 1 / 12 - x ** 2 / 180)
    k2 = _series(nm, lambda x: (-2 * x + 3 * np.sin(x) - x * np.cos(x)) / x ** 5,
                 lambda x: -1 / 60 + x ** 2 / 12604)
    k3 = _series(nm, lambda x: (x - np.sin(x)) / x ** 3, lambda x: 1 / 6 - x ** 2 / 120)
    return dp * (k1[:, None] * cp + k2[:, None] * ccp) + k3[:, None] * dccp


def _solve_rates(dt, rotvecs, periodic: bool):
    """Angular rates at the knots: (rates at each segment's start, d r / dt at each segment's end)."""
    n = len(dt)
    a, a_inv = rate_to_rotvec_dot(rotvecs), rotvec_dot_to_rate(rotvecs)
    chord = rotvecs / dt[:, None]
    if periodic:
        knots = list(range(n))  # unknown rates at knots 0..n-1; knot n is knot 0
        omega = (chord + np.roll(chord, 1, axis=0)) / 2.0
    else:
        knots = list(range(1, n))  # rates at the ends are the end segments' chords
        omega = np.vstack([chord[:1], chord])  # knots 0..n; omega[n] = chord[-1]
    if not periodic and n == 1:
        return chord, chord
    m = len(knots)
    mat = np.zeros((3 * m, 3 * m))
    b0 = np.zeros((m, 3))
    col = {k: c for c, k in enumerate(knots)}
    for row, k in enumerate(knots):
        p = (k - 1) % n  # the segment ending at knot k; segment k starts there
        mat[3 * row:3 * row + 3, 3 * row:3 * row + 3] += 4 * (1 / dt[p] + 1 / dt[k % n]) * np.eye(3)
        b0[row] = 6 * (rotvecs[p] / dt[p] ** 2 + rotvecs[k % n] / dt[k % n] ** 2)
        for nb, block in (((k - 1) % n if periodic else k - 1, 2 * a_inv[p] / dt[p]),
                          ((k + 1) % n if periodic else k + 1, 2 * a[k % n] / dt[k % n])):
            if nb in col:
                c = col[nb]
                mat[3 * row:3 * row + 3, 3 * c:3 * c + 3] += block
            else:  # a known end rate
                b0[row] -= block @ omega[nb]
    end_rate = (lambda w: np.roll(w, -1, axis=0)) if periodic else (lambda w: w[1:])
    for _ in range(MAX_ITER):
        rotvec_dot = np.einsum("ijk,ik->ij", a, end_rate(omega))
        b = b0 - acceleration_nonlinear(rotvecs[[(k - 1) % n for k in knots]],
                                        rotvec_dot[[(k - 1) % n for k in knots]])
        new = np.linalg.solve(mat, b.ravel()).reshape(-1, 3)
        delta = np.abs(new - omega[knots])
        omega[knots] = new
        if np.all(delta < TOL * (1 + np.abs(new))):
            break
    rotvec_dot = np.einsum("ijk,ik->ij", a, end_rate(omega))
    return omega[:n], rotvec_dot


@dataclass(frozen=True, eq=False)
class RotationSpline:
    """Fitted rotation spline; call it for (T, 4) unit quaternions (w first).

    Attributes
    ----------
    times : (n+1,) float64
        Knot times (s).
    keys : (n+1, 4) float64
        Key rotations, signs continuous.
    coeff : (3, n, 3) float64
        r_i(t) = coeff[0] u^3 + coeff[1] u^2 + coeff[2] u, u = t - t_i.
    """

    times: np.ndarray
    keys: np.ndarray
    coeff: np.ndarray

    def _segment(self, t: np.ndarray, segment: np.ndarray | None = None):
        """Segment index, rotation vector and its first two derivatives at ``t``; ``segment``
        forces the segment (to take one-sided limits at a knot)."""
        t = np.asarray(t, dtype=np.float64)
        i = segment_index(self.times, t) if segment is None else np.asarray(segment)
        u = (t - self.times[i])[:, None]
        c3, c2, c1 = self.coeff[0][i], self.coeff[1][i], self.coeff[2][i]
        r = ((c3 * u + c2) * u + c1) * u
        return i, r, (3 * c3 * u + 2 * c2) * u + c1, 6 * c3 * u + 2 * c2

    def __call__(self, t: np.ndarray, segment: np.ndarray | None = None) -> np.ndarray:
        i, r, _, _ = self._segment(t, segment)
        return quaternion_multiply(self.keys[i], rotvec_to_quaternion(r))

    def angular_rate(self, t: np.ndarray, segment: np.ndarray | None = None) -> np.ndarray:
        """(T, 3) angular velocity (rad/s) in the body frame, as scipy's ``order=1``."""
        _, r, r1, _ = self._segment(t, segment)
        return np.einsum("ijk,ik->ij", rotvec_dot_to_rate(r), r1)

    def angular_acceleration(self, t: np.ndarray, segment: np.ndarray | None = None) -> np.ndarray:
        """(T, 3) angular acceleration (rad/s^2) in the body frame, as scipy's ``order=2``."""
        _, r, r1, r2 = self._segment(t, segment)
        return np.einsum("ijk,ik->ij", rotvec_dot_to_rate(r), r2) + acceleration_nonlinear(r, r1)


def fit(times: np.ndarray, keys: np.ndarray, periodic: bool = False) -> RotationSpline:
    """Fit the spline through (n+1,) ``times`` and (n+1, 4) unit quaternion ``keys``.

    With ``periodic`` the last key must be the first one's rotation (a loop).
    """
    times = np.asarray(times, dtype=np.float64)
    keys = np.asarray(keys, dtype=np.float64)
    if len(times) != len(keys) or len(times) < 2 or np.any(np.diff(times) <= 0):
        raise ValueError("need at least 2 keys at strictly increasing times")
    dt = np.diff(times)
    rotvecs = relative_rotvec(keys[:-1], keys[1:])  # the shortest arc between neighbours
    rates, rotvec_dot = _solve_rates(dt, rotvecs, periodic)
    d = dt[:, None]
    coeff = np.stack([(-2 * rotvecs + d * rates + d * rotvec_dot) / d ** 3,
                      (3 * rotvecs - 2 * d * rates - d * rotvec_dot) / d ** 2, rates])
    return RotationSpline(times, keys, coeff)
