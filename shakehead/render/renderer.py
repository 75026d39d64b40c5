"""The renderer: a Mitsuba scene built once, rendering any frames of a Track.

With :mod:`.mitsuba_scene` and :mod:`.export` the only place that touches
Mitsuba. The scene is built once; a frame changes only the instance's
transform (``mi.traverse`` + ``update()``) and the JIT
compiles the render kernel once per run (the transform and the seed reach the
kernel as opaque values, not literals). A box reconstruction filter keeps
every sample inside its own pixel, which makes the film's accumulation order
fixed, and the scene is loaded in dict order, which fixes the emitters' order: the
same seed gives bit-identical frames on one machine and variant.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Iterable, Iterator

import numpy as np

from ..mesh.load import NormalizedMesh
from ..motion.track import Track, frame_seeds
from ..scene.model import Scene
from . import integrator, variant as variant_mod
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
    raw: np.ndarray | None = None  # denoised frames: (H, W, 3) the render before denoising


class Renderer:
    """A Mitsuba scene built once for a mesh; renders any pose of it.

    Parameters
    ----------
    scene : Scene
    mesh : NormalizedMesh
    choice : variant.Choice
        From :func:`shakehead.variant.choose`; activated here.
    """

    def __init__(self, scene: Scene, mesh: NormalizedMesh, choice: variant_mod.Choice):
        self.mi = mi = variant_mod.activate(choice, scene.render.threads)
        self.variant = choice.variant
        if scene.render.integrator == integrator.NAME:
            integrator.register(mi)
        # Mitsuba's parallel, optimizing loader can order the shapes and emitters differently
        # from run to run, which changes which light a random number picks: load in dict order
        self.mi_scene = mi.load_dict(scene_dict(mi, scene, mitsuba_mesh(mi, mesh, bsdf_dict(scene))), parallel=False, optimize=False)
        #: samples per pixel actually taken (some samplers round the scene's spp up)
        self.spp = int(self.mi_scene.sensors()[0].sampler().sample_count())
        self._params = mi.traverse(self.mi_scene)
        if scene.render.integrator == integrator.NAME:
            integrator.warm_up(mi, self.mi_scene)
        import drjit as dr

        self._dr = dr
        dr.set_flag(dr.JitFlag.KernelHistory, True)
        self._denoiser = None
        if scene.render.denoise == "oidn":
            from .denoise import Denoiser

            self._denoiser = Denoiser(mi, scene.render.denoise_quality)
        dr.kernel_history()  # drop what the scene build launched

    def _compiled(self) -> int:
        """JIT kernels compiled (not found in Dr.Jit's cache) since the last call; drains the history."""
        jit = self._dr.KernelType.JIT
        return sum(1 for k in self._dr.kernel_history() if k.get("type") == jit and not k.get("cache_hit"))

    def render_pair(self, matrix: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray | None]:
        """(picture, raw) of the object under the (4, 4) row-major ``matrix``, both (H, W, 3) float32
        linear RGB: with a denoiser the denoised picture and the render it came from, else (render, None)."""
        mi = self.mi
        self._params["object.to_world"] = mi.Transform4f(np.asarray(matrix, dtype=np.float64).tolist())
        self._params.update()
        # spp given every time: the denoiser's aux pass renders the same sensor at its own spp
        img = np.array(mi.render(self.mi_scene, seed=int(seed), spp=self.spp), dtype=np.float32)
        if self._denoiser is None:
            return img, None
        return self._denoiser(self.mi_scene, img, int(seed)), img

    def render(self, matrix: np.ndarray, seed: int) -> np.ndarray:
        """The (H, W, 3) float32 linear RGB picture of the object under ``matrix`` (denoised if asked)."""
        return self.render_pair(matrix, seed)[0]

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
            var = raw = None
            if golden_batches > 1:
                rgb, var = self.render_golden(track.matrix[i], int(track.seed[i]), golden_batches)
            else:
                rgb, raw = self.render_pair(track.matrix[i], int(track.seed[i]))
            seconds = time.perf_counter() - t0
            yield FrameResult(int(i), rgb, seconds, self.spp, self._compiled(), var, raw)
