"""``python -m shakehead.review OUT_DIR``: rebuild a render folder's review.html from what is on disk."""

from __future__ import annotations

import sys
from pathlib import Path

from .. import cli
from .page import write_page


def _main(argv: list[str] | None) -> int:
    p = cli.ArgumentParser(prog="python -m shakehead.review",
                           description="Rebuild OUT_DIR/review.html from the folder's report.json, frames, "
                                       "plots and orientation views (no rendering).")
    p.add_argument("out_dir", type=Path, metavar="OUT_DIR", help="a render output folder")
    args = p.parse_args(argv)

    path = write_page(args.out_dir)
    print(f"shakehead: wrote {path}")
    return 0


def main(argv: list[str] | None = None) -> int:
    return cli.run(lambda: _main(argv))


if __name__ == "__main__":
    sys.exit(main())
