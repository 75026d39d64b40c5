"""The whole job against a clean Mitsuba process (``python -m shakehead.bench --clean``).

The in-process figures (:mod:`.measure`) compare the loop's frame with the
still scene rendered beside it in the same process. This compares from the
outside, the way a user sees it:

- job: ``python -m shakehead.render`` as a fresh process, the whole job (EXR,
  PNG, the MP4, the report and review page); its per-frame wall time is the
  difference between a long and a short job over their difference in frames
  (start-up cancels);
- clean: a fresh process that imports nothing of shakehead's (``python -I``,
  Mitsuba and Dr.Jit alone) loads frame 0's scene as shakehead exports it
  (``--export-mitsuba``; with the ``lights`` integrator registered from its
  module file where the job uses it), renders it once untimed, then as many
  times as the long job has frames more than the short one, each with its own
  seed; its per-frame time is their mean, so that the machine's stalls count
  on both sides.

Rounds interleave the runs (every other round in reverse order); each
side's figure is its fastest round. The job runs frozen
(:mod:`shakehead.render.frozen`, as a job of frozen.MIN_FRAMES frames or more does) and,
beside it, unfrozen (its render call traced every frame). A second ratio
leaves the machine's stalls out on both sides: the median of the long job's
frame-to-frame wall times against the median clean render. Beside the ratio, what the job does on
top of the render, measured in its report: the writer thread's CPU (EXR, PNG,
video) and the render loop's own time per frame (``render_seconds``), and in
this process the trace (the integrator's Python building its kernel, no
kernel run) and the transform update.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..job.plan import plan
from ..render import frozen, integrator
from ..render.export import export_mitsuba
from ..render.renderer import Renderer
from ..scene.parse import load_scene
from .measure import ROOT, update_costs

CHILD = r"""
import importlib.util, json, sys, time
import numpy as np
a = json.loads(sys.argv[1])
import drjit as dr
import mitsuba as mi
if a["threads"] > 0:
    dr.set_thread_count(a["threads"])
mi.set_variant(a["variant"])
if a["lights"]:
    spec = importlib.util.spec_from_file_location("lights_plugin", a["lights"])
    plugin = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(plugin)
    plugin.register(mi)
scene = mi.load_file(a["xml"], parallel=False, optimize=False)
np.array(mi.render(scene, seed=0))
np.array(mi.render(scene, seed=1))
seconds, c0 = [], time.process_time()
for k in range(a["renders"]):
    t0 = time.perf_counter()
    np.array(mi.render(scene, seed=k + 2))
    seconds.append(time.perf_counter() - t0)
print(json.dumps({"seconds": seconds, "cpu": time.process_time() - c0, "modules": sorted(
    m for m in sys.modules if m.split(".")[0] == "shakehead")}))
"""


def clean_renders(xml: Path, variant: str, threads: int, llvm_path: str | None, lights: bool,
                  renders: int) -> dict[str, Any]:
    """A fresh Mitsuba-only process rendering ``xml`` ``renders`` times: its per-render seconds and CPU."""
    env = dict(os.environ)
    if llvm_path:
        env["DRJIT_LIBLLVM_PATH"] = llvm_path
    arg = json.dumps({"xml": str(xml), "variant": variant, "threads": threads, "renders": renders,
                      "lights": integrator.__file__ if lights else None})
    r = subprocess.run([sys.executable, "-I", "-c", CHILD, arg], env=env, capture_output=True, text=True,
                       cwd=xml.parent)
    if r.returncode != 0:
        raise RuntimeError(f"the clean Mitsuba process failed: {r.stderr.strip().splitlines()[-1:]}")
    out = json.loads(r.stdout.strip().splitlines()[-1])
    if out["modules"]:
        raise RuntimeError(f"the clean process imported shakehead: {out['modules']}")
    return out


def job_run(args: list[str], out: Path, env: dict[str, str] | None = None) -> tuple[float, dict[str, Any]]:
    """``python -m shakehead.render args --out out`` as a fresh process (``env`` added to its environment):
    (its wall seconds, its report)."""
    env = dict(os.environ, **(env or {}), PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "shakehead.render", *args, "--out", str(out), "--no-progress"],
                       env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise RuntimeError(f"the job failed: {r.stderr.strip().splitlines()[-1:]}")
    return wall, json.loads((out / "report.json").read_text())


def trace_ms(renderer, seed: int = 3, n: int = 5) -> float:
    """Median milliseconds to trace one frame's render (the integrator builds its kernel; nothing runs)."""
    mi, sc = renderer.mi, renderer.mi_scene
    out = []
    for k in range(n):
        t0 = time.perf_counter()
        img = sc.integrator().render(sc, sc.sensors()[0], seed + k, renderer.spp, False, False)
        out.append(1000 * (time.perf_counter() - t0))
        del img
    mi.render(sc, seed=seed, spp=1)  # runs the traced work left scheduled, here rather than in a timed render
    return round(float(np.median(out)), 3)


