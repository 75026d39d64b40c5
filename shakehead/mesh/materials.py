"""An asset's own look: trimesh visuals -> frozen material values (pure trimesh and numpy; no Mitsuba).

What a geometry carries becomes an :class:`AssetMaterial` (glTF metallic-roughness
terms; OBJ/MTL via trimesh's ``to_pbr``) and per-vertex UVs:

- a glTF PBR material: base colour factor and texture, metallic-roughness,
  normal map, emissive, alpha mode, double-sided;
- an OBJ/MTL material: Kd (linear, as Blender reads it) and map_Kd (trimesh's
  ``SimpleMaterial``); trimesh's grey stand-in for an OBJ without one is no material;
- vertex colours (PLY, glTF COLOR_0) and face colours: baked into a float
  colour atlas, one 2x2-texel cell per face whose bilinear lookup inside the
  face is exactly the linear interpolation of its corners' colours. A UV
  texture is shaded right inside a moved Mitsuba instance, where a vertex
  ``mesh_attribute`` is not (Mitsuba 3.9).

UVs are stored in trimesh's convention (origin bottom-left); the Mitsuba side
flips v. Colours here are linear unless named ``srgb``.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, fields

import numpy as np

from .. import srgb


@dataclass(frozen=True, eq=False)
class Texture:
    """An image map: (H, W, C) uint8 (C = 1..4), as in the file (sRGB for colour maps), read-only.

    ``linear``: (H, W, C) float32 linear values instead (the colour atlas); ``pixels`` then is None.
    """

    name: str
    pixels: np.ndarray | None = None
    linear: np.ndarray | None = None

    def update(self, h) -> None:
        h.update(self.name.encode())
        for a in (self.pixels, self.linear):
            h.update(b"-" if a is None else (str(a.shape) + a.dtype.str).encode() + np.ascontiguousarray(a).tobytes())


@dataclass(frozen=True, eq=False)
class AssetMaterial:
    """A geometry's own material in glTF metallic-roughness terms; factors linear."""

    name: str = ""
    base_color: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)  # RGBA factor
    base_texture: Texture | None = None
    metallic: float = 0.0
    roughness: float = 1.0
    metallic_roughness_texture: Texture | None = None  # G: roughness, B: metallic (glTF)
    normal_texture: Texture | None = None  # tangent space, +Y up (glTF)
    emissive: tuple[float, float, float] = (0.0, 0.0, 0.0)
    emissive_texture: Texture | None = None
    alpha_mode: str = "OPAQUE"  # OPAQUE | MASK | BLEND
    alpha_cutoff: float = 0.5
    double_sided: bool = False

    @property
    def textures(self) -> tuple[Texture, ...]:
        return tuple(t for t in (self.base_texture, self.metallic_roughness_texture, self.normal_texture,
                                 self.emissive_texture) if t is not None)

    @property
    def emits(self) -> bool:
        return any(self.emissive) and (self.emissive_texture is not None or max(self.emissive) > 0)

    def update(self, h) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, Texture):
                v.update(h)
            else:
                h.update(repr(v).encode())


srgb_to_linear = srgb.to_linear  # sRGB-encoded values in [0, 1] -> linear


def _texture(image, name: str, warn) -> Texture | None:
    """A PIL image (or None) -> Texture; an unreadable one warns and gives None."""
    if image is None:
        return None
    try:
        a = np.asarray(image.convert("RGBA") if image.mode in ("P", "PA", "LA", "I", "I;16", "F") else image)
        if a.dtype != np.uint8:
            a = np.asarray(image.convert("RGBA"))
    except Exception as err:  # PIL raises many types for a truncated or odd file
        warn(f"texture {name or '(embedded)'} is unreadable ({type(err).__name__}: {err}); using the scene's material")
        return None
    a = a.reshape(a.shape[0], a.shape[1], -1).copy()
    a.setflags(write=False)
    return Texture(name=name, pixels=a)


def _image_name(image) -> str:
    return str(getattr(image, "filename", "") or getattr(image, "info", {}).get("name", "") or "")


