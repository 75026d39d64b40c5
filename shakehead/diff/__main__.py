"""``python -m shakehead.diff GOLDEN TEST``: did a change alter the pictures, or is it noise?

GOLDEN and TEST are two render output folders, or two asset libraries (folders with a library.json,
diffed asset by asset: :mod:`.library`). Exit 0 when every frame passes, 1 on a regression, 2 on a usage
or input error.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

from .. import cli
from ..files import write_output
from ..ranges import format_ranges, parse_ranges
from . import ci
from .compare import diff_folders
from .library import diff_libraries, is_library
from .update import select, update


def build_parser() -> cli.ArgumentParser:
    p = cli.ArgumentParser(prog="python -m shakehead.diff",
                           description="Regression-diff two render output folders, telling real changes from noise.")
    p.add_argument("golden", type=Path, metavar="GOLDEN",
                   help="reference output folder (render --golden), or an asset library's")
    p.add_argument("test", type=Path, metavar="TEST", help="output folder to test")
    p.add_argument("--report", type=Path, metavar="DIR", help="write a self-contained HTML report and summary.json")
    p.add_argument("--json", type=Path, metavar="FILE", help="write the JSON summary")
    p.add_argument("--config", type=Path, metavar="FILE",
                   help="masks and rules (TOML); default: diff.toml in GOLDEN when there is one")
    p.add_argument("--junit", type=Path, metavar="FILE", help="write JUnit XML: a testcase per frame")
    p.add_argument("--summary", type=Path, metavar="FILE",
                   help="write a markdown summary (default: $GITHUB_STEP_SUMMARY when set)")
    p.add_argument("--update", nargs="?", const="failed", choices=("failed", "all"), metavar="all",
                   help="rewrite the golden frames that failed or are new; 'all': every frame; with --only: "
                        "the frames it names")
    p.add_argument("--only", metavar="FRAMES", help="frames to compare, e.g. 0-9,20")
    return p


def _main(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    if args.only:
        parse_ranges(args.only, "argument --only")  # a bad token: an error before the folders are read
    if is_library(args.golden) or is_library(args.test):
        return _libraries(args)
    result = diff_folders(args.golden, args.test, args.only or None, allow_new=bool(args.update), config=args.config,
                          only_what="argument --only")
    print(result.table())
    summ = result.summary()
    if args.json:
        write_output(args.json, json.dumps(summ, indent=1) + "\n", "--json")
    if args.report:
        result.write_report(args.report)
    if args.junit:
        write_output(args.junit, ci.junit(result, args.report), "--junit")
    _write_summary(args, ci.summary_markdown(result, result.config))
    if os.environ.get("GITHUB_ACTIONS") == "true":
        for line in ci.annotations(result):
            print(line)
    failed = result.failed_frames
    print(f"shakehead.diff: {len(result.frames) - len(failed)} of {len(result.frames)} frames pass"
          + (f"; failed: {format_ranges(failed)}" if failed else ""))
    if args.update:
        todo = select(list(result.frames), args.update, [d.index for d in result.frames] if args.only else None)
        done = update(result.golden, result.test, todo, log=lambda s: print(s, file=sys.stderr),
                      results=list(result.frames))
        return 0 if set(failed) <= set(done) else 1
    return 0 if not failed else 1


def _write_summary(args, text: str) -> None:
    """The markdown summary to --summary, else appended to $GITHUB_STEP_SUMMARY when set."""
    summary_to = args.summary or (Path(os.environ["GITHUB_STEP_SUMMARY"]) if os.environ.get("GITHUB_STEP_SUMMARY")
                                  else None)
    if args.summary:
        write_output(summary_to, text, "--summary")
    elif summary_to:  # GitHub's file of the step: other steps' summaries stay
        try:
            with open(summary_to, "a", encoding="utf-8") as f:
                f.write(text)
        except OSError as err:
            raise cli.UsageError(f"GITHUB_STEP_SUMMARY {summary_to}: cannot write ({err.strerror or err})") from None


def _libraries(args) -> int:
    """Two asset libraries, asset by asset (shakehead.diff.library)."""
    if args.update and args.only:
        raise cli.UsageError("argument --only: with two libraries, --update takes whole assets (their failing "
                             "frames, or all with --update all)")
    result = diff_libraries(args.golden, args.test, args.only or None, allow_new=bool(args.update),
                            config=args.config, only_what="argument --only")
    print(result.table())
    if args.json:
        write_output(args.json, json.dumps(result.summary(), indent=1) + "\n", "--json")
    if args.report:
        result.write_report(args.report)
    if args.junit:
        write_output(args.junit, result.junit(args.report), "--junit")
    _write_summary(args, result.summary_markdown())
    if os.environ.get("GITHUB_ACTIONS") == "true":
        for line in result.annotations():
            print(line)
    failed, n = result.failed, len(result.names)
    print(f"shakehead.diff: {n - len(failed)} of {n} assets pass"
          + (f"; failed: {', '.join(failed)}" if failed else ""))
    if args.update:
        result.update(args.update, log=lambda s: print(s, file=sys.stderr))
        return 1 if result.errors or result.removed else 0
    return 0 if not failed else 1


def main(argv: list[str] | None = None) -> int:
    return cli.run(lambda: _main(argv))


if __name__ == "__main__":
    sys.exit(main())
