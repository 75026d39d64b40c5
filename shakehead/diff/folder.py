"""A render output folder as the diff sees it: its frames by index, transforms.json and report.json."""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import UsageError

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
