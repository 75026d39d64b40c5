"""Shared pieces of the command-line entry points: argument types, the error contract.

A user's mistake prints one line on stderr and exits 2; Ctrl-C exits 130.
"""

from __future__ import annotations

import argparse
import gc
import re
import signal
import sys
from collections.abc import Callable
from pathlib import Path

from . import signals
from .errors import Interrupted, ShakeheadError, UsageError
from .options import (  # noqa: F401  (the command lines' argument types, from the one options table's module)
    axis,
    axis_or_degrees,
    exposure,
    finite_number,
    fraction,
    nonnegative_int,
    positive_int,
    positive_number,
    size,
)
from .render import mitsuba_log


class ArgumentParser(argparse.ArgumentParser):
    """argparse that reports a bad command line as one line (UsageError) instead of two."""

    def error(self, message: str):
        raise UsageError(f"{message} (see {self.prog} --help)")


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
    into one line and 128 + the signal (130 for Ctrl-C, 143 for SIGTERM, 129 for SIGHUP).

    Under :func:`shakehead.signals.defer` (``python -m shakehead.render``) signals are noted and acted on
    at the job's checkpoints; a signal noted when ``main`` returns still ends the process with its code.
    Elsewhere SIGTERM and SIGHUP are Ctrl-C's twins: they raise.
    """
    mitsuba_log.own_process()  # a command line: Mitsuba's log lines are shakehead's to word
    raising = signals.main_thread() and not signals.deferred()
    previous = {s: signal.signal(s, _terminated) for s in (signal.SIGTERM, signal.SIGHUP)} if raising else {}
    try:
        code = main()
        signals.check()  # a signal that came after the last checkpoint is not lost
        return code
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
        for s, handler in previous.items():
            signal.signal(s, handler)


def _terminated(signum, frame):
    raise Interrupted("interrupted", signum)
