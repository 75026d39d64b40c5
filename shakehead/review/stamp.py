"""The review page's small renders are made again only when what made them changed: a stamp file beside them.

A stamp (``review/views.json``, ``review/looks.json``) holds the digest of the
job's render key, frame 0's pose and the renders' own size and spp; the
pictures are current when the stamp's digest is this job's and every picture
is on disk.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..files import json_digest, write_text


def stamp_key(plan, **settings: Any) -> str:
    """The digest of ``plan``'s render key, frame 0's matrix and the renders' ``settings`` (size, spp)."""
    return json_digest({"render_key": plan.key, "matrix": np.asarray(plan.track.matrix[0]).tolist(), **settings})


def is_current(stamp: Path, key: str, paths: Sequence[Path]) -> bool:
    """The pictures ``paths`` were made by ``key`` (the stamp says so) and are all on disk."""
    try:
        return json.loads(Path(stamp).read_text()).get("key") == key and all(Path(p).is_file() for p in paths)
    except (OSError, ValueError, AttributeError):
        return False


def write_stamp(stamp: Path, key: str) -> None:
    """Record ``key`` as what made the pictures (after they are all written)."""
    write_text(stamp, json.dumps({"key": key}) + "\n")
