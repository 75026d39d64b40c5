"""A job's frames from its renderer, in small steps that share the renderer's channel layout.

For each frame: the beauty (one render; with a shutter the mean over its
sub-frame poses; for a golden frame the mean and variance of several
renders), the stack cut by :class:`~.channels.ChannelLayout`, the background
and the shadow catcher laid in (:mod:`.composite`), the denoiser (the render
kept beside the picture), then the passes: the AOVs from the stack, the exact
geometry passes (:mod:`.passes`) and the spp map, in the scene's pass order.
The job value says what to render (its track, its sub-frame poses); the
renderer only renders poses.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Iterator
from dataclasses import replace

import numpy as np

from ..motion.track import frame_seeds
from . import kernel_cache, passes as exact, shutter as blur
from .channels import PASS_CHANNELS
from .denoise import Denoiser, region  # imports pyoidn only when a Denoiser is made
from .frame import FrameResult, spp_stats
from .renderer import Renderer


class FramePipeline:
    """Frames of ``renderer``'s job (:class:`~.renderer.Renderer`): :meth:`frames` for the job's frames,
    :meth:`picture` for any pose as the frames show it."""

    def __init__(self, renderer: Renderer):
        self.renderer = r = renderer
        self.job = job = renderer.job
        self.scene = scene = job.scene
        want = set(scene.render.passes)
        self.geometry = exact.GeometryPasses(r.mi, r.mi_scene, r.camera) if {"depth", "mask", "flow"} & want \
            else None
        self._denoiser = None
        if scene.render.denoise != "none":
            self._denoiser = Denoiser(r.mi, scene.render.denoise_quality)
        self.background = scene.backdrop()

    # -- the steps ----------------------------------------------------------------------------------------

    def beauty(self, i: int, seed: int) -> tuple[np.ndarray, int]:
        """Frame ``i``'s stack and the samples per pixel taken: one render, or with a shutter the mean over
        its sub-frame poses (each pose's samples as its sampler took them, summed)."""
        r, poses = self.renderer, self.job.poses
        if poses is None or poses.n == 1:  # no shutter, or one that nothing moves across
            stack = r.render(self.job.track.matrix[i], seed)
            return stack, r.spp if r.adaptive is None else int(round(float(r.spp_map.mean())))
        n = poses.n
        total, taken = 0.0, 0
        for m, s, k in zip(poses.matrices(i), frame_seeds(seed, np.arange(n)),
                           blur.pose_spp(n, r.spp, self.scene.render.sampler), strict=True):
            total = total + r.render(m, int(s), spp=k).astype(np.float64)
            taken += r.taken()
        r.set_pose(self.job.track.matrix[i])
        return (total / n).astype(np.float32), taken

    def golden(self, matrix: np.ndarray, seed: int, batches: int) -> tuple[np.ndarray, np.ndarray]:
        """A reference frame: the mean stack of ``batches`` renders with independent seeds, and the
        per-pixel variance of one such render's colour (unbiased, over the batches), (H, W, 3) float32."""
        total = total_sq = None
        for s in frame_seeds(seed, np.arange(batches)):
            img = self.renderer.render(matrix, int(s)).astype(np.float64)
            total = img if total is None else total + img
            total_sq = img * img if total_sq is None else total_sq + img * img
        mean = total / batches
        var = np.maximum(total_sq - batches * mean * mean, 0.0) / (batches - 1)
        return mean.astype(np.float32), var[..., :3].astype(np.float32)

    def composite(self, stack: np.ndarray, matrix: np.ndarray, seed: int | None = None
                  ) -> tuple[np.ndarray, np.ndarray | None, dict[str, np.ndarray], np.ndarray | None]:
        """(rgb, alpha or None, the AOV passes' channels, the raw rgb or None) of a stack, the look's
        background laid in. With a denoiser (``render.denoise``) and the frame's ``seed``, the render is
        denoised before the background is laid in (the background is exact: the denoiser would only smear
        the catcher's shadow over it), and the raw rgb is the picture without the denoiser."""
        r = self.renderer
        parts = r.layout.split(stack)
        raw = None
        if self._denoiser is not None and seed is not None:
            if parts.alpha is None:  # no coverage to go by: the whole frame
                rgb = self._denoiser(r.mi_scene, parts.rgb, int(seed), parts.indirect, parts.guides)  # None: "oidn"
            else:  # what no camera ray met of the object stays as rendered (empty: the denoiser leaves a trace
                # there, and the shadow catcher is not shaded, its shadow laid in after): OIDN sees the object's box
                seen = parts.alpha if parts.catcher is None else parts.alpha - parts.catcher[..., 0]
                box = region(seen)
                rgb = parts.rgb if box is None else \
                    self._denoiser(r.mi_scene, parts.rgb, int(seed), parts.indirect, parts.guides, box)
                rgb = np.where(seen[..., None] > 0.0, rgb, parts.rgb).astype(np.float32)
            raw, parts = parts, replace(parts, rgb=rgb)
        rgb, alpha = parts.rgb, parts.alpha
        if r.compositor is not None:
            rgb, alpha = r.compositor.compose(parts, matrix)
            if raw is not None:
                raw = r.compositor.compose(raw, matrix)[0]
        elif raw is not None:
            raw = raw.rgb
        return rgb, alpha, dict(parts.aovs), raw

    def geometry_passes(self, i: int) -> dict[str, np.ndarray]:
        """depth, mask and flow of frame ``i`` (exact, at the frame's own pose)."""
        r, track = self.renderer, self.job.track
        want, g, cam, out = self.scene.render.passes, self.geometry, r.camera, {}
        r.set_pose(track.matrix[i])
        hit, points, mask = g.surface()
        if "depth" in want:
            out["Z"] = exact.depth(cam, hit, points)
        if "mask" in want:
            out["mask"] = mask
        if "flow" in want:
            n, loop = len(track), track.animation.loop or track.animation.turntable
            for name, j in (("flow", i + 1), ("back", i - 1)):
                if not loop and not 0 <= j < n:
                    flow = np.full(hit.shape + (2,), np.nan, dtype=np.float32)
                else:
                    m_to = track.matrix[j % n]
                    flow, idx, q = exact.carry(cam, hit, points, track.matrix[i], m_to)
                    r.set_pose(m_to)
                    flow = exact.finish_flow(flow, idx, g.visible(q), hit.shape)
                out[f"{name}.u"], out[f"{name}.v"] = flow[..., 0], flow[..., 1]
            r.set_pose(track.matrix[i])
        return out

    # -- whole frames -------------------------------------------------------------------------------------

    def picture(self, matrix: np.ndarray, seed: int) -> np.ndarray:
        """The object under ``matrix`` as the frames show it: (H, W, 3) float32 linear RGB with the look's
        background laid in (premultiplied where the background is transparent), denoised as the frames are,
        no passes."""
        matrix = np.asarray(matrix, np.float64)
        return self.composite(self.renderer.render(matrix, seed), matrix, seed)[0]

    def frames(self, frames: Iterable[int]) -> Iterator[FrameResult]:
        """Render exactly the given frame indices of the job's track, in the order given; each a golden
        (reference) frame when the job's ``golden_batches`` > 1."""
        for i in frames:
            self.renderer.use()
            with kernel_cache.watch() as compiled:
                result = self._frame(int(i))
            yield replace(result, kernels_compiled=compiled.count)

    def _frame(self, i: int) -> FrameResult:
        t0 = time.perf_counter()
        r, job = self.renderer, self.job
        track, golden, shutter = job.track, job.golden_batches, self.scene.render.shutter
        seed = int(track.seed[i])
        var = None
        if golden > 1:
            stack, var = self.golden(track.matrix[i], seed, golden)
            spp = r.spp if r.spp_map is None else int(round(float(r.spp_map.mean())))  # the last batch's
        else:
            stack, spp = self.beauty(i, seed)
        rgb, alpha, passes, raw = self.composite(stack, track.matrix[i], seed)  # raw: the render, not denoised
        if self.geometry is not None:
            passes.update(self.geometry_passes(i))
        adaptive = r.adaptive is not None and golden <= 1 and (job.poses is None or job.poses.n == 1)
        if "spp" in self.scene.render.passes:
            passes["spp"] = (r.spp_map.astype(np.float32) if adaptive
                             else np.full(rgb.shape[:2], spp, np.float32))
        passes = {c: passes[c] for name in self.scene.render.passes for c in PASS_CHANNELS[name]}
        return FrameResult(i, rgb, time.perf_counter() - t0, spp, 0, var, alpha, passes,
                           blur.interval(i, track.animation.fps, shutter) if shutter > 0 else None,
                           self.background, raw, spp_stats(r.spp_map) if adaptive else None)


def render_frames(job, frames: Iterable[int], instance_update: str | None = None,
                  threads: int | None = None) -> Iterator[FrameResult]:
    """The given frames of ``job`` (a :class:`shakehead.job.plan.Plan`) from a renderer built for it."""
    yield from FramePipeline(Renderer(job, instance_update, threads)).frames(frames)
