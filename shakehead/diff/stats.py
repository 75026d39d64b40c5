"""Per-frame statistics of the regression diff: noise-aware tests on linear RGB.

Golden frames (``render --golden``) carry, per pixel, the mean of K renders
and the variance of one render at their spp. A test frame x rendered at
spp_t is compared with the golden mean mu by

    z = (x - mu) / sqrt(var * spp_g / spp_t + var / K)

(the test's own noise plus the golden mean's), as Mitsuba's render tests do:

- per pixel: a pixel fails when a channel's |z| exceeds the Sidak-corrected
  critical value (alpha = 0.01 over all pixel channels); the frame passes
  when at least 99.75% of its pixels pass;
- per block of 2x2, 4x4 and 8x8 pixels: residuals and variances summed, the
  same Sidak rule over all blocks of all sizes (finds small structured
  changes, such as a slight turn, that hide in per-pixel noise);
- whole image: the mean residual per channel (finds small global shifts,
  such as a 5% brighter light).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from statistics import NormalDist

import numpy as np

ALPHA = 0.01
PASS_FRACTION = 0.9975
BLOCKS = (2, 4, 8)


def sidak(alpha: float, tests: int) -> float:
    """Per-test significance keeping the family-wise error at ``alpha`` over ``tests`` tests."""
    return -math.expm1(math.log1p(-alpha) / max(tests, 1))


@lru_cache(maxsize=256)
def critical_z(alpha: float) -> float:
    """|z| beyond which a two-sided normal test rejects at ``alpha``.

    The lower tail's quantile, negated: ``inv_cdf(1 - alpha / 2)`` would round
    the tiny per-test alphas of a Sidak correction away.
    """
    return -NormalDist().inv_cdf(alpha / 2)


@dataclass(frozen=True)
class FrameStats:
    """The noise-aware tests of one frame (see the module docstring)."""

    pixel_fail_fraction: float
    pixel_fail_mask: np.ndarray  # (H, W) bool
    block_fails: int
    block_allowed: int
    max_block_z: float
    global_z: tuple[float, float, float]
    global_z_crit: float
    residual_sum: np.ndarray  # (3,) sum of x - mu per channel
    variance_sum: np.ndarray  # (3,) sum of the variance of x - mu per channel
    pixel_z: np.ndarray | None = None  # (H, W) float32, the worst channel's |z| per pixel (the report's map)
    blocks_tested: int = 0  # blocks of all sizes (each tested on 3 channels)
    allowed_fraction: float = 1 - PASS_FRACTION  # of the pixels, outside the noise

    @property
    def failures(self) -> list[str]:
        out = []
        if self.pixel_fail_fraction > self.allowed_fraction:
            out.append(f"{100 * self.pixel_fail_fraction:.2f}% of pixels outside the noise "
                       f"(at most {100 * self.allowed_fraction:.2f}% allowed)")
        if self.block_fails > self.block_allowed:
            out.append(f"{self.block_fails} pixel blocks outside the noise (max |z| {self.max_block_z:.1f})")
        gz = max(self.global_z, key=abs)
        if abs(gz) > self.global_z_crit:
            out.append(f"image mean shifted (z = {gz:+.1f}, limit {self.global_z_crit:.1f})")
        return out


def frame_stats(x: np.ndarray, mu: np.ndarray, var: np.ndarray, batches: int, spp_golden: int,
                spp_test: int, frames_tested: int = 1, mask: np.ndarray | None = None,
                allowed_fraction: float = 1 - PASS_FRACTION, mean_z: float | None = None) -> FrameStats:
    """Run the three tests on one frame; all arrays (H, W, 3) float, linear RGB.

    ``mask`` (H, W, 3) bool: the pixel channels that count for nothing (no residual, no variance, not
    among the tests); ``allowed_fraction`` and ``mean_z`` replace the default limits (a diff.toml rule).
    """
    x, mu, var = (np.asarray(a, dtype=np.float64) for a in (x, mu, var))
    keep = np.ones(x.shape, bool) if mask is None else ~np.asarray(mask, bool)
    tot = var * (spp_golden / spp_test) + var / batches
    tot = tot + 1e-12 + (1e-6 * np.abs(mu)) ** 2  # zero-variance pixels: only float rounding may differ
    tot = np.where(keep, tot, 0.0)
    r = np.where(keep, x - mu, 0.0)
    z = r / np.sqrt(np.where(keep, tot, 1.0))
    h, w, _ = x.shape
    z_px = critical_z(sidak(ALPHA, int(keep.sum())))
    fail = np.any(np.abs(z) > z_px, axis=2)
    counted = max(int(np.count_nonzero(np.any(keep, axis=2))), 1)

    zbs = []
    for b in BLOCKS:
        hb, wb = h // b, w // b
        if hb and wb:
            rs = r[: hb * b, : wb * b].reshape(hb, b, wb, b, 3).sum(axis=(1, 3))
            vs = tot[: hb * b, : wb * b].reshape(hb, b, wb, b, 3).sum(axis=(1, 3))
            zb = np.abs(rs / np.sqrt(np.where(vs > 0, vs, 1.0))).reshape(-1, 3)
            zbs.append(zb[np.any(vs.reshape(-1, 3) > 0, axis=1)])  # blocks wholly masked are no test
    if zbs and sum(len(z) for z in zbs):
        zb = np.concatenate(zbs)
        z_blk = critical_z(sidak(ALPHA, zb.size))
        block_fails = int(np.count_nonzero(np.any(zb > z_blk, axis=1)))
        max_block_z = float(zb.max())
        allowed = int(math.floor((1 - PASS_FRACTION) * len(zb)))
    else:
        zb, block_fails, max_block_z, allowed = np.zeros((0, 3)), 0, 0.0, 0
    rsum, vsum = r.sum(axis=(0, 1)), tot.sum(axis=(0, 1))
    gz = tuple(float(v) for v in rsum / np.sqrt(np.where(vsum > 0, vsum, 1.0)))
    return FrameStats(
        pixel_fail_fraction=float(np.count_nonzero(fail)) / counted, pixel_fail_mask=fail, block_fails=block_fails,
        block_allowed=allowed, max_block_z=max_block_z, global_z=gz,
        global_z_crit=mean_z if mean_z is not None else critical_z(sidak(ALPHA, 3 * frames_tested)),
        residual_sum=rsum, variance_sum=vsum, allowed_fraction=allowed_fraction,
        pixel_z=np.abs(z).max(axis=2).astype(np.float32), blocks_tested=len(zb))


def temporal_z(prev: FrameStats, cur: FrameStats) -> float:
    """z of the change of the mean residual from one frame to the next (flicker), worst channel."""
    d = (cur.residual_sum - prev.residual_sum) / np.sqrt(cur.variance_sum + prev.variance_sum)
    return float(d[np.argmax(np.abs(d))])
