"""Shared pieces of the command-line entry points: argument types, the error contract.

A user's mistake prints one line on stderr and exits 2; Ctrl-C exits 130.
"""

from __future__ import annotations

import argparse
import gc
import re
import signal
import sys
import threading
from collections.abc import Callable
from pathlib import Path

from .errors import Interrupted, ShakeheadError, UsageError


class ArgumentParser(argparse.ArgumentParser):
    """argparse that reports a bad command line as one line (UsageError) instead of two."""

    def error(self, message: str):
        raise UsageError(f"{message} (see {self.prog} --help)")


def positive_int(text: str) -> int:
    if not re.fullmatch(r"\+?\d+", text.strip()) or int(text) < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return int(text)


def nonnegative_int(text: str) -> int:
    if not re.fullmatch(r"\+?\d+", text.strip()):
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text!r}")
    return int(text)


def positive_number(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not (v > 0 and v < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return int(v) if v.is_integer() else v


def finite_number(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not (abs(v) < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return int(v) if v.is_integer() else v


def fraction(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not 0.0 <= v <= 1.0:
        raise argparse.ArgumentTypeError(f"must be a number from 0 to 1, got {text!r}")
    return v


def exposure(text: str) -> float:
    """EV within :data:`shakehead.output.view.EXPOSURE_RANGE` (render.exposure)."""
    from .output.view import EXPOSURE_RANGE

    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    lo, hi = EXPOSURE_RANGE
    if not lo <= v <= hi:
        raise argparse.ArgumentTypeError(f"must be a number of EV from {lo:g} to {hi:g}, got {text!r}")
    return v


def size(text: str) -> list[int]:
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not m or int(m.group(1)) < 1 or int(m.group(2)) < 1 or max(int(m.group(1)), int(m.group(2))) > 16384:
        raise argparse.ArgumentTypeError(f"must be WxH with positive integers up to 16384 (e.g. 320x240), got {text!r}")
    return [int(m.group(1)), int(m.group(2))]


def axis(text: str) -> str:
    a = text.strip().lower()
    a = a if a == "auto" or a[:1] in "+-" else "+" + a
    if a not in ("auto", "+x", "-x", "+y", "-y", "+z", "-z"):
        raise argparse.ArgumentTypeError(f"must be auto or an axis: +x, -x, +y, -y, +z, -z; got {text!r}")
    return a


def axis_or_degrees(text: str) -> str | float:
    try:
        v = float(text)
    except ValueError:
        return axis(text)
    if not v == v or abs(v) == float("inf"):
        raise argparse.ArgumentTypeError(f"must be an axis or a finite number of degrees, got {text!r}")
    return v


def join_signed_axes(argv: list[str], flags: tuple[str, ...]) -> list[str]:
    """``--up -x`` -> ``--up=-x``: argparse would take a value starting with '-' for a flag."""
    out, i = [], 0
    while i < len(argv):
        if argv[i] in flags and i + 1 < len(argv) and re.fullmatch(r"-[xyzXYZ]", argv[i + 1]):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out


def add_scene_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", nargs="?", type=Path, default=None, metavar="SCENE",
                        help="scene file (TOML); default scenes/shakehead.toml")


def run(main: Callable[[], int]) -> int:
    """Call ``main``; turn a ShakeheadError into one line on stderr and exit code 2, an interrupt
    into one line and 128 + the signal (130 for Ctrl-C).

    SIGTERM is Ctrl-C's twin here: before and after a job's frames it raises (nothing is being
    written then); during them the run loop notes it and stops between frames.
    """
    from .render import mitsuba_log

    mitsuba_log.own_process()  # a command line: Mitsuba's log lines are shakehead's to word
    previous = signal.signal(signal.SIGTERM, _terminated) if _main_thread() else None
    try:
        return main()
    except ShakeheadError as err:
        print(f"shakehead: error: {err}", file=sys.stderr)
        return 2
    except Interrupted as err:
        print(f"shakehead: {err}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print("shakehead: interrupted", file=sys.stderr)
        return 130
    finally:
        # the error's traceback held Mitsuba's and OpenImageIO's objects in reference cycles: free them
        # now, while their modules are alive, or nanobind lists them as leaks at exit
        gc.collect()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _terminated(signum, frame):
    raise Interrupted("interrupted", signum)


def add_motion_arguments(parser: argparse.ArgumentParser) -> None:
    """--frames, --fps, --loops, --turntable and --turns, shared by shakehead.render and shakehead.spline."""
    parser.add_argument("--frames", type=positive_int, metavar="N",
                        help="frames per keyframe interval (scene: animation.frames_per_key, default 50)")
    parser.add_argument("--fps", type=positive_number, metavar="N", help="frames per second (animation.fps)")
    parser.add_argument("--loops", type=positive_int, metavar="N", help="passes over a looping track (animation.loops)")
    parser.add_argument("--turntable", action="store_true",
                        help="turn about the vertical axis in even steps, --frames frames a turn (a seamless loop)")
    parser.add_argument("--turns", type=positive_int, metavar="N", help="turns of a turntable (default 1)")


def options(args, names) -> dict:
    """The options ``names`` (see :data:`shakehead.api.OPTION_KEYS`) as parsed from the command line."""
    return {name: getattr(args, name) for name in names}


MOTION_OPTIONS = ("frames", "fps", "loops", "turntable", "turns")
