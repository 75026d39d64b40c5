"""``python -m shakehead.render [SCENE] [flags]``: render a scene to frames, a video and a report."""

from __future__ import annotations

import time

_STARTED = time.perf_counter()

import sys  # noqa: E402
from pathlib import Path  # noqa: E402

from . import cli  # noqa: E402
from .scene import VARIANTS, load_scene  # noqa: E402


def build_parser() -> cli.ArgumentParser:
    p = cli.ArgumentParser(prog="python -m shakehead.render",
                           description="Render a keyframed mesh to EXR/PNG frames, an MP4 and a report. "
                                       "Flags override the scene file.")
    cli.add_scene_argument(p)
    cli.add_motion_arguments(p)
    p.add_argument("--out", type=Path, metavar="DIR", help="output folder (default out/<scene name>)")
    p.add_argument("--spp", type=cli.positive_int, metavar="N", help="samples per pixel (render.spp)")
    p.add_argument("--size", type=cli.size, metavar="WxH", help="frame size in pixels (render.size)")
    p.add_argument("--seed", type=cli.nonnegative_int, metavar="N", help="scene seed (render.seed)")
    p.add_argument("--variant", choices=VARIANTS, help="Mitsuba variant (render.variant, default auto)")
    p.add_argument("--threads", type=cli.nonnegative_int, metavar="N", help="render threads, 0 = all cores (render.threads)")
    p.add_argument("--no-video", action="store_true", help="do not encode the MP4")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--only", metavar="FRAMES", help="render just these frames, e.g. 0-99,150,200-210")
    p.add_argument("--force", action="store_true",
                   help="render every frame, also those already on disk with matching records")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="send the frames to this Dask cluster")
    p.add_argument("--workers", type=cli.positive_int, metavar="N",
                   help="start a local Dask cluster of N worker processes")
    p.add_argument("--chunk", type=cli.positive_int, default=8, metavar="K",
                   help="frames per Dask task (default 8)")
    p.add_argument("--retries", type=cli.nonnegative_int, default=2, metavar="N",
                   help="retries of a failed Dask task (default 2)")
    p.add_argument("--golden", action="store_true",
                   help="render reference frames for python -m shakehead.diff: per frame the mean and "
                        "variance of --golden-batches renders at the scene's spp")
    p.add_argument("--golden-batches", type=cli.positive_int, default=16, metavar="K",
                   help="renders per golden frame (default 16, at least 2)")
    p.add_argument("--export-mitsuba", type=Path, metavar="PATH",
                   help="write frame 0's Mitsuba scene (PATH as XML, a .ply beside it) and exit")
    return p


_FLAGS = {"spp": "render.spp", "size": "render.size", "seed": "render.seed", "variant": "render.variant",
          "threads": "render.threads"}


def overrides(args) -> dict:
    """The scene keys that the given flags replace."""
    over = {key: getattr(args, flag) for flag, key in _FLAGS.items() if getattr(args, flag) is not None}
    return {**over, **cli.motion_overrides(args)}


def _main(argv: list[str] | None) -> int:
    from .diff import parse_only
    from .job import export, plan, run

    args = build_parser().parse_args(argv)
    if args.seed is not None and args.seed >= 2**32:
        raise cli.UsageError(f"argument --seed: must be below 2**32, got {args.seed}")
    scene = load_scene(args.scene or cli.default_scene(), overrides(args))
    out_dir = args.out if args.out is not None else Path("out") / scene.name
    if args.export_mitsuba is not None:
        ply = export(plan(scene, out_dir, make_output=False), args.export_mitsuba)
        print(f"shakehead: wrote {args.export_mitsuba} and {ply}; render with mi.load_file")
        return 0
    if args.golden and args.golden_batches < 2:
        raise cli.UsageError(f"argument --golden-batches: must be at least 2, got {args.golden_batches}")
    if args.scheduler and args.workers:
        raise cli.UsageError("arguments --scheduler and --workers: use one or the other")
    only = parse_only(args.only) if args.only else None
    p = plan(scene, out_dir, golden_batches=args.golden_batches if args.golden else 0)
    if args.scheduler or args.workers:
        from .scheduler import run_dask

        report = run_dask(p, scheduler=args.scheduler, workers=args.workers, chunk=args.chunk,
                          retries=args.retries, video=not args.no_video, progress=not args.no_progress,
                          frames=only, force=args.force, started=_STARTED)
    else:
        report = run(p, video=not args.no_video, progress=not args.no_progress, started=_STARTED,
                     frames=only, force=args.force)
    video = report["outputs"]["video"]
    where = f" -> {out_dir / video}" if video else f" -> {out_dir}"
    for f in report.get("failed_frames", []):
        print(f"shakehead: frame {f['index']} failed: {f['error']}", file=sys.stderr)
    n = report["frame_count"]
    reused = f", {report['frames_reused']} kept from an earlier run" if report["frames_reused"] else ""
    print(f"shakehead: {n} frames in {report['total_seconds']:.1f} s "
          f"({report['fps'] or 0:.2f} fps, {report['render_seconds'] / max(n, 1):.3f} s "
          f"per frame rendering, {report['startup_seconds']:.1f} s start-up{reused}){where}")
    return 1 if report.get("failed_frames") else 0


def main(argv: list[str] | None = None) -> int:
    return cli.run(lambda: _main(argv))


if __name__ == "__main__":
    sys.exit(main())
