"""The diff's rules and masks, kept in the repository: ``--config FILE`` or ``diff.toml`` in GOLDEN.

::

    [[mask]]                    # pixels that count for nothing
    rect = [x, y, width, height]  # in pixels, from the top left; or
    image = "mask.png"          # white = ignored (relative to the config file)
    frames = "0-9,20"           # optional: every frame when left out
    channels = ["R", "G", "B"]  # optional: every channel when left out

    [[rule]]                    # thresholds for a range of frames (later rules win, key by key)
    name = "hero close-up"      # optional: named in every failure line it judges
    frames = "10-19"
    pixel_fail_fraction = 0.01  # pixels outside the noise allowed (default 0.0025)
    mean_z = 6.0                # |z| of the image mean's shift allowed
    flicker_z = 6.0             # |z| of the frame-to-frame change of the mean residual allowed
    flip_mean = 0.05            # FLIP mean allowed (default: FLIP is reported, never the verdict)
"""

from __future__ import annotations

import difflib
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ShakeheadError, UsageError
from ..ranges import FrameSet, parse_ranges
from . import stats

CONFIG_NAME = "diff.toml"
THRESHOLDS = ("pixel_fail_fraction", "mean_z", "flicker_z", "flip_mean")
_KEYS = {"": ("mask", "rule"), "mask": ("rect", "image", "frames", "channels"), "rule": ("name", "frames", *THRESHOLDS)}


@dataclass(frozen=True)
class Thresholds:
    """What judges one frame: the rule's name and its limits (None: the diff's own)."""

    rule: str = "default"
    pixel_fail_fraction: float = 1 - stats.PASS_FRACTION
    mean_z: float | None = None
    flicker_z: float | None = None
    flip_mean: float | None = None


@dataclass
class Mask:
    frames: FrameSet | None
    channels: tuple[str, ...] | None
    rect: tuple[int, int, int, int] | None = None
    image: Path | None = None
    _pixels: np.ndarray | None = field(default=None, repr=False)

    def pixels(self, h: int, w: int, where: str) -> np.ndarray:
        """(H, W) bool, True where ignored."""
        if self.rect is not None:
            x, y, rw, rh = self.rect
            if x < 0 or y < 0 or x + rw > w or y + rh > h:
                raise UsageError(f"{where}: rect = {list(self.rect)} reaches outside the frames ({w}x{h} pixels); "
                                 f"x + width must be at most {w}, y + height at most {h}")
            m = np.zeros((h, w), bool)
            m[max(y, 0):max(y + rh, 0), max(x, 0):max(x + rw, 0)] = True
            return m
        if self._pixels is None:
            self._pixels = _read_mask(self.image, where)
        if self._pixels.shape != (h, w):
            raise UsageError(f"{where}: image {self.image} is {self._pixels.shape[1]}x{self._pixels.shape[0]}, "
                             f"the frames are {w}x{h}")
        return self._pixels


def _read_mask(path: Path, where: str) -> np.ndarray:
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(str(path))
    px = buf.get_pixels(oiio.FLOAT) if not buf.has_error else None
    if px is None or buf.has_error:
        raise UsageError(f"{where}: image {path}: unreadable ({buf.geterror() or 'no pixels'})")
    px = px.reshape(px.shape[0], px.shape[1], -1)
    return px[..., : min(px.shape[2], 3)].mean(axis=2) > 0.5


@dataclass
class Config:
    path: Path | None = None
    masks: list[Mask] = field(default_factory=list)
    rules: list[tuple[str, set[int] | None, dict[str, float]]] = field(default_factory=list)

    def thresholds(self, index: int) -> Thresholds:
        names, limits = [], {}
        for name, frames, values in self.rules:
            if frames is None or index in frames:
                names.append(name)
                limits.update(values)
        return Thresholds(rule=" + ".join(names) or "default", **limits)

    def mask(self, index: int, h: int, w: int, channel: str) -> np.ndarray:
        """(H, W) bool: the pixels of ``channel`` of frame ``index`` that count for nothing."""
        m = np.zeros((h, w), bool)
        for k, mk in enumerate(self.masks, 1):
            if (mk.frames is None or index in mk.frames) and (mk.channels is None or channel in mk.channels):
                m |= mk.pixels(h, w, f"{self.path}: [[mask]] {k}")
        return m


