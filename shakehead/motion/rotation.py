"""Euler angles -> unit quaternions -> rotation matrices, in scipy's convention.

A sequence of three axes in lower case ("xyz") is extrinsic: the rotations
are about the fixed world axes, applied first to last, so for "xyz"
R = Rz(gamma) @ Ry(beta) @ Rx(alpha). Upper case ("XYZ") is intrinsic: about
the body's axes, R = Rx(alpha) @ Ry(beta) @ Rz(gamma). Quaternions are
(N, 4) float64, w first, unit length. Angles are in radians.
"""

from __future__ import annotations

import numpy as np

_AXIS = {"x": 0, "y": 1, "z": 2}
_SEQUENCES = tuple(a + b + c for a in "xyz" for b in "xyz" for c in "xyz" if a != b and b != c)
#: scipy's 12 Euler sequences, lower case extrinsic, upper case intrinsic.
EULER_ORDERS = _SEQUENCES + tuple(s.upper() for s in _SEQUENCES)


def _axis_quaternions(axis: str, angle: np.ndarray) -> np.ndarray:
    """(N,) angles about one axis -> (N, 4) quaternions, w first."""
    q = np.zeros(angle.shape + (4,))
    q[..., 0] = np.cos(angle / 2.0)
    q[..., 1 + _AXIS[axis]] = np.sin(angle / 2.0)
    return q


def quaternion_multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product p * q of (..., 4) quaternions, w first."""
    pw, px, py, pz = np.moveaxis(p, -1, 0)
    qw, qx, qy, qz = np.moveaxis(q, -1, 0)
    return np.stack([
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    ], axis=-1)


def euler_to_quaternion(euler: np.ndarray, order: str = "xyz") -> np.ndarray:
    """(N, 3) Euler angles (radians, scipy's ``order``) -> (N, 4) unit quaternions, w first.

    The sign of each quaternion is as the product gives it; use
    :func:`continuous_sign` to make a sequence continuous.
    """
    euler = np.atleast_2d(np.asarray(euler, dtype=np.float64))
    if euler.shape[-1] != 3 or order not in EULER_ORDERS:
        raise ValueError(f"need (N, 3) angles and one of scipy's 12 Euler orders, got {euler.shape}, {order!r}")
    axes = order.lower()
    q = [_axis_quaternions(axes[k], euler[:, k]) for k in range(3)]
    if order.islower():  # extrinsic: later rotations multiply on the left
        out = quaternion_multiply(q[2], quaternion_multiply(q[1], q[0]))
    else:  # intrinsic: later rotations multiply on the right
        out = quaternion_multiply(quaternion_multiply(q[0], q[1]), q[2])
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def continuous_sign(q: np.ndarray) -> np.ndarray:
    """Flip signs of (N, 4) quaternions so that neighbours have a dot product >= 0.

    q and -q are the same rotation; a sequence that keeps its sign from frame
    to frame can be interpolated and compared component-wise. The first
    quaternion is made to have w >= 0.
    """
    q = np.array(q, dtype=np.float64)
    if len(q) == 0:
        return q
    flips = np.ones(len(q))
    flips[0] = -1.0 if q[0, 0] < 0 else 1.0
    flips[1:] = np.where(np.sum(q[1:] * q[:-1], axis=-1) < 0, -1.0, 1.0)
    return q * np.cumprod(flips)[:, None]


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions, w first -> (N, 3, 3) rotation matrices (orthonormal, det 1)."""
    q = np.atleast_2d(np.asarray(q, dtype=np.float64))
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], axis=-2)


