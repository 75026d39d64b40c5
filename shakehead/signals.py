"""The signals that end a job, SIGINT (Ctrl-C), SIGTERM and SIGHUP (a closed terminal): noted, then acted on
where the job can stop cleanly. Pure Python, imported before anything heavy.

Raising KeyboardInterrupt wherever the main thread happens to be loses the
signal or corrupts the job: trimesh wraps its optional imports in ``except
BaseException`` (a Ctrl-C during them is swallowed and the job runs on to exit
0), numpy's import turns one into a 40-line "broken install" message, and a
signal in the middle of a render or a rename leaves half-written files. So
``python -m shakehead.render`` calls :func:`defer` as its first statement:
from then on a signal is only noted (:func:`pending`), the job looks at it at
its checkpoints (after the scene, after the plan, between frames, in every
wait) and stops there with exit code 128 + the signal (130, 143, 129).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

from .errors import Interrupted

#: the signals that end a job
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
_pending: list[int] = []  # the first signal noted and not yet acted on (a list: set from a handler)
_deferred = False


def note(signum, frame=None) -> None:
    """A signal handler that only notes the first signal."""
    if not _pending:
        _pending.append(signum)


def main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def defer() -> None:
    """From now on in this process, :data:`SIGNALS` are noted, never raised (main thread only)."""
    global _deferred
    if main_thread():
        for s in SIGNALS:
            signal.signal(s, note)
        _deferred = True


def deferred() -> bool:
    """Whether :func:`defer` was called in this process (a command line, not a library user's program)."""
    return _deferred


def pending() -> int | None:
    """The signal noted and not yet acted on, or None."""
    return _pending[0] if _pending else None


def take() -> int | None:
    """The signal noted, now acted on (cleared): a program that goes on after the job starts afresh."""
    return _pending.pop() if _pending else None


def check(message: str = "interrupted") -> None:
    """A checkpoint: raise :class:`Interrupted` (and clear the signal) if one was noted."""
    signum = take()
    if signum is not None:
        raise Interrupted(message, signum)


def ignore() -> None:
    """Ignore :data:`SIGNALS` in this process from now on (main thread only): a job's local worker process."""
    if main_thread():
        for s in SIGNALS:
            signal.signal(s, signal.SIG_IGN)


@contextlib.contextmanager
def blocked() -> Iterator[None]:
    """:data:`SIGNALS` blocked in this thread within the block: a signal that comes meanwhile waits, and is
    delivered (noted) once the block ends; threads and child processes started in the block inherit the
    mask, so a job's local Dask workers (and the cluster's own thread) never take a signal meant for the
    job (a terminal's Ctrl-C goes to the whole process group)."""
    if not main_thread():
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)