def _check_keys(file: Path, section: str, table: dict[str, Any]) -> None:
    known = _KEYS[section]
    for key in table:
        if key not in known:
            hint = difflib.get_close_matches(key, known, n=1)
            tail = f"; did you mean '{hint[0]}'?" if hint else f"; valid keys: {', '.join(known)}"
            where = f"[[{section}]] " if section else ""
            raise UsageError(f"{file}: {where}unknown key '{key}'{tail}")


def _frames(where: str, v: Any) -> FrameSet | None:
    """A rule's or a mask's frames, as ranges (a huge range is no list of a billion frames)."""
    if v is None:
        return None
    if isinstance(v, int) and not isinstance(v, bool) and v >= 0:
        return FrameSet([(v, v)])
    try:
        if not isinstance(v, str):
            raise ShakeheadError("not a string")
        return FrameSet(parse_ranges(v))
    except ShakeheadError:
        raise UsageError(f"{where}: frames = {v!r}: must be frames and ranges such as \"0-9,20\"") from None


def _number(where: str, key: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0 \
            or (key == "pixel_fail_fraction" and v > 1):
        rng = "from 0 to 1" if key == "pixel_fail_fraction" else ">= 0"
        raise UsageError(f"{where}: {key} = {v!r}: must be a number {rng}")
    return float(v)


def _tables(file: Path, data: dict[str, Any], section: str) -> list[dict[str, Any]]:
    v = data.get(section, [])
    if not isinstance(v, list) or not all(isinstance(t, dict) for t in v):
        raise UsageError(f"{file}: {section} must be an array of tables ([[{section}]])")
    return v


def parse_config(file: Path, data: dict[str, Any]) -> Config:
    _check_keys(file, "", data)
    cfg = Config(file)
    for k, t in enumerate(_tables(file, data, "mask"), 1):
        where = f"{file}: [[mask]] {k}"
        _check_keys(file, "mask", t)
        if ("rect" in t) == ("image" in t):
            raise UsageError(f"{where}: needs one of rect = [x, y, width, height] or image = \"mask.png\"")
        ch = t.get("channels")
        if ch is not None and (isinstance(ch, str) or not isinstance(ch, list)
                               or not all(isinstance(c, str) for c in ch)):
            raise UsageError(f"{where}: channels = {ch!r}: must be a list of channel names such as [\"R\", \"Z\"]")
        mk = Mask(_frames(where, t.get("frames")), tuple(ch) if ch is not None else None)
        if "rect" in t:
            r = t["rect"]
            if not (isinstance(r, list) and len(r) == 4 and all(isinstance(v, int) and not isinstance(v, bool)
                                                                  for v in r) and r[2] > 0 and r[3] > 0):
                raise UsageError(f"{where}: rect = {r!r}: must be [x, y, width, height], integer pixels, "
                                 "width and height > 0")
            mk.rect = tuple(r)
        else:
            if not isinstance(t["image"], str):
                raise UsageError(f"{where}: image = {t['image']!r}: must be a file name")
            mk.image = file.parent / t["image"]
            if not mk.image.is_file():
                raise UsageError(f"{where}: image = {t['image']!r}: no such file {mk.image}")
        cfg.masks.append(mk)
    for k, t in enumerate(_tables(file, data, "rule"), 1):
        where = f"{file}: [[rule]] {k}"
        _check_keys(file, "rule", t)
        name = t.get("name", f"{file.name} rule {k}")
        if not isinstance(name, str) or not name:
            raise UsageError(f"{where}: name = {name!r}: must be a non-empty string")
        cfg.rules.append((name, _frames(where, t.get("frames")),
                          {key: _number(where, key, t[key]) for key in THRESHOLDS if key in t}))
    return cfg


def load_config(path: Path | None, golden: Path) -> Config:
    """``path`` (``--config``), else GOLDEN's ``diff.toml`` when there is one, else no masks and no rules."""
    if path is None:
        if not (golden / CONFIG_NAME).is_file():
            return Config()
        path = golden / CONFIG_NAME
    try:
        data = tomllib.loads(Path(path).read_text())
    except OSError as err:
        raise UsageError(f"--config {path}: unreadable ({err.strerror or err})") from err
    except tomllib.TOMLDecodeError as err:
        raise UsageError(f"{path}: not valid TOML ({err})") from err
    return parse_config(Path(path), data)
