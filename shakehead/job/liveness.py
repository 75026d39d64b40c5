"""Whether the writer of a job record or a partial file still runs: on this host by its pid (and the
pid's start time, so that a reused pid is not taken for the old process), elsewhere by a lease."""

from __future__ import annotations

import contextlib
import os
import socket
import time
from pathlib import Path

LEASE_SECONDS = 120.0  # a job (or a partial file) of another host older than this is dead


def host_name() -> str:
    return socket.gethostname()


def pid_start(pid: int) -> str | None:
    """The start time (clock ticks since boot) of process ``pid``, None if it is gone or a zombie."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat[stat.rindex(")") + 2:].split()
    return None if fields[0] in ("Z", "X") else fields[19]


def pid_alive(pid: int, start: str | None = None) -> bool:
    """Process ``pid`` of this host runs (and, given its recorded ``start``, is still that process)."""
    if pid <= 0:
        return False
    if Path("/proc/self/stat").exists():
        now = pid_start(pid)
        return now is not None and (start is None or now == start)
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _partial_owner(name: str) -> tuple[str, int] | None:
    """(host, pid) from a partial file's name ``.NAME.partial-HOST-PID`` (or the older ``-PID``)."""
    tail = name.rsplit(".partial-", 1)[-1]
    host, _, pid = tail.rpartition("-")
    if not pid.isdigit():
        return None
    return host or host_name(), int(pid)


def clean_partials(out_dir: Path, live_jobs: set[str] | None = None, now: float | None = None) -> int:
    """Remove the hidden partial files whose writer is gone; returns how many.

    A partial file of this host is removed when its pid no longer runs; one of another host when no
    live job of that host and pid is in ``live_jobs`` and the file is older than the lease (a Dask
    worker writing into a shared folder has no record of its own, and its partials are fresh).
    """
    now = time.time() if now is None else now
    me, n = host_name(), 0
    for d in (out_dir, out_dir / "frames", out_dir / "review"):
        for f in d.glob(".*.partial-*"):
            owner = _partial_owner(f.name)
            if owner is None:
                continue
            host, pid = owner
            if host == me:
                gone = pid != os.getpid() and not pid_alive(pid)
            else:
                age = 0.0
                with contextlib.suppress(OSError):
                    age = now - f.stat().st_mtime
                gone = f"{host}-{pid}" not in (live_jobs or set()) and age > LEASE_SECONDS
            if gone:
                with contextlib.suppress(OSError):
                    f.unlink()
                    n += 1
    return n
