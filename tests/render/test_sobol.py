"""The progressive sequence of adaptive sampling's passes (shakehead.render.sobol): Sobol' as defined by its
direction numbers, Owen-scrambled into nets at every power-of-two prefix, its dimensions not correlated."""

import numpy as np
import pytest


@pytest.fixture(scope="module")
def mi():
    from shakehead.render import variant

    return variant.activate(variant.choose("llvm"), 1)


def _points(mi, key: int, n: int, dims: int, start: int = 0):
    from shakehead.render import sobol

    s = sobol.sampler_class(mi)(mi.UInt32(np.full(n, key, np.uint32)), mi.UInt32(np.arange(start, start + n,
                                                                                             dtype=np.uint32)))
    out = []
    for _ in range(dims):
        p = s.next_2d()
        out.append(np.stack([np.array(p.x), np.array(p.y)], axis=1))
    return out


def _is_net(p: np.ndarray) -> bool:
    """Whether the 2^m points ``p`` (n, 2) hold one point in every elementary interval of area 2^-m."""
    m = int(round(np.log2(len(p))))
    return all(len({(int(x * 2**a), int(y * 2 ** (m - a))) for x, y in p}) == len(p) for a in range(m + 1))


def test_the_second_dimension_is_sobols_from_its_direction_numbers(mi):
    from shakehead.render import sobol

    def by_direction_numbers(i: int) -> int:
        v, r = 1 << 31, 0
        while i:
            if i & 1:
                r ^= v
            i >>= 1
            v ^= v >> 1
        return r

    idx = np.r_[np.arange(4096), np.random.default_rng(1).integers(0, 2**32, 4096, dtype=np.uint64)].astype(np.uint32)
    got = np.array(sobol.reverse_bits(sobol.pascal(mi.UInt32(idx))))
    assert np.array_equal(got, np.array([by_direction_numbers(int(i)) for i in idx], np.uint32))


def test_every_power_of_two_prefix_and_aligned_block_is_a_net(mi):
    """The first 2^m samples of a pixel, and the 2^m after them, are (0, m, 2)-nets in every dimension."""
    for key in (1, 77, 123456789):
        for m in (2, 4, 6, 8):
            n = 2**m
            for start in (0, n):
                assert all(_is_net(p) for p in _points(mi, key, n, 4, start)), (key, m, start)
    a = _points(mi, 5, 64, 1)[0]
    b = _points(mi, 5, 64, 1)[0]
    assert np.array_equal(a, b)  # the same key and index: the same point


def test_dimensions_and_pixels_are_not_correlated(mi):
    """Each draw has its own scramble: across pixels the points of two dimensions (and of two pixels in one
    dimension) are independent uniforms, not copies of each other."""
    first, second = [], []
    for key in range(300):
        p = _points(mi, key * 7919 + 3, 16, 2)
        first.append(p[0])
        second.append(p[1])
    first, second = np.array(first), np.array(second)  # (pixels, 16, 2)
    assert abs(np.corrcoef(first[..., 0].ravel(), second[..., 0].ravel())[0, 1]) < 0.05
    assert abs(np.corrcoef(first[:-1, :, 0].ravel(), first[1:, :, 0].ravel())[0, 1]) < 0.05
    assert abs(first.mean() - 0.5) < 0.01 and abs(second.std() - np.sqrt(1 / 12)) < 0.01
    assert not np.array_equal(np.sort(first[0, :, 0]), np.sort(first[1, :, 0]))