def from_pbr(mat, warn, name: str = "") -> AssetMaterial:
    """A trimesh PBRMaterial (or SimpleMaterial, via ``to_pbr``) -> AssetMaterial."""
    name = str(getattr(mat, "name", "") or name)
    if not hasattr(mat, "baseColorFactor") and hasattr(mat, "to_pbr"):  # an MTL: Kd (linear, as Blender reads it)
        mat = mat.to_pbr()

    def tex(attr: str) -> Texture | None:
        img = getattr(mat, attr, None)
        return _texture(img, _image_name(img), warn) if img is not None else None

    base = np.ones(4) if mat.baseColorFactor is None else np.asarray(mat.baseColorFactor).ravel()
    base = base / 255.0 if base.dtype.kind in "iu" else base.astype(np.float64)  # trimesh keeps uint8 RGBA
    base = tuple(float(x) for x in (*base[:3], base[3] if len(base) > 3 else 1.0))
    emissive = mat.emissiveFactor
    emissive = (0.0, 0.0, 0.0) if emissive is None else tuple(float(x) for x in np.asarray(emissive, float).ravel()[:3])

    def factor(v, default: float) -> float:
        return default if v is None else float(v)

    return AssetMaterial(
        name=name, base_color=base, base_texture=tex("baseColorTexture"),
        metallic=factor(mat.metallicFactor, 1.0 if mat.metallicRoughnessTexture is not None else 0.0),
        roughness=factor(mat.roughnessFactor, 1.0),
        metallic_roughness_texture=tex("metallicRoughnessTexture"), normal_texture=tex("normalTexture"),
        emissive=emissive, emissive_texture=tex("emissiveTexture"),
        alpha_mode=str(mat.alphaMode or "OPAQUE").upper(), alpha_cutoff=factor(mat.alphaCutoff, 0.5),
        double_sided=bool(mat.doubleSided))


def _invented(mat) -> bool:
    """trimesh's stand-in for a file that names no material (an OBJ with UVs but no MTL): plain grey 102."""
    grey = [102, 102, 102, 255]
    if hasattr(mat, "baseColorFactor") or not np.array_equal(np.asarray(getattr(mat, "diffuse", [])).ravel(), grey):
        return False
    image = getattr(mat, "image", None)  # none, or a tiny image of that grey
    return image is None or (max(image.size) <= 4
                             and np.all(np.abs(np.asarray(image.convert("RGBA"), dtype=int) - grey) <= 3))


