"""A render output folder as the diff sees it: its frames by index, transforms.json and report.json."""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import UsageError
from .channels import COLOUR_CHANNELS

_FRAME = re.compile(r"(\d+)\.exr")


@dataclass(frozen=True)
class Folder:
    """A render output folder: its frames by index, transforms and report."""

    path: Path
    frames: dict[int, Path]
    transforms: dict[str, Any] | None
    report: dict[str, Any] | None


def load_folder(path: Path, role: str) -> Folder:
    if not (path / "frames").is_dir():
        raise UsageError(f"{role} {path}: not a render output folder (no frames/ in it)")
    found = {int(m.group(1)): p for p in (path / "frames").iterdir() if (m := _FRAME.fullmatch(p.name))}
    if not found:
        raise UsageError(f"{role} {path}: frames/ holds no .exr frame")

    def read_json(name: str):
        f = path / name
        if not f.exists():
            return None
        try:
            return json.loads(f.read_text())
        except (OSError, ValueError) as err:
            raise UsageError(f"{role} {f}: unreadable ({err})") from err

    return Folder(path, dict(sorted(found.items())), read_json("transforms.json"), read_json("report.json"))


def _meta(f: Folder) -> dict[str, Any]:
    """The sequence's frame count, fps, size and extra channels (passes), where its files say (None: unknown)."""
    tr = f.transforms or {}
    timing, cam = tr.get("timing") or {}, tr.get("camera") or {}
    size = f"{cam['width']}x{cam['height']}" if cam.get("width") and cam.get("height") else None
    return {"frame count": timing.get("frame_count") or (f.report or {}).get("frame_count"),
            "fps": timing.get("fps"), "size": size, "channels": _channel_names(next(iter(f.frames.values())))}


def _channel_names(path: Path) -> list[str] | None:
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        return None  # the frame's own read names it
    try:
        # a golden frame's variance, a denoised frame's raw render: not passes
        return sorted(c for c in inp.spec().channelnames if c not in COLOUR_CHANNELS)
    finally:
        inp.close()


def check_sequences(golden: Folder, test: Folder, allow_new: bool = False) -> list[int]:
    """The frame indices of the diff; raises UsageError, naming both sides, where the sequences differ
    in frame count (TEST may have more with ``allow_new``), fps, size or channel set."""
    g, t = _meta(golden), _meta(test)
    for key in ("frame count", "fps", "size", "channels"):
        a, b = g[key], t[key]
        if a is None or b is None or a == b or (key == "frame count" and allow_new and b > a):
            continue
        if key == "channels":
            only_g, only_t = (", ".join(sorted(set(x) - set(y))) or "none" for x, y in ((a, b), (b, a)))
            raise UsageError(f"different channel sets: only in GOLDEN {golden.path}: {only_g}; "
                             f"only in TEST {test.path}: {only_t}")
        label = {"frame count": "frame counts", "fps": "frame rates (fps)"}.get(key, key)
        raise UsageError(f"different {label}: GOLDEN {golden.path} has {a:g}, TEST {test.path} has {b:g}"
                         if key != "size" else f"different sizes: GOLDEN {golden.path} is {a}, TEST {test.path} is {b}")
    count = t["frame count"] or g["frame count"] or 0
    return sorted(set(range(int(count))) | set(golden.frames) | set(test.frames))
