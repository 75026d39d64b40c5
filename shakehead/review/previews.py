"""Pictures of a frame's extra channels for the review page: depth, normals, mask, flow, albedo, alpha."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..output import frames as frames_io


def _uri(rgb8: np.ndarray) -> str:
    return frames_io.png_data_uri(rgb8)


def _grey(v: np.ndarray) -> np.ndarray:
    return np.repeat((np.clip(v, 0, 1) * 255 + 0.5).astype(np.uint8)[..., None], 3, axis=2)


def _depth(z: np.ndarray) -> np.ndarray:
    """Near bright, far dark, the background black."""
    ok = np.isfinite(z)
    v = np.zeros_like(z)
    if ok.any():
        lo, hi = float(z[ok].min()), float(z[ok].max())
        v[ok] = 1.0 - 0.8 * (z[ok] - lo) / max(hi - lo, 1e-9)
    return _grey(v)


def _flow(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The usual colour wheel: hue is the direction, brightness the length; invalid black."""
    from matplotlib.colors import hsv_to_rgb

    ok = np.isfinite(u) & np.isfinite(v)
    out = np.zeros(u.shape + (3,), np.uint8)
    if ok.any():
        mag = np.hypot(u[ok], v[ok])
        hue = (np.arctan2(v[ok], u[ok]) / (2 * np.pi)) % 1.0
        val = mag / max(float(mag.max()), 1e-9)
        rgb = hsv_to_rgb(np.stack([hue, np.ones_like(hue), 0.25 + 0.75 * val], axis=-1))
        out[ok] = (rgb * 255 + 0.5).astype(np.uint8)
    return out


def previews(exr: Path) -> list[tuple[str, str]]:
    """(label, PNG data URI) for each extra channel group the frame has; empty for a colour-only frame."""
    try:
        ch, _ = frames_io.read_channels(exr)
    except OSError:
        return []
    out = []
    if "A" in ch:
        out.append(("alpha (A)", _uri(_grey(ch["A"]))))
    if "Z" in ch:
        out.append(("depth (Z)", _uri(_depth(ch["Z"]))))
    if "N.X" in ch:
        n = np.stack([ch["N.X"], ch["N.Y"], ch["N.Z"]], axis=2)
        out.append(("normals (N, world)", _uri((np.clip(n * 0.5 + 0.5, 0, 1) * 255 + 0.5).astype(np.uint8))))
    if "mask" in ch:
        out.append(("mask", _uri(_grey(ch["mask"]))))
    if "flow.u" in ch:
        out.append(("flow to the next frame", _uri(_flow(ch["flow.u"], ch["flow.v"]))))
    if "albedo.R" in ch:
        a = np.stack([ch["albedo.R"], ch["albedo.G"], ch["albedo.B"]], axis=2)
        out.append(("albedo", _uri(frames_io.to_srgb8(a))))
    return out
