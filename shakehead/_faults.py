"""Fault injection for the test suite, in one place: the ``SHAKEHEAD_TEST_FAULTS`` variable.

Unset in normal use. The test suite sets it to a comma-separated list of
``NAME`` or ``NAME=VALUE`` items to reach failure paths that a healthy
machine never takes:

- ``fastpath_mismatch``: the fast instance update's self-check moves the
  object without telling Embree (the self-check must then fail);
- ``worker_exit=FRAME:MARKER``: the Dask worker about to finish frame FRAME
  exits hard, once (the file MARKER records that it did);
- ``renew_seconds=S``: a job renews its record in a shared folder every S
  seconds (a heartbeat a test can watch), not every 15;
- ``kill_after=NAME``: the process kills itself (SIGKILL) the moment a file
  named NAME is renamed into place: a kill between two files of one frame, at
  a moment no outside watcher can hit reliably on a loaded machine.

A malformed item (an unknown name, a bad value) is ignored with one warning
line on stderr: a stray variable must never break a render.
"""

from __future__ import annotations

import os
import re
import sys
from functools import lru_cache

ENV = "SHAKEHEAD_TEST_FAULTS"
#: fault name -> the pattern its value must match in full ("" = no value)
KNOWN = {"fastpath_mismatch": "", "worker_exit": r"\d+:.+", "renew_seconds": r"\d+(\.\d+)?",
         "kill_after": r"[^/\\]+"}


@lru_cache(maxsize=8)
def _parse(text: str) -> dict[str, str]:
    out, bad = {}, []
    for item in filter(None, (s.strip() for s in text.split(","))):
        name, _, value = item.partition("=")
        name, value = name.strip(), value.strip()
        if name in KNOWN and re.fullmatch(KNOWN[name], value):
            out[name] = value
        else:
            bad.append(item)
    if bad:
        print(f"shakehead: ignoring malformed {ENV} item(s) {', '.join(map(repr, bad))} "
              f"(known: {', '.join(KNOWN)})", file=sys.stderr)
    return out


def fault(name: str) -> str | None:
    """The value of the injected fault ``name`` ("" when it takes none), None when not asked for."""
    return _parse(os.environ.get(ENV, "")).get(name)
