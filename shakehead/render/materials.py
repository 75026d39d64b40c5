"""An asset's own materials in Mitsuba: :class:`~shakehead.mesh.materials.AssetMaterial` -> BSDF dicts.

glTF metallic-roughness maps onto ``principled`` (``roughplastic`` cannot take
a texture colour); a normal map wraps it in ``normalmap``, double-sided in
``twosided``, alpha MASK/BLEND in ``mask``. Colour maps are uint8
``mi.Bitmap`` (sRGB: base colour, emissive), data maps (metallic-roughness,
normals, opacity) float and ``raw``. trimesh's UV origin is bottom-left and
Mitsuba samples v = 0 at the top row, so the mesh's v is flipped
(:func:`mitsuba_uv`). Mitsuba does not instance emitters: emissive parts are
rendered by a world-space copy of the part that the renderer moves each frame
(:func:`emitter_dict`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..mesh.materials import AssetMaterial, Texture, srgb_to_linear


def mitsuba_uv(uv: np.ndarray) -> np.ndarray:
    """(V, 2) trimesh UVs (v up from the bottom) -> Mitsuba's (v down from the top), float32."""
    out = np.array(uv, dtype=np.float32)
    out[:, 1] = 1.0 - out[:, 1]
    return out


def _bitmap(mi, a: np.ndarray, raw: bool, filter_type: str = "bilinear") -> dict[str, Any]:
    a = np.array(a, order="C")  # a writable copy: mi.Bitmap refuses read-only arrays
    return {"type": "bitmap", "bitmap": mi.Bitmap(a), "raw": raw, "filter_type": filter_type}


def _channels(tex: Texture) -> np.ndarray:
    """(H, W, C) linear float of a texture (sRGB uint8 decoded)."""
    if tex.linear is not None:
        return np.asarray(tex.linear, dtype=np.float32)
    return srgb_to_linear(tex.pixels / 255.0).astype(np.float32)


def _base_color(mi, m: AssetMaterial) -> dict[str, Any]:
    factor = np.asarray(m.base_color[:3], dtype=np.float64)
    t = m.base_texture
    if t is None:
        return {"type": "rgb", "value": factor.tolist()}
    if t.linear is None and np.all(factor == 1.0):
        rgb = t.pixels[..., :3] if t.pixels.shape[2] >= 3 else np.repeat(t.pixels[..., :1], 3, axis=2)
        return _bitmap(mi, rgb, raw=False)  # uint8: Mitsuba decodes sRGB itself
    lin = _channels(t)
    rgb = lin[..., :3] if lin.shape[2] >= 3 else np.repeat(lin[..., :1], 3, axis=2)
    return _bitmap(mi, (rgb * factor).astype(np.float32), raw=True)


def _data(mi, tex: Texture, channel: int, factor: float) -> dict[str, Any]:
    a = tex.pixels[..., min(channel, tex.pixels.shape[2] - 1)].astype(np.float32) / 255.0 * factor
    return _bitmap(mi, a[..., None], raw=True)


def _alpha(m: AssetMaterial) -> np.ndarray | None:
    """(H, W) float32 opacity (1 x 1 for a constant), None when opaque."""
    if m.alpha_mode not in ("MASK", "BLEND"):
        return None
    t, a = m.base_texture, float(m.base_color[3])
    if t is not None and t.pixels is not None and t.pixels.shape[2] in (2, 4):
        alpha = t.pixels[..., -1].astype(np.float32) / 255.0 * a
    else:
        alpha = np.full((1, 1), a, dtype=np.float32)
    if m.alpha_mode == "MASK":
        alpha = (alpha >= m.alpha_cutoff).astype(np.float32)
    return None if np.all(alpha >= 1.0) else alpha


def _opacity(mi, m: AssetMaterial) -> dict[str, Any] | float | None:
    alpha = _alpha(m)
    if alpha is None:
        return None
    if alpha.size == 1:
        return float(alpha.ravel()[0])
    return _bitmap(mi, alpha[..., None], raw=True, filter_type="nearest" if m.alpha_mode == "MASK" else "bilinear")


def asset_bsdf(mi, m: AssetMaterial) -> dict[str, Any]:
    """The Mitsuba BSDF dict of an asset material (bitmaps already loaded)."""
    bsdf: dict[str, Any] = {"type": "principled", "base_color": _base_color(mi, m)}
    mr = m.metallic_roughness_texture
    if mr is not None and mr.pixels is not None:
        bsdf["roughness"] = _data(mi, mr, 1, m.roughness)
        bsdf["metallic"] = _data(mi, mr, 2, m.metallic)
    else:
        bsdf["roughness"], bsdf["metallic"] = float(np.clip(m.roughness, 0.0, 1.0)), float(np.clip(m.metallic, 0, 1))
    if m.normal_texture is not None and m.normal_texture.pixels is not None:
        px = m.normal_texture.pixels[..., :3].astype(np.float32) / 255.0
        bsdf = {"type": "normalmap", "normalmap": _bitmap(mi, px, raw=True), "bsdf": bsdf}
    if m.double_sided:
        bsdf = {"type": "twosided", "bsdf": bsdf}
    opacity = _opacity(mi, m)
    if opacity is not None:
        bsdf = {"type": "mask", "opacity": opacity, "bsdf": bsdf}
    return bsdf


def emitter_dict(mi, m: AssetMaterial) -> dict[str, Any]:
    """An area emitter: the emissive factor times the emissive texture (linear radiance), cut out
    where the material's alpha is (a mask BSDF lets rays through, but they would still see the emission)."""
    factor = np.asarray(m.emissive, dtype=np.float64)
    alpha = _alpha(m)
    if (m.emissive_texture is None or m.emissive_texture.pixels is None) and (alpha is None or alpha.size == 1):
        k = 1.0 if alpha is None else float(alpha.ravel()[0])
        return {"type": "area", "radiance": {"type": "rgb", "value": (factor * k).tolist()}}
    if m.emissive_texture is not None and m.emissive_texture.pixels is not None:
        lin = _channels(m.emissive_texture)
        rgb = lin[..., :3] if lin.shape[2] >= 3 else np.repeat(lin[..., :1], 3, axis=2)
    else:
        rgb = np.ones((1, 1, 3), dtype=np.float32)
    rgb = rgb * factor
    if alpha is not None:
        if alpha.shape != rgb.shape[:2]:  # put both on the larger grid (nearest), texture space is shared
            h, w = max(alpha.shape[0], rgb.shape[0]), max(alpha.shape[1], rgb.shape[1])
            pick = lambda a: a[(np.arange(h) * a.shape[0]) // h][:, (np.arange(w) * a.shape[1]) // w]  # noqa: E731
            rgb, alpha = pick(rgb), pick(alpha)
        rgb = rgb * alpha[..., None]
    return {"type": "area", "radiance": _bitmap(mi, rgb.astype(np.float32), raw=True)}
