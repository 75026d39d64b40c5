"""SIGINT and SIGTERM during a job: noted, never raised in the middle of a render.

Raising KeyboardInterrupt wherever the main thread happens to be (inside
Mitsuba's Python integrator, between an EXR write and its rename, in the
encoder) leaves tracebacks, aborts and half-written files. Instead the
handlers only note the signal; the run loop looks at :attr:`Stop.signum`
between frames, drops the frame in flight, lets the writer finish what it
holds and stops. Mitsuba installs its own SIGINT handler around a render,
which cancels the render and then hands the signal on to ours.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator


class Stop:
    """The first SIGINT or SIGTERM that arrived, if any."""

    def __init__(self) -> None:
        self.signum: int | None = None

    def __bool__(self) -> bool:
        return self.signum is not None

    def _note(self, signum, frame) -> None:
        if self.signum is None:
            self.signum = signum


@contextlib.contextmanager
def noted_signals() -> Iterator[Stop]:
    """Within the block, SIGINT and SIGTERM are noted in the yielded :class:`Stop` (main thread only:
    elsewhere signals cannot be caught, and the host program keeps its own handling)."""
    stop = Stop()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return
    previous = {s: signal.signal(s, stop._note) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
