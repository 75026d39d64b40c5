"""Mesh loading and auto-framing (trimesh; no Mitsuba).

Any mesh trimesh reads (OBJ, PLY, STL, GLB/GLTF, OFF, ...), in any units and
about any origin, is centred on its bounding-box centre and scaled so that
its farthest vertex lies at distance 1: the normalized mesh fits the unit
sphere in every orientation, and the camera frames that sphere. A file of
several geometries (a glTF scene) keeps each with its node transform; all of
them are framed together and move as one. With ``materials`` each geometry
keeps its own look (:mod:`.materials`) as a :class:`MeshPart`.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from ..errors import MeshError
from ..motion import rotation
from . import materials as mats
from .materials import AssetMaterial
from .orient import Upright, resolve
from .stats import mesh_stats

FORMATS = ("obj", "ply", "stl", "glb", "gltf", "off")


@dataclass(frozen=True, eq=False)
class MeshPart:
    """One geometry of an asset with its own material, in normalized coordinates.

    Attributes
    ----------
    vertices : (V, 3) float32
    faces : (F, 3) uint32
    normals : (V, 3) float32 or None
    uv : (V, 2) float32 or None
        Texture coordinates, trimesh's convention (origin bottom-left).
    material : AssetMaterial or None
        None: the scene's material.
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None
    uv: np.ndarray | None
    material: AssetMaterial | None

    @cached_property
    def is_closed(self) -> bool:
        """:func:`closed` of the part's faces, found once (the render key and the scene builder both ask)."""
        return closed(self.faces)


@dataclass(frozen=True, eq=False)
class NormalizedMesh:
    """A triangle mesh inside the unit sphere, centred at the origin.

    Attributes
    ----------
    vertices : (V, 3) float32
        Every geometry's vertices, concatenated.
    faces : (F, 3) uint32
    normals : (V, 3) float32 or None
        Unit vertex normals for smooth shading, None for flat.
    center : (3,) float64
        The original mesh's bounding-box centre, in its own units.
    scale : float
        Original units per normalized unit (the farthest vertex's distance).
    source : Path
    upright : Upright
        How the asset was stood upright (mesh.up, mesh.front).
    parts : tuple of MeshPart
        The geometries with their own materials; empty when none has one (or
        materials are not wanted): then the whole mesh wears the scene's material.
    geometries : int
        Geometries in the file.
    warnings : tuple of str
        One line per problem that was worked around (a missing texture, ...).
    stats : dict
        :func:`shakehead.mesh.stats.mesh_stats` of the file (not part of the digest).
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None
    center: np.ndarray
    scale: float
    source: Path
    upright: Upright | None = None
    parts: tuple[MeshPart, ...] = ()
    geometries: int = 1
    warnings: tuple[str, ...] = ()
    stats: dict = field(default_factory=dict)

    @property
    def materials(self) -> tuple[AssetMaterial, ...]:
        """The distinct asset materials in use."""
        out: list[AssetMaterial] = []
        for p in self.parts:
            if p.material is not None and all(p.material is not m for m in out):
                out.append(p.material)
        return tuple(out)

    @cached_property
    def is_closed(self) -> bool:
        """:func:`closed` of the whole mesh's faces, found once (the render key and the scene builder both ask)."""
        return closed(self.faces)

    @property
    def open_in_scene_material(self) -> bool:
        """Whether a geometry that wears the scene's material (the whole mesh, or a part without a material of
        its own) is open (not :func:`closed`): the renderer makes that material two-sided there."""
        if not self.parts:
            return not self.is_closed
        return any(p.material is None and not p.is_closed for p in self.parts)

    @property
    def digest(self) -> str:
        """sha256 (hex) of what is rendered: vertices, faces and normals, and the parts' UVs and materials."""
        h = hashlib.sha256()
        for a in (self.vertices, self.faces, self.normals):
            h.update(b"-" if a is None else np.ascontiguousarray(a).tobytes())
        for p in self.parts:
            for a in (p.vertices, p.faces, p.normals, p.uv):
                h.update(b"-" if a is None else np.ascontiguousarray(a).tobytes())
            mats.digest(h, [p.material])
        return h.hexdigest()


def closed(faces: np.ndarray) -> bool:
    """Whether every edge of the triangles ``faces`` (F, 3) is shared by exactly two of them (by vertex index):
    a closed surface, never seen from behind (trimesh's watertightness test; no faces: not closed)."""
    from trimesh.geometry import faces_to_edges
    from trimesh.graph import is_watertight

    f = np.asarray(faces, np.int64).reshape(-1, 3)
    return len(f) > 0 and is_watertight(faces_to_edges(f))[0]


