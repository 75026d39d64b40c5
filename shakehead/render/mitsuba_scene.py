"""The Mitsuba scene description of a shakehead scene: camera, lights, material, the mesh in an instance.

The mesh sits in a ``shapegroup`` referenced by an ``instance`` named
``object``, whose ``to_world`` is traversable (a mesh's own is not): moving
the object each frame changes only that transform. Lights are loaded in dict
order (``light_0``, ``light_1``, ...), which fixes the order of the emitters.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from ..mesh.load import NormalizedMesh
from ..motion.track import Track
from ..scene.camera import GROUND_HALF_SIZE, clip_range, eye_position, look_at_up
from ..scene.model import Light, Scene
from .channels import aov_spec
from .environment import SUNS, above_horizon, floor_light, gradient_map, load, soft_boxes, sun_split
from .materials import asset_bsdf, emitter_dict, mitsuba_uv


def _rgb(value) -> dict[str, Any]:
    return {"type": "rgb", "value": list(value)}


def _look_at(mi, origin, target):
    origin, target = np.asarray(origin, float), np.asarray(target, float)
    return mi.ScalarTransform4f().look_at(origin=origin.tolist(), target=target.tolist(),
                                          up=look_at_up(origin, target))


def bsdf_dict(scene: Scene) -> dict[str, Any]:
    """The scene's material (``[material]``), one-sided, as Mitsuba's BSDFs are: see :func:`mesh_bsdf`."""
    m = scene.material
    if m.type == "diffuse":
        return {"type": "diffuse", "reflectance": _rgb(m.color)}
    if m.type == "plastic":
        return {"type": "plastic", "diffuse_reflectance": _rgb(m.color)}
    if m.type == "roughplastic":
        return {"type": "roughplastic", "distribution": "ggx", "alpha": m.roughness,
                "diffuse_reflectance": _rgb(m.color)}
    return {"type": "principled", "base_color": _rgb(m.color), "roughness": m.roughness}


def mesh_bsdf(scene: Scene, is_closed: bool) -> dict[str, Any]:
    """The scene's material on a mesh (or a part without a material of its own), closed or not
    (``NormalizedMesh.is_closed``, :func:`shakehead.mesh.load.closed`): on an open one
    the same on both sides of its surface (Mitsuba's ``twosided``). Mitsuba's BSDFs are black from behind, and
    an open shell (a scan with holes, a CAD sheet, a ShapeNet chair whose seat lies doubled with opposite
    windings) showed black patches wherever the camera or a bounce met a face's back. A closed mesh keeps the
    one-sided material: its pictures stay as they were, bit for bit (the default head)."""
    bsdf = bsdf_dict(scene)
    return bsdf if is_closed else {"type": "twosided", "bsdf": bsdf}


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


#: BSDFs loaded from plain dicts (the scene's material), by variant and content: Mitsuba's roughplastic
#: takes about 20 ms to build (its tables), and a job builds a scene for the frames, the views and each look
_BSDFS: dict[tuple[str, str], Any] = {}


def load_bsdf(mi, bsdf: dict[str, Any]):
    """``mi.load_dict(bsdf)``, the same object again for a dict of the same content in this variant; a dict
    that holds loaded objects (an asset's bitmaps) is loaded anew each time."""
    try:
        key = (mi.variant() or "", json.dumps(bsdf, sort_keys=True))
    except TypeError:
        return mi.load_dict(bsdf)
    loaded = _BSDFS.get(key)
    if loaded is None:
        if len(_BSDFS) >= 32:  # a handful of materials in any one process
            _BSDFS.clear()
        loaded = _BSDFS[key] = mi.load_dict(bsdf)
    return loaded


def mitsuba_mesh(mi, mesh: NormalizedMesh, bsdf: dict[str, Any], name: str = "object", uv: np.ndarray | None = None,
                 emitter: dict[str, Any] | None = None):
    """A Mitsuba ``Mesh`` holding a normalized mesh's (or a :class:`MeshPart`'s) buffers and ``bsdf``.

    ``uv`` : (V, 2) trimesh texture coordinates (flipped to Mitsuba's here), optional.
    ``emitter`` : an area emitter dict, optional.
    """
    props = mi.Properties()
    props["bsdf"] = load_bsdf(mi, bsdf)
    if emitter is not None:
        props["emitter"] = mi.load_dict(emitter)
    m = mi.Mesh(name, len(mesh.vertices), len(mesh.faces), props=props,
                has_vertex_normals=mesh.normals is not None, has_vertex_texcoords=uv is not None)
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
    if uv is not None:
        params["vertex_texcoords"] = type(params["vertex_texcoords"])(buffer(mitsuba_uv(uv)))
    params.update()
    return m


def object_shapes(mi, mesh: NormalizedMesh, scene: Scene) -> tuple[dict[str, Any], dict[str, Any]]:
    """(the object's shapegroup shapes, its emitting shapes), each by name.

    The group holds the whole mesh in the scene's material, or one mesh per part
    (``part_0``, ...) in its own material (the scene's where it has none). Mitsuba
    instances no emitters, so an emissive part (``emissive_<i>``) stands outside the
    group, in world space; :class:`~shakehead.render.renderer.Renderer` moves its
    vertices each frame.
    """
    if not mesh.parts:
        return {"mesh": mitsuba_mesh(mi, mesh, mesh_bsdf(scene, mesh.is_closed))}, {}
    group, emitting = {}, {}
    for i, p in enumerate(mesh.parts):
        m = p.material
        if m is not None and m.emits:
            emitting[f"emissive_{i}"] = mitsuba_mesh(mi, p, asset_bsdf(mi, m), name=f"emissive_{i}", uv=p.uv,
                                                     emitter=emitter_dict(mi, m))
        else:
            bsdf = mesh_bsdf(scene, p.is_closed) if m is None else asset_bsdf(mi, m)
            group[f"part_{i}"] = mitsuba_mesh(mi, p, bsdf, name=f"part_{i}", uv=p.uv if m is not None else None)
    return group, emitting


#: how far a look's own lights (its soft boxes, its sun) stand from the object (normalized units: the object
#: is in the unit sphere, so that they subtend the map's boxes and sun to within a few percent from anywhere on it)
LOOK_LIGHT_DISTANCE = 50.0
#: how far a sun stands: at LOOK_LIGHT_DISTANCE its direction would swing by a degree across the object (the
#: head under the city map's sun disc: relRMSE 0.0137 against the head under the whole map at 50 units, a
#: smooth shift of its light; 0.0085 at 1000, the two 4096-spp renders' own noise)
SUN_DISTANCE = 1000.0
#: with a ground, each soft box cut to its part above the floor's plane (:func:`above_floor`) and the map black
#: below what the floor hides from the object (:func:`hidden_below`): the same picture, less noise (the figures
#: are in docs/pages/looks.md); False: whole, as before (tests/render/test_integrator.py compares the two)
CLIP_BOXES = True
CUT_MAP = True


#: the procedural maps with soft boxes
BOXED = ("studio", "product")


def analytic_boxes(scene: Scene) -> bool:
    """Whether the environment's soft boxes are rectangle lights (:func:`look_light_dicts`) and the map keeps
    only its gradient: the ``studio`` and ``product`` presets, with the map fixed to the camera (a map that
    follows the object turns every frame, which only an envmap does without a rebuild)."""
    e = scene.environment
    return e is not None and e.file is None and e.preset in BOXED and e.follow == "camera"


def _map_file(e) -> str | None:
    return None if e.file is None else str(e.file)


def analytic_sun(scene: Scene) -> bool:
    """Whether the environment's sun is a disc light (:func:`look_light_dicts`) and the map keeps its sky:
    the ``outdoor`` preset, or a photographic map (bundled or a file) with a sun in it
    (:func:`~shakehead.render.environment.sun_split`), with the map fixed to the camera."""
    e = scene.environment
    return (e is not None and e.follow == "camera" and e.preset != "flat"
            and sun_split(e.preset, _map_file(e)) is not None)


def environment_dict(mi, scene: Scene, yaw: float = 0.0, floor: float | None = None,
                     object_reach: float = 0.0) -> dict[str, Any]:
    """The ``envmap`` emitter of ``scene.environment``, turned by its rotation plus ``yaw`` radians about +Y
    (without its soft boxes or its sun where they are lights of their own). With a ground at y = ``floor``
    under an object that never leaves ``object_reach`` of the origin, the map is black where the ground hides
    it from every point of the object (:func:`hidden_below`)."""
    e = scene.environment
    if e.preset == "flat":  # even light: Mitsuba's constant emitter, found by BSDF sampling (a uniform map's
        return {"type": "constant", "radiance": _rgb([e.strength] * 3)}  # warp has nothing to importance-sample)
    if analytic_boxes(scene):
        img = gradient_map(e.preset)
    elif analytic_sun(scene):
        img = sun_split(e.preset, _map_file(e))[0]
    else:
        img = load(e.preset, _map_file(e))
    drop = hidden_below(floor, object_reach) if CUT_MAP else None
    if drop is not None:
        img = above_horizon(img, drop)
    return {"type": "envmap", "bitmap": mi.Bitmap(np.array(img, dtype=np.float32)), "scale": e.strength,
            "to_world": environment_to_world(mi, e.rotation, yaw), "mis_compensation": mis_compensation(scene)}


def hidden_below(floor: float | None, object_reach: float) -> float | None:
    """How far below the horizon (radians) the ground at y = ``floor`` (a square of GROUND_HALF_SIZE) hides the
    map from every point within ``object_reach`` of the origin above it: a ray from height h at angle a below
    the horizon meets the floor h / tan a away, inside the square where that is at most its half side less the
    reach. None without a floor or a known reach."""
    if floor is None or object_reach <= 0.0 or object_reach >= GROUND_HALF_SIZE:
        return None
    return math.atan((object_reach - floor) / (GROUND_HALF_SIZE - object_reach))


def mis_compensation(scene: Scene) -> bool:
    """The environment's ``mis_compensation``, "auto" resolved: off where its sun is a light of its own
    (:func:`analytic_sun`), so that the sky left is warped with its mean; on elsewhere."""
    e = scene.environment
    return (not analytic_sun(scene)) if e.mis_compensation == "auto" else bool(e.mis_compensation)


def _far_light(mi, shape: str, c, t, b, half: tuple[float, float], radiance, turn,
               r: float = LOOK_LIGHT_DISTANCE, shift: float = 0.0) -> dict[str, Any]:
    """A black ``shape`` (rectangle or disk) at distance ``r`` in direction ``c``, facing the origin, of
    half-extents ``half`` (tan of the half angles along ``t`` and ``b``), its centre moved ``shift`` (the
    same units) along ``b``, emitting ``radiance``."""
    m = np.eye(4)  # columns: the shape's x along t, y along b, its normal (+z) towards the origin
    m[:3, 0], m[:3, 1], m[:3, 2] = t * (r * half[0]), b * (r * half[1]), -np.asarray(c)
    m[:3, 3] = (np.asarray(c) + shift * np.asarray(b)) * r
    return {"type": shape, "to_world": turn @ mi.ScalarTransform4f(m.tolist()),
            "bsdf": {"type": "diffuse", "reflectance": _rgb([0.0] * 3)},
            "emitter": {"type": "area", "radiance": _rgb(np.asarray(radiance, float).tolist())}}


def above_floor(c, b, half: tuple[float, float], floor: float,
                r: float = LOOK_LIGHT_DISTANCE) -> tuple[float, tuple[float, float]] | None:
    """The part of a box (:func:`_far_light`'s ``c``, ``b``, ``half``, ``r``; its ``t`` level) above the plane
    y = ``floor``: (its centre's shift along ``b``, its half-extents), the whole box where all of it is above,
    None where none of it is. A box's edges along ``t`` are level, so that part is a rectangle too."""
    c, b = np.asarray(c, np.float64), np.asarray(b, np.float64)
    lo, hi = sorted((r * (c[1] - half[1] * b[1]), r * (c[1] + half[1] * b[1])))
    if lo >= floor:
        return 0.0, half
    if hi <= floor or b[1] == 0.0:
        return None
    v = (floor / r - c[1]) / (half[1] * b[1])  # where the plane cuts the box, in [-1, 1] along b
    v_lo, v_hi = (v, 1.0) if b[1] > 0.0 else (-1.0, v)
    return half[1] * (v_lo + v_hi) / 2, (half[0], half[1] * (v_hi - v_lo) / 2)


def look_light_dicts(mi, scene: Scene, floor: float | None = None) -> dict[str, Any]:
    """The environment's own lights, turned with the map: its soft boxes as rectangle area lights
    (``look_box_0``, ...), each of its box's extent as seen from the origin and of even radiance
    (:func:`~shakehead.render.environment.soft_boxes`), and its sun as a disc light (``look_sun``,
    :func:`~shakehead.render.environment.sun_split`); black, so that a path that meets one ends there.
    Empty where they stay in the map (:func:`analytic_boxes`, :func:`analytic_sun`).

    With a ground at y = ``floor`` a box is cut to its part above it (:func:`above_floor`), and left out where
    none is: the floor hides the rest from every point above it, so that part sends no light the picture shows,
    and each light sample lands where it can (the fill box of ``studio`` reaches 32 degrees below the horizon:
    a light sample from the milk truck's rear door met the floor one time in three)."""
    e = scene.environment
    out: dict[str, Any] = {}
    if analytic_boxes(scene) or analytic_sun(scene):
        turn = environment_to_world(mi, e.rotation)
    if analytic_boxes(scene):
        for i, (c, t, b, half, radiance) in enumerate(soft_boxes(e.preset)):
            part = (0.0, half) if floor is None or not CLIP_BOXES else above_floor(c, b, half, floor)
            if part is not None:
                out[f"look_box_{i}"] = _far_light(mi, "rectangle", c, t, b, part[1], radiance * e.strength, turn,
                                                  shift=part[0])
    if analytic_sun(scene):
        _, c, radius, radiance = sun_split(e.preset, _map_file(e))
        t = np.cross([0.0, 1.0, 0.0], c)
        t /= np.linalg.norm(t)
        k = math.tan(math.radians(radius))
        out["look_sun"] = _far_light(mi, "disk", c, t, np.cross(c, t), (k, k), radiance * e.strength, turn,
                                     SUN_DISTANCE)
    return out


def environment_to_world(mi, rotation_degrees: float, yaw: float = 0.0):
    return mi.ScalarTransform4f().rotate([0.0, 1.0, 0.0], rotation_degrees + np.degrees(yaw))


def lowest_point(mesh: NormalizedMesh, track: Track) -> float:
    """The lowest y the normalized mesh reaches over every pose of ``track`` (where the ground goes)."""
    v = np.asarray(mesh.vertices, np.float64)
    low = np.inf
    for m in track.matrix:  # y of every vertex: (row 1 of the rotation) . v + t_y
        low = min(low, float((v @ m[1, :3]).min() + m[1, 3]))
    return low


def reach(mesh: NormalizedMesh, track: Track) -> float:
    """A radius about the origin that the object never leaves over ``track`` (a little over its farthest
    vertex from the origin plus its farthest translation): only what lies inside it can shadow the catcher."""
    r = float(np.linalg.norm(np.asarray(mesh.vertices, np.float64), axis=1).max(initial=0.0))
    t = float(np.linalg.norm(np.asarray(track.matrix, np.float64)[:, :3, 3], axis=1).max(initial=0.0))
    return (r + t) * 1.01 + 1e-3


def catcher_albedo(scene: Scene) -> tuple[float, float, float]:
    """The albedo of a shadow catcher, as the object's reflections and bounce light see it: that of a floor
    which, lit by the environment, looks as bright as the picture shows the floor (the background colour,
    or the map below the horizon), so that a dark backdrop is a dark floor in the reflections too.
    ``ground.color`` without an environment map, or over a transparent background."""
    e, g = scene.environment, scene.ground
    if e is None or e.background == "transparent":
        return g.color
    if e.preset == "flat":
        irradiance, below = math.pi * e.strength, e.strength
    else:
        irradiance, below = floor_light(load(e.preset, None if e.file is None else str(e.file)))
        irradiance, below = irradiance * e.strength, below * e.strength
    shown = float(np.mean(e.color)) if e.background == "color" else below
    a = float(np.clip(math.pi * shown / max(irradiance, 1e-6), 0.02, 0.9))
    return (a, a, a)


def ground_dict(mi, scene: Scene, height: float) -> dict[str, Any]:
    """The ground: a horizontal square at y = ``height``, facing up, id ``ground``: a floor of
    ``ground.color``, or the shadow catcher (of :func:`catcher_albedo`)."""
    to_world = (mi.ScalarTransform4f().translate([0.0, height, 0.0]) @ mi.ScalarTransform4f().rotate([1, 0, 0], -90.0)
                @ mi.ScalarTransform4f().scale(GROUND_HALF_SIZE))
    albedo = catcher_albedo(scene) if scene.ground.mode == "shadow" else scene.ground.color
    return {"type": "rectangle", "id": "ground", "to_world": to_world,
            "bsdf": {"type": "diffuse", "reflectance": _rgb(albedo)}}


def scene_dict(mi, scene: Scene, mesh_shape, emitting: dict[str, Any] | None = None,
               ground_height: float = -1.0, object_reach: float = 0.0) -> dict[str, Any]:
    """The Mitsuba scene description; ``mesh_shape`` is a mesh object or a ply dict, or a dict
    of them by name, and ``emitting`` shapes outside the instance (:func:`object_shapes`);
    ``ground_height`` the y of the ground plane (with ``scene.ground.mode`` other than none);
    ``object_reach`` the radius the object never leaves (:func:`reach`; 0: not known)."""
    shapes = mesh_shape if isinstance(mesh_shape, dict) and "type" not in mesh_shape else {"mesh": mesh_shape}
    c, r = scene.camera, scene.render
    near, far = clip_range(scene)
    kind = r.integrator
    if kind == "lights" and (mi.variant() or "").startswith("scalar"):
        kind = "path"  # a Python integrator runs per sample in Python there: Mitsuba's own, same picture
    integrator: dict[str, Any] = {"type": kind, "max_depth": r.max_depth}
    look = scene.composited
    if r.alpha or look:  # the backdrop seen directly is left out: premultiplied colour over a transparent
        integrator["hide_emitters"] = True  # background (with an environment, the background is composited)
    if scene.ground.mode == "shadow":
        integrator["shadow_catcher"] = True
        if kind == "lights" and object_reach > 0.0:
            integrator["object_reach"] = float(object_reach)
    from . import integrator as lights

    if kind == "lights" and r.denoise == "indirect":  # the light that came by a bounce, an AOV of its own
        integrator["split_indirect"] = True
    split = lights.sky_split(scene) if kind == "lights" else 0
    if split:
        integrator["sky_split"] = split
    env = scene.environment
    procedural = env is not None and env.file is None and env.preset in (*BOXED, *SUNS)
    if kind == "lights" and env is not None:
        if analytic_boxes(scene):
            integrator["env_samples"] = 0  # the map left is a smooth gradient: BSDF samples find it
        elif analytic_sun(scene):  # the map left is a sky without its sun
            integrator["env_samples"] = lights.SKY_SAMPLES if procedural else lights.PHOTO_SKY_SAMPLES
        elif procedural:  # the map follows the object: its soft boxes or its sun stay in it
            integrator["env_samples"] = lights.LIGHTS_IN_MAP_SAMPLES
    aovs = aov_spec(r.passes)
    if aovs:  # the beauty pass is unchanged inside the aov integrator (same rays, same random numbers)
        integrator = {"type": "aov", "aovs": aovs, "beauty": integrator}
    d: dict[str, Any] = {
        "type": "scene",
        "integrator": integrator,
        "sensor": {
            "type": "perspective", "fov": c.fov, "fov_axis": "smaller",
            "near_clip": near, "far_clip": far,
            "to_world": _look_at(mi, eye_position(scene), [0.0, 0.0, 0.0]),
            "film": {"type": "hdrfilm", "width": r.width, "height": r.height,
                     "pixel_format": "rgba" if r.alpha or look else "rgb", "rfilter": {"type": "box"}},
            "sampler": {"type": r.sampler, "sample_count": r.spp},
        },
    }
    if shapes:  # empty when every part of the asset emits
        d["object_group"] = {"type": "shapegroup", **shapes}
        d["object"] = {"type": "instance", "shapegroup": {"type": "ref", "id": "object_group"}}
    d.update(emitting or {})
    if scene.ground.mode != "none":
        d["ground"] = ground_dict(mi, scene, ground_height)
    for i, light in enumerate(scene.lights):
        d[f"light_{i}"] = _light(mi, light)
    if scene.environment is not None:  # after the lights: their order stays the rig's
        floor = None if scene.ground.mode == "none" else ground_height
        d["environment"] = environment_dict(mi, scene, floor=floor, object_reach=object_reach)
        d.update(look_light_dicts(mi, scene, floor))
    return d


def check_scene(mi, scene: Scene, mesh: NormalizedMesh, ground_height: float, size: int, spp: int, faces: int):
    """The fast path's self-check scene: the job's at ``size`` squared and ``spp``, no passes, with every
    k-th face of the mesh (at most ``faces``) in the scene's material (the check is about geometry)."""
    from dataclasses import replace

    step = max(1, -(-len(mesh.faces) // faces))
    r = replace(scene.render, width=size, height=size, spp=spp, passes=(), alpha=False)
    small = replace(mesh, faces=np.ascontiguousarray(mesh.faces[::step]), parts=())
    group, emitting = object_shapes(mi, small, scene)
    return mi.load_dict(scene_dict(mi, replace(scene, render=r), group, emitting, ground_height), parallel=False,
                        optimize=False)
