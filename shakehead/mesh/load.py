"""Mesh loading and auto-framing (trimesh; no Mitsuba).

Any mesh trimesh reads (OBJ, PLY, STL, GLB/GLTF, OFF, ...), in any units and
about any origin, is centred on its bounding-box centre and scaled so that
its farthest vertex lies at distance 1: the normalized mesh fits the unit
sphere in every orientation, and the camera frames that sphere.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import MeshError
from ..motion import rotation
from .orient import Upright, resolve

FORMATS = ("obj", "ply", "stl", "glb", "gltf", "off")


@dataclass(frozen=True, eq=False)
class NormalizedMesh:
    """A triangle mesh inside the unit sphere, centred at the origin.

    Attributes
    ----------
    vertices : (V, 3) float32
    faces : (F, 3) uint32
    normals : (V, 3) float32 or None
        Unit vertex normals for smooth shading, None for flat.
    center : (3,) float64
        The original mesh's bounding-box centre, in its own units.
    scale : float
        Original units per normalized unit (the farthest vertex's distance).
    source : Path
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None
    center: np.ndarray
    scale: float
    source: Path
    upright: Upright | None = None  # how the asset was stood upright (mesh.up, mesh.front)

    @property
    def digest(self) -> str:
        """sha256 (hex) of what is rendered: vertices, faces and normals."""
        h = hashlib.sha256()
        for a in (self.vertices, self.faces, self.normals):
            h.update(b"-" if a is None else np.ascontiguousarray(a).tobytes())
        return h.hexdigest()


def _read(path: Path):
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
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as err:  # trimesh raises many types for a broken file
        raise MeshError(f"{path}: cannot read mesh ({type(err).__name__}: {err})") from err
    if not isinstance(mesh, trimesh.Trimesh):
        raise MeshError(f"{path}: holds no triangle mesh")
    return mesh


def load_mesh(path: str | Path, orientation: np.ndarray | None = None, euler_order: str = "xyz",
              smooth: bool = True, up: str = "auto", front: str | float = "auto") -> NormalizedMesh:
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

    Raises
    ------
    MeshError
        If the file is missing, empty, unreadable, has no faces, has
        non-finite vertices or has zero extent.
    """
    path = Path(path)
    turned = orientation is not None and bool(np.any(orientation))
    try:
        upright = resolve(path, up, front, as_stored=turned)
    except ValueError as err:
        raise MeshError(f"{path}: {err}") from err
    mesh = _read(path)
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    if len(f) == 0 or len(v) == 0:
        raise MeshError(f"{path}: mesh has no faces (a point cloud or an empty mesh?)")
    if not np.all(np.isfinite(v)):
        bad = int(np.count_nonzero(~np.isfinite(v).all(axis=1)))
        raise MeshError(f"{path}: {bad} vertices are not finite (NaN or inf)")
    if f.min() < 0 or f.max() >= len(v):
        raise MeshError(f"{path}: face indices out of range 0..{len(v) - 1}")
    used = np.unique(f)
    lo, hi = v[used].min(axis=0), v[used].max(axis=0)
    center = (lo + hi) / 2.0
    v = v - center
    scale = float(np.sqrt(np.max(np.sum(v[used] ** 2, axis=1))))
    if not scale > 0.0:
        raise MeshError(f"{path}: mesh has zero extent (all vertices in one point)")
    v /= scale
    if not upright.is_identity:
        v = v @ upright.matrix.T
    if turned:
        r = rotation.quaternion_to_matrix(rotation.euler_to_quaternion(orientation, euler_order))[0]
        v = v @ r.T
    normals = None
    if smooth:
        normals = _vertex_normals(v, f)
    return NormalizedMesh(vertices=v.astype(np.float32), faces=f.astype(np.uint32),
                          normals=normals, center=center, scale=scale, source=path, upright=upright)


def _vertex_normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals; (0, 0, 1) for isolated vertices."""
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])  # length = 2 * area
    n = np.stack([sum(np.bincount(f[:, k], weights=fn[:, c], minlength=len(v)) for k in range(3))
                  for c in range(3)], axis=1)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.where(length > 0, n / np.where(length > 0, length, 1.0), np.array([0.0, 0.0, 1.0]))
    return n.astype(np.float32)
