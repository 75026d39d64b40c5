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
    if euler.shape[-1] != 3 or len(order) != 3 or order.lower() not in {
            a + b + c for a in "xyz" for b in "xyz" for c in "xyz" if a != b and b != c} \
            or not (order.islower() or order.isupper()):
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