def _read(path: Path) -> list:
    """The file's triangle geometries, each with its scene-graph transform applied."""
    import trimesh

    if not path.exists():
        raise MeshError(f"{path}: mesh file not found")
    if path.is_dir():
        raise MeshError(f"{path}: is a folder, not a mesh file")
    if path.stat().st_size == 0:
        raise MeshError(f"{path}: mesh file is empty")
    ext = path.suffix.lower().lstrip(".")
    if ext not in trimesh.available_formats():
        raise MeshError(f"{path}: unknown mesh format '.{ext}'; use one of {', '.join(FORMATS)}")
    try:
        loaded = trimesh.load(path, process=False)
        geoms = loaded.dump() if isinstance(loaded, trimesh.Scene) else [loaded]
    except Exception as err:  # trimesh raises many types for a broken file
        raise MeshError(f"{path}: cannot read mesh ({type(err).__name__}: {err})") from err
    geoms = [g for g in geoms if isinstance(g, trimesh.Trimesh)]
    if not geoms:
        raise MeshError(f"{path}: holds no triangle mesh")
    geoms = [g for g in geoms if len(g.faces) and len(g.vertices)]
    if not geoms:
        raise MeshError(f"{path}: mesh has no faces (a point cloud or an empty mesh?)")
    return geoms


def load_mesh(path: str | Path, orientation: np.ndarray | None = None, euler_order: str = "xyz",
              smooth: bool = True, up: str = "auto", front: str | float = "auto",
              materials: bool = False) -> NormalizedMesh:
    """Read, check and normalize a mesh file.

    Parameters
    ----------
    path : str or Path
    orientation : (3,) float, optional
        Euler angles (radians, ``euler_order``) baked into the normalized mesh,
        e.g. to turn a Z-up scan upright.
    smooth : bool
        Compute area-weighted vertex normals for smooth shading.
    up, front : str or float
        The asset's up axis and front (see :func:`shakehead.mesh.orient.resolve`): the mesh is
        turned so that they point along +Y and +Z, before ``orientation``. "auto" goes by the
        file format, unless ``orientation`` is non-zero (then the mesh is taken as stored).
    materials : bool
        Keep each geometry's own material (``material.source = "asset"``) as :attr:`NormalizedMesh.parts`.

    Raises
    ------
    MeshError
        If the file is missing, empty, unreadable, has no faces, has
        non-finite vertices or has zero extent. A missing or unreadable
        texture is not an error: it is a warning, and the scene's material.
    """
    path = Path(path)
    turned = orientation is not None and bool(np.any(orientation))
    try:
        upright = resolve(path, up, front, as_stored=turned)
    except ValueError as err:
        raise MeshError(f"{path}: {err}") from err
    geoms = _read(path)
    vs = [np.asarray(g.vertices, dtype=np.float64) for g in geoms]
    fs = [np.asarray(g.faces, dtype=np.int64) for g in geoms]
    for v, f in zip(vs, fs, strict=True):
        if not np.all(np.isfinite(v)):
            bad = int(np.count_nonzero(~np.isfinite(v).all(axis=1)))
            raise MeshError(f"{path}: {bad} vertices are not finite (NaN or inf)")
        if f.min() < 0 or f.max() >= len(v):
            raise MeshError(f"{path}: face indices out of range 0..{len(v) - 1}")
    used = np.concatenate([v[np.unique(f)] for v, f in zip(vs, fs, strict=True)])
    lo, hi = used.min(axis=0), used.max(axis=0)
    center = (lo + hi) / 2.0
    scale = float(np.sqrt(np.max(np.sum((used - center) ** 2, axis=1))))
    if not scale > 0.0:
        raise MeshError(f"{path}: mesh has zero extent (all vertices in one point)")
    r = None
    if turned:
        r = rotation.quaternion_to_matrix(rotation.euler_to_quaternion(orientation, euler_order))[0]

    def place(v: np.ndarray, offset: bool = True) -> np.ndarray:
        if offset:
            v = v - center
            v /= scale
        if not upright.is_identity:
            v = v @ upright.matrix.T
        if r is not None:
            v = v @ r.T
        return v

    warnings: list[str] = []
    looks = _looks(path, geoms, warnings) if materials else [(None, None, False)] * len(geoms)
    parts: tuple[MeshPart, ...] = ()
    if any(m is not None for m, _, _ in looks):
        parts = tuple(_part(place(v), f, g, look, smooth, place) for v, f, g, look in zip(vs, fs, geoms, looks,
                                                                                          strict=True))
        v = np.concatenate([p.vertices for p in parts]).astype(np.float64)
        offsets = np.cumsum([0] + [len(p.vertices) for p in parts[:-1]])
        f = np.concatenate([p.faces.astype(np.int64) + o for p, o in zip(parts, offsets, strict=True)])
    else:
        offsets = np.cumsum([0] + [len(x) for x in vs[:-1]])
        v = place(np.concatenate(vs) if len(vs) > 1 else vs[0])
        f = np.concatenate([x + o for x, o in zip(fs, offsets, strict=True)]) if len(fs) > 1 else fs[0]
    if len(f) == 0 or len(v) == 0:
        raise MeshError(f"{path}: mesh has no faces (a point cloud or an empty mesh?)")
    normals = None
    if smooth:
        normals = (np.concatenate([p.normals for p in parts]) if parts and all(p.normals is not None for p in parts)
                   else _vertex_normals(v, f))
    own = [p.material for p in parts if p.material is not None]
    distinct = {id(m): m for m in own}.values()
    stats = mesh_stats(geoms, materials=len(distinct),
                       textures=len({id(t) for m in distinct for t in m.textures}))
    return NormalizedMesh(vertices=v.astype(np.float32), faces=f.astype(np.uint32),
                          normals=normals, center=center, scale=scale, source=path, upright=upright,
                          parts=parts, geometries=len(geoms), warnings=tuple(warnings), stats=stats)


