"""Frame files: linear float EXR with the frame's metadata, 8-bit sRGB PNG (through the view transform).

Both are written under a hidden temporary name and renamed into place
(:func:`shakehead.files.atomic_path`), so a crash never leaves a truncated
frame under a real name. EXR header attributes are named ``shakehead:*``.
"""

from __future__ import annotations

import base64
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import RenderError
from ..files import atomic_path
from .view import display8


def to_srgb8(rgb: np.ndarray) -> np.ndarray:
    """(H, W, 3) linear float -> (H, W, 3) uint8 sRGB (IEC 61966-2-1 transfer, clipped): the standard view."""
    return display8(rgb, "standard", 0.0)


def _attribute(spec, name: str, value: Any) -> None:
    """Store ints that fit 32 bits natively, everything else as exact JSON text.

    EXR through OpenImageIO keeps int, float32, float[3], matrix44 and string
    attributes and silently drops doubles and 64-bit ints; JSON text keeps the
    seeds and double-precision times and transforms exact.
    """
    if isinstance(value, (bool, int, np.integer)) and -(2**31) <= int(value) < 2**31:
        spec.attribute(name, int(value))
        return
    if isinstance(value, np.ndarray):
        value = value.tolist()
    elif isinstance(value, (np.floating, np.integer)):
        value = value.item()
    spec.attribute(name, json.dumps(value))


VARIANCE_CHANNELS = ("variance.R", "variance.G", "variance.B")
RAW_CHANNELS = ("raw.R", "raw.G", "raw.B")  # a denoised frame's render before denoising


def _write(path: Path, fmt: str, pixels: np.ndarray, attrs: Mapping[str, Any], compression: str,
           names: tuple[str, ...] | None = None) -> None:
    import OpenImageIO as oiio

    h, w, c = pixels.shape
    spec = oiio.ImageSpec(w, h, c, oiio.FLOAT if pixels.dtype == np.float32 else oiio.UINT8)
    if names is not None:
        spec.channelnames = names
        if "A" in names:
            spec.alpha_channel = names.index("A")
            if fmt == "png":  # the colour is straight already: else OIIO divides it by alpha once more
                spec.attribute("oiio:UnassociatedAlpha", 1)
    spec.attribute("compression", compression)
    # zlib level 1 and PNG's "average" filter alone: a third of the default's CPU, no more bytes
    # (measured on rendered frames); EXR zip at level 1: lossless as ever, less CPU in the writer
    spec.attribute("png:compressionLevel", 1)
    spec.attribute("png:filter", 64)  # PNG_FILTER_AVG
    spec.attribute("Software", "shakehead")
    spec.attribute("DateTime", "")  # no timestamp: the same frame is the same file, byte for byte
    for k, v in attrs.items():
        _attribute(spec, f"shakehead:{k}", v)
    with atomic_path(path) as tmp:
        out = oiio.ImageOutput.create(fmt)
        if out is None or not out.open(str(tmp), spec):
            raise RenderError(f"{path}: cannot write {fmt}: {oiio.geterror()}")
        ok = out.write_image(np.ascontiguousarray(pixels))
        ok = out.close() and ok
        if not ok:
            raise RenderError(f"{path}: cannot write {fmt} (disk full?): {out.geterror()}")


def write_exr(path: Path, rgb: np.ndarray, attrs: Mapping[str, Any], variance: np.ndarray | None = None,
              alpha: np.ndarray | None = None, extra: Mapping[str, np.ndarray] | None = None) -> None:
    """(H, W, 3) float32 linear RGB -> lossless (zip) float EXR with ``shakehead:`` attributes.

    ``alpha`` (H, W) adds channel A (the colour is premultiplied by it, as EXR
    expects); a golden frame also stores its (H, W, 3) per-pixel ``variance``
    as channels variance.R, variance.G, variance.B; ``extra`` maps more channel
    names (the passes: Z, N.X, ...) to (H, W) arrays.
    """
    names, planes = ["R", "G", "B"], [rgb]
    if alpha is not None:
        names.append("A")
        planes.append(alpha[..., None])
    if variance is not None:
        names += VARIANCE_CHANNELS
        planes.append(variance)
    for name, plane in (extra or {}).items():
        names.append(name)
        planes.append(plane[..., None])
    pixels = np.concatenate(planes, axis=2) if len(planes) > 1 else rgb
    _write(path, "exr", pixels.astype(np.float32, copy=False), attrs, "zip:1",
           tuple(names) if len(names) > 3 else None)


def write_png(path: Path, srgb8: np.ndarray, attrs: Mapping[str, Any] | None = None) -> None:
    """(H, W, 3) uint8 sRGB, or (H, W, 4) with straight (not premultiplied) alpha -> PNG, with ``attrs`` as
    ``shakehead:`` text chunks (a frame's hash: :func:`read_attrs` reads them back)."""
    _write(path, "png", srgb8, attrs or {}, "zip", ("R", "G", "B", "A") if srgb8.shape[2] == 4 else None)


def png_data_uri(png: bytes | np.ndarray) -> str:
    """A ``data:image/png;base64,...`` URI of PNG bytes, or of uint8 pixels (see :func:`png_bytes`): the
    one way pages here embed pictures."""
    data = png if isinstance(png, bytes) else png_bytes(np.ascontiguousarray(png))
    return "data:image/png;base64," + base64.b64encode(data).decode("ascii")


