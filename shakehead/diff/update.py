"""``--update``: rewrite golden frames from TEST (re-rendered as reference frames, or copied)."""

from __future__ import annotations

import shutil

from ..errors import UsageError
from ..files import atomic_path
from .compare import FrameDiff, _read, format_ranges
from .folder import Folder


def update(golden: Folder, test: Folder, results: list[FrameDiff], log) -> list[int]:
    """Rewrite the golden frames that failed or are new; returns their indices."""
    todo = [d.index for d in results if not d.passed]
    if not todo:
        return []
    _, var, attrs, _ = _read(next(iter(golden.frames.values())), "GOLDEN")
    if var is None:  # an ordinary render as golden: take the test's frames as they are
        for i in todo:
            for ext in ("exr", "png"):
                src = test.frames[i].with_suffix(f".{ext}")
                if src.exists():
                    with atomic_path(golden.path / "frames" / src.name) as tmp:
                        shutil.copyfile(src, tmp)
        log(f"shakehead.diff: copied {len(todo)} frames from TEST into GOLDEN")
        return todo
    from ..job import loop, plan as planning
    from ..scene.parse import parse_scene

    if not test.report or "settings" not in test.report:
        raise UsageError(f"TEST {test.path}: no report.json with settings, cannot re-render golden frames")
    settings = test.report["settings"]
    scene = parse_scene(settings, overrides={"render.spp": int(attrs.get("spp") or settings["render"]["spp"])})
    p = planning.plan(scene, golden.path, golden_batches=int(attrs.get("golden_batches") or 16))
    loop.run(p, video=False, progress=False, frames=todo, force=True, log=log)
    log(f"shakehead.diff: re-rendered {len(todo)} golden frames ({format_ranges(todo)})")
    return todo
