"""``python -m shakehead.bench``: the render loop against Mitsuba's own speed, start-up and memory.

See :mod:`shakehead.bench.measure` for what each run measures.
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path
from typing import Any

from .. import cli
from ..api import DEFAULT_SCENE
from ..scene.model import DEFAULT_MESH, VARIANTS
from .measure import bench_dask, bench_mesh, child_report, format_table, memory_record, startup_record


def build_parser() -> cli.ArgumentParser:
    p = cli.ArgumentParser(prog="python -m shakehead.bench",
                           description="The render loop against Mitsuba's own speed, start-up and memory.")
    p.add_argument("--frames", type=cli.positive_int, default=24, metavar="N", help="frames per run (default 24)")
    p.add_argument("--rounds", type=cli.positive_int, default=3, metavar="N",
                   help="interleaved rounds of the three runs (default 3)")
    p.add_argument("--size", type=cli.size, default=[256, 256], metavar="WxH", help="default 256x256")
    p.add_argument("--spp", type=cli.positive_int, default=32, metavar="N", help="default 32")
    p.add_argument("--variant", default="auto", choices=VARIANTS)
    p.add_argument("--meshes", default="small,large", help="small, large or both (default)")
    p.add_argument("--no-memory", action="store_true", help="skip the start-up and peak-memory runs")
    p.add_argument("--no-dask", action="store_true", help="skip the Dask scheduling-overhead run")
    p.add_argument("--no-clean", action="store_true",
                   help="skip the whole job against a clean Mitsuba process (see shakehead.bench.clean)")
    p.add_argument("--integrators", default="path,lights",
                   help="the clean-process comparison's integrators (default path,lights)")
    p.add_argument("--json", type=Path, metavar="FILE", help="also write the results as JSON")
    p.add_argument("--quality", action="store_true",
                   help="equal-quality figures instead: error, FLIP and flicker against a converged reference, "
                        "seconds per frame, speed-up at equal error, for the old default and every new option")
    p.add_argument("--reference-spp", type=cli.positive_int, default=4096, metavar="N",
                   help="--quality: samples per pixel of the reference (default 4096)")
    p.add_argument("--threads", type=cli.nonnegative_int, default=0, metavar="N",
                   help="--quality: render threads, 0 = all cores")
    p.add_argument("--scenes", metavar="LIST",
                   help="--quality on these scenes instead (default, matched, hdri, studio): fixed spp against "
                        "adaptive sampling, and on matched each family's seconds at relRMSE 0.0070 "
                        "(see shakehead.bench.adaptive)")
    p.add_argument("--cycles", metavar="PYTHON",
                   help="shakehead against Blender Cycles on the matched scenes (--scenes hdri,point by default): "
                        "PYTHON is an interpreter with Blender's bpy module, e.g. a venv's after pip install "
                        "bpy==5.0.1; --rounds passes (see shakehead.bench.cycles)")
    p.add_argument("--library", type=cli.positive_int, metavar="N",
                   help="the per-asset overhead of a library job of N small assets against a process per asset "
                        "(see shakehead.bench.library)")
    p.add_argument("--assets", metavar="FILES",
                   help="--looks on these mesh files instead of the default scene (comma-separated): each a bare "
                        "--mesh FILE --turntable at --size, its frame 5 of 24 (see shakehead.bench.looks)")
    p.add_argument("--looks", metavar="LIST",
                   help="--quality under these looks instead (e.g. rig,studio,product,outdoor): each look's error "
                        "and the seconds and spp at the first one's error (see shakehead.bench.looks)")
    return p


def _main(argv: list[str] | None) -> int:
    from ..mesh.head import make_head
    from ..scene.parse import load_scene

    args = build_parser().parse_args(argv)
    if args.cycles:
        return _cycles(args)
    if args.quality:
        return _quality(args)
    if args.library:
        from .library import bench_library, format_library

        with tempfile.TemporaryDirectory(prefix="shakehead-bench-library-") as tmp:
            res = bench_library(Path(tmp), args.library, args.rounds, args.variant)
        print(format_library(res))
        _write_json(args.json, res)
        return 0
    labels = [m for m in args.meshes.split(",") if m]
    if not labels or any(m not in ("small", "large") for m in labels):
        raise cli.UsageError(f"--meshes must be small, large or small,large, got {args.meshes!r}")
    over = {"render.size": args.size, "render.spp": args.spp, "render.sampler": "independent",
            "render.variant": args.variant}
    scene = load_scene(DEFAULT_SCENE, over)
    extra: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="shakehead-bench-") as tmp:
        work = Path(tmp)
        meshes = {"small": DEFAULT_MESH}
        if "large" in labels:
            meshes["large"] = work / "head-large.ply"
            make_head(subdivisions=7).export(meshes["large"])
        if not args.no_memory:
            common = ["--size", "64x64", "--spp", "4", "--variant", args.variant]
            extra["startup_seconds"] = startup_record(["--frames", "1", "--no-video", *common], work)
            extra["peak_rss_mib"] = memory_record(child_report(["--frames", "5", *common], work / "mem-short"),
                                                  child_report(["--frames", "100", *common], work / "mem-long"))
        if not args.no_dask:
            extra["dask"] = bench_dask(args, work)
        results = [bench_mesh(m, meshes[m], scene, args.frames, args.rounds, work) for m in labels]
        if not args.no_clean:
            from .clean import bench_clean

            integrators = [x for x in args.integrators.split(",") if x]
            if not integrators or any(x not in ("path", "lights") for x in integrators):
                raise cli.UsageError(f"--integrators must be path, lights or path,lights, got {args.integrators!r}")
            # the large mesh at half the spp: its frames take as long as the small one's at full spp
            extra["clean"] = [bench_clean(DEFAULT_SCENE, meshes[m], m, i, tuple(args.size),
                                          args.spp if m == "small" else max(1, args.spp // 2), args.variant,
                                          args.rounds, work) for m in labels for i in integrators]
    settings = {"frames": args.frames, "rounds": args.rounds, "size": args.size, "spp": args.spp,
                "sampler": "independent", "max_depth": scene.render.max_depth, "lights": len(scene.lights)}
    print(f"shakehead.bench: {settings}")
    print(format_table(results, extra))
    if extra.get("clean"):
        from .clean import format_clean

        print("\nthe whole job (a fresh process: EXR, PNG, MP4, report) against a clean Mitsuba process rendering "
              "its exported frame 0, seconds per frame (see shakehead.bench.clean):")
        print(format_clean(extra["clean"]))
    _write_json(args.json, {"settings": settings, "results": results, **extra})
    return 0


def _cycles(args) -> int:
    from ..scene.parse import load_scene
    from .cycles import SCENES, bench_cycles, format_cycles

    if not Path(args.cycles).is_file():
        raise cli.UsageError(f"argument --cycles: {args.cycles}: no such file; give a Python that has bpy "
                             "(python3.11 -m venv DIR && DIR/bin/pip install bpy==5.0.1, then DIR/bin/python)")
    names = _names("--scenes", args.scenes or "hdri,point", SCENES, "a scene matched with Cycles")
    scene = load_scene(DEFAULT_SCENE, {"render.variant": args.variant})
    with tempfile.TemporaryDirectory(prefix="shakehead-bench-cycles-") as tmp:
        res = bench_cycles(scene, args.cycles, names, args.rounds, args.reference_spp, Path(tmp),
                           log=lambda s: print(s, flush=True))
    print(format_cycles(res))
    _write_json(args.json, res)
    return 0


def _names(flag: str, text: str, valid, what: str) -> list[str]:
    """The comma-separated names of ``flag``; a usage error names the first that is not in ``valid``."""
    names = [x for x in text.split(",") if x]
    bad = [x for x in names if x not in valid]
    if bad or not names:
        raise cli.UsageError(f"argument {flag}: {bad[0] if bad else text!r} is not {what}; valid: {', '.join(valid)}")
    return names


def _write_json(path: Path | None, res) -> None:
    """``--json FILE``: the results as JSON (nothing without the flag)."""
    if path is not None:
        from ..files import ensure_dir, write_text

        ensure_dir(path.parent)
        write_text(path, json.dumps(res, indent=1) + "\n")


def _quality(args) -> int:
    from ..scene.parse import load_scene
    from .quality import bench_quality, format_quality

    over = {"render.size": args.size, "render.variant": args.variant, "render.threads": args.threads}
    scene = load_scene(DEFAULT_SCENE, over)
    if args.scenes:
        from .adaptive import SCENES, bench_scenes

        names = _names("--scenes", args.scenes, SCENES, "a bench scene")
        res = bench_scenes(scene, names, args.rounds, args.reference_spp, log=lambda s: print(s, flush=True))
        for name, r in res.items():
            print(f"\n== {name}: {r['settings']}")
            print(format_quality(r))
        _write_json(args.json, res)
        return 0
    if args.looks:
        from ..scene.look import LOOKS
        from .looks import bench_looks, format_looks

        looks = _names("--looks", args.looks, LOOKS, "a look")
        if not args.assets:
            res = bench_looks(scene, looks, rounds=args.rounds, ref_spp=args.reference_spp,
                              log=lambda s: print(s, flush=True))
            print(format_looks(res))
            _write_json(args.json, res)
            return 0
        from .. import api
        from .looks import ASSET_FRAME, ASSET_FRAMES

        out = {}
        for path in [Path(x) for x in args.assets.split(",") if x]:
            if not path.is_file():
                raise cli.UsageError(f"argument --assets: {path}: no such file")
            # a bare --mesh FILE --turntable --frames 24, at --size
            asset = api.load_scene(mesh=str(path), turntable=True, frames=ASSET_FRAMES, size=list(args.size))
            res = bench_looks(asset, looks, rounds=args.rounds, ref_spp=args.reference_spp,
                              log=lambda s: print(s, flush=True), frame=ASSET_FRAME)
            print(format_looks(res) + "\n", flush=True)
            out[path.name] = res
        _write_json(args.json, out)
        return 0
    res = bench_quality(scene, rounds=args.rounds, ref_spp=args.reference_spp, log=lambda s: print(s, flush=True))
    print(f"shakehead.bench --quality: {res['settings']}")
    print(format_quality(res))
    _write_json(args.json, res)
    return 0


def main(argv: list[str] | None = None) -> int:
    return cli.run(lambda: _main(argv))


if __name__ == "__main__":
    sys.exit(main())
