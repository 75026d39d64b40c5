"""Jobs that share an output folder: job records, frame claims, leases, and who finishes the folder.

Several processes (on one machine or on several, over a shared disk) may
render disjoint or overlapping frames of one job into one folder, as a
render farm does with ``--only``. They cooperate through ``.shakehead/`` in
the folder:

- ``jobs/HOST-PID.json``: one record per running job (its host, pid, the
  start time of that pid, its render settings and track). The job renews the
  file's mtime every :data:`RENEW_SECONDS`; that is its lease.
- ``claims/NNNN.json``: the claim of frame NNNN, naming the job that renders
  it. A frame is claimed just before it is rendered.
- ``lock``: an exclusive ``flock`` held for the few milliseconds of every
  claim, take-over or check, so that two jobs never both take a frame.

A job is alive when its record exists and, on this host, its pid runs (and
is the same process: the pid's start time matches) or, on another host, its
lease is younger than :data:`LEASE_SECONDS`. Claims and partial files of a
dead job are taken over or removed; a live job's never are. The last job to
leave the folder (no other live job remains) is the one that writes the
video and report.json.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .. import signals
from ..errors import RenderError
from ..files import ensure_dir, write_text
from .key import differences
from .liveness import LEASE_SECONDS, clean_partials, host_name, pid_alive, pid_start

__all__ = ["LEASE_SECONDS", "SharedFolder", "JobRecord", "clean_partials", "differences", "host_name", "pid_alive",
           "pid_start"]

RENEW_SECONDS = 15.0  # how often a job renews its record
LOCK_NOTICE_SECONDS = 2.0  # a wait for the folder's lock longer than this is said


@dataclass(frozen=True)
class JobRecord:
    """A job in the folder, as its record says."""

    host: str
    pid: int
    pid_start: str | None
    started: float  # time.time() at its start
    key: str  # render key
    track_hash: str
    settings: dict[str, Any]  # what the render key is the digest of
    animation: dict[str, Any]
    renewed: float = 0.0  # the record's mtime

    @property
    def name(self) -> str:
        return f"{self.host}-{self.pid}"

    def describe(self) -> str:
        return f"job {self.host}:{self.pid} (started {time.strftime('%H:%M:%S', time.localtime(self.started))})"

    def alive(self, now: float | None = None) -> bool:
        if self.host == host_name():
            return pid_alive(self.pid, self.pid_start)
        return (time.time() if now is None else now) - self.renewed < LEASE_SECONDS

    def to_json(self) -> dict[str, Any]:
        return {"host": self.host, "pid": self.pid, "pid_start": self.pid_start, "started": self.started,
                "key": self.key, "track_hash": self.track_hash, "settings": self.settings,
                "animation": self.animation}


class SharedFolder:
    """This job's place in a shared output folder; use :meth:`join`, :meth:`claim`, :meth:`leave`.

    Parameters
    ----------
    plan : shakehead.job.plan.Plan
    settings : dict
        What the job's render key is the digest of (``plan.settings``).
    clock : callable
        ``time.time``; injected for tests.
    log : callable
        Where a long wait says what it waits for (default: a line on stderr).
    """

    def __init__(self, plan, clock: Callable[[], float] = time.time, log: Callable[[str], None] | None = None):
        self.plan = plan
        self.log = log or (lambda s: print(s, file=sys.stderr))
        self.root = Path(plan.out_dir) / ".shakehead"
        self.clock = clock
        self.me = JobRecord(host_name(), os.getpid(), pid_start(os.getpid()), clock(), plan.key,
                            plan.track.content_hash, plan.settings, plan.scene.to_dict()["animation"])
        self._claimed: set[int] = set()
        self._stop = threading.Event()
        self._heart: threading.Thread | None = None
        self._mutex = threading.Lock()  # flock excludes other processes; this, other threads here

    # -- the folder lock and the records ---------------------------------------------------------

    @contextlib.contextmanager
    def _locked(self) -> Iterator[None]:
        """The folder's lock, held for the block. Waited for in short tries, never in one blocking call: a
        wait of more than :data:`LOCK_NOTICE_SECONDS` says what it waits for, and a signal ends it (see
        :mod:`shakehead.signals`; the one noted is acted on at once)."""
        with self._mutex, open(self.root / "lock", "a+b") as f:
            t0, said = time.monotonic(), False
            while True:
                try:
                    fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    pass
                if signals.main_thread():  # the heartbeat thread waits on; the job's own thread acts
                    signals.check(f"interrupted while waiting for the folder's lock ({self.root / 'lock'})")
                if not said and time.monotonic() - t0 > LOCK_NOTICE_SECONDS:
                    self.log(f"shakehead: waiting for the folder's lock ({self.root / 'lock'}): another job "
                             "holds it (a stopped job holds it until it goes on or ends)")
                    said = True
                time.sleep(0.05)
            try:
                yield
            finally:
                fcntl.flock(f, fcntl.LOCK_UN)

    def _record_path(self, rec: JobRecord) -> Path:
        return self.root / "jobs" / f"{rec.name}.json"

    def _claim_path(self, i: int) -> Path:
        return self.root / "claims" / f"{i:06d}.json"

    def jobs(self) -> list[JobRecord]:
        """Every job record in the folder (ours too), alive or not."""
        out = []
        for f in sorted((self.root / "jobs").glob("*.json")):
            try:
                d = json.loads(f.read_text())
                out.append(JobRecord(d["host"], int(d["pid"]), d.get("pid_start"), float(d["started"]),
                                     d["key"], d["track_hash"], d.get("settings", {}), d.get("animation", {}),
                                     f.stat().st_mtime))
            except (OSError, ValueError, KeyError, TypeError):
                continue  # being written, or not ours to read: never a reason to fail
        return out

    def others(self) -> list[JobRecord]:
        """The other live jobs in the folder."""
        now = self.clock()
        return [r for r in self.jobs() if r.name != self.me.name and r.alive(now)]

    def _owner(self, i: int) -> str | None:
        """The job name in frame ``i``'s claim, None if unclaimed."""
        try:
            return json.loads(self._claim_path(i).read_text())["job"]
        except (OSError, ValueError, KeyError, TypeError):
            return None

    # -- joining and leaving ---------------------------------------------------------------------

    def join(self, force: bool = False, conflict: Callable[[], str | None] | None = None) -> None:
        """Enter the folder: refuse a live job of other settings (unless ``force``), write our record,
        clear what dead jobs left (records, claims, partial files) and start renewing our lease.

        ``conflict`` (called before the lock is taken, unless ``force``: it reads every frame's header,
        which other jobs need not wait for; a live job of other settings is refused under the lock) says
        why the frames on disk forbid this job, or None.

        Raises
        ------
        RenderError
            If another live job renders this folder with other settings or another track, or
            ``conflict`` says so; nothing is written then.
        """
        for d in ("jobs", "claims"):
            ensure_dir(self.root / d)
        why = conflict() if conflict is not None and not force else None
        with self._locked():
            if not force:
                self._refuse_others()
                if why:
                    raise RenderError(f"{self.plan.out_dir}: {why}; use --force to replace them, or another --out")
            self._clear_dead()
            _write(self._record_path(self.me), self.me.to_json())
        self._heart = threading.Thread(target=self._renew, name="shakehead-lease", daemon=True)
        self._heart.start()

    def _refuse_others(self) -> None:
        for rec in self.others():
            if rec.key == self.me.key and rec.track_hash == self.me.track_hash:
                continue
            diff = differences(self.me.settings, rec.settings) if rec.key != self.me.key else []
            if rec.track_hash != self.me.track_hash:
                diff += differences(self.me.animation, rec.animation, "animation.") or ["the track (its motion)"]
            raise RenderError(f"{self.plan.out_dir}: {rec.describe()} is rendering this folder with other "
                              f"settings ({'; '.join(diff[:3])}); wait for it, use another --out, or --force")

    def _clear_dead(self) -> None:
        """Remove the records and claims of dead jobs, and the partial files whose writer is gone."""
        now, live = self.clock(), set()
        for rec in self.jobs():
            if rec.name == self.me.name or rec.alive(now):
                live.add(rec.name)
            else:
                with contextlib.suppress(OSError):
                    self._record_path(rec).unlink()
        for f in (self.root / "claims").glob("*.json"):
            with contextlib.suppress(OSError, ValueError, KeyError, TypeError):
                if json.loads(f.read_text())["job"] not in live:
                    f.unlink()
        clean_partials(Path(self.plan.out_dir), live, now)

    def _renew(self) -> None:
        path = self._record_path(self.me)
        while not self._stop.wait(RENEW_SECONDS):
            with contextlib.suppress(OSError):
                os.utime(path)

    def claim(self, i: int, done: Callable[[int], bool]) -> bool:
        """Take frame ``i`` for this job: False if ``done(i)`` (on disk with this job's record) or a
        live job holds it; a dead job's claim is taken over."""
        with self._locked():
            owner = self._owner(i)
            if owner is not None and owner != self.me.name:
                if any(r.name == owner for r in self.others()):
                    return False
            if done(i):
                return False
            _write(self._claim_path(i), {"job": self.me.name, "host": self.me.host, "pid": self.me.pid,
                                         "time": self.clock()})
            self._claimed.add(i)
            return True

    def leave(self) -> list[JobRecord]:
        """Drop our claims and record, stop the lease; returns the other live jobs at that moment (none:
        this job is the last in the folder and writes the video and report)."""
        self._stop.set()
        if self._heart is not None:
            self._heart.join()
        with self._locked():
            for i in sorted(self._claimed):
                if self._owner(i) == self.me.name:
                    with contextlib.suppress(OSError):
                        self._claim_path(i).unlink()
            self._claimed.clear()
            with contextlib.suppress(OSError):
                self._record_path(self.me).unlink()
            return self.others()


def _write(path: Path, obj: dict[str, Any]) -> None:
    """Write a record or claim atomically; a full or read-only disk is the user's one-line error."""
    try:
        write_text(path, json.dumps(obj))
    except OSError as err:
        raise RenderError(f"{path}: cannot write ({err.strerror or err})") from err