def to_homogeneous(r: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations -> (N, 4, 4) row-major transforms with zero translation."""
    m = np.zeros(r.shape[:-2] + (4, 4))
    m[..., :3, :3] = r
    m[..., 3, 3] = 1.0
    return m


def quaternion_conjugate(q: np.ndarray) -> np.ndarray:
    """The inverse rotation of unit quaternions (..., 4), w first."""
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quaternion_to_rotvec(q: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions -> (N, 3) rotation vectors (axis * angle, angle in [0, pi])."""
    q = np.where(q[:, :1] < 0, -q, q)  # the short way
    v = q[:, 1:]
    s = np.linalg.norm(v, axis=1)
    angle = 2.0 * np.arctan2(s, q[:, 0])
    # angle / sin(angle / 2), with its limit 2 + angle^2 / 12 near zero
    scale = np.where(s > 1e-8, angle / np.where(s > 1e-8, s, 1.0), 2.0 + angle ** 2 / 12.0)
    return v * scale[:, None]


def relative_rotvec(q_from: np.ndarray, q_to: np.ndarray) -> np.ndarray:
    """(N, 3) rotation vectors of q_from^-1 q_to (body frame, the shortest arc) for (N, 4) quaternions."""
    return quaternion_to_rotvec(quaternion_multiply(quaternion_conjugate(q_from), q_to))


def rotvec_to_quaternion(r: np.ndarray) -> np.ndarray:
    """(N, 3) rotation vectors -> (N, 4) unit quaternions, w first."""
    angle = np.linalg.norm(r, axis=1)
    half = angle / 2.0
    # sin(angle / 2) / angle, with its limit 1/2 - angle^2 / 48 near zero
    scale = np.where(angle > 1e-8, np.sin(half) / np.where(angle > 1e-8, angle, 1.0), 0.5 - angle ** 2 / 48.0)
    return np.concatenate([np.cos(half)[:, None], r * scale[:, None]], axis=1)


def quaternion_to_euler(q: np.ndarray, order: str = "xyz") -> np.ndarray:
    """(N, 4) unit quaternions, w first -> (N, 3) Euler angles (radians) in scipy's ``order``.

    The direct method of Bernardes and Viollet (2022), as scipy uses: the
    middle angle in [0, pi] for proper Euler sequences (xyx, ...) and in
    [-pi/2, pi/2] for Tait-Bryan ones (xyz, ...); at gimbal lock the third
    angle is set to zero.
    """
    q = np.atleast_2d(np.asarray(q, dtype=np.float64))
    extrinsic = order.islower()
    seq = order.lower()
    if not extrinsic:
        seq = seq[::-1]
    i, j = _AXIS[seq[0]], _AXIS[seq[1]]
    k = _AXIS[seq[2]]
    symmetric = i == k
    if symmetric:
        k = 3 - i - j
    sign = float((i - j) * (j - k) * (k - i) // 2)
    w, v = q[:, 0], q[:, 1:]
    if symmetric:
        a, b, c, d = w, v[:, i], v[:, j], v[:, k] * sign
    else:
        a, b = w - v[:, j], v[:, i] + v[:, k] * sign
        c, d = v[:, j] + w, v[:, k] * sign - v[:, i]
    angles = np.empty((len(q), 3))
    angles[:, 1] = 2.0 * np.arctan2(np.hypot(c, d), np.hypot(a, b))
    half_sum, half_diff = np.arctan2(b, a), np.arctan2(d, c)
    first, third = (0, 2) if extrinsic else (2, 0)
    angles[:, first] = half_sum - half_diff
    angles[:, third] = half_sum + half_diff
    eps = 1e-7
    lock0 = np.abs(angles[:, 1]) <= eps
    lock_pi = np.abs(angles[:, 1] - np.pi) <= eps
    lock = lock0 | lock_pi
    angles[lock, 2] = 0.0
    angles[lock0, 0] = 2 * half_sum[lock0]
    angles[lock_pi, 0] = 2 * half_diff[lock_pi] * (-1.0 if extrinsic else 1.0)
    if not symmetric:
        angles[:, third] *= sign
        angles[:, 1] -= np.pi / 2
    return (angles + np.pi) % (2 * np.pi) - np.pi
