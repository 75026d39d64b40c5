"""``--export-mitsuba PATH``: one frame's scene as Mitsuba XML plus a PLY mesh.

The file is what :class:`shakehead.render.renderer.Renderer` renders, written so that
Mitsuba alone can render and compare it: ``mi.render(mi.load_file(PATH),
seed=SEED)`` with the frame's seed (noted in the XML); loaded with
``parallel=False, optimize=False`` it is shakehead's frame to float rounding.

shakehead's ``lights`` integrator is a Python plugin that Mitsuba alone does
not know: the XML names Mitsuba's ``path`` instead (same ``max_depth``), whose
picture converges to the same image (``lights`` is unbiased) with more noise
at the same spp. ``shakehead.render.integrator.register(mi)`` before
``mi.load_file`` and ``type="lights"`` in the XML give shakehead's frame
exactly. A denoiser is never part of the XML (the raw render is).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np

from ..files import atomic_path, write_text
from ..mesh.load import NormalizedMesh
from ..scene.model import Scene
from .mitsuba_scene import mesh_bsdf, scene_dict

# plugin type -> XML tag
_TAGS = {
    "path": "integrator", "lights": "integrator", "perspective": "sensor", "hdrfilm": "film", "box": "rfilter",
    "ldsampler": "sampler", "independent": "sampler", "stratified": "sampler",
    "multijitter": "sampler", "orthogonal": "sampler",
    "shapegroup": "shape", "instance": "shape", "ply": "shape", "rectangle": "shape",
    "diffuse": "bsdf", "plastic": "bsdf", "roughplastic": "bsdf", "principled": "bsdf", "twosided": "bsdf",
    "area": "emitter", "point": "emitter", "constant": "emitter", "directional": "emitter",
}
_POINTS = {"position": "point", "direction": "vector"}


def _num(v: float) -> str:
    return repr(float(v))


def _element(name: str, value: Any, indent: str, mi) -> list[str]:
    """One XML element for a dict entry ``name: value``."""
    attr = f" name={quoteattr(name)}"
    if isinstance(value, dict):
        if value["type"] == "rgb":
            return [f'{indent}<rgb{attr} value="{", ".join(_num(x) for x in value["value"])}"/>']
        if value["type"] == "ref":
            return [f'{indent}<ref id={quoteattr(value["id"])}/>']
        return _plugin(value, indent, mi, ident=None)
    if isinstance(value, mi.ScalarTransform4f):
        m = np.array(value.matrix, dtype=np.float64).ravel()
        return [f"{indent}<transform{attr}>", f'{indent}  <matrix value="{" ".join(_num(x) for x in m)}"/>',
                f"{indent}</transform>"]
    if isinstance(value, bool):
        return [f'{indent}<boolean{attr} value="{str(value).lower()}"/>']
    if isinstance(value, int):
        return [f'{indent}<integer{attr} value="{value}"/>']
    if isinstance(value, float):
        return [f'{indent}<float{attr} value="{_num(value)}"/>']
    if isinstance(value, str):
        return [f"{indent}<string{attr} value={quoteattr(value)}/>"]
    if isinstance(value, (list, tuple)) and len(value) == 3 and name in _POINTS:
        x, y, z = (_num(c) for c in value)
        return [f'{indent}<{_POINTS[name]}{attr} x="{x}" y="{y}" z="{z}"/>']
    raise TypeError(f"cannot write {name}={value!r} as Mitsuba XML")


def _plugin(d: dict[str, Any], indent: str, mi, ident: str | None) -> list[str]:
    tag = _TAGS[d["type"]]
    head = f'{indent}<{tag} type={quoteattr(d["type"])}' + (f" id={quoteattr(ident)}" if ident else "")
    body = []
    for k, v in d.items():
        if k == "type":
            continue
        if isinstance(v, dict) and v.get("type") in _TAGS and tag == "shape" and d["type"] == "shapegroup":
            body += _plugin(v, indent + "  ", mi, ident=k)
        else:
            body += _element(k, v, indent + "  ", mi)
    return [head + ">", *body, f"{indent}</{tag}>"] if body else [head + "/>"]


def to_xml(d: dict[str, Any], mi, comment: str = "") -> str:
    """A Mitsuba scene dict (as built by :func:`shakehead.render.mitsuba_scene.scene_dict`) -> XML text."""
    lines = ['<?xml version="1.0" encoding="utf-8"?>']
    if comment:
        lines.append(f"<!-- {comment} -->")
    lines.append('<scene version="3.0.0">')
    for k, v in d.items():
        if k != "type":
            lines += _plugin(v, "  ", mi, ident=k)
    lines.append("</scene>")
    return "\n".join(lines) + "\n"


def export_mitsuba(scene: Scene, mesh: NormalizedMesh, matrix: np.ndarray, seed: int, path: Path, mi) -> Path:
    """Write ``path`` (XML) and ``<stem>.ply`` beside it for the object under ``matrix``.

    ``mi`` is the mitsuba module with a variant set. Returns the PLY's path.
    """
    import trimesh

    path = Path(path)
    ply = path.with_suffix(".ply")
    tm = trimesh.Trimesh(vertices=mesh.vertices, faces=mesh.faces, process=False,
                         vertex_normals=mesh.normals if mesh.normals is not None else None)
    with atomic_path(ply) as tmp:
        tmp.write_bytes(trimesh.exchange.ply.export_ply(tm, encoding="binary",
                                                        vertex_normal=mesh.normals is not None))
    shape = {"type": "ply", "filename": ply.name, "face_normals": mesh.normals is None,
             "bsdf": mesh_bsdf(scene, mesh.is_closed)}
    d = scene_dict(mi, scene, shape)
    d["object"]["to_world"] = mi.ScalarTransform4f(np.asarray(matrix, dtype=np.float64).tolist())
    note = (f"shakehead scene '{scene.name}', frame 0. mi.render(mi.load_file(PATH, parallel=False, "
            f"optimize=False), seed={int(seed)}) matches shakehead's frame 0 (the loader's defaults may "
            f"order the lights differently: the same picture, other noise)")
    if d["integrator"]["type"] == "lights":
        d["integrator"]["type"] = "path"
        note += (". shakehead renders this with its 'lights' integrator (every light sampled at each vertex), "
                 "a Python plugin: Mitsuba's 'path' here converges to the same picture with more noise; "
                 "shakehead.render.integrator.register(mi) and type='lights' give shakehead's frame exactly")
    if scene.render.denoise != "none":
        note += f". shakehead also denoises its frames ({scene.render.denoise}); this file renders the raw frame"
    write_text(path, to_xml(d, mi, note))
    return ply
