"""``python -m shakehead.render [SCENE] [flags]``: render a scene to frames, a video and a report.

A thin layer over :func:`shakehead.api.render_job`.
"""

from __future__ import annotations

import time

_STARTED = time.perf_counter()

from .. import signals  # noqa: E402

if __name__ == "__main__":  # the command line (`shakehead render` defers in shakehead.__main__), not an import
    signals.defer()  # before the heavy imports: a signal from now on is noted, and ends the job at a checkpoint

import sys  # noqa: E402
from pathlib import Path  # noqa: E402

from .. import api, cli, options  # noqa: E402


def build_parser() -> cli.ArgumentParser:
    p = cli.ArgumentParser(prog="python -m shakehead.render",
                           description="Render a keyframed mesh to EXR/PNG frames, an MP4 and a report. "
                                       "Flags override the scene file.")
    cli.add_scene_argument(p)
    options.add_arguments(p, "render")  # every flag that sets a scene key: the one table, shakehead.options
    p.add_argument("--out", type=Path, metavar="DIR", help="output folder (default out/<scene name>)")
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
    p.add_argument("--shared-output", action="store_true",
                   help="Dask workers write the frames into --out themselves (it must be at the same path on "
                        "every worker); by default the frames come back and this process writes them")
    p.add_argument("--golden", action="store_true",
                   help="render reference frames for python -m shakehead.diff: per frame the mean and "
                        "variance of --golden-batches renders at the scene's spp")
    p.add_argument("--golden-batches", type=cli.positive_int, default=16, metavar="K",
                   help="renders per golden frame (default 16, at least 2)")
    p.add_argument("--export-mitsuba", type=Path, metavar="PATH",
                   help="write frame 0's Mitsuba scene (PATH as XML, a .ply beside it) and exit")
    return p


def _main(argv: list[str] | None) -> int:
    argv = cli.join_signed_axes(sys.argv[1:] if argv is None else list(argv), ("--up", "--front"))
    args = build_parser().parse_args(argv)
    meshes = args.mesh
    if meshes is not None and (len(meshes) > 1 or Path(meshes[0]).is_dir()):
        return _library(args, meshes)
    args.mesh = None if meshes is None else meshes[0]  # one file: a single job, as ever
    scene = api.load_scene(args.scene, _flags=True, **options.given(args, "render"))
    if meshes is None and scene.library.assets:  # a scene file that lists its assets ([library] assets)
        return _library(args, None)
    if args.export_mitsuba is not None:
        ply = api.export_mitsuba(scene, args.export_mitsuba)
        print(f"shakehead: wrote {args.export_mitsuba} and {ply}; render with mi.load_file")
        return 0
    report = api.render_job(scene, **_job_args(args))
    where = f" -> {report.video}" if report.video else f" -> {report.out_dir}"
    for f in report.failed:
        print(f"shakehead: frame {f.index} failed: {f.error}", file=sys.stderr)
    n, t = report.frame_count, report.timing
    reused = f", {report.frames_reused} kept from an earlier run" if report.frames_reused else ""
    print(f"shakehead: {n} frames in {t.total_seconds:.1f} s "
          f"({report.fps or 0:.2f} fps, {report.render_seconds / max(n, 1):.3f} s "
          f"per frame rendering, {t.startup_seconds:.1f} s start-up{reused}){where}")
    return report.exit_code


def _job_args(args) -> dict:
    """The job's keywords of render_job (and render_library) from the command line's flags."""
    if args.golden and args.golden_batches < 2:
        raise cli.UsageError(f"argument --golden-batches: must be at least 2, got {args.golden_batches}")
    return {"out": args.out, "only": args.only, "force": args.force, "video": not args.no_video,
            "progress": not args.no_progress, "workers": args.workers, "scheduler": args.scheduler,
            "chunk": args.chunk, "retries": args.retries, "shared_output": args.shared_output,
            "golden_batches": args.golden_batches if args.golden else 0, "started": _STARTED, "_flags": True}


def _library(args, meshes: list[Path] | None) -> int:
    """Several meshes, a folder, or a scene file's [library] assets (None): an asset library
    (shakehead.library), a job per asset, one process."""
    if args.export_mitsuba is not None:
        given = "the scene lists [library] assets" if meshes is None else f"--mesh got {len(meshes)} paths or a folder"
        raise cli.UsageError(f"argument --export-mitsuba: one mesh at a time ({given})")
    given = options.given(args, "render")
    given.pop("mesh", None)
    report = api.render_library(meshes, args.scene, **_job_args(args), **given)
    ok = sum(1 for a in report.assets if a.exit_code == 0)
    print(f"shakehead: library of {len(report.assets)} assets: {ok} rendered, {len(report.broken)} with errors "
          f"-> {report.index}")
    return report.exit_code


def main(argv: list[str] | None = None) -> int:
    return cli.run(lambda: _main(argv))


if __name__ == "__main__":
    sys.exit(main())
