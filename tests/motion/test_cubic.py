import numpy as np
import pytest
from scipy.interpolate import CubicSpline as Oracle

from shakehead.motion import cubic

RNG = np.random.default_rng(7)


def knots(n, uniform):
    if uniform:
        return np.arange(n + 1, dtype=float) * 0.5
    return np.cumsum(np.concatenate([[0.3], RNG.uniform(0.05, 2.0, n)]))


def assert_matches_scipy(n, uniform, boundary):
    x = knots(n, uniform)
    y = RNG.normal(size=(n + 1, 3))
    if boundary == "periodic":
        y[-1] = y[0]
    s = cubic.fit(x, y, boundary)
    t = np.linspace(x[0], x[-1], 997)
    o = Oracle(x, y, bc_type=boundary)
    for nu in range(3):
        np.testing.assert_allclose(s(t, nu), o(t, nu), atol=1e-9, rtol=0)


@pytest.mark.parametrize("uniform", [True, False])
@pytest.mark.parametrize("n", [1, 2, 3, 7, 40])
def test_natural_matches_scipy(n, uniform):
    assert_matches_scipy(n, uniform, "natural")


@pytest.mark.parametrize("uniform", [True, False])
@pytest.mark.parametrize("n", [2, 3, 4, 9, 33])
def test_periodic_matches_scipy(n, uniform):
    assert_matches_scipy(n, uniform, "periodic")


@pytest.mark.parametrize("uniform", [True, False])
@pytest.mark.parametrize("n", [1, 2, 5, 20])
def test_clamped_matches_scipy(n, uniform):
    x = knots(n, uniform)
    y = RNG.normal(size=(n + 1, 2))
    slopes = RNG.normal(size=(2, 2))
    s = cubic.fit(x, y, "clamped", slopes)
    o = Oracle(x, y, bc_type=((1, slopes[0]), (1, slopes[1])))
    t = np.linspace(x[0], x[-1], 501)
    np.testing.assert_allclose(s(t), o(t), atol=1e-9, rtol=0)
    zero = cubic.fit(x, y, "clamped")
    np.testing.assert_allclose(zero(x[[0, -1]], 1), 0.0, atol=1e-12)


@pytest.mark.parametrize("boundary", ["natural", "periodic", "clamped"])
def test_properties_through_knots_c1_c2(boundary):
    x = knots(12, False)
    y = RNG.normal(size=(13, 3))
    if boundary == "periodic":
        y[-1] = y[0]
    s = cubic.fit(x, y, boundary)
    np.testing.assert_allclose(s(x), y, atol=1e-12)
    eps = 1e-10
    inner = x[1:-1]
    for nu, tol in ((0, 1e-8), (1, 1e-7), (2, 1e-6)):
        left, right = s(inner - eps, nu), s(inner + eps, nu)
        np.testing.assert_allclose(left, right, atol=tol)
    if boundary == "natural":
        np.testing.assert_allclose(s(x[[0, -1]], 2), 0.0, atol=1e-12)
    if boundary == "periodic":  # the seam: value, slope and curvature agree at both ends
        for nu in range(3):
            np.testing.assert_allclose(s(x[:1], nu), s(x[-1:], nu), atol=1e-9)


def test_seed_diagonal_is_a_sum_not_a_difference():
    # with equal spacing h the interior diagonal is 2(h + h) = 4h; the typo 2(h - h) would be singular
    x = np.array([0.0, 1.0, 2.0, 3.0])
    y = np.array([0.0, 1.0, 0.0, 1.0])
    s = cubic.fit(x, y, "natural")
    # solve the 2x2 interior system by hand: [[4, 1], [1, 4]] m = 6 * [-2, 2]
    m = np.linalg.solve([[4.0, 1.0], [1.0, 4.0]], [-12.0, 12.0])
    np.testing.assert_allclose(s.m[1:3, 0], m)


def test_bad_input():
    with pytest.raises(ValueError, match="increasing"):
        cubic.fit([0.0, 0.0, 1.0], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="periodic"):
        cubic.fit([0.0, 1.0, 2.0], [1.0, 2.0, 3.0], "periodic")
    with pytest.raises(ValueError, match="unknown boundary"):
        cubic.fit([0.0, 1.0], [1.0, 2.0], "bogus")


@pytest.mark.parametrize("boundary", ["natural", "periodic", "clamped"])
def test_third_derivative_is_the_jerk(boundary):
    """nu = 3 is the constant third derivative per segment (once it silently gave the second)."""
    x = knots(6, uniform=False)
    y = RNG.normal(size=(7, 3))
    if boundary == "periodic":
        y[-1] = y[0]
    s = cubic.fit(x, y, boundary)
    mid = (x[:-1] + x[1:]) / 2
    h = 1e-4
    np.testing.assert_allclose(s(mid, 3), (s(mid + h, 2) - s(mid - h, 2)) / (2 * h), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(s(mid, 3), Oracle(x, y, bc_type=boundary)(mid, 3), rtol=1e-9, atol=1e-9)
    assert not np.allclose(s(mid, 3), s(mid, 2))


def test_fourth_derivative_is_refused():
    s = cubic.fit(np.arange(4.0), RNG.normal(size=(4, 2)))
    with pytest.raises(ValueError, match="derivative order must be 0..3, got 4"):
        s(np.array([0.5]), 4)
    with pytest.raises(ValueError, match="derivative order"):
        cubic.evaluate(s.coefficients()[:1], np.array([0.5]), -1)
