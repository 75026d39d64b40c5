"""``python -m shakehead`` / ``shakehead``: one command, its subcommands the pipeline's command lines.

``shakehead render ...`` is ``python -m shakehead.render ...``; the same for
spline, diff, review, bench and headmesh.
"""

from __future__ import annotations

import importlib
import sys

from . import signals
from .version import __version__

#: subcommand -> (module whose main(argv) runs it, one line of help)
COMMANDS = {
    "render": ("shakehead.render.__main__", "render a scene to EXR/PNG frames, an MP4 and report.json"),
    "spline": ("shakehead.spline", "the spline stage alone: transforms.json, euler.csv, plots, --check"),
    "diff": ("shakehead.diff.__main__", "regression-diff two render output folders, telling changes from noise"),
    "review": ("shakehead.review.__main__", "rebuild a render folder's review.html from what is on disk"),
    "bench": ("shakehead.bench.__main__", "the render loop's speed against Mitsuba's own, and memory"),
    "headmesh": ("shakehead.mesh.head", "regenerate the default scene's head mesh"),
}


def usage() -> str:
    width = max(map(len, COMMANDS))
    rows = "\n".join(f"  {name:<{width}}  {help_}" for name, (_, help_) in COMMANDS.items())
    return (f"usage: shakehead COMMAND [ARGS...]   (or python -m shakehead COMMAND ...)\n\ncommands:\n{rows}\n\n"
            f"shakehead COMMAND --help shows a command's options; shakehead --version the version.")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(usage())
        return 0
    if argv[0] in ("-V", "--version"):

        print(f"shakehead {__version__}")
        return 0
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        import difflib

        hint = difflib.get_close_matches(name, COMMANDS, n=1)
        print(f"shakehead: error: unknown command {name!r}"
              + (f"; did you mean '{hint[0]}'?" if hint else f"; use one of {', '.join(COMMANDS)}"), file=sys.stderr)
        return 2
    if name == "render":  # as python -m shakehead.render does, before its heavy imports (see shakehead.signals)
        signals.defer()
    return importlib.import_module(COMMANDS[name][0]).main(rest)


if __name__ == "__main__":
    sys.exit(main())
