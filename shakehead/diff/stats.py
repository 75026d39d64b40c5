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

The variance is itself estimated, from the K golden batches (K - 1 degrees
of freedom): z is then Student's t, not normal, and with few batches its
tails are far heavier (at K = 2 it is Cauchy's). The critical values are
the t distribution's (:func:`critical_t`): K - 1 degrees of freedom per
pixel, b^2 (K - 1) for a b x b block (its variances pooled), the normal's
for the whole image. A golden of 2 batches is as likely to pass a correct
re-render as one of 16; it only finds fewer small changes.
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


def _beta_cf(a: float, b: float, x: float) -> float:
    """The continued fraction of the incomplete beta function (modified Lentz), for x < (a + 1) / (a + b + 2)."""
    tiny, c, d = 1e-300, 1.0, 1.0 - (a + b) * x / (a + 1.0)
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 500):
        for num in (m * (b - m) * x / ((a + 2 * m - 1) * (a + 2 * m)),
                    -(a + m) * (a + b + m) * x / ((a + 2 * m) * (a + 2 * m + 1))):
            d = 1.0 + num * d
            d = 1.0 / (d if abs(d) > tiny else tiny)
            c = 1.0 + num / c
            c = c if abs(c) > tiny else tiny
            h *= d * c
        if abs(d * c - 1.0) < 1e-15:
            break
    return h


def beta_inc(a: float, b: float, x: float) -> float:
    """The regularized incomplete beta function I_x(a, b), 0 <= x <= 1."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    log_front = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x)
    if x < (a + 1.0) / (a + b + 2.0):
        return math.exp(log_front) * _beta_cf(a, b, x) / a
    return 1.0 - math.exp(log_front) * _beta_cf(b, a, 1.0 - x) / b


def t_tail(t: float, dof: float) -> float:
    """Two-sided tail P(|T| > t) of Student's t with ``dof`` degrees of freedom."""
    return beta_inc(dof / 2.0, 0.5, dof / (dof + t * t))


@lru_cache(maxsize=1024)
def critical_t(alpha: float, dof: float | None) -> float:
    """|t| beyond which a two-sided test on Student's t with ``dof`` degrees of freedom rejects at ``alpha``
    (the normal's :func:`critical_z` for None or many degrees of freedom). Bisection on the tail, in log t:
    exact to 1e-10 relative, for the tiny alphas of a Sidak correction too."""
    if dof is None or dof > 1e5:
        return critical_z(alpha)
    lo, hi = critical_z(alpha), critical_z(alpha)  # t's quantile is never below the normal's
    while t_tail(hi, dof) > alpha:
        hi *= 2.0
    for _ in range(200):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if t_tail(mid, dof) > alpha else (lo, mid)
        if hi / lo - 1.0 < 1e-12:
            break
    return hi


def neighbourhood_mean(a: np.ndarray) -> np.ndarray:
    """The mean of each pixel's 3x3 neighbourhood (edges repeated), per channel: (H, W, C) -> (H, W, C).

    A golden pixel's variance comes from K batches; at a silhouette the K may all have missed (or all hit)
    the object by chance, a variance of 0 that the pixel does not have. Its neighbours, straddling the same
    edge, carry the variance it has: the test takes the larger of the two, never less than the pixel's own.
    """
    p = np.pad(a, ((1, 1), (1, 1), (0, 0)), mode="edge")
    h, w = a.shape[:2]
    return sum(p[1 + dy:1 + dy + h, 1 + dx:1 + dx + w] for dy in (-1, 0, 1) for dx in (-1, 0, 1)) / 9.0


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
    pixel_z_crit: float = 0.0  # the per-pixel limit on |z| (Student's t of the golden's batches)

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
    var = np.maximum(var, neighbourhood_mean(var))  # a pixel whose few batches agreed by chance (a silhouette)
    keep = np.ones(x.shape, bool) if mask is None else ~np.asarray(mask, bool)
    tot = var * (spp_golden / spp_test) + var / batches
    tot = tot + 1e-12 + (1e-6 * np.abs(mu)) ** 2  # zero-variance pixels: only float rounding may differ
    tot = np.where(keep, tot, 0.0)
    r = np.where(keep, x - mu, 0.0)
    z = r / np.sqrt(np.where(keep, tot, 1.0))
    h, w, _ = x.shape
    dof = max(batches - 1, 1)  # the golden variance's degrees of freedom (K batches)
    z_px = critical_t(sidak(ALPHA, int(keep.sum())), dof)
    fail = np.any(np.abs(z) > z_px, axis=2)
    counted = max(int(np.count_nonzero(np.any(keep, axis=2))), 1)

    zbs, sizes = [], []
    for b in BLOCKS:
        hb, wb = h // b, w // b
        if hb and wb:
            rs = r[: hb * b, : wb * b].reshape(hb, b, wb, b, 3).sum(axis=(1, 3))
            vs = tot[: hb * b, : wb * b].reshape(hb, b, wb, b, 3).sum(axis=(1, 3))
            zb = np.abs(rs / np.sqrt(np.where(vs > 0, vs, 1.0))).reshape(-1, 3)
            zb = zb[np.any(vs.reshape(-1, 3) > 0, axis=1)]  # blocks wholly masked are no test
            zbs.append(zb)
            sizes.append(b)
    if zbs and sum(len(z) for z in zbs):
        n_tests = sum(z.size for z in zbs)
        # each block size against its own t: its variance pooled over b^2 pixels
        crit = [critical_t(sidak(ALPHA, n_tests), dof * b * b) for b in sizes]
        scaled = [z * (critical_z(sidak(ALPHA, n_tests)) / c) for z, c in zip(zbs, crit, strict=True)]
        zb = np.concatenate(scaled)  # in the normal's units, so that one limit and one max serve all sizes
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
        pixel_z=np.abs(z).max(axis=2).astype(np.float32), blocks_tested=len(zb), pixel_z_crit=z_px)


def temporal_z(prev: FrameStats, cur: FrameStats) -> float:
    """z of the change of the mean residual from one frame to the next (flicker), worst channel."""
    d = (cur.residual_sum - prev.residual_sum) / np.sqrt(cur.variance_sum + prev.variance_sum)
    return float(d[np.argmax(np.abs(d))])
