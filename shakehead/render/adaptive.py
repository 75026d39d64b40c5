"""Adaptive sampling: samples where the noise is.

Mitsuba renders a whole film per call, every pixel at the same count. Here
a frame is rendered in passes over chosen pixels instead, with Mitsuba's own
parts (the sensor's rays, the scene's sampler, the scene's integrator) driven
from Python, and the samples summed per pixel deterministically:

1. every pixel gets ``render.min_spp`` samples (the scene's sampler,
   stratified within the pixel), and from them an estimate of its relative
   variance, sigma^2 = mean over R, G, B of var / (mean^2 + 0.01) (the
   weighting of the bench's relRMSE), averaged over its 5x5 neighbourhood
   (:func:`neighbourhood`: deciding on a pixel's own few samples biases it).
   On a shadow catcher the picture is the background times the shadow
   S / U, a ratio of the same samples' means: its variance is the ratio's
   (:func:`shadow_variance`, the delta method), in the picture's units, so
   that a lit ground, where S = U sample by sample, takes no more samples;
2. each pixel's share of samples is n_i = sigma_i * mean(sigma) /
   ``noise_threshold``^2 (at most ``render.max_spp``): the allocation that
   minimises the frame's mean squared relative error for its number of
   samples (n proportional to sigma, not sigma^2), with which the frame's
   predicted relRMSE is the threshold;
3. the pixels short of their share get more, in a few passes of growing
   counts (:data:`PASS_SIZES`, each pass stratified on its own); a pixel
   stops when it has its share. Before each pass the estimate is made again
   from all of a pixel's samples.

The picture of a pixel is the mean of all its samples, as the film's box
filter makes it; alpha and every AOV are averaged the same way. Under the
``lights`` integrator a pixel's passes take the next points of one
progressive sequence (:mod:`.sobol`: Owen-scrambled Sobol', keyed by the
pixel and the frame's seed), so that all its samples together are one
stratified set, whatever ``render.sampler`` (the fixed-spp renders') is;
elsewhere (Mitsuba's ``path``, or ``lights`` inside Mitsuba's ``aov``
integrator, which takes only Mitsuba's samplers) each pass is a stratified
set of the scene's sampler, seeded from the frame's seed. The pixel sets
and counts come from numpy and the sums are taken in fixed order: the same
seed gives the same frame, bit for bit. The variance estimate ignores the
stratification's gain, so the measured error is at or under the threshold.
"""

from __future__ import annotations

import numpy as np

from ..motion.track import frame_seeds
from . import frozen, sobol
from .channels import ChannelLayout
from .samples import taken_spp

#: the passes after the first: their samples per pixel as multiples of the first's (measured on the bench's
#: point-light scene: fewer, larger passes beat doubling, whose per-pass cost outweighs its finer shares)
PASS_SIZES = (8, 16, 32)
#: the same for the progressive sequence (:mod:`.sobol`): they bring a pixel to 8, 32 and 64 times the first
#: pass's samples (4: to 32, 128, 256), where the sequence's prefix is a whole (0, m, 2)-net; at other counts
#: its prefix has more error than a multijitter set of that count (the milk truck under the rig, 36 samples:
#: 1.25x the variance, 64 samples: 1.03x). Measured against PASS_SIZES' schedule for the sequence and for
#: multijitter's passes: see docs/pages/quality.md
PROGRESSIVE_PASS_SIZES = (7, 24, 32)
#: the radius of the neighbourhood whose mean relative variance decides a pixel's share (see neighbourhood)
NEIGHBOURHOOD = 2
#: the relative variance's floor under mean^2 (the bench's relRMSE uses 0.01: dark pixels' error counts as absolute)
FLOOR = 1e-2


def progressive(settings) -> bool:
    """Whether adaptive passes under ``settings`` (a scene's RenderSettings) take their samples from the
    progressive sequence: under the ``lights`` integrator itself, not inside Mitsuba's ``aov`` integrator
    (AOV passes), which takes only Mitsuba's samplers."""
    from .channels import aov_spec
    from .integrator import NAME

    return settings.integrator == NAME and not aov_spec(settings.passes)


