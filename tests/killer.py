"""Killing a job at an exact moment: when a given file is renamed into a folder (inotify IN_MOVED_TO).

ctypes' ``inotify_init1`` and ``inotify_add_watch`` are enough: a thread reads
the folder's events and sends the signal the moment the name appears, before
the job can take another step (the rename is the frame's commit).
"""

from __future__ import annotations

import ctypes
import os
import select
import struct
import threading
from pathlib import Path

IN_MOVED_TO = 0x00000080
IN_CLOEXEC = 0o2000000
_libc = ctypes.CDLL(None, use_errno=True)


class KillOnRename:
    """Watch ``folder``; send ``signum`` to ``pid`` (a process group with ``group``) when ``name`` is renamed in.

    Use as a context manager around the job's run; ``fired`` says whether it happened.
    """

    def __init__(self, folder: Path, name: str, signum: int, group: bool = False):
        self.folder, self.name, self.signum, self.group = Path(folder), name, signum, group
        self.pid: int | None = None
        self.fired = threading.Event()
        self._fd = _libc.inotify_init1(IN_CLOEXEC)
        if self._fd < 0:
            raise OSError(ctypes.get_errno(), "inotify_init1")
        if _libc.inotify_add_watch(self._fd, str(self.folder).encode(), IN_MOVED_TO) < 0:
            raise OSError(ctypes.get_errno(), f"inotify_add_watch {self.folder}")
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._watch, daemon=True)

    def start(self, pid: int) -> None:
        self.pid = pid
        self._thread.start()

    def _watch(self) -> None:
        while not self._done.is_set():
            ready, _, _ = select.select([self._fd], [], [], 0.1)
            if not ready:
                continue
            buf = os.read(self._fd, 65536)
            k = 0
            while k < len(buf):
                _, mask, _, n = struct.unpack_from("iIII", buf, k)
                name = buf[k + 16:k + 16 + n].rstrip(b"\0").decode()
                k += 16 + n
                if mask & IN_MOVED_TO and name == self.name and not self.fired.is_set():
                    (os.killpg if self.group else os.kill)(self.pid, self.signum)
                    self.fired.set()

    def __enter__(self) -> KillOnRename:
        return self

    def __exit__(self, *exc) -> None:
        self._done.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2)
        os.close(self._fd)
