"""The per-asset overhead of a library job (``python -m shakehead.bench --library N``).

N small, different assets (trimesh primitives: boxes, spheres, cylinders,
capsules, each its own size, as PLY files) are rendered two ways, in one
run, interleaved over the rounds: as one library job (``--mesh FOLDER``: one
process), and as N jobs of one asset each (a process per asset, what a shell
loop does). Each asset's overhead is its share of the wall time beyond the
time its frames took to render (report.json's ``render_seconds``): process
start, imports, the variant, scene loads, kernel compiles, the video and
the review page. The figure is the ratio of the two overheads per asset,
the fastest round of each (other load on a shared machine only adds time).
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

FLAGS = ("--turntable", "--frames", "4", "--size", "64x48", "--spp", "4", "--no-progress")


def make_assets(folder: Path, n: int) -> list[Path]:
    """``n`` different small meshes as PLY files in ``folder``."""
    import trimesh

    folder.mkdir(parents=True, exist_ok=True)
    makers = (lambda k: trimesh.creation.box(extents=[1.0, 1.0 + 0.1 * k, 0.6]),
              lambda k: trimesh.creation.icosphere(subdivisions=2, radius=0.8 + 0.05 * k),
              lambda k: trimesh.creation.cylinder(radius=0.5, height=1.0 + 0.1 * k),
              lambda k: trimesh.creation.capsule(height=1.0 + 0.1 * k, radius=0.4))
    out = []
    for k in range(n):
        path = folder / f"asset{k:03d}.ply"
        makers[k % len(makers)](k).export(path)
        out.append(path)
    return out


def _run(args: list[str]) -> float:
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "shakehead.render", *args], capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"shakehead.render {' '.join(args)} failed: {r.stderr.strip().splitlines()[-1:]}")
    return time.perf_counter() - t0


def _render_seconds(folders: list[Path]) -> float:
    return sum(json.loads((f / "report.json").read_text())["render_seconds"] for f in folders)


def bench_library(work: Path, n: int = 8, rounds: int = 3, variant: str = "auto") -> dict[str, Any]:
    """The library job's and the per-asset processes' overhead per asset (see the module doc)."""
    files = make_assets(work / "assets", n)
    flags = [*FLAGS, "--variant", variant]
    rows: dict[str, list[dict[str, float]]] = {"library": [], "processes": []}
    for k in range(rounds):
        for how in (("library", "processes") if k % 2 == 0 else ("processes", "library")):
            out = work / f"{how}-{k}"
            if how == "library":
                wall = _run(["--mesh", str(work / "assets"), "--out", str(out), *flags])
            else:
                wall = sum(_run(["--mesh", str(f), "--out", str(out / f.stem), *flags]) for f in files)
            frames = _render_seconds([out / f.stem for f in files])  # each asset's folder, either way
            rows[how].append({"wall": wall, "render": frames, "overhead_per_asset": (wall - frames) / n})
    best = {how: min(r, key=lambda x: x["overhead_per_asset"]) for how, r in rows.items()}
    return {"assets": n, "rounds": rounds, "flags": list(flags), "rounds_measured": rows, "best": best,
            "overhead_ratio": best["processes"]["overhead_per_asset"] / best["library"]["overhead_per_asset"]}


def format_library(res: dict[str, Any]) -> str:
    b = res["best"]
    lines = [f"{res['assets']} assets ({' '.join(res['flags'])}), fastest of {res['rounds']} rounds:",
             f"{'':<28}{'wall s':>9}{'frames s':>10}{'overhead s/asset':>18}"]
    for how, label in (("library", "one library job"), ("processes", "a process per asset")):
        lines.append(f"{label:<28}{b[how]['wall']:>9.2f}{b[how]['render']:>10.2f}{b[how]['overhead_per_asset']:>18.3f}")
    lines.append(f"overhead per asset: {res['overhead_ratio']:.2f}x less in one library job")
    return "\n".join(lines)
