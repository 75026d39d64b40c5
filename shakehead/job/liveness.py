"""Whether the writer of a job record or a partial file still runs, without trusting host names or clocks.

A job is known by a random token of its process (:func:`shakehead.files.owner_token`), never by its host
name: containers of a farm often share one, and in PID namespaces of their own they can all be pid 1.

- Where a record proves it comes from this very kernel and PID namespace (its :func:`machine_id`: the
  boot id and the PID namespace), its pid tells (and the pid's start time, so that a reused pid is not
  taken for the old process).
- Elsewhere the record's own heartbeat counter tells: its job rewrites the record with the counter one
  higher every few seconds, and a reader judges it dead only when the counter has not changed for
  :data:`LEASE_SECONDS` of the reader's own monotonic clock, as lease systems (etcd, ZooKeeper, Chubby)
  do. Wall clocks are never compared across hosts: a clock minutes ahead takes no live job for dead.
"""

from __future__ import annotations

import contextlib
import os
import socket
import time
from pathlib import Path

from ..files import owner_token

LEASE_SECONDS = 120.0  # a record of another machine whose heartbeat stood still this long is dead


def host_name() -> str:
    """This host's name: for people (messages, record names), never for liveness."""
    return socket.gethostname()


def machine_id() -> str | None:
    """The kernel boot and PID namespace this process runs in (``BOOT-ID:pid:[NS]``), or None where /proc
    does not tell: two processes with one machine id can see each other's pids."""
    try:
        boot = Path("/proc/sys/kernel/random/boot_id").read_text().strip()
        return f"{boot}:{os.readlink('/proc/self/ns/pid')}"
    except OSError:
        return None


def pid_start(pid: int) -> str | None:
    """The start time (clock ticks since boot) of process ``pid``, None if it is gone or a zombie."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat[stat.rindex(")") + 2:].split()
    return None if fields[0] in ("Z", "X") else fields[19]


def pid_stopped(pid: int) -> bool:
    """Process ``pid`` of this machine is stopped (SIGSTOP, or a debugger's stop): alive, but not working."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rindex(")") + 2:].split()[0] in ("T", "t")


def pid_alive(pid: int, start: str | None = None) -> bool:
    """Process ``pid`` of this machine runs (and, given its recorded ``start``, is still that process)."""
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


def partial_owner(name: str) -> str | None:
    """The owner token of a partial file ``.NAME.partial-HOST-PID-TOKEN``; None for other names (and the
    token-less names of older versions)."""
    if ".partial-" not in name:
        return None
    tail = name.rsplit(".partial-", 1)[-1]
    parts = tail.rsplit("-", 2)
    return parts[2] if len(parts) == 3 and parts[1].isdigit() and parts[2] else None


def clean_partials(out_dir: Path, live: set[str], dead: set[str], now: float | None = None) -> int:
    """Remove the hidden partial files whose writer is gone; returns how many.

    A partial file is kept while its owner token is a live job's (``live``) or this process's; removed when
    it is a dead job's (``dead``); a partial of no job in the folder (a Dask worker writing a shared output
    folder has no record of its own, nor has an older version's) is removed only when older than the lease.
    """
    now = time.time() if now is None else now
    mine, n = owner_token(), 0
    for d in (out_dir, out_dir / "frames", out_dir / "review"):
        for f in d.glob(".*.partial-*"):
            owner = partial_owner(f.name)
            if owner == mine or owner in live:
                continue
            gone = owner in dead
            if not gone:
                with contextlib.suppress(OSError):
                    gone = now - f.stat().st_mtime > LEASE_SECONDS
            if gone:
                with contextlib.suppress(OSError):
                    f.unlink()
                    n += 1
    return n