def png_bytes(srgb8: np.ndarray) -> bytes:
    """(H, W) grey, (H, W, 3) or (H, W, 4) uint8 -> the bytes of a PNG file (for data URIs in pages).

    OpenImageIO's Python API writes only to files, so this goes through a temporary one.
    """
    import tempfile

    px = np.ascontiguousarray(np.repeat(srgb8[..., None], 3, axis=2) if srgb8.ndim == 2 else srgb8)
    with tempfile.TemporaryDirectory(prefix="shakehead-png-") as tmp:
        path = Path(tmp) / "image.png"
        write_png(path, px)
        return path.read_bytes()


def png_thumbnail(path: Path, max_side: int) -> bytes:
    """A PNG file's bytes, as RGB scaled down (aspect kept) so that its larger side is at most ``max_side``."""
    import OpenImageIO as oiio

    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)  # the colour as stored (straight), not premultiplied on reading
    buf = oiio.ImageBuf(str(path), 0, 0, config)
    spec = buf.spec()
    if buf.has_error or max(spec.width, spec.height) <= max_side:
        return path.read_bytes()
    k = max_side / max(spec.width, spec.height)
    w, h = max(1, round(spec.width * k)), max(1, round(spec.height * k))
    rgb = oiio.ImageBufAlgo.channels(buf, (0, 1, 2)) if spec.nchannels != 3 else buf
    small = oiio.ImageBufAlgo.resize(rgb, roi=oiio.ROI(0, w, 0, h, 0, 1, 0, 3))
    return png_bytes(np.asarray(small.get_pixels(oiio.UINT8)).reshape(h, w, 3))


def straight_srgb8(rgb: np.ndarray, alpha: np.ndarray, view: str = "standard", exposure: float = 0.0) -> np.ndarray:
    """Premultiplied linear RGB and alpha -> (H, W, 4) uint8: sRGB colour with straight alpha (PNG's way).

    The straight (unpremultiplied) colour goes through ``view`` at ``exposure`` EV
    (:func:`shakehead.output.view.display8`); alpha is kept as it is.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        straight = np.where(alpha[..., None] > 0, rgb / alpha[..., None], 0.0)
    a8 = (np.clip(alpha, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
    return np.concatenate([display8(straight, view, exposure), a8[..., None]], axis=2)


def over(rgb: np.ndarray, alpha: np.ndarray, background) -> np.ndarray:
    """Premultiplied ``rgb`` with ``alpha`` over a uniform linear ``background`` colour: (H, W, 3)."""
    return rgb + (1.0 - alpha[..., None]) * np.asarray(background, dtype=np.float32)


def _decode(spec) -> dict[str, Any]:
    attrs = {}
    for p in spec.extra_attribs:
        if p.name.startswith("shakehead:"):
            v = p.value
            attrs[p.name[len("shakehead:"):]] = json.loads(v) if isinstance(v, str) else v
    return attrs


def read_attrs(path: Path) -> dict[str, Any] | None:
    """The ``shakehead:*`` header attributes of an EXR or a PNG (pixels unread), or None if unreadable."""
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        oiio.geterror()
        return None
    try:
        return _decode(inp.spec())
    except ValueError:
        return None
    finally:
        inp.close()


def read_png(path: Path) -> np.ndarray:
    """(H, W, 3) uint8 from a PNG; raises OSError if unreadable."""
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(str(path))
    px = buf.get_pixels(oiio.UINT8) if not buf.has_error else None
    if px is None or buf.has_error:
        raise OSError(f"{path}: cannot read: {buf.geterror()}")
    return np.asarray(px)[..., :3]


def read_channels(path: Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Every channel of an EXR by name ((H, W) float32 each) and the ``shakehead:*`` attributes.

    Raises
    ------
    OSError
        If the file cannot be read as an image.
    """
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise OSError(f"{path}: cannot read: {oiio.geterror()}")
    try:
        spec = inp.spec()
        pixels = inp.read_image(0, 0, 0, spec.nchannels, oiio.FLOAT)
        if pixels is None:
            raise OSError(f"{path}: cannot read pixels: {inp.geterror()}")
        attrs = _decode(spec)
    finally:
        inp.close()
    pixels = np.asarray(pixels, dtype=np.float32).reshape(spec.height, spec.width, spec.nchannels)
    return {name: pixels[..., k] for k, name in enumerate(spec.channelnames)}, attrs


def read_raw(path: Path) -> np.ndarray | None:
    """A denoised frame's (H, W, 3) float32 raw render (channels raw.R, raw.G, raw.B), or None if it has none.

    Raises
    ------
    OSError
        If the file cannot be read as an image.
    """
    channels, _ = read_channels(path)
    if not all(c in channels for c in RAW_CHANNELS):
        return None
    return np.stack([channels[c] for c in RAW_CHANNELS], axis=2)


def read_exr(path: Path, variance: bool = False):
    """(H, W, 3) float32 pixels (R, G, B) and the ``shakehead:*`` attributes (prefix removed, values decoded).

    With ``variance``, returns (rgb, variance or None, attributes).

    Raises
    ------
    OSError
        If the file cannot be read as an image or has no R, G, B channels.
    """
    channels, attrs = read_channels(path)
    if not all(c in channels for c in "RGB"):
        raise OSError(f"{path}: has channels {', '.join(channels)}, not R, G, B")
    rgb = np.stack([channels[c] for c in "RGB"], axis=2)
    if not variance:
        return rgb, attrs
    var = np.stack([channels[c] for c in VARIANCE_CHANNELS], axis=2) if all(
        c in channels for c in VARIANCE_CHANNELS) else None
    return rgb, var, attrs