def _looks(path: Path, geoms: list, warnings: list[str]) -> list:
    """(material, uv, unwelded) per geometry; every geometry the scene's material if a texture is bad."""
    problems = mats.texture_problems(path)
    looks = [mats.extract(g, problems.append, srgb_vertex_colors=path.suffix.lower() not in (".glb", ".gltf"))
             for g in geoms]
    if problems:
        warnings.extend(f"{path.name}: {p}; using the scene's material" for p in problems)
        return [(None, None, False)] * len(geoms)
    return looks


def _part(v: np.ndarray, f: np.ndarray, geom, look, smooth: bool, place) -> MeshPart:
    material, uv, unwelded = look
    normals = None
    if unwelded:  # a colour atlas: UVs per face corner, so every corner gets its own vertex
        if smooth:  # smooth, except across creases sharper than 60 degrees (a cube stays a cube)
            fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
            fn /= np.where(np.linalg.norm(fn, axis=1, keepdims=True) > 0, np.linalg.norm(fn, axis=1, keepdims=True), 1)
            corner = _vertex_normals(v, f)[f]  # (F, 3, 3)
            sharp = np.einsum("fkc,fc->fk", corner, fn) < 0.5
            corner[sharp] = np.repeat(fn[:, None], 3, axis=1)[sharp]
            normals = corner.reshape(-1, 3).astype(np.float32)
        v, f = v[f].reshape(-1, 3), np.arange(3 * len(f), dtype=np.int64).reshape(-1, 3)
    elif smooth:
        # trimesh's vertex normals: the file's own where it has them (hard edges stay hard), else
        # trimesh's angle-weighted ones; they turn like the mesh
        own = geom.vertex_normals
        if np.shape(own) == v.shape and np.all(np.isfinite(own)):
            n = place(np.asarray(own, dtype=np.float64), offset=False)
            length = np.linalg.norm(n, axis=1, keepdims=True)
            normals = np.where(length > 0, n / np.where(length > 0, length, 1.0), [0.0, 0.0, 1.0]).astype(np.float32)
        else:
            normals = _vertex_normals(v, f)
    return MeshPart(vertices=v.astype(np.float32), faces=f.astype(np.uint32), normals=normals,
                    uv=None if uv is None else uv.astype(np.float32), material=material)


def _vertex_normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals; (0, 0, 1) for isolated vertices."""
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])  # length = 2 * area
    n = np.stack([sum(np.bincount(f[:, k], weights=fn[:, c], minlength=len(v)) for k in range(3))
                  for c in range(3)], axis=1)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.where(length > 0, n / np.where(length > 0, length, 1.0), np.array([0.0, 0.0, 1.0]))
    return n.astype(np.float32)
