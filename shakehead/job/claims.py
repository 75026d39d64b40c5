"""Jobs that share an output folder: job records, frame claims, leases, and who finishes the folder.

Several processes (on one machine or on several, over a shared disk) may
render disjoint or overlapping frames of one job into one folder, as a
render farm does with ``--only``. They cooperate through ``.shakehead/`` in
the folder:

- ``jobs/HOST-PID-TOKEN.json``: one record per running job: its random token
  (:func:`shakehead.files.owner_token`, the job's identity: host names and
  pids repeat across containers), its host and pid (for people, and for
  liveness on the same machine), the machine it runs on (boot id and PID
  namespace), its heartbeat counter, its render settings and track. The job
  rewrites the record with the counter one higher every
  :data:`RENEW_SECONDS`; that is its lease. A job whose record vanished (taken
  for dead by a job with a broken view, or removed by hand) writes it again
  and gives up the claims that others took meanwhile.
- ``claims/NNNNNN.json``: the claim of frame NNNNNN, naming the job that
  renders it. A frame is claimed just before it is rendered.
- ``lock``: an exclusive ``flock`` held for the few milliseconds of every
  claim, take-over or check, so that two jobs never both take a frame.

A job is alive when its record exists and, on the same machine (see
:mod:`.liveness`), its pid runs and is the same process; elsewhere, while its
heartbeat counter keeps changing within :data:`LEASE_SECONDS` of this job's
own monotonic clock (wall clocks are never compared across hosts). Claims and
partial files of a dead job are taken over or removed; a live job's never
are. The last job to leave the folder (no other live job remains) is the one
that writes the video and report.json.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import math
import os
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from .. import signals
from .._faults import fault
from ..errors import RenderError
from ..files import ensure_dir, owner_token, write_text
from .key import differences
from .liveness import LEASE_SECONDS, clean_partials, host_name, machine_id, pid_alive, pid_start, pid_stopped

__all__ = ["LEASE_SECONDS", "RENEW_SECONDS", "SharedFolder", "JobRecord"]

#: how often a job renews its record (the test suite's fault ``renew_seconds=S`` shortens it)
RENEW_SECONDS = 15.0
LOCK_NOTICE_SECONDS = 2.0  # a wait for the folder's lock longer than this is said


def _finite(v: Any, default: float = 0.0) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return default
    return f if math.isfinite(f) else default


@dataclass(frozen=True)
class JobRecord:
    """A job in the folder, as its record says (values checked when read: a damaged record is a record of
    a job with no settings, never a traceback)."""

    host: str
    pid: int
    pid_start: str | None
    started: float  # time.time() at its start, on its own clock: for people only
    key: str  # render key
    track_hash: str
    settings: dict[str, Any]  # what the render key is the digest of
    animation: dict[str, Any]
    token: str = ""  # the job's identity ("" in an older version's record: its host and pid then)
    machine: str | None = None  # liveness.machine_id() of its process
    beat: int = 0  # the heartbeat counter, one higher at every renewal
    finishing: bool = False  # the last job in the folder, writing its video and report

    @property
    def name(self) -> str:
        return f"{self.host}-{self.pid}-{self.token}" if self.token else f"{self.host}-{self.pid}"

    def describe(self) -> str:
        try:
            when = time.strftime("%H:%M:%S", time.localtime(self.started))
        except (OverflowError, OSError, ValueError):
            when = "at an unknown time"
        return f"job {self.host}:{self.pid} (started {when})"

    def to_json(self) -> dict[str, Any]:
        return {"host": self.host, "pid": self.pid, "pid_start": self.pid_start, "started": self.started,
                "key": self.key, "track_hash": self.track_hash, "settings": self.settings,
                "animation": self.animation, "token": self.token, "machine": self.machine, "beat": self.beat,
                "finishing": self.finishing}

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> JobRecord:
        """A record as read from disk: KeyError / ValueError / TypeError when it is no record at all."""
        settings, animation = d.get("settings"), d.get("animation")
        return cls(str(d["host"]), int(d["pid"]), d.get("pid_start") if isinstance(d.get("pid_start"), str) else None,
                   _finite(d.get("started")), str(d["key"]), str(d["track_hash"]),
                   settings if isinstance(settings, dict) else {}, animation if isinstance(animation, dict) else {},
                   str(d.get("token") or ""), d.get("machine") if isinstance(d.get("machine"), str) else None,
                   int(_finite(d.get("beat"))), d.get("finishing") is True)


class SharedFolder:
    """This job's place in a shared output folder; use :meth:`join`, :meth:`claim`, :meth:`leave`.

    Parameters
    ----------
    plan : shakehead.job.plan.Plan
    settings : dict
        What the job's render key is the digest of (``plan.settings``).
    clock : callable
        ``time.time``: the start time in our record (for people) and the age of record-less partial files.
    monotonic : callable
        ``time.monotonic``: how long another machine's heartbeat has stood still. Both injected for tests.
    log : callable
        Where a long wait, or a record written again, is said (default: a line on stderr).
    """

    def __init__(self, plan, clock: Callable[[], float] = time.time, log: Callable[[str], None] | None = None,
                 monotonic: Callable[[], float] = time.monotonic):
        self.plan = plan
        self.log = log or (lambda s: print(s, file=sys.stderr))
        self.root = Path(plan.out_dir) / ".shakehead"
        self.clock, self.monotonic = clock, monotonic
        self.machine = machine_id()
        self.me = JobRecord(host_name(), os.getpid(), pid_start(os.getpid()), clock(), plan.key,
                            plan.track.content_hash, plan.settings, plan.scene.to_dict()["animation"],
                            token=owner_token(), machine=self.machine)
        self._seen: dict[str, tuple[int, float]] = {}  # another machine's record -> (its beat, when first seen)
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
        with self._mutex, self._lock_file() as f:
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

    @contextlib.contextmanager
    def _lock_file(self):
        """The lock file, open (``.shakehead/`` made again if it was removed mid-run); a one-line error when
        it cannot be (a read-only folder, ``lock`` a folder)."""
        path = self.root / "lock"
        for attempt in range(5):
            try:
                ensure_dir(self.root)
                f = open(path, "a+b")  # noqa: SIM115  (closed below)
                break
            except FileNotFoundError as err:  # the folder went again (a removal still going on)
                if attempt == 4:
                    raise RenderError(f"{path}: cannot open the folder's lock ({err.strerror or err})") from None
                time.sleep(0.05)
            except OSError as err:
                raise RenderError(f"{path}: cannot open the folder's lock ({err.strerror or err})") from None
        with f:
            yield f

    def _record_path(self, rec: JobRecord) -> Path:
        return self.root / "jobs" / f"{rec.name}.json"

    def _claim_path(self, i: int) -> Path:
        return self.root / "claims" / f"{i:06d}.json"

    def jobs(self) -> list[JobRecord]:
        """Every job record in the folder (ours too), alive or not."""
        out = []
        for f in sorted((self.root / "jobs").glob("*.json")):
            try:
                out.append(JobRecord.from_json(json.loads(f.read_text())))
            except (OSError, ValueError, KeyError, TypeError, AttributeError):
                continue  # being written, damaged, or not ours to read: never a reason to fail
        return out

    def alive(self, rec: JobRecord) -> bool:
        """Whether the job of ``rec`` runs (see the module doc): by its pid where it is on this machine, by
        its heartbeat elsewhere (dead once the counter stood still for the lease, on our own clock)."""
        if rec.machine is not None and rec.machine == self.machine and rec.pid_start is not None:
            return pid_alive(rec.pid, rec.pid_start)  # (no start time: the pid proves nothing; its heartbeat does)
        if rec.machine is None and not rec.token and rec.host == host_name():  # an older version's record
            return pid_alive(rec.pid, rec.pid_start)
        now = self.monotonic()
        beat, since = self._seen.get(rec.name, (None, now))
        if beat != rec.beat:
            self._seen[rec.name] = (rec.beat, now)
            return True
        return now - since < LEASE_SECONDS

    def stopped(self, rec: JobRecord) -> bool:
        """The job of ``rec`` runs on this machine but is stopped (SIGSTOP): alive, holding its frames,
        rendering none."""
        return rec.machine is not None and rec.machine == self.machine and pid_stopped(rec.pid)

    def held_by_stopped(self, frames: list[int]) -> dict[str, tuple[JobRecord, list[int]]]:
        """Of ``frames``, those claimed by a live job that is stopped, by that job's name."""
        by_name = {r.name: r for r in self.others()}
        out: dict[str, tuple[JobRecord, list[int]]] = {}
        for i in frames:
            rec = by_name.get(self._owner(i) or "")
            if rec is not None and self.stopped(rec):
                out.setdefault(rec.name, (rec, []))[1].append(i)
        return out

    def others(self) -> list[JobRecord]:
        """The other live jobs in the folder."""
        return [r for r in self.jobs() if r.name != self.me.name and self.alive(r)]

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
        """Remove the records and claims of dead jobs, damaged records older than the lease, and the
        partial files whose writer is gone."""
        now, live, dead = self.clock(), {self.me.name}, set()
        tokens, dead_tokens = {self.me.token}, set()
        for rec in self.jobs():
            if rec.name == self.me.name or self.alive(rec):
                live.add(rec.name)
                tokens.add(rec.token)
            else:
                dead.add(rec.name)
                dead_tokens.add(rec.token)
                with contextlib.suppress(OSError):
                    self._record_path(rec).unlink()
        readable = {f"{n}.json" for n in live | dead}
        for f in (self.root / "jobs").glob("*.json"):  # no record at all, for a lease: garbage
            with contextlib.suppress(OSError):
                if f.name not in readable and now - f.stat().st_mtime > LEASE_SECONDS:
                    f.unlink()
        for f in (self.root / "claims").glob("*.json"):
            with contextlib.suppress(OSError, ValueError, KeyError, TypeError):
                if json.loads(f.read_text())["job"] not in live:
                    f.unlink()
        clean_partials(Path(self.plan.out_dir), tokens - {""}, dead_tokens - {""}, now)

    def _renew(self) -> None:
        """The heartbeat: every :data:`RENEW_SECONDS` the record is written again with its counter one
        higher. A record found gone is written again (said in a line), and the claims that another job took
        meanwhile are its now."""
        every = float(fault("renew_seconds") or RENEW_SECONDS)
        path = self._record_path(self.me)
        while not self._stop.wait(every):
            with contextlib.suppress(OSError, RenderError), self._locked():
                if self._stop.is_set():
                    return
                gone = not path.exists()
                self.me = replace(self.me, beat=self.me.beat + 1)
                _write(path, self.me.to_json())
                if gone:
                    taken = sorted(i for i in self._claimed if self._owner(i) != self.me.name)
                    self._claimed.difference_update(taken)
                    self.log(f"shakehead: this job's record in {self.root} was gone (another job took it for dead, "
                             f"or it was removed); written again" + (f", {len(taken)} claimed frames left to the "
                                                                      "job that took them" if taken else ""))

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

    def leave(self, rendered: bool = True, finishing: bool = False) -> list[JobRecord]:
        """Drop our claims and stop the lease; returns the other live jobs at that moment. None left: this job
        is the last in the folder; with ``finishing`` (it goes on to write the video and report) its record
        is kept, marked finishing, until :meth:`done` (a job that comes meanwhile leaves the folder's last
        files to it), else it goes now. When the only others are finishing and this job ``rendered``
        frames, it waits for them and finishes after them (their video may have been made without its
        frames)."""
        self._stop.set()
        if self._heart is not None:
            self._heart.join()
        waited = False
        while True:
            with self._locked():
                for i in sorted(self._claimed):
                    if self._owner(i) == self.me.name:
                        with contextlib.suppress(OSError):
                            self._claim_path(i).unlink()
                self._claimed.clear()
                others = self.others()
                if not others and finishing:
                    self.me = replace(self.me, finishing=True)
                    _write(self._record_path(self.me), self.me.to_json())
                    return []
                if not others or not (finishing and rendered and all(o.finishing for o in others)):
                    with contextlib.suppress(OSError):
                        self._record_path(self.me).unlink()
                    return others
            if not waited:
                self.log(f"shakehead: waiting for {others[0].describe()} to finish the folder's video and report "
                         "(then this job finishes them, with its own frames)")
                waited = True
            signals.check("interrupted while waiting for another job to finish the folder")
            time.sleep(0.2)

    def done(self) -> None:
        """After the last job's video, report and review page: its record goes (see :meth:`leave`)."""
        with contextlib.suppress(OSError, RenderError), self._locked():
            self._record_path(self.me).unlink()


def _write(path: Path, obj: dict[str, Any]) -> None:
    """Write a record or claim atomically (its folder made again if ``.shakehead/`` was removed mid-run,
    even while the removal is still going on); a full or read-only disk is the user's one-line error."""
    for attempt in range(5):
        try:
            ensure_dir(path.parent)
            write_text(path, json.dumps(obj))
            return
        except FileNotFoundError as err:  # the folder went again between making it and the rename
            if attempt == 4:
                raise RenderError(f"{path}: cannot write ({err.strerror or err})") from err
            time.sleep(0.05)
        except OSError as err:
            raise RenderError(f"{path}: cannot write ({err.strerror or err})") from err