def color_atlas(corner_colors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-face corner colours -> a float atlas and per-corner UVs.

    Parameters
    ----------
    corner_colors : (F, 3, 3) float
        Linear RGB of each face's three corners.

    Returns
    -------
    atlas : (H, W, 3) float32
        2x2 texels per face: c0, c1, c2 and c1 + c2 - c0, so that bilinear
        filtering inside the face is exactly linear in the corners.
    uv : (F, 3, 2) float64
        Each corner on its texel's centre, trimesh convention (v up from the bottom).
    """
    f = len(corner_colors)
    cols = int(np.ceil(np.sqrt(f)))
    rows = int(np.ceil(f / cols))
    c = np.asarray(corner_colors, dtype=np.float64)
    atlas = np.zeros((2 * rows, 2 * cols, 3))
    i = np.arange(f)
    r0, q0 = 2 * (i // cols), 2 * (i % cols)  # top-left texel of each cell (row, column; rows from the top)
    atlas[r0, q0], atlas[r0, q0 + 1], atlas[r0 + 1, q0] = c[:, 0], c[:, 1], c[:, 2]
    atlas[r0 + 1, q0 + 1] = c[:, 1] + c[:, 2] - c[:, 0]
    w, h = 2 * cols, 2 * rows
    u = np.stack([q0 + 0.5, q0 + 1.5, q0 + 0.5], axis=1) / w
    v_top = np.stack([r0 + 0.5, r0 + 0.5, r0 + 1.5], axis=1) / h  # from the top row
    uv = np.stack([u, 1.0 - v_top], axis=2)
    return atlas.astype(np.float32), uv


def extract(geom, warn, srgb_vertex_colors: bool = True):
    """A trimesh geometry's own look.

    Returns
    -------
    (material, uv, unwelded) : (AssetMaterial or None, (V, 2) float64 or None, bool)
        None when the geometry has no material of its own. ``unwelded`` means the
        UVs are per face corner ((3F, 2)): the caller splits the vertices (colour atlas).
    """
    vis = getattr(geom, "visual", None)
    kind = getattr(vis, "kind", None)
    if kind == "texture":
        mat = getattr(vis, "material", None)
        if mat is None or _invented(mat):
            return None, None, False
        uv = None if vis.uv is None or len(vis.uv) != len(geom.vertices) else np.asarray(vis.uv, dtype=np.float64)
        m = from_pbr(mat, warn)
        if uv is None:  # textures cannot be placed: keep the factors only
            m = AssetMaterial(name=m.name, base_color=m.base_color, metallic=m.metallic, roughness=m.roughness,
                              emissive=m.emissive, alpha_mode=m.alpha_mode, alpha_cutoff=m.alpha_cutoff,
                              double_sided=m.double_sided)
        return m, uv, False
    if kind in ("vertex", "face"):
        faces = np.asarray(geom.faces)
        if kind == "vertex":
            rgba = np.asarray(vis.vertex_colors, dtype=np.float64)[faces] / 255.0  # (F, 3, 4)
        else:
            rgba = np.repeat((np.asarray(vis.face_colors, dtype=np.float64) / 255.0)[:, None], 3, axis=1)
        rgb = srgb_to_linear(rgba[..., :3]) if srgb_vertex_colors or kind == "face" else rgba[..., :3]
        atlas, uv = color_atlas(rgb)
        atlas.setflags(write=False)
        alpha = float(rgba[..., 3].mean())
        m = AssetMaterial(name=f"{kind} colours", base_texture=Texture(name=f"{kind} colours", linear=atlas),
                          roughness=0.5, alpha_mode="BLEND" if alpha < 0.999 else "OPAQUE",
                          base_color=(1.0, 1.0, 1.0, alpha))
        return m, uv.reshape(-1, 2), True
    return None, None, False


_MTL_MAPS = ("map_kd", "map_ka", "map_ks", "map_d", "map_bump", "bump", "norm", "map_ke", "map_pr", "map_pm")


def _image_problem(path, named_in: str) -> str | None:
    if not path.is_file():
        return f"texture {path.name} (named in {named_in}) is missing"
    try:
        from PIL import Image

        with Image.open(path) as im:
            im.load()
    except Exception as err:  # PIL raises many types for a broken image
        return f"texture {path.name} (named in {named_in}) is unreadable ({type(err).__name__})"
    return None


def texture_problems(path) -> list[str]:
    """Missing or unreadable image files an OBJ's MTL or a .gltf names, one line each (trimesh just drops them)."""
    import json
    from pathlib import Path
    from urllib.parse import unquote

    path = Path(path)
    ext, found = path.suffix.lower(), []
    try:
        if ext == ".obj":
            libs = [line.split(None, 1)[1].strip() for line in path.read_text(errors="replace").splitlines()
                    if line.startswith("mtllib") and len(line.split(None, 1)) > 1]
            for lib in libs:
                mtl = path.parent / lib
                if not mtl.is_file():
                    found.append(f"material library {lib} is missing")
                    continue
                for line in mtl.read_text(errors="replace").splitlines():
                    words = line.split()
                    if len(words) > 1 and words[0].lower() in _MTL_MAPS:
                        rest = line.strip().split(None, 1)[1]  # a name with spaces, or options then a name
                        name = rest if (mtl.parent / rest).is_file() else words[-1]
                        found.append(_image_problem(mtl.parent / name, mtl.name))
        elif ext == ".gltf":
            for image in json.loads(path.read_text()).get("images", []):
                uri = image.get("uri", "")
                if uri and not uri.startswith("data:"):
                    found.append(_image_problem(path.parent / unquote(uri), path.name))
    except (OSError, ValueError, AttributeError):
        return found  # the mesh reader reports a broken file itself
    return sorted({p for p in found if p})


def digest(h: hashlib._Hash, materials) -> None:
    """Feed materials (AssetMaterial or None each) into a hash."""
    for m in materials:
        h.update(b"none" if m is None else b"material")
        if m is not None:
            m.update(h)
