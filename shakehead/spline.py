"""``python -m shakehead.spline [SCENE]``: the spline stage alone, no renderer.

Writes transforms.json, euler.csv, euler.png and motion.png (or prints the
JSON with ``--stdout``); ``--check`` checks the motion. Needs numpy (and
matplotlib for the plots) only.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from . import api, cli, options
from .files import ensure_dir
from .motion import checks
from .motion.io import transforms_json, write_track
from .scene.camera import pinhole


def build_parser() -> cli.ArgumentParser:
    p = cli.ArgumentParser(prog="python -m shakehead.spline",
                           description="Interpolate a scene's keyframes into the per-frame transform list.")
    cli.add_scene_argument(p)
    p.add_argument("--out", type=Path, metavar="DIR", help="output folder (default out/<scene name>)")
    options.add_arguments(p, "spline")
    p.add_argument("--stdout", action="store_true", help="print transforms.json instead of writing files")
    p.add_argument("--check", action="store_true",
                   help="check the motion: exit 1 naming the frame on a discontinuity, a flip or a pose "
                        "near gimbal lock, 0 on a clean track")
    p.add_argument("--gimbal-threshold", type=cli.positive_number, default=10, metavar="DEG",
                   help="closest allowed distance to gimbal lock for --check, degrees (default 10)")
    return p


def _main(argv: list[str] | None) -> int:

    args = build_parser().parse_args(argv)
    scene = api.load_scene(args.scene, _flags=True, **options.given(args, "spline"))
    track = api.build_track(scene)
    if args.check:
        problems = checks.check(track, gimbal_threshold=math.radians(args.gimbal_threshold))
        for prob in problems:
            print(f"shakehead.spline: {prob}")
        s = checks.summary(track, problems)
        print(f"shakehead.spline: {len(track)} frames, {len(problems)} problems; max angular speed "
              f"{s['max_angular_speed']:.3f} rad/s, max acceleration {s['max_angular_acceleration']:.3f} rad/s^2"
              + ("" if s["min_gimbal_distance"] is None else
                 f", closest to gimbal lock {math.degrees(s['min_gimbal_distance']):.1f} degrees"))
        return 1 if problems else 0
    if args.stdout:
        json.dump(transforms_json(track, pinhole(scene), scene.render.shutter), sys.stdout, indent=1)
        sys.stdout.write("\n")
        return 0
    out_dir = args.out if args.out is not None else Path("out") / scene.name
    ensure_dir(out_dir)
    write_track(track, out_dir, camera=pinhole(scene), shutter=scene.render.shutter)
    print(f"shakehead: {len(track)} frames -> {out_dir}/transforms.json, euler.csv, euler.png, motion.png")
    return 0


def main(argv: list[str] | None = None) -> int:
    return cli.run(lambda: _main(argv))


if __name__ == "__main__":
    sys.exit(main())
