"""The benchmark's measurements: the render loop against Mitsuba's own speed (``python -m shakehead.bench``).

For a small mesh (the default head, 5,120 faces) and a large one (the same
head subdivided to 327,680 faces, made here), with the same size, spp,
max_depth, lights, sampler, variant and threads:

- shakehead: the real loop (transform update, render, EXR + PNG, video), with
  the instance update the renderer picks (the fast path where it passes its
  self-check); shakehead-std: the same loop with the standard update forced;
- limit: one Mitsuba scene, built once, rendering the same pose with nothing
  changed while timed and nothing written (its pose is set before its timer
  starts). A limit frame is rendered right after each of the loop's frames
  (:mod:`.interleave`): these machines drift by 10% over seconds, and a limit
  run apart from the loop would measure the drift;
- naive: the scene rebuilt with ``mi.load_dict`` every frame;
- update: the transform update alone, standard (Mitsuba rebuilds the
  acceleration structure) and fast (Embree's top-level scene recommitted).

shakehead/limit is the median over frames of the loop's frame over the limit
frame beside it, and the ratio of their totals; frame 0 (the kernel lookup,
the first move) is left out and reported on its own. Rounds repeat the runs,
every other one in reverse order. Start-up and peak memory are measured in
child processes running ``python -m shakehead.render``.
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ..files import ensure_dir
from ..job.plan import plan
from ..output.video import VideoWriter
from ..render.export import export_mitsuba
from ..render.fastpath import MODE_ENV
from ..render.mitsuba_scene import mesh_bsdf, scene_dict
from ..render.pipeline import FramePipeline
from ..render.renderer import Renderer
from ..scene.parse import derive
from . import interleave

ROOT = Path(__file__).resolve().parent.parent.parent


def _stats(seconds: list[float]) -> dict[str, float]:
    steady = np.asarray(seconds[1:] if len(seconds) > 1 else seconds)
    return {"first": round(seconds[0], 4), "median": round(float(np.median(steady)), 5),
            "p10": round(float(np.percentile(steady, 10)), 5), "p90": round(float(np.percentile(steady, 90)), 5),
            "total": round(float(np.sum(steady)), 4)}


def child_report(args: list[str], out: Path, env: dict[str, str] | None = None) -> tuple[dict[str, Any], int]:
    """Run ``python -m shakehead.render args --out out`` (``env`` added to the environment); (its report,
    peak RSS in KiB).

    The child's stderr goes to a file, not a pipe: a pipe nobody reads while
    waiting for the child blocks it once 64 KiB are written.
    """
    env = dict(os.environ, **(env or {}), PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    with tempfile.TemporaryFile() as err:
        proc = subprocess.Popen([sys.executable, "-m", "shakehead.render", *args, "--out", str(out),
                                 "--no-progress"], env=env, stdout=subprocess.DEVNULL, stderr=err)
        _, status, usage = os.wait4(proc.pid, 0)
        err.seek(0)
        text = err.read().decode(errors="replace")
    if os.waitstatus_to_exitcode(status) != 0:
        raise RuntimeError(f"child render failed: {text.strip().splitlines()[-1:]}")
    return json.loads((out / "report.json").read_text()), usage.ru_maxrss


def startup_record(args: list[str], work: Path) -> dict[str, float]:
    """Start-up before frame 0 with an empty kernel cache (a new cache folder: Dr.Jit compiles every kernel)
    and then with that cache warm, each in a fresh process."""
    env = {"DRJIT_CACHE_DIR": str(work / "kernel-cache")}
    cold, _ = child_report(args, work / "startup-cold", env)
    warm, _ = child_report(args, work / "startup-warm", env)
    return {"cold": cold["startup_seconds"], "warm": warm["startup_seconds"]}


def memory_record(short: tuple[dict[str, Any], int], long: tuple[dict[str, Any], int]) -> dict[str, Any]:
    """The ``peak_rss_mib`` entry from two :func:`child_report` results, (report, peak RSS in KiB).

    Each run's frame count is its report's ``track_frames``, the length of the track it rendered
    (20 for the default 4-key loop at --frames 5, not for every scene), not a constant.
    """
    (short_rep, short_kib), (long_rep, long_kib) = short, long
    return {"short_frames": short_rep["track_frames"], "short": short_kib / 1024,
            "long_frames": long_rep["track_frames"], "long": long_kib / 1024}


@contextlib.contextmanager
def instance_update(mode: str):
    """The renderers built inside use the ``mode`` instance update (auto, fast, standard)."""
    old = os.environ.get(MODE_ENV)
    os.environ[MODE_ENV] = mode
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(MODE_ENV, None)
        else:
            os.environ[MODE_ENV] = old


def update_costs(renderer, matrices) -> dict[str, float | None]:
    """Median milliseconds of one transform update, standard and fast (None: no fast path here)."""
    fast = renderer.fast_update
    std_ms, fast_ms = [], []
    for k, m in enumerate(matrices):
        t0 = time.perf_counter()
        renderer.standard_update(m)
        std_ms.append(1000 * (time.perf_counter() - t0))
        if fast is not None:
            t0 = time.perf_counter()
            fast(matrices[(k + 1) % len(matrices)])  # a move too
            fast_ms.append(1000 * (time.perf_counter() - t0))
    return {"standard": round(float(np.median(std_ms)), 4),
            "fast": round(float(np.median(fast_ms)), 4) if fast_ms else None}


def write_cost(renderer, out: Path, frames: int = 4, passes: int = 3) -> dict[str, float]:
    """What the writer thread costs a frame, measured alone: process CPU and wall milliseconds of
    writing one frame's EXR and PNG and encoding it into the video (every thread of the process counted:
    OpenEXR compresses in a pool of its own). While rendering, that CPU is taken from the render."""
    p = replace(renderer.job, out_dir=ensure_dir(out / "frames").parent)
    results = list(FramePipeline(renderer).frames(range(1, 1 + frames)))
    scene = p.scene
    r = scene.render
    cpu = wall = 0.0
    v = scene.video
    with VideoWriter(out / "bench.mp4", r.width, r.height, scene.animation.fps, v.crf, v.preset) as video:
        for _ in range(passes):
            for res in results:
                c0, w0 = time.process_time(), time.perf_counter()
                video.write(p.write_frame(res))
                cpu += time.process_time() - c0
                wall += time.perf_counter() - w0
    n = frames * passes
    return {"cpu": round(1000 * cpu / n, 3), "wall": round(1000 * wall / n, 3)}


def bench_mesh(label: str, mesh_path: Path, scene, frames: int, rounds: int, workdir: Path) -> dict[str, Any]:
    """limit / naive / shakehead (both updates) for one mesh, in this process, ``rounds`` times interleaved."""
    # a loop of exactly ``frames`` frames (4 keys), so that the real loop streams its video
    scene = derive(scene, {"name": f"bench-{label}", "mesh.path": str(mesh_path),
                           "animation.frames_per_key": max(1, frames // len(scene.animation.keyframes))})
    job = plan(scene, workdir, make_output=False)
    mesh, track, choice = job.mesh, job.track, job.choice
    frames = len(track)
    with instance_update("auto"):
        renderer = Renderer(job)
    mi = renderer.mi
    costs = update_costs(renderer, track.matrix)

    write_ms = write_cost(renderer, workdir / f"{label}-write")
    ply = export_mitsuba(scene, mesh, track.matrix[0], int(track.seed[0]), workdir / f"{label}.xml", mi)
    shape = {"type": "ply", "filename": str(ply), "face_normals": mesh.normals is None,
             "bsdf": mesh_bsdf(scene, mesh.is_closed)}

    def run_naive() -> list[float]:  # mi.load_dict every frame, the mesh read from a PLY file
        out = []
        for i in range(frames):
            t0 = time.perf_counter()
            d = scene_dict(mi, scene, shape)
            d["object"]["to_world"] = mi.ScalarTransform4f(track.matrix[i].tolist())
            np.array(mi.render(mi.load_dict(d, parallel=False, optimize=False), seed=int(track.seed[i])))
            out.append(time.perf_counter() - t0)
        return out

    def run_shakehead(k: int, mode: str) -> tuple[list[float], list[float], list[float], dict[str, Any]]:
        # the real loop (files, video), a limit frame of the same pose after each of its frames
        p = replace(job, out_dir=ensure_dir(workdir / f"{label}-{mode}-{k}" / "frames").parent)
        with instance_update(mode):
            return interleave.run(p, renderer)

    # Each round runs the loop with each instance update, a limit frame beside each of its frames
    # (see .interleave), and the naive rebuild; every other round in reverse order. Frame 0 of each run
    # (the kernel lookup, the first move) is left out of the steady figures.
    series: dict[str, list[float]] = {"limit": [], "limit_standard": [], "naive": [], "auto": [], "standard": []}
    render_only, waited, compiled, write_cpu = [], [], 0, 0.0
    path: dict[str, str] = {"path": "standard", "reason": "not reported"}
    order = ("auto", "standard", "naive")
    for k in range(rounds):
        for run in order if k % 2 == 0 else order[::-1]:
            if run == "naive":
                series["naive"] += run_naive()[0 if k == 0 else 1:]
                continue
            t, lim, wait, rep = run_shakehead(k, run)
            compiled += rep["kernels_compiled_after_first_frame"]
            series[run] += t if k == 0 else t[1:]
            series["limit" if run == "auto" else "limit_standard"] += lim if k == 0 else lim[1:]
            if run == "auto":
                path = rep.get("instance_update", path)
                render_only += [f["render_seconds"] for f in rep["frames"]][0 if k == 0 else 1:]
                waited += wait[1:]
                write_cpu += rep["write_cpu_seconds"] / len(t) / rounds
    steady = {name: np.asarray(v[1:]) for name, v in series.items()}
    out = {"mesh": label, "faces": len(mesh.faces), "variant": choice.variant, "spp": renderer.spp,
           "limit": _stats(series["limit"]), "naive": _stats(series["naive"]), "shakehead": _stats(series["auto"]),
           "shakehead_standard": _stats(series["standard"]), "instance_update": path,
           "update_ms": costs, "shakehead_render_only": _stats(render_only),
           "write_cpu_seconds_per_frame": round(write_cpu, 5), "write_ms": write_ms, "rounds": rounds,
           "writer_wait_ms": {"mean": round(1000 * float(np.mean(waited)), 3),
                              "max": round(1000 * float(np.max(waited)), 3)},
           "kernels_compiled_after_first_frame": compiled}
    # the loop's frames against the limit frames beside them: each pair's ratio (median), and the totals
    out["shakehead_over_limit"] = round(float(np.median(steady["auto"] / steady["limit"])), 4)
    out["shakehead_over_limit_total"] = round(float(steady["auto"].sum() / steady["limit"].sum()), 4)
    out["shakehead_standard_over_limit"] = round(float(np.median(steady["standard"] / steady["limit_standard"])), 4)
    out["shakehead_standard_over_limit_total"] = round(
        float(steady["standard"].sum() / steady["limit_standard"].sum()), 4)
    out["shakehead_standard_over_limit"] = round(out["shakehead_standard"]["median"] / out["limit"]["median"], 4)
    out["naive_over_shakehead"] = round(out["naive"]["median"] / out["shakehead"]["median"], 4)
    return out


def bench_dask(args, work: Path) -> dict[str, Any] | None:
    """Per-frame scheduling overhead: one local Dask worker against one process, same job, both ways
    of getting the frames to disk (pixels back to the client, or the worker writing a shared folder)."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        return None
    common = ["--frames", str(max(1, args.frames // 4)), "--size", f"{args.size[0]}x{args.size[1]}",
              "--spp", str(args.spp), "--variant", args.variant, "--no-video"]
    single, _ = child_report(common, work / "dask-single")
    dask, _ = child_report([*common, "--workers", "1", "--chunk", "4"], work / "dask-one-worker")
    shared, _ = child_report([*common, "--workers", "1", "--chunk", "4", "--shared-output"], work / "dask-shared")
    n = single["frame_count"]
    return {"frames": n, "single_loop_seconds": single["loop_seconds"], "dask_loop_seconds": dask["loop_seconds"],
            "dask_shared_loop_seconds": shared["loop_seconds"], "dask_startup_seconds": dask["startup_seconds"],
            "overhead_per_frame_seconds": round((dask["loop_seconds"] - single["loop_seconds"]) / n, 5),
            "shared_overhead_per_frame_seconds": round((shared["loop_seconds"] - single["loop_seconds"]) / n, 5)}


def format_table(results: list[dict[str, Any]], extra: dict[str, Any]) -> str:
    rows = [f"{'mesh':<7}{'faces':>9}  {'run':<14}{'median s':>10}{'p10..p90 s':>18}{'frame 0 s':>11}"]
    for r in results:
        for run, name in (("limit", "limit"), ("naive", "naive"), ("shakehead", "shakehead"),
                          ("shakehead_standard", "shakehead-std")):
            s = r[run]
            rows.append(f"{r['mesh']:<7}{r['faces']:>9}  {name:<14}{s['median']:>10.4f}"
                        f"{s['p10']:>9.4f}..{s['p90']:<7.4f}{s['first']:>11.3f}")
    rows.append("")
    for r in results:
        u, fast = r["update_ms"], r["update_ms"]["fast"]
        rows.append(f"{r['mesh']}: shakehead/limit {r['shakehead_over_limit']:.3f} (frame pairs' median; totals "
                    f"{r['shakehead_over_limit_total']:.3f}; {r['instance_update']['path']} instance update), "
                    f"shakehead-std/limit {r['shakehead_standard_over_limit']:.3f} "
                    f"(totals {r['shakehead_standard_over_limit_total']:.3f}), "
                    f"naive/shakehead {r['naive_over_shakehead']:.2f}, "
                    f"kernels compiled after frame 0: {r['kernels_compiled_after_first_frame']}, "
                    f"writer CPU {1000 * r['write_cpu_seconds_per_frame']:.1f} ms/frame in its thread")
        rows.append(f"{r['mesh']}: writing a frame (EXR, PNG, video) alone: {r['write_ms']['cpu']:.1f} ms CPU, "
                    f"{r['write_ms']['wall']:.1f} ms wall; the loop waited for its writer "
                    f"{r['writer_wait_ms']['mean']:.2f} ms a frame (at most {r['writer_wait_ms']['max']:.1f}); "
                    f"{r['rounds']} rounds")
        rows.append(f"{r['mesh']}: instance update {u['standard']:.2f} ms standard, "
                    + (f"{fast:.2f} ms fast" if fast is not None else "no fast path")
                    + f" ({r['instance_update']['reason']})")
    if "startup_seconds" in extra:
        st = extra["startup_seconds"]
        rows.append(f"start-up before frame 0 (default scene, fresh process): {st['cold']:.2f} s cold (an empty "
                    f"kernel cache: Dr.Jit compiles the kernels), {st['warm']:.2f} s warm")
    if extra.get("dask"):
        d = extra["dask"]
        rows.append(f"Dask (1 local worker, chunks of 4) vs one process, {d['frames']} frames: "
                    f"{d['dask_loop_seconds']:.2f} s vs {d['single_loop_seconds']:.2f} s, "
                    f"{1000 * d['overhead_per_frame_seconds']:+.1f} ms per frame (pixels back to the client); "
                    f"--shared-output {d['dask_shared_loop_seconds']:.2f} s, "
                    f"{1000 * d['shared_overhead_per_frame_seconds']:+.1f} ms per frame")
    if "peak_rss_mib" in extra:
        m = extra["peak_rss_mib"]
        rows.append(f"peak RSS: {m['short_frames']} frames {m['short']:.0f} MiB, {m['long_frames']} frames "
                    f"{m['long']:.0f} MiB ({100 * (m['long'] / m['short'] - 1):+.1f}%)")
    return "\n".join(rows)


