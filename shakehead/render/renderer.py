"""The renderer: a job's Mitsuba scene built once, rendering any pose of its object at a seed and an spp.

With :mod:`.mitsuba_scene` and :mod:`.export` the only place that touches
Mitsuba; :mod:`.pipeline` turns its renders into frames. The scene is built once; a frame changes only the instance's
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

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from ..errors import RenderError
from ..scene.camera import pinhole
from . import composite, fastpath, frozen, integrator, variant as variant_mod
from .adaptive import AdaptiveSampler
from .channels import ChannelLayout
from .mitsuba_scene import check_scene, lowest_point, object_shapes, reach, scene_dict

if TYPE_CHECKING:
    from ..job.plan import Plan

__all__ = ["Renderer"]

class Renderer:
    """A job's Mitsuba scene, built once; renders any pose of its object.

    Parameters
    ----------
    job : shakehead.job.plan.Plan
        The job value: its scene, normalized mesh, variant choice (activated here) and track are used
        as they are.
    instance_update : str, optional
        ``auto`` (default: env ``SHAKEHEAD_INSTANCE_UPDATE``, else auto), ``fast`` or ``standard``.
    threads : int, optional
        Render threads (0: all cores); default the scene's ``render.threads`` (a Dask worker gives its
        own share of its machine). The pictures do not depend on it.
    stills : int
        How many still pictures this renderer is for (the review's views and looks), 0 for a job's
        frames (the default). Stills get no warm-up render (it only moves frame 1's kernel compile into
        the start-up) and no frozen render call; a single still no fast instance update either (its
        self-check would cost more than the one move it speeds up). The pictures are the same.
    """

    #: the self-check's scene: the job's, tiny, with at most this many of the mesh's faces
    CHECK_SIZE, CHECK_SPP, CHECK_FACES = 16, 4, 20480

    def __init__(self, job: Plan, instance_update: str | None = None, threads: int | None = None,
                 stills: int = 0):
        scene, mesh = job.scene, job.mesh
        self.job, self.scene = job, scene
        self.mi = mi = variant_mod.activate(job.choice, scene.render.threads if threads is None else threads)
        self.variant = job.choice.variant
        if scene.render.integrator == integrator.NAME:
            integrator.register(mi)
        # Mitsuba's parallel, optimizing loader can order the shapes and emitters differently
        # from run to run, which changes which light a random number picks: load in dict order
        group, emitting = object_shapes(mi, mesh, scene)
        self.ground_height = lowest_point(mesh, job.track) if scene.ground.mode != "none" else -1.0
        description = scene_dict(mi, scene, group, emitting, self.ground_height, reach(mesh, job.track))
        self.mi_scene = mi.load_dict(description, parallel=False, optimize=False)
        self._instanced = bool(group)
        # emissive parts live outside the instance (Mitsuba instances no emitters): moved by hand each frame
        self._emitting = [(name, mesh.parts[int(name.rsplit("_", 1)[1])]) for name in emitting]
        #: samples per pixel actually taken (some samplers round the scene's spp up)
        self.spp = self.taken()
        self._params = mi.traverse(self.mi_scene)  # the standard update; nothing else changes per frame
        freeze = frozen.enabled(self.variant, len(job.track)) and not scene.render.adaptive and not stills
        if scene.render.integrator == integrator.NAME and not self.variant.startswith("scalar") and not stills:
            integrator.warm_up(mi, self.mi_scene)
        elif freeze:
            mi.render(self.mi_scene, spp=1, seed=0)  # the scene's first render, before the recording
        if self._emitting:  # emissive parts move by their vertices: a full rebuild every frame anyway
            self._fast, self.instance_update = None, fastpath.Decision(
                "standard", "emissive parts of the asset move by their vertices (a full rebuild each frame)")
        elif not self._instanced:
            self._fast, self.instance_update = None, fastpath.Decision("standard", "no instance to move")
        elif stills == 1:
            self._fast, self.instance_update = None, fastpath.Decision("standard", "one still picture: one move")
        else:
            try:
                tiny = (self.ground_height, self.CHECK_SIZE, self.CHECK_SPP, self.CHECK_FACES)
                self._fast, self.instance_update = fastpath.choose(
                    mi, self.mi_scene, lambda: check_scene(mi, scene, mesh, *tiny), instance_update,
                    kind=fastpath.scene_kind(description))
            except ValueError as err:
                raise RenderError(str(err)) from None
        self._unverified = self._fast is not None
        r = scene.render
        self.camera = pinhole(scene)
        #: where colour, alpha, the catcher's channels and the AOV passes sit in every stack rendered here
        self.layout = ChannelLayout.of(scene)
        if self.variant.startswith("scalar"):  # Mitsuba's path integrator renders there: no indirect split, the
            self.layout = replace(self.layout, indirect=False)  # denoiser then takes the whole picture
        self.compositor = composite.Compositor(mi, self.mi_scene, scene, self.camera, job.track.matrix[0]) \
            if scene.composited else None
        self.spp_map = None  # the last adaptive render's (H, W) samples per pixel
        #: render.adaptive: samples where the noise is (not on scalar variants: no lanes to pick pixels with)
        self.adaptive = AdaptiveSampler(mi, self.mi_scene, r, self.layout,
                                        freeze=frozen.enabled(self.variant, len(job.track)) and not stills) \
            if r.adaptive and not self.variant.startswith("scalar") else None
        self._frozen = frozen.render_call(mi, self.mi_scene, self.spp) if freeze else None

    def use(self) -> None:
        """Make this renderer's variant the active one: Mitsuba holds one per process, and a Renderer of
        another variant built since (a library user's) switched it; this one's scene still works then."""
        if self.mi.variant() != self.variant:
            self.mi.set_variant(self.variant)

    def set_pose(self, matrix: np.ndarray) -> None:
        """Move the object (the instance, and any emissive part by its vertices) to the (4, 4) row-major
        to-world ``matrix``; an environment that follows the object turns with it."""
        self.use()
        matrix = np.asarray(matrix, dtype=np.float64)
        if self.compositor is not None:
            self.compositor.turn(matrix)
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
        self.standard_update(matrix)

    def standard_update(self, matrix: np.ndarray) -> None:
        """Move the object through ``mi.traverse`` + ``update()`` (the path without :mod:`.fastpath`)."""
        if self._instanced:
            self._params["object.to_world"] = self.mi.Transform4f(np.asarray(matrix, np.float64).tolist())
        for name, part in self._emitting:
            v = part.vertices.astype(np.float64) @ matrix[:3, :3].T + matrix[:3, 3]
            self._params[f"{name}.vertex_positions"] = type(self._params[f"{name}.vertex_positions"])(
                v.astype(np.float32).ravel())
            if part.normals is not None:
                n = part.normals.astype(np.float64) @ matrix[:3, :3].T
                self._params[f"{name}.vertex_normals"] = type(self._params[f"{name}.vertex_normals"])(
                    n.astype(np.float32).ravel())
        self._params.update()

    @property
    def fast_update(self):
        """The fast path's mover (:mod:`.fastpath`), or None when the standard update runs."""
        return self._fast

    def render(self, matrix: np.ndarray, seed: int, spp: int | None = None) -> np.ndarray:
        """Render the object under the (4, 4) row-major ``matrix``: the (H, W, C) float32 channel stack of
        :attr:`layout` (linear RGB, then alpha, the catcher's channels and the AOV passes' as the scene has
        them). ``spp`` None: the scene's (adaptive sampling's per-pixel counts with ``render.adaptive``,
        recorded in :attr:`spp_map`)."""
        self.set_pose(matrix)
        if spp is None and self.adaptive is not None:
            level = 1.0 if self.compositor is None else self.compositor.shadow_level(matrix)
            stack, self.spp_map = self.adaptive.render(int(seed), level)
            return stack
        if (spp is None or spp == self.spp) and self._frozen is not None:  # recorded once, replayed (no tracing)
            return self._frozen(seed)
        img = self.mi.render(self.mi_scene, seed=int(seed), spp=int(self.spp if spp is None else spp))
        return np.array(img, dtype=np.float32)

    def taken(self) -> int:
        """Samples per pixel the last render took (the sampler rounds what it is asked for)."""
        return int(self.mi_scene.sensors()[0].sampler().sample_count())