def relative_variance(total: np.ndarray, squares: np.ndarray, n: np.ndarray, channels=(0, 1, 2)) -> np.ndarray:
    """(P,) per-sample relative variance of each pixel, from the sums of its ``n`` samples (``total``
    (C, P)) and of the squares of ``channels`` of them (``squares`` (len(channels), P)): the mean over
    those channels of var / (mean^2 + 0.01). float32, channel by channel (contiguous rows: several times
    faster)."""
    nf = n.astype(np.float32)
    unbiased = nf / np.maximum(nf - 1.0, 1.0)
    out = np.zeros(len(nf), np.float32)
    for row, c in enumerate(channels):
        mean = total[c].astype(np.float32) / nf
        m2 = mean * mean
        var = np.maximum(squares[row].astype(np.float32) / nf - m2, 0.0) * unbiased
        out += var / (m2 + FLOOR)
    return out / len(channels)


def shadow_variance(total: np.ndarray, squares: np.ndarray, n: np.ndarray, at, level) -> np.ndarray:
    """(P,) per-sample relative variance of the shadow catcher's part of each pixel's picture.

    ``at``: :attr:`ChannelLayout.shadow_light`; ``squares`` (3, P): the sums of S^2, U^2 and S U of the
    samples' light (the mean of R, G, B); ``level``: the background's brightness behind each pixel (P,) or
    one for all (1 where the shadow lives in alpha). The picture there is ``level`` cov S/U, whose estimate
    is the ratio of the sums; its per-sample variance, by the delta method, is
    (E[S^2] - 2 R E[SU] + R^2 E[U^2]) / E[U]^2 with R = E[S] / E[U], zero where S = U in every sample."""
    nf = n.astype(np.float64)
    s_idx, u_idx = at
    m_s = sum(total[c] for c in s_idx) / (3.0 * nf)
    m_u = sum(total[c] for c in u_idx) / (3.0 * nf)
    lit = m_u > 0
    ratio = np.where(lit, m_s / np.where(lit, m_u, 1.0), 1.0)
    e_ss, e_uu, e_su = squares[0] / nf, squares[1] / nf, squares[2] / nf
    var = np.maximum(e_ss - 2.0 * ratio * e_su + ratio * ratio * e_uu, 0.0) / np.where(lit, m_u * m_u, 1.0)
    var = np.where(lit, var, 0.0) * (nf / np.maximum(nf - 1.0, 1.0))
    cov = total[s_idx[0] - 1] / nf  # the fraction of the pixel's samples on the catcher
    scale = np.asarray(level, np.float64) * cov
    picture = scale * ratio
    return (scale * scale * var / (picture * picture + FLOOR)).astype(np.float32)


def neighbourhood(a: np.ndarray, radius: int = NEIGHBOURHOOD) -> np.ndarray:
    """(H, W): the mean of each value's (2r+1)^2 neighbourhood (edges repeated).

    The pixel's own samples weigh 1/25 in the estimate that decides whether it gets more: a pixel whose own
    few samples happened to agree (and so, for the skewed distributions of light transport, whose mean is
    likely low) is not stopped for it. Deciding on the pixel's own estimate biases the frame (measured on the
    bench's point-light scene: the mean of 6 frames' error, blurred over 9x9 pixels, 0.0022 against 0.0004
    for fixed spp, and FLIP at 67 pixels per degree 30% worse at the same relRMSE); over 5x5 the bias is
    fixed spp's, at 3x3 twice that."""
    h, w = a.shape
    p = np.pad(a, radius, mode="edge")
    span = range(-radius, radius + 1)
    return sum(p[radius + dy:radius + dy + h, radius + dx:radius + dx + w] for dy in span for dx in span) \
        / float(len(span) ** 2)


def shares(sigma2: np.ndarray, threshold: float, max_spp: int) -> np.ndarray:
    """(P,) samples each pixel should have: sigma_i * mean(sigma) / threshold^2, from 1 to ``max_spp``."""
    sigma = np.sqrt(sigma2)
    want = np.ceil(sigma * (float(sigma.mean()) / (threshold * threshold)))
    return np.clip(want, 1, max_spp).astype(np.int64)


