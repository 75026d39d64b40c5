"""The Mitsuba scene description of a shakehead scene: camera, lights, material, the mesh in an instance.

The mesh sits in a ``shapegroup`` referenced by an ``instance`` named
``object``, whose ``to_world`` is traversable (a mesh's own is not): moving
the object each frame changes only that transform. Lights are loaded in dict
order (``light_0``, ``light_1``, ...), which fixes the order of the emitters.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..mesh.load import NormalizedMesh
from ..scene.model import Light, Scene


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


def bsdf_dict(scene: Scene) -> dict[str, Any]:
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


def mitsuba_mesh(mi, mesh: NormalizedMesh, bsdf: dict[str, Any]):
    """A Mitsuba ``Mesh`` named ``object`` holding the normalized mesh's buffers and ``bsdf``."""
    props = mi.Properties()
    props["bsdf"] = mi.load_dict(bsdf)
    m = mi.Mesh("object", len(mesh.vertices), len(mesh.faces), props=props,
                has_vertex_normals=mesh.normals is not None)
    params = mi.traverse(m)

    def buffer(a: np.ndarray):
        # aligned copies: arrays unpickled from a Dask worker's message may sit at odd addresses,
        # which Embree refuses ("data must be 4 bytes aligned") and renders as garbage
        return np.require(a, requirements=("C", "ALIGNED")).ravel()

    # the buffers' own types: mi.Float is an array in the JIT variants but a plain float in scalar ones
    params["vertex_positions"] = type(params["vertex_positions"])(buffer(mesh.vertices))
    params["faces"] = type(params["faces"])(buffer(mesh.faces))
    if mesh.normals is not None:
        params["vertex_normals"] = type(params["vertex_normals"])(buffer(mesh.normals))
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
        "integrator": {"type": r.integrator, "max_depth": r.max_depth},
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
