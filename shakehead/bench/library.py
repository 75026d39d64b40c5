"""The per-asset overhead of a library job (``python -m shakehead.bench --library N``).

2N small, different assets (trimesh primitives: boxes, spheres, cylinders,
capsules, each its own size, as PLY files) are made; the first N are
rendered two ways, in one run, interleaved over the rounds: as one library
job (``--mesh A B ...``: one process), and as N jobs of one asset each (a
process per asset, what a shell loop does); a library job of all 2N runs
beside them. Each asset's overhead is its share of the wall time beyond the
time its frames took to render (report.json's ``render_seconds``): process
start, imports, the variant, scene loads, kernel compiles, the plots, the
video and the review page (its orientation views and look sheet are
renders of their own, counted here as overhead). Two figures:

- per asset at N: the library job's overhead over N assets, its one
  start-up included (a library of N assets pays it once: 1/N of it each);
- per further asset: what N more assets add to a library job's overhead
  (the 2N job's less the N job's, over N), the start-up left out, which is
  what each asset of a large library costs.

Each is set against a process per asset's overhead; the fastest round of
each (other load on a shared machine only adds time).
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


HOWS = ("library", "library_2n", "processes")


def bench_library(work: Path, n: int = 8, rounds: int = 3, variant: str = "auto") -> dict[str, Any]:
    """The library job's and the per-asset processes' overhead per asset (see the module doc)."""
    every = make_assets(work / "assets", 2 * n)
    flags = [*FLAGS, "--variant", variant]
    rows: dict[str, list[dict[str, float]]] = {how: [] for how in HOWS}
    for k in range(rounds):
        for how in (HOWS if k % 2 == 0 else HOWS[::-1]):
            out = work / f"{how}-{k}"
            files = every if how == "library_2n" else every[:n]
            if how == "processes":
                wall = sum(_run(["--mesh", str(f), "--out", str(out / f.stem), *flags]) for f in files)
            else:
                wall = _run(["--mesh", *map(str, files), "--out", str(out), *flags])
            frames = _render_seconds([out / f.stem for f in files])  # each asset's folder, either way
            rows[how].append({"wall": wall, "render": frames, "overhead_per_asset": (wall - frames) / len(files)})
    best = {how: min(r, key=lambda x: x["overhead_per_asset"]) for how, r in rows.items()}
    over = {how: best[how]["overhead_per_asset"] * (2 * n if how == "library_2n" else n) for how in HOWS}
    further = (over["library_2n"] - over["library"]) / n
    per_process = best["processes"]["overhead_per_asset"]
    return {"assets": n, "rounds": rounds, "flags": list(flags), "rounds_measured": rows, "best": best,
            "overhead_per_further_asset": further,
            "overhead_ratio": per_process / best["library"]["overhead_per_asset"],
            "further_ratio": per_process / further if further > 0 else None}


def format_library(res: dict[str, Any]) -> str:
    b, n = res["best"], res["assets"]
    lines = [f"{n} assets ({' '.join(res['flags'])}), fastest of {res['rounds']} rounds:",
             f"{'':<32}{'wall s':>9}{'frames s':>10}{'overhead s/asset':>18}"]
    for how, label in (("library", "one library job"), ("library_2n", f"one library job of {2 * n}"),
                       ("processes", "a process per asset")):
        lines.append(f"{label:<32}{b[how]['wall']:>9.2f}{b[how]['render']:>10.2f}{b[how]['overhead_per_asset']:>18.3f}")
    lines.append(f"overhead per asset: {res['overhead_ratio']:.2f}x less in one library job of {n} "
                 f"(its start-up shared by {n})")
    further = res["overhead_per_further_asset"]
    ratio = "n/a" if res["further_ratio"] is None else f"{res['further_ratio']:.2f}x less"
    lines.append(f"overhead per further asset: {further:.3f} s ({n} to {2 * n} assets), "
                 f"{ratio} than a process per asset")
    return "\n".join(lines)
