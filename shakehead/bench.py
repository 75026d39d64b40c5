"""``python -m shakehead.bench``: the render loop against Mitsuba's own speed.

For a small mesh (the default head, 5,120 faces) and a large one (the same
head subdivided to 327,680 faces, made here), with the same size, spp,
max_depth, lights, sampler, variant and threads:

- limit: one Mitsuba scene rendered N times, nothing changed while timed,
  nothing written (each frame's pose is set before its timer starts, so that
  the poses' own costs are the same in all three runs);
- naive: the scene rebuilt with ``mi.load_dict`` every frame;
- shakehead: the real loop (transform update, render, EXR + PNG, video).

Per-frame figures are medians over frames 1..N-1 of every round (frame 0
compiles the kernel and is reported on its own); the rounds interleave the
three runs so that the machine's drift falls on all of them alike. Start-up and peak memory are measured in
child processes running ``python -m shakehead.render``.
"""

from __future__ import annotations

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

from . import cli

ROOT = Path(__file__).resolve().parent.parent


def _stats(seconds: list[float]) -> dict[str, float]:
    steady = np.asarray(seconds[1:] if len(seconds) > 1 else seconds)
    return {"first": round(seconds[0], 4), "median": round(float(np.median(steady)), 5),
            "p10": round(float(np.percentile(steady, 10)), 5), "p90": round(float(np.percentile(steady, 90)), 5),
            "total": round(float(np.sum(steady)), 4)}