def bench_clean(scene_path: Path, mesh_path: Path, label: str, integrator: str, size: tuple[int, int], spp: int,
                variant_name: str, rounds: int, work: Path, short: int = 2, long: int = 8) -> dict[str, Any]:
    """The job against the clean process for one mesh and integrator (see the module doc); ``short`` and
    ``long`` are ``--frames`` (frames per key: the default scene's 4 keys make 8 and 32 frames)."""
    common = [str(scene_path), "--size", f"{size[0]}x{size[1]}", "--spp", str(spp), "--integrator", integrator,
              "--variant", variant_name, "--mesh", str(mesh_path), "--sampler", "independent"]
    over = {"render.size": list(size), "render.spp": spp, "render.integrator": integrator,
            "render.variant": variant_name, "mesh.path": str(mesh_path), "render.sampler": "independent"}
    scene = load_scene(scene_path, over)
    job = plan(scene, work, make_output=False)
    mesh, track, choice = job.mesh, job.track, job.choice
    renderer = Renderer(job)
    xml = work / f"clean-{label}-{integrator}.xml"
    export_mitsuba(scene, mesh, track.matrix[0], int(track.seed[0]), xml, renderer.mi)
    if integrator == "lights":
        xml.write_text(xml.read_text().replace('<integrator type="path"', '<integrator type="lights"', 1))
    extra = {"trace_ms": trace_ms(renderer), "update_ms": update_costs(renderer, track.matrix[:8])}
    del renderer
    keys = len(scene.animation.keyframes)
    n_short, n_long = short * keys, long * keys
    job, unfrozen, clean, clean_median, reports = [], [], [], [], []
    order = ("short", "long", "clean", "short-unfrozen", "long-unfrozen")
    for k in range(rounds):
        walls = {}
        for run in order if k % 2 == 0 else order[::-1]:
            if run == "clean":
                c = clean_renders(xml, choice.variant, scene.render.threads, choice.llvm_path, integrator == "lights",
                                  n_long - n_short)
                clean.append(float(np.mean(c["seconds"])))
                clean_median.append(float(np.median(c["seconds"])))
                continue
            n = short if run.startswith("short") else long
            # frozen as a job of frames.MIN_FRAMES or more is; unfrozen: the render call traced every frame
            env = {frozen.ENV: "0" if run.endswith("unfrozen") else "1"}
            walls[run], rep = job_run(["--frames", str(n), *common, "--force"], work / f"job-{label}-{run}", env)
            if run == "long":
                reports.append(rep)
        job.append((walls["long"] - walls["short"]) / (n_long - n_short))
        unfrozen.append((walls["long-unfrozen"] - walls["short-unfrozen"]) / (n_long - n_short))
    best = int(np.argmin(job))
    rep = reports[best]
    frames = [f for f in rep["frames"] if not f.get("reused")]
    return {"mesh": label, "faces": len(mesh.faces), "integrator": integrator, "variant": choice.variant,
            "spp": spp, "size": list(size),
            "frames": [n_short, n_long], "rounds": rounds,
            "job_seconds_per_frame": round(min(job), 7), "clean_seconds_per_frame": round(min(clean), 7),
            "job_over_clean": round(min(job) / min(clean), 4),
            "unfrozen_seconds_per_frame": round(min(unfrozen), 7),
            # stalls left out on both sides: the job's frame-to-frame wall times and the clean renders, medians
            "job_median_over_clean_median": round(min(float(np.median([f["wall_seconds"] for f in rp["frames"][1:]]))
                                                      for rp in reports) / min(clean_median), 4),
            "unfrozen_over_clean": round(min(unfrozen) / min(clean), 4),
            "rounds_job": [round(x, 7) for x in job], "rounds_clean": [round(x, 7) for x in clean],
            "rounds_unfrozen": [round(x, 7) for x in unfrozen],
            "job_render_seconds": round(float(np.median([f["render_seconds"] for f in frames[1:]])), 5),
            "job_write_cpu_seconds": round(rep["write_cpu_seconds"] / len(frames), 5), **extra}


def format_clean(results: list[dict[str, Any]]) -> str:
    lines = [f"{'mesh':<7}{'faces':>9} {'integrator':<8}{'job s':>9}{'clean s':>9}{'job/clean':>10}"
             f"{'unfrozen':>10}{'medians':>9}{'render s':>10}{'writer CPU':>11}{'trace ms':>9}{'update ms':>10}"]
    for r in results:
        u = r["update_ms"]
        upd = u["fast"] if u["fast"] is not None else u["standard"]
        lines.append(f"{r['mesh']:<7}{r['faces']:>9} {r['integrator']:<8}{r['job_seconds_per_frame']:>9.4f}"
                     f"{r['clean_seconds_per_frame']:>9.4f}{r['job_over_clean']:>10.3f}{r['unfrozen_over_clean']:>10.3f}"
                     f"{r['job_median_over_clean_median']:>9.3f}"
                     f"{r['job_render_seconds']:>10.4f}"
                     f"{r['job_write_cpu_seconds']:>11.4f}{r['trace_ms']:>9.2f}{upd:>10.2f}")
    return "\n".join(lines)