class AdaptiveSampler:
    """Renders a loaded Mitsuba scene's frames adaptively (see the module doc); JIT variants only.

    Parameters
    ----------
    mi : module
        Mitsuba, its variant active.
    mi_scene : mitsuba.Scene
        The scene, its object already where the frame wants it.
    settings : RenderSettings
        ``min_spp``, ``max_spp``, ``noise_threshold`` and ``sampler`` are used.
    layout : ChannelLayout
        The job's (:mod:`.channels`): the stack is colour, [alpha], the catcher's channels and the AOVs',
        as the film gives them, and its noisy channels are those whose noise is estimated.
    freeze : bool
        Record each pass size's samples once and replay them (Dr.Jit's frozen functions, as
        :mod:`.frozen` does for a whole frame): a pass is then not traced again. The sums are the same, bit
        for bit; a scene that Dr.Jit cannot record is traced.
    """

    def __init__(self, mi, mi_scene, settings, layout: ChannelLayout, freeze: bool = False):
        import drjit as dr

        self.mi, self.dr, self.scene = mi, dr, mi_scene
        self.sensor = mi_scene.sensors()[0]
        self.sampler = self.sensor.sampler().clone()
        self.integrator = mi_scene.integrator()
        self.alpha = layout.alpha
        self.width, self.height = (int(x) for x in self.sensor.film().crop_size())
        self.settings = settings
        #: the passes' samples: one progressive sequence per pixel (see the module doc), where the scene's
        #: integrator is ``lights`` itself (Python: it takes any object with next_1d and next_2d)
        self.progressive = progressive(settings)
        #: the first pass's samples a pixel (any count is a prefix of the sequence; Mitsuba's samplers round it)
        self.first = settings.min_spp if self.progressive else taken_spp(settings.sampler, settings.min_spp)
        aovs = list(self.integrator.aov_names())
        # Mitsuba's aov integrator lists its inner integrator's R, G, B, A among its AOVs; its film does not
        self.keep = [i for i, name in enumerate(aovs) if name not in ("beauty.R", "beauty.G", "beauty.B", "beauty.A")]
        self.noisy = [0, 1, 2]  # R, G, B: the object's picture
        self.shadow = layout.shadow_light  # the catcher's S and U: the shadow's ratio (shadow_variance)
        #: per pass size, the pass's samples recorded once and replayed (dr.freeze); None: traced every pass
        self._frozen: dict[int, object] | None = {} if freeze else None
        # each pass size is a kernel of its own (the sampler's count is a constant in it): compile them all now,
        # on one pixel, so that no frame but the first compiles
        for k in self.sizes():
            self._pass(np.zeros(1, np.int64), k, 0, np.zeros(1, np.int64))

    def sizes(self) -> list[int]:
        """The samples per pixel of each pass: the first (every pixel), then :data:`PASS_SIZES`
        (:data:`PROGRESSIVE_PASS_SIZES` for the progressive sequence)."""
        if self.progressive:
            return [self.first] + [self.first * m for m in PROGRESSIVE_PASS_SIZES]
        return [self.first] + [taken_spp(self.settings.sampler, self.first * m) for m in PASS_SIZES]

    def _samples(self, scene, idx, index, seed, k: int) -> tuple[list, list]:
        """(the channels (R, G, B, [A], AOVs) of a pass's samples, a lane each (``idx``: its pixel's flat index,
        ``k`` consecutive lanes a pixel; ``index``: the sample's number in its pixel, for the progressive
        sequence); the :attr:`noisy` channels squared and, on a catcher, the products of its light that
        :func:`shadow_variance` takes)."""
        mi, dr = self.mi, self.dr
        w, h = self.width, self.height
        if self.progressive:
            s = sobol.sampler_class(mi)(sobol.pixel_keys(idx, seed), index)
        else:
            s = self.sampler
            s.seed(seed, dr.width(idx))
        y = idx // w
        x = idx - y * w
        pos = (mi.Vector2f(mi.Float(x), mi.Float(y)) + s.next_2d()) * mi.ScalarVector2f(1.0 / w, 1.0 / h)
        ray, weight = self.sensor.sample_ray_differential(self.sensor.shutter_open(), 0.0, pos, mi.Point2f(0.5))
        ray.scale_differential(dr.opaque(mi.Float, 1.0 / np.sqrt(k)))
        L, valid, aovs = self.integrator.sample(scene, s, ray, None, True)
        L = weight * L
        channels = [L[0], L[1], L[2]] + ([dr.select(valid, 1.0, 0.0)] if self.alpha else [])
        channels += [aovs[i] for i in self.keep]
        squares = [channels[c] * channels[c] for c in self.noisy]
        if self.shadow is not None:  # each sample's shadowed and unshadowed light (the mean of R, G, B)
            s_light, u_light = (sum(channels[c] for c in at) / 3.0 for at in self.shadow)
            squares += [s_light * s_light, u_light * u_light, s_light * u_light]
        return channels, squares

    def _pass(self, pixels: np.ndarray, k: int, seed: int, taken: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``k`` samples in each of ``pixels`` (flat indices), which have ``taken`` samples each before it:
        (C, P) float64 sums of every channel (R, G, B, [A], AOVs) and (len(noisy), P) sums of the
        :attr:`noisy` channels squared, over each pixel's samples."""
        mi, dr = self.mi, self.dr
        s = self.sampler
        if not self.progressive:
            s.set_sample_count(k)
            s.set_samples_per_wavefront(k)  # consecutive lanes are one pixel's k stratified samples
        kk = dr.opaque(mi.UInt32, k)
        lane = dr.arange(mi.UInt32, len(pixels) * k)
        pixel = lane // kk
        idx = dr.gather(mi.UInt32, mi.UInt32(pixels.astype(np.uint32)), pixel)
        index = dr.gather(mi.UInt32, mi.UInt32(taken.astype(np.uint32)), pixel) + (lane - pixel * kk)
        samples = None
        if self._frozen is not None:
            if k not in self._frozen:
                self._frozen[k] = frozen.freeze(
                    mi, lambda scene, idx, index, sd: self._samples(scene, idx, index, sd, k))
            if not self.progressive:
                s.schedule_state()  # the sampler's state evaluated, and the lanes: a recording cannot start
            dr.eval(idx, index)  # their kernels (Dr.Jit aborts the process on it)
            try:
                with frozen.collector_paused():  # a Mitsuba object freed in a recording aborts the process
                    samples = self._frozen[k](self.scene, idx, index, dr.opaque(mi.UInt32, int(seed)))
            except RuntimeError:  # a scene Dr.Jit cannot record (seen: another scene's lights alive): traced
                self._frozen = None  # from now on, as before
        if samples is None:
            samples = self._samples(self.scene, idx, index, dr.opaque(mi.UInt32, int(seed)), k)
        channels, squares = samples
        dr.eval(*channels, *squares)  # one kernel for all of them, then each pixel's k samples summed in order
        sums = [[dr.block_sum(c, k, mode="evaluated") for c in part] for part in (channels, squares)]
        dr.eval(*sums[0], *sums[1])
        return tuple(np.stack([np.asarray(c) for c in part]).astype(np.float64) for part in sums)

    def variance(self, total: np.ndarray, squares: np.ndarray, n: np.ndarray, level) -> np.ndarray:
        """(P,) each pixel's per-sample relative variance: its colour's, plus its shadow's on a catcher."""
        k = len(self.noisy)
        out = relative_variance(total, squares[:k], n, self.noisy)
        if self.shadow is not None:
            out = out + shadow_variance(total, squares[k:], n, self.shadow, level)
        return out

    def render(self, seed: int, level=1.0) -> tuple[np.ndarray, np.ndarray]:
        """One frame: (H, W, C) float32 channel stack as Mitsuba's film gives it (R, G, B, [A], AOVs),
        and (H, W) uint32 samples each pixel took. ``level``: the background's brightness behind the
        shadow catcher, (H, W) or one value (see :func:`shadow_variance`)."""
        level = np.broadcast_to(np.asarray(level, np.float64), (self.height, self.width)).ravel()
        st = self.settings
        w, h = self.width, self.height
        seeds = frame_seeds(int(seed), np.arange(len(self.sizes())))
        if self.progressive:  # one sequence a pixel: every pass continues it
            seeds[:] = seeds[0]
        n = np.zeros(w * h, np.int64)
        total, squares = self._pass(np.arange(w * h, dtype=np.int64), self.first, int(seeds[0]), n)
        n += self.first
        for p, k in enumerate(self.sizes()[1:], start=1):
            sigma2 = neighbourhood(self.variance(total, squares, n, level).reshape(h, w)).ravel()
            short = np.flatnonzero((shares(sigma2, st.noise_threshold, st.max_spp) > n) & (n + k <= st.max_spp))
            if len(short) == 0:
                break
            t, q = self._pass(short, k, int(seeds[p]), n[short])
            total[:, short] += t
            squares[:, short] += q
            n[short] += k
        stack = (total / n).astype(np.float32)
        return np.ascontiguousarray(np.moveaxis(stack, 0, -1)).reshape(h, w, -1), n.astype(np.uint32).reshape(h, w)
