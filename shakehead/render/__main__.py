"""``python -m shakehead.render [SCENE] [flags]``: render a scene to frames, a video and a report.

A thin layer over :func:`shakehead.api.render_job`.
"""

from __future__ import annotations

import time

_STARTED = time.perf_counter()

import argparse  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

from .. import api, cli  # noqa: E402
from ..scene.look import BACKGROUNDS, ENVIRONMENT_PRESETS, GROUND_MODES, LOOKS  # noqa: E402
from ..scene.model import DENOISE_QUALITIES, DENOISERS, INTEGRATORS, SAMPLERS, VARIANTS, VIEWS  # noqa: E402


def build_parser() -> cli.ArgumentParser:
    p = cli.ArgumentParser(prog="python -m shakehead.render",
                           description="Render a keyframed mesh to EXR/PNG frames, an MP4 and a report. "
                                       "Flags override the scene file.")
    cli.add_scene_argument(p)
    cli.add_motion_arguments(p)
    p.add_argument("--mesh", type=Path, metavar="PATH",
                   help="the mesh file to render (mesh.path); without a SCENE, every other setting is the default")
    p.add_argument("--up", type=cli.axis, metavar="AXIS", help="the mesh's up axis: auto, +x, -x, +y, -y, +z, -z "
                   "(mesh.up; auto: +Y for glTF, OBJ, PLY, OFF, +Z for STL, 3MF)")
    p.add_argument("--front", type=cli.axis_or_degrees, metavar="AXIS|DEG",
                   help="the mesh's front: an axis, or a yaw in degrees from the default front (mesh.front)")
    p.add_argument("--clay", action="store_true",
                   help="the scene's material everywhere, not the mesh's own (material.source = \"scene\")")
    p.add_argument("--out", type=Path, metavar="DIR", help="output folder (default out/<scene name>)")
    p.add_argument("--spp", type=cli.positive_int, metavar="N", help="samples per pixel (render.spp)")
    p.add_argument("--size", type=cli.size, metavar="WxH", help="frame size in pixels (render.size)")
    p.add_argument("--seed", type=cli.nonnegative_int, metavar="N", help="scene seed (render.seed)")
    p.add_argument("--variant", choices=VARIANTS, help="Mitsuba variant (render.variant, default auto)")
    p.add_argument("--threads", type=cli.nonnegative_int, metavar="N",
                   help="render threads, 0 = all cores (render.threads)")
    p.add_argument("--passes", metavar="LIST",
                   help="extra EXR channels, any of depth,normal,mask,flow,albedo,uv,spp (render.passes)")
    p.add_argument("--alpha", action="store_true", help="transparent background: RGBA frames (render.alpha)")
    p.add_argument("--shutter", type=cli.fraction, metavar="S",
                   help="motion blur: shutter open for this fraction of a frame, 0..1; 0.5 = 180 degrees "
                        "(render.shutter)")
    p.add_argument("--adaptive", action=argparse.BooleanOptionalAction, default=None,
                   help="adaptive sampling: more samples where the noise is, fewer where it is not "
                        "(render.adaptive); --no-adaptive: render.spp in every pixel")
    p.add_argument("--noise-threshold", type=cli.positive_number, metavar="E",
                   help="adaptive: the frame's relative error to stop at (render.noise_threshold)")
    p.add_argument("--min-spp", type=cli.positive_int, metavar="N",
                   help="adaptive: samples every pixel gets first, at least 2 (render.min_spp)")
    p.add_argument("--max-spp", type=cli.positive_int, metavar="N",
                   help="adaptive: the most samples a pixel gets (render.max_spp)")
    p.add_argument("--sampler", choices=SAMPLERS, help="Mitsuba sampler (render.sampler)")
    p.add_argument("--integrator", choices=INTEGRATORS,
                   help="lights: every light sampled at each vertex (default); path: Mitsuba's (render.integrator)")
    p.add_argument("--denoise", choices=DENOISERS, help="denoiser (render.denoise)")
    p.add_argument("--denoise-quality", choices=DENOISE_QUALITIES, help="OIDN preset (render.denoise_quality)")
    p.add_argument("--view", choices=VIEWS,
                   help="view transform of the PNG frames, video and review page: standard (sRGB clip), agx, "
                        "filmic (ACES fit), neutral (Khronos PBR Neutral); EXR frames stay linear (render.view)")
    p.add_argument("--exposure", type=cli.exposure, metavar="EV",
                   help="exposure in stops before the view transform, -10 to 10 (render.exposure)")
    p.add_argument("--look", choices=tuple(LOOKS),
                   help="environment, ground, background and view together (look; the scene's and the flags' "
                        "own keys win)")
    p.add_argument("--env", metavar="NAME|PATH",
                   help=f"environment map: a preset ({', '.join(ENVIRONMENT_PRESETS)}) or a lat-long .exr/.hdr "
                        "(environment.preset / environment.file)")
    p.add_argument("--env-rotation", type=cli.finite_number, metavar="DEG",
                   help="yaw of the environment about the up axis, degrees (environment.rotation)")
    p.add_argument("--env-strength", type=cli.positive_number, metavar="X",
                   help="the environment's brightness factor (environment.strength)")
    p.add_argument("--ground", choices=GROUND_MODES,
                   help="shadow: a shadow catcher under the object; visible: a floor; none (ground.mode)")
    p.add_argument("--background", choices=BACKGROUNDS,
                   help="behind the object: color, environment, blurred or transparent (environment.background)")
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


