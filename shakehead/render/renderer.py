"""The renderer: a Mitsuba scene built once, rendering any frames of a Track.

With :mod:`.mitsuba_scene` and :mod:`.export` the only place that touches
Mitsuba. The scene is built once; a frame changes only the instance's
transform (``mi.traverse`` + ``update()``) and the JIT
compiles the render kernel once per run (the transform and the seed reach the
kernel as opaque values, not literals). On the llvm variants a move normally
takes the fast path of :mod:`.fastpath` (only Embree's top-level scene is
recommitted), after a start-up self-check; :attr:`Renderer.instance_update`
says which path runs and why. A box reconstruction filter keeps
every sample inside its own pixel, which makes the film's accumulation order
fixed, and the scene is loaded in dict order, which fixes the emitters' order: the
same seed gives bit-identical frames on one machine and variant.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterable, Iterator

import numpy as np

from ..errors import RenderError
from ..mesh.load import NormalizedMesh
from ..motion.track import Track, build_track, frame_seeds
from ..scene.camera import pinhole
from ..scene.model import Scene
from . import composite, fastpath, frozen, integrator, passes as geometry, shutter as blur, variant as variant_mod
from .channels import PASS_CHANNELS, ChannelLayout
from .frame import FrameResult, spp_stats
from .mitsuba_scene import check_scene, lowest_point, object_shapes, scene_dict

__all__ = ["PASS_CHANNELS", "FrameResult", "Renderer"]

class Renderer:
    """A Mitsuba scene built once for a mesh; renders any pose of it.

    Parameters
    ----------
    scene : Scene
    mesh : NormalizedMesh
    choice : variant.Choice
        From :func:`shakehead.variant.choose`; activated here.
    instance_update : str, optional
        ``auto`` (default: env ``SHAKEHEAD_INSTANCE_UPDATE``, else auto), ``fast`` or ``standard``.
    """

    #: the self-check's scene: the job's, tiny, with at most this many of the mesh's faces
    CHECK_SIZE, CHECK_SPP, CHECK_FACES = 16, 4, 20480

    def __init__(self, scene: Scene, mesh: NormalizedMesh, choice: variant_mod.Choice,
                 instance_update: str | None = None):
        self.mi = mi = variant_mod.activate(choice, scene.render.threads)
        self.variant = choice.variant
        if scene.render.integrator == integrator.NAME:
            integrator.register(mi)
        # Mitsuba's parallel, optimizing loader can order the shapes and emitters differently
        # from run to run, which changes which light a random number picks: load in dict order
        group, emitting = object_shapes(mi, mesh, scene)
        self._track = build_track(scene.name, scene.animation, scene.render.seed)
        self.ground_height = lowest_point(mesh, self._track) if scene.ground.mode != "none" else -1.0
        self.mi_scene = mi.load_dict(scene_dict(mi, scene, group, emitting, self.ground_height), parallel=False,
                                     optimize=False)
        self._instanced = bool(group)
        # emissive parts live outside the instance (Mitsuba instances no emitters): moved by hand each frame
        self._emitting = [(name, mesh.parts[int(name.rsplit("_", 1)[1])]) for name in emitting]
        #: samples per pixel actually taken (some samplers round the scene's spp up)
        self.spp = int(self.mi_scene.sensors()[0].sampler().sample_count())
        self._params = mi.traverse(self.mi_scene)  # the standard update; nothing else changes per frame
        freeze = frozen.enabled(self.variant, len(self._track)) and not scene.render.adaptive
        if scene.render.integrator == integrator.NAME and not self.variant.startswith("scalar"):
            integrator.warm_up(mi, self.mi_scene)
        elif freeze:
            mi.render(self.mi_scene, spp=1, seed=0)  # the scene's first render, before the recording
        import drjit as dr

        self._dr = dr
        if self._emitting:  # emissive parts move by their vertices: a full rebuild every frame anyway
            self._fast, self.instance_update = None, fastpath.Decision(
                "standard", "emissive parts of the asset move by their vertices (a full rebuild each frame)")
        elif not self._instanced:
            self._fast, self.instance_update = None, fastpath.Decision("standard", "no instance to move")
        else:
            try:
                tiny = (self.ground_height, self.CHECK_SIZE, self.CHECK_SPP, self.CHECK_FACES)
                self._fast, self.instance_update = fastpath.choose(
                    mi, self.mi_scene, lambda: check_scene(mi, scene, mesh, *tiny), instance_update)
            except ValueError as err:
                raise RenderError(str(err)) from None
        self._unverified = self._fast is not None
        r = scene.render
        self.scene = scene
        self.camera = pinhole(scene)
        self.layout = ChannelLayout.of(scene)
        self._geometry = (geometry.GeometryPasses(mi, self.mi_scene, self.camera)
                          if {"depth", "mask", "flow"} & set(r.passes) else None)
        self.background = scene.backdrop()
        self._look = composite.Compositor(mi, self.mi_scene, scene, self.camera, self._track.matrix[0]) \
            if scene.composited else None
        self._blur: tuple[str, int, object] | None = None  # (track hash, poses per frame, pose sampler)
        self._adaptive = self.spp_map = None  # spp_map: the last adaptive render's (H, W) samples per pixel
        if r.adaptive and not self.variant.startswith("scalar"):  # scalar: no lanes to pick pixels with
            from .adaptive import AdaptiveSampler

            self._adaptive = AdaptiveSampler(mi, self.mi_scene, r, self.layout)
        self._frozen = frozen.render_call(mi, self.mi_scene, self.spp) if freeze else None
        self._denoiser = None
        if scene.render.denoise == "oidn":
            from .denoise import Denoiser

            self._denoiser = Denoiser(mi, scene.render.denoise_quality)

    def _use(self) -> None:
        """Make this renderer's variant the active one: Mitsuba holds one per process, and a Renderer of
        another variant built since (a library user's) switched it; this one's scene still works then."""
        if self.mi.variant() != self.variant:
            self.mi.set_variant(self.variant)

    @contextlib.contextmanager
    def _kernel_history(self):
        """Dr.Jit's kernel history on while one frame renders (to count its compiles), as found after."""
        dr, flag = self._dr, self._dr.JitFlag.KernelHistory
        was = dr.flag(flag)
        dr.set_flag(flag, True)
        dr.kernel_history()  # drop what was launched before this frame
        try:
            yield
        finally:
            dr.set_flag(flag, was)

    def _compiled(self) -> int:
        """JIT kernels compiled (not found in Dr.Jit's cache) since the last call; drains the history."""
        jit = self._dr.KernelType.JIT
        return sum(1 for k in self._dr.kernel_history() if k.get("type") == jit and not k.get("cache_hit"))

    def set_pose(self, matrix: np.ndarray) -> None:
        """Move the object (the instance, and any emissive part by its vertices) to the (4, 4) row-major
        to-world ``matrix``."""
        self._use()
        matrix = np.asarray(matrix, dtype=np.float64)
        if self._look is not None:
            self._look.turn(matrix)
        if self._fast is not None:
            self._fast(matrix)
            if not self._unverified:
                return
            self._unverified = False
            try:  # the first move of the job's own scene: Embree must now hold Mitsuba's matrix
                self._fast.verify()
                return
            except fastpath.FastUpdateUnavailable as err:  # the standard update below repairs it
                self._fast = None
                self.instance_update = fastpath.Decision("standard", f"after the first move: {err}")
        if self._instanced:
            self._params["object.to_world"] = self.mi.Transform4f(matrix.tolist())
        for name, part in self._emitting:
            v = part.vertices.astype(np.float64) @ matrix[:3, :3].T + matrix[:3, 3]
            self._params[f"{name}.vertex_positions"] = type(self._params[f"{name}.vertex_positions"])(
                v.astype(np.float32).ravel())
            if part.normals is not None:
                n = part.normals.astype(np.float64) @ matrix[:3, :3].T
                self._params[f"{name}.vertex_normals"] = type(self._params[f"{name}.vertex_normals"])(
                    n.astype(np.float32).ravel())
        self._params.update()

    def render(self, matrix: np.ndarray, seed: int, spp: int | None = None) -> np.ndarray:
        """Render the object under the (4, 4) row-major ``matrix``: (H, W, C) float32 linear RGB,
        then alpha (``render.alpha``) and the AOV passes' channels (``render.passes``)."""
        self.set_pose(matrix)
        if spp is None and self._adaptive is not None:  # render.adaptive: as many samples as each pixel needs
            stack, self.spp_map = self._adaptive.render(int(seed))
            return stack
        if (spp is None or spp == self.spp) and self._frozen is not None:  # recorded once, replayed (no tracing)
            return self._frozen(seed)
        # spp given every time: the denoiser's aux pass renders the same sensor at its own spp
        img = self.mi.render(self.mi_scene, seed=int(seed), spp=int(self.spp if spp is None else spp))
        return np.array(img, dtype=np.float32)

    def picture(self, matrix: np.ndarray, seed: int) -> np.ndarray:
        """The object under ``matrix`` as the frames show it: (H, W, 3) float32 linear RGB with the look's
        background laid in (premultiplied where the background is transparent), denoised as the frames are,
        no passes."""
        rgb, _, _ = self._split(self.render(matrix, seed), np.asarray(matrix, np.float64))
        return rgb if self._denoiser is None else self._denoiser(self.mi_scene, rgb, int(seed))

    def _poses(self, track: Track) -> tuple[int, object]:
        """(sub-frame poses per frame, the pose sampler) of ``track`` for motion blur, once per track."""
        if self._blur is None or self._blur[0] != track.content_hash:
            self._blur = (track.content_hash, *blur.job_poses(self.scene, track))
        return self._blur[1], self._blur[2]

    def _taken(self) -> int:
        """Samples per pixel the last render took (the sampler rounds what it is asked for)."""
        return int(self.mi_scene.sensors()[0].sampler().sample_count())

    def _beauty(self, track: Track, i: int, seed: int) -> tuple[np.ndarray, int]:
        """Frame ``i``'s channels and the samples per pixel taken: one render, or with a shutter the mean
        over its sub-frame poses (each pose's samples as its sampler took them, summed)."""
        n, sample = self._poses(track)
        if n == 1:
            stack = self.render(track.matrix[i], seed)
            return stack, self.spp if self._adaptive is None else int(round(float(self.spp_map.mean())))
        mats = blur.sub_frame_matrices(sample, i, n, self.scene.render.shutter)
        seeds = frame_seeds(seed, np.arange(n))
        total, taken = 0.0, 0
        for m, s, k in zip(mats, seeds, blur.pose_spp(n, self.spp, self.scene.render.sampler), strict=True):
            total = total + self.render(m, int(s), spp=k).astype(np.float64)
            taken += self._taken()
        self.set_pose(track.matrix[i])
        return (total / n).astype(np.float32), taken

    def _geometry_passes(self, track: Track, i: int) -> dict[str, np.ndarray]:
        """depth, mask and flow of frame ``i`` (exact, at the frame's own pose)."""
        want, g, cam, out = self.scene.render.passes, self._geometry, self.camera, {}
        self.set_pose(track.matrix[i])
        hit, points, mask = g.surface()
        if "depth" in want:
            out["Z"] = geometry.depth(cam, hit, points)
        if "mask" in want:
            out["mask"] = mask
        if "flow" in want:
            n, loop = len(track), track.animation.loop or track.animation.turntable
            for name, j in (("flow", i + 1), ("back", i - 1)):
                if not loop and not 0 <= j < n:
                    flow = np.full(hit.shape + (2,), np.nan, dtype=np.float32)
                else:
                    m_to = track.matrix[j % n]
                    flow, idx, q = geometry.carry(cam, hit, points, track.matrix[i], m_to)
                    self.set_pose(m_to)
                    flow = geometry.finish_flow(flow, idx, g.visible(q), hit.shape)
                out[f"{name}.u"], out[f"{name}.v"] = flow[..., 0], flow[..., 1]
            self.set_pose(track.matrix[i])
        return out

    def _split(self, stack: np.ndarray, matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray | None,
                                                                   dict[str, np.ndarray]]:
        """(rgb, alpha, AOV channels) of a rendered channel stack, the background laid in (a look)."""
        parts = self.layout.split(stack)
        rgb, alpha = parts.rgb, parts.alpha
        if self.scene.composited:
            rgb, alpha = self._look.compose(parts, matrix)
        return rgb, alpha, dict(parts.aovs)

    def render_golden(self, matrix: np.ndarray, seed: int, batches: int) -> tuple[np.ndarray, np.ndarray]:
        """A reference frame: the mean of ``batches`` renders with independent seeds, and the
        per-pixel variance of one such render (unbiased, over the batches); both (H, W, 3) float32."""
        seeds = frame_seeds(seed, np.arange(batches))
        total = total_sq = None
        for s in seeds:
            img = self.render(matrix, int(s)).astype(np.float64)
            total = img if total is None else total + img
            total_sq = img * img if total_sq is None else total_sq + img * img
        mean = total / batches
        var = np.maximum(total_sq - batches * mean * mean, 0.0) / (batches - 1)
        return mean.astype(np.float32), var[..., :3].astype(np.float32)

    def render_frames(self, track: Track, frames: Iterable[int], golden_batches: int = 0) -> Iterator[FrameResult]:
        """Render exactly the given frame indices of ``track``, in the order given.

        With ``golden_batches`` > 1 each frame is a reference (see :meth:`render_golden`).
        """
        shutter = self.scene.render.shutter
        for i in frames:
            self._use()
            with self._kernel_history():
                result = self._frame(track, int(i), golden_batches, shutter)
            yield result

    def _frame(self, track: Track, i: int, golden_batches: int, shutter: float) -> FrameResult:
        """Frame ``i`` of ``track``, rendered (see :meth:`render_frames`)."""
        t0 = time.perf_counter()
        var = raw = None
        spp = self.spp
        if golden_batches > 1:
            stack, var = self.render_golden(track.matrix[i], int(track.seed[i]), golden_batches)
            spp = spp if self.spp_map is None else int(round(float(self.spp_map.mean())))  # the last batch's
        else:
            stack, spp = self._beauty(track, int(i), int(track.seed[i]))
        rgb, alpha, passes = self._split(stack, track.matrix[i])
        raw = None
        if self._denoiser is not None:  # the picture denoised, the render kept beside it
            rgb, raw = self._denoiser(self.mi_scene, rgb, int(track.seed[i])), rgb
        if self._geometry is not None:
            passes.update(self._geometry_passes(track, int(i)))
        adaptive = self._adaptive is not None and golden_batches <= 1 and self._poses(track)[0] == 1
        if "spp" in self.scene.render.passes:
            passes["spp"] = (self.spp_map.astype(np.float32) if adaptive
                             else np.full(rgb.shape[:2], spp, np.float32))
        passes = {c: passes[c] for name in self.scene.render.passes for c in PASS_CHANNELS[name]}
        seconds = time.perf_counter() - t0
        return FrameResult(int(i), rgb, seconds, spp, self._compiled(), var, alpha, passes,
                           blur.interval(int(i), track.animation.fps, shutter) if shutter > 0 else None,
                           self.background, raw, spp_stats(self.spp_map) if adaptive else None)
