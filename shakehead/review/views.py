"""The orientation sheet: frame 0's pose seen from the six axis directions (Mitsuba, via the Renderer).

The camera stays on +Z; to look at the object from a world direction d the
object is turned by the rotation that takes d to +Z, after frame 0's own
transform. Views go to ``review/view_<name>.png`` in the output folder.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..files import ensure_dir
from ..output import frames as frames_io
from ..render.pipeline import FramePipeline
from ..render.renderer import Renderer
from .stamp import is_current, stamp_key, write_stamp

#: name, label and the rotation (3x3) that brings that side to the camera
ORIENTATIONS = (
    ("front", "front (from +Z)", np.eye(3)),
    ("back", "back (from -Z)", np.diag([-1.0, 1.0, -1.0])),
    ("right", "from +X", np.array([[0.0, 0, -1], [0, 1, 0], [1, 0, 0]])),
    ("left", "from -X", np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]])),
    ("top", "top (from +Y)", np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])),
    ("bottom", "bottom (from -Y)", np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])),
)
VIEW_SIZE = 160  # pixels, the larger side
VIEW_SPP = 16


def view_path(out_dir: Path, name: str) -> Path:
    return Path(out_dir) / "review" / f"view_{name}.png"


def render_views(plan, size: int = VIEW_SIZE, spp: int = VIEW_SPP) -> list[Path]:
    """Render the six views of ``plan``'s frame 0 pose; returns the PNG paths (written atomically)."""
    paths = [view_path(plan.out_dir, name) for name, _, _ in ORIENTATIONS]
    stamp = Path(plan.out_dir) / "review" / "views.json"
    key = stamp_key(plan, size=size, spp=spp)
    if is_current(stamp, key, paths):
        return paths  # made by these settings already (a resumed run)
    r = plan.scene.render
    k = size / max(r.width, r.height)
    w, h = max(1, round(r.width * k)), max(1, round(r.height * k))
    # RGB only: the job's passes and alpha would add channels that a PNG view cannot hold (or means wrongly);
    # no ground: turned to show its top or bottom, the object would cut through it
    small = plan.derive({"render.size": [w, h], "render.spp": spp, "render.sampler": "independent",
                         "render.passes": [], "render.alpha": False, "ground.mode": "none"})
    pipeline = FramePipeline(Renderer(small, stills=len(ORIENTATIONS)))
    m0 = np.asarray(plan.track.matrix[0], dtype=np.float64)
    ensure_dir(Path(plan.out_dir) / "review")
    out = []
    for name, _, rot in ORIENTATIONS:
        turn = np.eye(4)
        turn[:3, :3] = rot
        rgb = pipeline.picture(turn @ m0, int(plan.track.seed[0]))
        path = view_path(plan.out_dir, name)
        frames_io.write_png(path, plan.display8(rgb))  # the frames' view transform and exposure
        out.append(path)
    write_stamp(stamp, key)
    return out
