import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from shakehead.motion import rotation
from shakehead.scene import EULER_ORDERS

RNG = np.random.default_rng(3)


@pytest.mark.parametrize("order", EULER_ORDERS)
def test_euler_matches_scipy(order):
    e = RNG.uniform(-4, 4, size=(200, 3))
    q = rotation.euler_to_quaternion(e, order)
    oracle = Rotation.from_euler(order, e)
    np.testing.assert_allclose(rotation.quaternion_to_matrix(q), oracle.as_matrix(), atol=1e-9)
    o = oracle.as_quat()  # x, y, z, w
    o = np.concatenate([o[:, 3:], o[:, :3]], axis=1)
    # the same rotation: equal up to sign
    np.testing.assert_allclose(np.abs(np.sum(q * o, axis=1)), 1.0, atol=1e-9)


def test_xyz_is_extrinsic_rz_ry_rx():
    a, b, g = 0.3, -0.7, 1.1
    rx = Rotation.from_rotvec([a, 0, 0]).as_matrix()
    ry = Rotation.from_rotvec([0, b, 0]).as_matrix()
    rz = Rotation.from_rotvec([0, 0, g]).as_matrix()
    m = rotation.quaternion_to_matrix(rotation.euler_to_quaternion([[a, b, g]], "xyz"))[0]
    np.testing.assert_allclose(m, rz @ ry @ rx, atol=1e-12)


def test_matrices_orthonormal_det_one():
    m = rotation.quaternion_to_matrix(rotation.euler_to_quaternion(RNG.normal(size=(500, 3)) * 3, "ZXZ"))
    np.testing.assert_allclose(m @ np.swapaxes(m, 1, 2), np.broadcast_to(np.eye(3), m.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(m), 1.0, atol=1e-12)


def test_continuous_sign():
    angles = np.linspace(0, 6 * np.pi, 400)  # three full turns: the raw quaternion changes sign
    e = np.stack([angles, np.zeros_like(angles), np.zeros_like(angles)], axis=1)
    raw = rotation.euler_to_quaternion(e)
    q = rotation.continuous_sign(raw)
    assert np.all(np.sum(q[1:] * q[:-1], axis=1) > 0)
    assert q[0, 0] >= 0
    np.testing.assert_allclose(np.abs(np.sum(q * raw, axis=1)), 1.0, atol=1e-12)


def test_homogeneous():
    m = rotation.to_homogeneous(np.broadcast_to(np.eye(3), (2, 3, 3)))
    assert m.shape == (2, 4, 4) and np.all(m[:, 3, :3] == 0) and np.all(m[:, :3, 3] == 0) and np.all(m[:, 3, 3] == 1)