RENDER_OPTIONS = (*cli.MOTION_OPTIONS, "spp", "size", "seed", "variant", "threads", "passes", "alpha", "shutter",
                  "mesh", "up", "front", "clay", "sampler", "integrator", "denoise", "denoise_quality", "view",
                  "exposure", "look", "env", "env_rotation", "env_strength", "ground", "background", "adaptive",
                  "noise_threshold", "min_spp", "max_spp")


def _main(argv: list[str] | None) -> int:
    argv = cli.join_signed_axes(sys.argv[1:] if argv is None else list(argv), ("--up", "--front"))
    args = build_parser().parse_args(argv)
    if args.seed is not None and args.seed >= 2**32:
        raise cli.UsageError(f"argument --seed: must be below 2**32, got {args.seed}")
    scene = api.load_scene(args.scene, **cli.options(args, RENDER_OPTIONS))
    if args.export_mitsuba is not None:
        ply = api.export_mitsuba(scene, args.export_mitsuba)
        print(f"shakehead: wrote {args.export_mitsuba} and {ply}; render with mi.load_file")
        return 0
    if args.golden and args.golden_batches < 2:
        raise cli.UsageError(f"argument --golden-batches: must be at least 2, got {args.golden_batches}")
    report = api.render_job(scene, out=args.out, only=args.only, force=args.force, video=not args.no_video,
                            progress=not args.no_progress, workers=args.workers, scheduler=args.scheduler,
                            chunk=args.chunk, retries=args.retries, shared_output=args.shared_output,
                            golden_batches=args.golden_batches if args.golden else 0, started=_STARTED)
    where = f" -> {report.video}" if report.video else f" -> {report.out_dir}"
    for f in report.failed:
        print(f"shakehead: frame {f.index} failed: {f.error}", file=sys.stderr)
    n, t = report.frame_count, report.timing
    reused = f", {report.frames_reused} kept from an earlier run" if report.frames_reused else ""
    print(f"shakehead: {n} frames in {t.total_seconds:.1f} s "
          f"({report.fps or 0:.2f} fps, {report.render_seconds / max(n, 1):.3f} s "
          f"per frame rendering, {t.startup_seconds:.1f} s start-up{reused}){where}")
    return 1 if report.failed else 0


def main(argv: list[str] | None = None) -> int:
    return cli.run(lambda: _main(argv))


if __name__ == "__main__":
    sys.exit(main())
