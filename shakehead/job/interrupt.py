"""SIGINT, SIGTERM and SIGHUP during a job: noted, never raised in the middle of a render.

Raising KeyboardInterrupt wherever the main thread happens to be (inside
Mitsuba's Python integrator, between an EXR write and its rename, in the
encoder) leaves tracebacks, aborts and half-written files. Instead the
handlers only note the signal (:mod:`shakehead.signals`); the run loop looks
at :class:`Stop` between frames, drops the frame in flight, lets the writer
finish what it holds and stops. A signal noted before the loop (during
start-up, under :func:`shakehead.signals.defer`) stops it at once. Mitsuba
installs its own SIGINT handler around a render, which cancels the render
and then hands the signal on to ours.
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator

from .. import signals


class Stop:
    """The first signal that arrived (this job's, or noted before it started), if any."""

    @property
    def signum(self) -> int | None:
        return signals.pending()

    def __bool__(self) -> bool:
        return self.signum is not None


@contextlib.contextmanager
def noted_signals() -> Iterator[Stop]:
    """Within the block, :data:`shakehead.signals.SIGNALS` are noted in the yielded :class:`Stop` (main thread
    only: elsewhere signals cannot be caught, and the host program keeps its own handling)."""
    stop = Stop()
    if not signals.main_thread():
        yield stop
        return
    previous = {s: signal.signal(s, signals.note) for s in signals.SIGNALS}
    try:
        yield stop
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