def _child_report(args: list[str], out: Path) -> tuple[dict[str, Any], int]:
    """Run ``python -m shakehead.render args --out out``; (its report, peak RSS in KiB)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-m", "shakehead.render", *args, "--out", str(out), "--no-progress"],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
    if os.waitstatus_to_exitcode(status) != 0:
        raise RuntimeError(f"child render failed: {err.strip().splitlines()[-1:]}")
    return json.loads((out / "report.json").read_text()), usage.ru_maxrss


def bench_mesh(label: str, mesh_path: Path, scene, frames: int, rounds: int, workdir: Path) -> dict[str, Any]:
    """limit / naive / shakehead for one mesh, in this process, ``rounds`` times interleaved."""
    from . import job, variant
    from .export import export_mitsuba
    from .mesh import load_mesh
    from .renderer import Renderer, _bsdf, scene_dict
    from .track import build_track

    # a loop of exactly ``frames`` frames (4 keys), so that the real loop streams its video
    anim = replace(scene.animation, frames_per_key=max(1, frames // len(scene.animation.keyframes)))
    scene = replace(scene, name=f"bench-{label}", mesh=replace(scene.mesh, path=mesh_path), animation=anim)
    mesh = load_mesh(mesh_path, scene.mesh.orientation, scene.animation.euler_order, scene.mesh.smooth)
    track = build_track(scene.name, scene.animation, scene.render.seed)
    frames = len(track)
    choice = variant.choose(scene.render.variant)
    renderer = Renderer(scene, mesh, choice)
    mi = renderer.mi

    ply = export_mitsuba(scene, mesh, track.matrix[0], int(track.seed[0]), workdir / f"{label}.xml", mi)
    shape = {"type": "ply", "filename": str(ply), "face_normals": mesh.normals is None, "bsdf": _bsdf(scene)}

    def run_limit() -> list[float]:  # nothing changed while timed, nothing written
        out = []
        for i in range(frames):
            # the frame's pose, set untimed: a pose's cost (pixels covered) is not the loop's
            renderer._params["object.to_world"] = mi.Transform4f(track.matrix[i].tolist())
            renderer._params.update()
            t0 = time.perf_counter()
            np.array(mi.render(renderer.mi_scene, seed=int(track.seed[i])))
            out.append(time.perf_counter() - t0)
        return out

    def run_naive() -> list[float]:  # mi.load_dict every frame, the mesh read from a PLY file
        out = []
        for i in range(frames):
            t0 = time.perf_counter()
            d = scene_dict(mi, scene, shape)
            d["object"]["to_world"] = mi.ScalarTransform4f(track.matrix[i].tolist())
            np.array(mi.render(mi.load_dict(d, parallel=False, optimize=False), seed=int(track.seed[i])))
            out.append(time.perf_counter() - t0)
        return out

    def run_shakehead(k: int) -> tuple[list[float], dict[str, Any]]:  # the real loop, files and video
        p = job.Plan(scene, track, mesh, choice, job.ensure_dir(workdir / f"{label}-{k}" / "frames").parent)
        rep = job.run(p, video=True, progress=False, log=lambda s: None)
        walls = [f["wall_seconds"] for f in rep["frames"]]
        walls[-1] += rep["loop_seconds"] - sum(walls)  # the encoder's flush belongs to the loop too
        return walls, rep

    # rounds interleave the three runs so that the machine's drift falls on all of them alike
    limit, naive, walls, render_only, compiled, write_cpu = [], [], [], [], 0, 0.0
    for k in range(rounds):
        lim = run_limit()
        w, rep = run_shakehead(k)
        nai = run_naive()
        first = k == 0
        limit += lim if first else lim[1:]
        naive += nai if first else nai[1:]
        walls += w if first else w[1:]
        render_only += [f["render_seconds"] for f in rep["frames"]][0 if first else 1:]
        compiled += rep["kernels_compiled_after_first_frame"]
        write_cpu += rep["write_cpu_seconds"] / len(w) / rounds
    out = {"mesh": label, "faces": len(mesh.faces), "variant": choice.variant, "spp": renderer.spp,
           "limit": _stats(limit), "naive": _stats(naive), "shakehead": _stats(walls),
           "shakehead_render_only": _stats(render_only), "write_cpu_seconds_per_frame": round(write_cpu, 5),
           "rounds": rounds, "kernels_compiled_after_first_frame": compiled}
    out["shakehead_over_limit"] = round(out["shakehead"]["median"] / out["limit"]["median"], 4)
    out["shakehead_over_limit_total"] = round(out["shakehead"]["total"] / out["limit"]["total"], 4)
    out["naive_over_shakehead"] = round(out["naive"]["median"] / out["shakehead"]["median"], 4)
    return out


def bench_dask(args, work: Path) -> dict[str, Any] | None:
    """Per-frame scheduling overhead: one local Dask worker against one process, same job."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        return None
    common = ["--frames", str(max(1, args.frames // 4)), "--size", f"{args.size[0]}x{args.size[1]}",
              "--spp", str(args.spp), "--variant", args.variant, "--no-video"]
    single, _ = _child_report(common, work / "dask-single")
    dask, _ = _child_report([*common, "--workers", "1", "--chunk", "4"], work / "dask-one-worker")
    n = single["frame_count"]
    return {"frames": n, "single_loop_seconds": single["loop_seconds"], "dask_loop_seconds": dask["loop_seconds"],
            "dask_startup_seconds": dask["startup_seconds"],
            "overhead_per_frame_seconds": round((dask["loop_seconds"] - single["loop_seconds"]) / n, 5)}


def _table(results: list[dict[str, Any]], extra: dict[str, Any]) -> str:
    rows = [f"{'mesh':<7}{'faces':>9}  {'run':<10}{'median s':>10}{'p10..p90 s':>18}{'frame 0 s':>11}"]
    for r in results:
        for run in ("limit", "naive", "shakehead"):
            s = r[run]
            rows.append(f"{r['mesh']:<7}{r['faces']:>9}  {run:<10}{s['median']:>10.4f}"
                        f"{s['p10']:>9.4f}..{s['p90']:<7.4f}{s['first']:>11.3f}")
    rows.append("")
    for r in results:
        rows.append(f"{r['mesh']}: shakehead/limit {r['shakehead_over_limit']:.3f} (totals "
                    f"{r['shakehead_over_limit_total']:.3f}), naive/shakehead {r['naive_over_shakehead']:.2f}, "
                    f"kernels compiled after frame 0: {r['kernels_compiled_after_first_frame']}, "
                    f"writer CPU {1000 * r['write_cpu_seconds_per_frame']:.1f} ms/frame")
    if "startup_seconds" in extra:
        rows.append(f"start-up before frame 0 (default scene, fresh process): {extra['startup_seconds']:.2f} s")
    if extra.get("dask"):
        d = extra["dask"]
        rows.append(f"Dask (1 local worker, chunks of 4) vs one process, {d['frames']} frames: "
                    f"{d['dask_loop_seconds']:.2f} s vs {d['single_loop_seconds']:.2f} s, "
                    f"{1000 * d['overhead_per_frame_seconds']:+.1f} ms per frame")
    if "peak_rss_mib" in extra:
        m = extra["peak_rss_mib"]
        rows.append(f"peak RSS: {m['short_frames']} frames {m['short']:.0f} MiB, {m['long_frames']} frames "
                    f"{m['long']:.0f} MiB ({100 * (m['long'] / m['short'] - 1):+.1f}%)")
    return "\n".join(rows)


def build_parser() -> cli.ArgumentParser:
    p = cli.ArgumentParser(prog="python -m shakehead.bench", description=__doc__.split("\n\n")[0])
    p.add_argument("--frames", type=cli.positive_int, default=24, metavar="N", help="frames per run (default 24)")
    p.add_argument("--rounds", type=cli.positive_int, default=3, metavar="N",
                   help="interleaved rounds of the three runs (default 3)")
    p.add_argument("--size", type=cli.size, default=[256, 256], metavar="WxH", help="default 256x256")
    p.add_argument("--spp", type=cli.positive_int, default=32, metavar="N", help="default 32")
    p.add_argument("--variant", default="auto", choices=("auto", "scalar_rgb", "llvm_ad_rgb", "cuda_ad_rgb"))
    p.add_argument("--meshes", default="small,large", help="small, large or both (default)")
    p.add_argument("--no-memory", action="store_true", help="skip the start-up and peak-memory runs")
    p.add_argument("--no-dask", action="store_true", help="skip the Dask scheduling-overhead run")
    p.add_argument("--json", type=Path, metavar="FILE", help="also write the results as JSON")
    return p


def _main(argv: list[str] | None) -> int:
    from .headmesh import make_head
    from .scene import load_scene

    args = build_parser().parse_args(argv)
    labels = [m for m in args.meshes.split(",") if m]
    if not labels or any(m not in ("small", "large") for m in labels):
        raise cli.UsageError(f"--meshes must be small, large or small,large, got {args.meshes!r}")
    over = {"render.size": args.size, "render.spp": args.spp, "render.sampler": "independent",
            "render.variant": args.variant}
    scene = load_scene(ROOT / "scenes" / "shakehead.toml", over)
    extra: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="shakehead-bench-") as tmp:
        work = Path(tmp)
        meshes = {"small": ROOT / "scenes" / "head.ply"}
        if "large" in labels:
            meshes["large"] = work / "head-large.ply"
            make_head(subdivisions=7).export(meshes["large"])
        if not args.no_memory:
            common = ["--size", "64x64", "--spp", "4", "--variant", args.variant]
            rep, _ = _child_report(["--frames", "1", "--no-video", *common], work / "startup")
            extra["startup_seconds"] = rep["startup_seconds"]
            _, short = _child_report(["--frames", "5", *common], work / "mem-short")
            _, long = _child_report(["--frames", "100", *common], work / "mem-long")
            extra["peak_rss_mib"] = {"short_frames": 20, "short": short / 1024, "long_frames": 400,
                                     "long": long / 1024}
        if not args.no_dask:
            extra["dask"] = bench_dask(args, work)
        results = [bench_mesh(m, meshes[m], scene, args.frames, args.rounds, work) for m in labels]
    settings = {"frames": args.frames, "rounds": args.rounds, "size": args.size, "spp": args.spp, "sampler": "independent",
                "max_depth": scene.render.max_depth, "lights": len(scene.lights)}
    print(f"shakehead.bench: {settings}")
    print(_table(results, extra))
    if args.json:
        from .files import ensure_dir, write_text

        ensure_dir(args.json.parent)
        write_text(args.json, json.dumps({"settings": settings, "results": results, **extra}, indent=1) + "\n")
    return 0


def main(argv: list[str] | None = None) -> int:
    return cli.run(lambda: _main(argv))


if __name__ == "__main__":
    sys.exit(main())
