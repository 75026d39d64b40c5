"""The look sheet: frame 0's pose under each bundled look, rendered small, for the review page.

Only for a job that uses an environment (a look-dev job): four small renders
cost seconds that the default job does not spend. Each look is the job's
scene with ``look = NAME`` (the job's own environment, ground and view keys
give way to the look's, its camera, mesh, material and size stay), at the
job's own quality settings (integrator, sampler, spp or adaptive sampling,
denoiser), so that the sheet is never grainier than the frames; images go
to ``review/look_<name>.png``, rendered again only when the job's settings
change.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..files import ensure_dir
from ..output import frames as frames_io
from ..render.pipeline import FramePipeline
from ..render.renderer import Renderer
from ..scene.look import LOOKS
from ..scene.parse import under_look
from .stamp import is_current, stamp_key, write_stamp

LOOK_SIZE = 160  # pixels, the larger side


def look_path(out_dir: Path, name: str) -> Path:
    return Path(out_dir) / "review" / f"look_{name}.png"


def look_scene(scene, name: str, size: int = LOOK_SIZE):
    """``scene`` under the look ``name``, small: no passes, no alpha, no blur; its sampling and denoising
    as the job's."""
    r = scene.render
    k = size / max(r.width, r.height)
    return under_look(scene, name, render={"size": [max(1, round(r.width * k)), max(1, round(r.height * k))],
                                           "passes": [], "alpha": False, "shutter": 0.0})


def render_look_sheet(plan) -> list[Path]:
    """Render frame 0 under every look (when the job has an environment); returns the PNG paths."""
    if plan.scene.environment is None:
        return []
    paths = [look_path(plan.out_dir, name) for name in LOOKS]
    stamp = Path(plan.out_dir) / "review" / "looks.json"
    key = stamp_key(plan, size=LOOK_SIZE, sampling="the job's")  # the render key holds the job's sampling
    if is_current(stamp, key, paths):
        return paths
    ensure_dir(Path(plan.out_dir) / "review")
    m0 = np.asarray(plan.track.matrix[0], dtype=np.float64)
    for name, path in zip(LOOKS, paths, strict=True):
        job = plan.with_scene(look_scene(plan.scene, name))
        pipeline = FramePipeline(Renderer(job, stills=1))
        rgb = pipeline.picture(m0, int(plan.track.seed[0]))
        frames_io.write_png(path, job.display8(rgb))
        del pipeline  # one Mitsuba scene alive at a time
    write_stamp(stamp, key)
    return paths
