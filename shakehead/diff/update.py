"""``--update``: rewrite golden frames from TEST (re-rendered as reference frames, or copied).

Which frames: the failing and the new ones (``--update``), every frame (``--update all``), or those
``--only`` names. The frames are made in a hidden folder beside GOLDEN first and moved in (each file
by an atomic rename) only once every one of them exists: a failed or interrupted render leaves
GOLDEN as it was.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from ..errors import UsageError
from ..job import loop, plan as planning
from ..ranges import format_ranges, stem_index
from ..scene.parse import parse_scene
from .compare import FrameDiff, _read
from .folder import Folder


def select(results: list[FrameDiff], mode: str, only: list[int] | None) -> list[int]:
    """The frames ``--update [all]`` (with ``--only``) rewrites."""
    if only is not None:
        return sorted(only)
    present = [d for d in results if d.mode != "missing"]  # nothing in TEST to take
    if mode == "all":
        return sorted(d.index for d in present)
    return sorted(d.index for d in present if not d.passed)


def _stage(golden: Folder, test: Folder, todo: list[int], staging: Path, log) -> str:
    """Make the new golden frames ``todo`` in ``staging``/frames; returns what was done ('copied' ...)."""
    _, var, attrs, _ = _read(next(iter(golden.frames.values())), "GOLDEN")
    if var is None:  # an ordinary render as golden: take the test's frames as they are
        (staging / "frames").mkdir(parents=True)
        for i in todo:
            for ext in ("exr", "png"):
                src = test.frames[i].with_suffix(f".{ext}")
                if src.exists():
                    shutil.copyfile(src, staging / "frames" / src.name)
        return "copied from TEST"
    if not test.report or "settings" not in test.report:
        raise UsageError(f"TEST {test.path}: no report.json with settings, cannot re-render golden frames")
    settings = test.report["settings"]
    scene = parse_scene(settings, overrides={"render.spp": int(attrs.get("spp") or settings["render"]["spp"])})
    p = planning.plan(scene, staging, golden_batches=int(attrs.get("golden_batches") or 16))
    loop.run(p, video=False, progress=False, frames=todo, force=True, log=log, review=False)
    return f"re-rendered ({int(attrs.get('golden_batches') or 16)} golden batches)"


def update(golden: Folder, test: Folder, todo: list[int], log, results: list[FrameDiff] = ()) -> list[int]:
    """Rewrite the golden frames ``todo`` from TEST; returns them (see the module docstring)."""
    if not todo:
        log("shakehead.diff: no golden frame to update")
        return []
    # staged inside GOLDEN, beside its frames: one file system (GOLDEN may be a mount point), one rename each
    staging = golden.path / f".update-{os.getpid()}"
    shutil.rmtree(staging, ignore_errors=True)
    try:
        how = _stage(golden, test, todo, staging, log)
        want = set(todo)
        made = sorted(p for p in (staging / "frames").iterdir() if stem_index(p.name) in want)
        missing = sorted(want - {stem_index(p.name) for p in made})
        if missing:
            raise UsageError(f"GOLDEN {golden.path}: frames {format_ranges(missing)} were not made; "
                             "GOLDEN is unchanged")
        for p in made:  # every frame exists: move them in
            os.replace(p, golden.path / "frames" / p.name)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    by = {d.index: d for d in results}
    kinds = {k: [i for i in todo if i in by and (by[i].mode == "new") == (k == "new") and not by[i].passed]
             for k in ("failing", "new")}
    log(f"shakehead.diff: {how}: {len(todo)} golden frames ({format_ranges(todo)}); failing: "
        f"{format_ranges(kinds['failing'])}; new: {format_ranges(kinds['new'])}")
    return todo
