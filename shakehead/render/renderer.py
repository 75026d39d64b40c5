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

import time
from dataclasses import dataclass, replace
from typing import Iterable, Iterator

import numpy as np

from ..errors import RenderError
from ..mesh.load import NormalizedMesh
from ..motion.track import Track, frame_seeds
from ..scene.model import Scene
from . import fastpath
from . import variant as variant_mod
from .mitsuba_scene import bsdf_dict, mitsuba_mesh, scene_dict


@dataclass(frozen=True, eq=False)
class FrameResult:
    """One rendered frame: (H, W, 3) float32 linear RGB, the seconds it took, its JIT compiles."""

    index: int
    rgb: np.ndarray
    seconds: float
    spp: int  # samples per pixel taken
    kernels_compiled: int = 0  # JIT kernels not found in Dr.Jit's cache: compiled for this frame
    variance: np.ndarray | None = None  # golden frames: (H, W, 3) variance of one render at this spp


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
        # Mitsuba's parallel, optimizing loader can order the shapes and emitters differently
        # from run to run, which changes which light a random number picks: load in dict order
        self.mi_scene = mi.load_dict(scene_dict(mi, scene, mitsuba_mesh(mi, mesh, bsdf_dict(scene))), parallel=False, optimize=False)
        #: samples per pixel actually taken (some samplers round the scene's spp up)
        self.spp = int(self.mi_scene.sensors()[0].sampler().sample_count())
        self._params = mi.traverse(self.mi_scene)  # the standard update; nothing else changes per frame
        import drjit as dr

        self._dr = dr
        try:
            self._fast, self.instance_update = fastpath.choose(
                mi, self.mi_scene, lambda: self._tiny_scene(scene, mesh), instance_update)
        except ValueError as err:
            raise RenderError(str(err)) from None
        self._unverified = self._fast is not None
        dr.set_flag(dr.JitFlag.KernelHistory, True)
        dr.kernel_history()  # drop what the scene build and the self-check launched

    def _tiny_scene(self, scene: Scene, mesh: NormalizedMesh):
        """The job's scene at 16x16, 4 spp, with every k-th face of the mesh (self-check)."""
        mi, step = self.mi, max(1, -(-len(mesh.faces) // self.CHECK_FACES))
        r = replace(scene.render, width=self.CHECK_SIZE, height=self.CHECK_SIZE, spp=self.CHECK_SPP)
        small = replace(mesh, faces=np.ascontiguousarray(mesh.faces[::step]))
        d = scene_dict(mi, replace(scene, render=r), mitsuba_mesh(mi, small, bsdf_dict(scene)))
        return mi.load_dict(d, parallel=False, optimize=False)

    def set_pose(self, matrix: np.ndarray) -> None:
        """Put the object under the (4, 4) row-major ``matrix`` (fast or standard update)."""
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
        self._params["object.to_world"] = self.mi.Transform4f(np.asarray(matrix, dtype=np.float64).tolist())
        self._params.update()

    def _compiled(self) -> int:
        """JIT kernels compiled (not found in Dr.Jit's cache) since the last call; drains the history."""
        jit = self._dr.KernelType.JIT
        return sum(1 for k in self._dr.kernel_history() if k.get("type") == jit and not k.get("cache_hit"))

    def render(self, matrix: np.ndarray, seed: int) -> np.ndarray:
        """Render the object under the (4, 4) row-major ``matrix``: (H, W, 3) float32 linear RGB."""
        self.set_pose(matrix)
        img = self.mi.render(self.mi_scene, seed=int(seed))
        return np.array(img, dtype=np.float32)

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
        return mean.astype(np.float32), var.astype(np.float32)

    def render_frames(self, track: Track, frames: Iterable[int], golden_batches: int = 0) -> Iterator[FrameResult]:
        """Render exactly the given frame indices of ``track``, in the order given.

        With ``golden_batches`` > 1 each frame is a reference (see :meth:`render_golden`).
        """
        for i in frames:
            t0 = time.perf_counter()
            var = None
            if golden_batches > 1:
                rgb, var = self.render_golden(track.matrix[i], int(track.seed[i]), golden_batches)
            else:
                rgb = self.render(track.matrix[i], int(track.seed[i]))
            seconds = time.perf_counter() - t0
            yield FrameResult(int(i), rgb, seconds, self.spp, self._compiled(), var)
