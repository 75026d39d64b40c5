"""A progressive sample sequence for adaptive sampling's passes: Owen-scrambled Sobol'.

Mitsuba's samplers stratify one pass: ``multijitter`` lays a pass's k samples
of a pixel over k strata, but the next pass is a set of its own, and the
union of a pixel's passes (4, then 32, 64, 128 more) is stratified only
within each part. Measured on the bench's point-light scene (256x256, 10
seeds, the variance of each pixel's mean): 100 samples as passes of 4, 36
and 64 have 1.24x the variance of one 100-sample set.

Here the samples of a pixel are the points 0, 1, 2, ... of one sequence, and
each pass takes the next ones: any prefix is a stratified set. Each draw
is the first two dimensions of Sobol' (the second one is the Pascal
matrix's binomial transform of the index's bits), with its index shuffled
and both coordinates Owen-scrambled by the hash-based nested uniform
scramble of Burley, "Practical Hash-based Owen Scrambling" (JCGT 9(4),
2020). Each draw (each 1D or 2D dimension of the path) has its own seeds
from the pixel's key and the dimension's number, so that dimensions are
not correlated. Its first 2^m points in a pixel are a (0, m, 2)-net
(every elementary interval of area 2^-m holds one), and so is every
aligned block of 2^m after them. At other counts a prefix is less even
than a multijitter set of that count (the milk truck under the rig, per
sample: 36 samples 1.25x multijitter's variance, 64 samples 1.03x), so
the passes bring a pixel to powers of two (render.adaptive's
PROGRESSIVE_PASS_SIZES).

The sampler is the integrator's sampler argument: the ``lights``
integrator (Python) calls :meth:`next_1d` and :meth:`next_2d` only; its
state (key, the bit-reversed index, the dimension) is a Dr.Jit struct,
carried through symbolic loops and branches like Mitsuba's own samplers.
"""

from __future__ import annotations

import functools

_M16, _M8, _M4, _M2, _M1 = 0x0000FFFF, 0x00FF00FF, 0x0F0F0F0F, 0x33333333, 0x55555555
#: the golden ratio's 32-bit fraction: spreads consecutive numbers (pixels, dimensions) over the hash's input
GOLDEN = 0x9E3779B9


# every function below binds a new array: Dr.Jit's in-place operators (x ^= ...) change the caller's array too


def reverse_bits(x):
    """A UInt32 array's bits in reverse order."""
    x = ((x >> 1) & _M1) | ((x & _M1) << 1)
    x = ((x >> 2) & _M2) | ((x & _M2) << 2)
    x = ((x >> 4) & _M4) | ((x & _M4) << 4)
    x = ((x >> 8) & _M8) | ((x & _M8) << 8)
    return (x >> 16) | (x << 16)


def laine_karras(x, seed):
    """Burley's Laine-Karras-style permutation: each output bit depends only on the input's bits below it,
    so that on bit-reversed numbers it is a nested uniform (Owen) scramble. (pbrt-v4's variant, which also
    multiplies by the seed, gave the same error on the milk truck under ``product``.)"""
    x = x + seed
    x = x ^ (x * 0x6C50B47C)
    x = x ^ (x * 0xB82F1E52)
    x = x ^ (x * 0xC7AFE638)
    x = x ^ (x * 0x8D22F6E6)
    return x


def pascal(x):
    """Sobol's second dimension of index ``x``, bit-reversed (least significant bit first): over GF(2) its
    bits are the polynomial of the index's bits taken at 1 + t, and (1 + t)^(2^k) = 1 + t^(2^k) makes that
    five shifts."""
    x = x ^ ((x >> 16) & _M16)
    x = x ^ ((x >> 8) & _M8)
    x = x ^ ((x >> 4) & _M4)
    x = x ^ ((x >> 2) & _M2)
    x = x ^ ((x >> 1) & _M1)
    return x


def mix(x):
    """A 32-bit integer hash (Wellons' lowbias32) of a UInt32 array."""
    x = x ^ (x >> 16)
    x = x * 0x7FEB352D
    x = x ^ (x >> 15)
    x = x * 0x846CA68B
    x = x ^ (x >> 16)
    return x


def sampler_class(mi):
    """The sampler's class for Mitsuba's active variant (its struct fields are that variant's UInt32)."""
    return _sampler_class(mi, mi.variant())


@functools.cache
def _sampler_class(mi, variant: str):
    def unit(x):  # the top 24 bits, as a float in [0, 1)
        return mi.Float(x >> 8) * (1.0 / 16777216.0)

    class OwenSobol:
        """Sample ``index`` of each lane's pixel (``key``: a hash of the pixel and the frame's seed)."""

        DRJIT_STRUCT = {"key": mi.UInt32, "rev": mi.UInt32, "dim": mi.UInt32}

        def __init__(self, key=None, index=None):
            self.key = mi.UInt32(0) if key is None else mi.UInt32(key)
            self.rev = mi.UInt32(0) if index is None else reverse_bits(mi.UInt32(index))
            self.dim = mi.UInt32(0)

        def _draw(self):
            """(the shuffled index, and the seeds of its two coordinates) of the next dimension."""
            s = mix(self.key ^ (self.dim * GOLDEN))
            self.dim = self.dim + 1
            shuffled = reverse_bits(laine_karras(self.rev, s))  # the index's own nested uniform scramble
            return shuffled, mix(s ^ 0x68BC21EB), mix(s ^ 0x02E5BE93)

        def next_1d(self, active=True):
            shuffled, sx, _ = self._draw()
            return unit(reverse_bits(laine_karras(shuffled, sx)))

        def next_2d(self, active=True):
            shuffled, sx, sy = self._draw()
            return mi.Point2f(unit(reverse_bits(laine_karras(shuffled, sx))),
                              unit(reverse_bits(laine_karras(pascal(shuffled), sy))))

    return OwenSobol


def pixel_keys(pixels, seed):
    """Each lane's key: a hash of its pixel (UInt32 flat index) and the frame's ``seed`` (a UInt32 array)."""
    return mix(pixels * GOLDEN ^ mix(seed))
