"""The Mitsuba scene builder and render loop: the only module that imports Mitsuba.

The scene is built once. The mesh sits in a ``shapegroup`` referenced by an
``instance`` whose ``to_world`` is traversable, so a frame changes only that
transform (``mi.traverse`` + ``update()``): the BVH is built once and the JIT
compiles the render kernel once per run (the transform and the seed reach the
kernel as opaque values, not literals). A box reconstruction filter keeps
every sample inside its own pixel, which makes the film's accumulation order
fixed, and the scene is loaded in dict order, which fixes the emitters' order: the
same seed gives bit-identical frames on one machine and variant.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Iterable, Iterator

import numpy as np

from . import variant as variant_mod
from .mesh import NormalizedMesh
from .scene import Light, Scene
from .track import Track, frame_seeds


@dataclass(frozen=True)
class FrameResult:
    """One rendered frame: (H, W, 3) float32 linear RGB, the seconds it took, its JIT compiles."""

    index: int
    rgb: np.ndarray
    seconds: float
    kernels_compiled: int = 0  # JIT kernels not found in Dr.Jit's cache: compiled for this frame
    variance: np.ndarray | None = None  # golden frames: (H, W, 3) variance of one render at this spp


def _rgb(value) -> dict[str, Any]:
    return {"type": "rgb", "value": list(value)}


def camera_distance(fov_deg: float, margin: float) -> float:
    """Distance at which a sphere of radius ``margin`` just fills ``fov_deg``."""
    return margin / math.sin(math.radians(fov_deg) / 2.0)


def _look_at(mi, origin, target):
    origin, target = np.asarray(origin, float), np.asarray(target, float)
    d = target - origin
    up = [0.0, 1.0, 0.0] if abs(d[1]) < 0.999 * np.linalg.norm(d) else [0.0, 0.0, 1.0]
    return mi.ScalarTransform4f().look_at(origin=origin.tolist(), target=target.tolist(), up=up)


def _bsdf(scene: Scene) -> dict[str, Any]:
    m = scene.material
    if m.type == "diffuse":
        return {"type": "diffuse", "reflectance": _rgb(m.color)}
    if m.type == "plastic":
        return {"type": "plastic", "diffuse_reflectance": _rgb(m.color)}
    if m.type == "roughplastic":
        return {"type": "roughplastic", "distribution": "ggx", "alpha": m.roughness,
                "diffuse_reflectance": _rgb(m.color)}
    return {"type": "principled", "base_color": _rgb(m.color), "roughness": m.roughness}


def _light(mi, light: Light) -> dict[str, Any]:
    if light.type == "area":
        to_world = _look_at(mi, light.position, light.target) @ mi.ScalarTransform4f().scale(light.size / 2.0)
        return {"type": "rectangle", "to_world": to_world,
                "emitter": {"type": "area", "radiance": _rgb(light.radiance)}}
    if light.type == "point":
        return {"type": "point", "position": list(light.position), "intensity": _rgb(light.radiance)}
    if light.type == "directional":
        return {"type": "directional", "direction": list(light.direction), "irradiance": _rgb(light.radiance)}
    return {"type": "constant", "radiance": _rgb(light.radiance)}


def _mitsuba_mesh(mi, mesh: NormalizedMesh, bsdf: dict[str, Any]):
    props = mi.Properties()
    props["bsdf"] = mi.load_dict(bsdf)
    m = mi.Mesh("object", len(mesh.vertices), len(mesh.faces), props=props,
                has_vertex_normals=mesh.normals is not None)
    params = mi.traverse(m)
    params["vertex_positions"] = mi.Float(mesh.vertices.ravel())
    params["faces"] = mi.UInt32(mesh.faces.ravel())
    if mesh.normals is not None:
        params["vertex_normals"] = mi.Float(mesh.normals.ravel())
    params.update()
    return m


def scene_dict(mi, scene: Scene, mesh_shape) -> dict[str, Any]:
    """The Mitsuba scene description; ``mesh_shape`` is a mesh object or a ply dict."""
    c, r = scene.camera, scene.render
    dist = camera_distance(c.fov, c.margin)
    el, az = math.radians(c.elevation), math.radians(c.azimuth)
    eye = [dist * math.cos(el) * math.sin(az), dist * math.sin(el), dist * math.cos(el) * math.cos(az)]
    d: dict[str, Any] = {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": r.max_depth},
        "sensor": {
            "type": "perspective", "fov": c.fov, "fov_axis": "smaller",
            "near_clip": max(dist - 1.5 * c.margin, 1e-3), "far_clip": dist + 100.0,
            "to_world": _look_at(mi, eye, [0.0, 0.0, 0.0]),
            "film": {"type": "hdrfilm", "width": r.width, "height": r.height,
                     "pixel_format": "rgb", "rfilter": {"type": "box"}},
            "sampler": {"type": r.sampler, "sample_count": r.spp},
        },
        "object_group": {"type": "shapegroup", "mesh": mesh_shape},
        "object": {"type": "instance", "shapegroup": {"type": "ref", "id": "object_group"}},
    }
    for i, light in enumerate(scene.lights):
        d[f"light_{i}"] = _light(mi, light)
    return d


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
        # Mitsuba's parallel, optimizing loader can order the shapes and emitters differently
        # from run to run, which changes which light a random number picks: load in dict order
        self.mi_scene = mi.load_dict(scene_dict(mi, scene, _mitsuba_mesh(mi, mesh, _bsdf(scene))), parallel=False, optimize=False)
        #: samples per pixel actually taken (some samplers round the scene's spp up)
        self.spp = int(self.mi_scene.sensors()[0].sampler().sample_count())
        self._params = mi.traverse(self.mi_scene)
        import drjit as dr

        self._dr = dr
        dr.set_flag(dr.JitFlag.KernelHistory, True)
        dr.kernel_history()  # drop what the scene build launched

    def _compiled(self) -> int:
        """JIT kernels compiled (not found in Dr.Jit's cache) since the last call; drains the history."""
        jit = self._dr.KernelType.JIT
        return sum(1 for k in self._dr.kernel_history() if k.get("type") == jit and not k.get("cache_hit"))

    def render(self, matrix: np.ndarray, seed: int) -> np.ndarray:
        """Render the object under the (4, 4) row-major ``matrix``: (H, W, 3) float32 linear RGB."""
        mi = self.mi
        self._params["object.to_world"] = mi.Transform4f(np.asarray(matrix, dtype=np.float64).tolist())
        self._params.update()
        img = mi.render(self.mi_scene, seed=int(seed))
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
            yield FrameResult(int(i), rgb, seconds, self._compiled(), var)
