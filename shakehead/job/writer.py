"""The writer thread: frame files and the video encoder, overlapped with rendering.

Frames reach it through a short queue (memory stays flat however long the
job) and are written in the order they arrive; the thread runs below the
render threads' priority, so that it fills the gaps between their bursts.
"""

from __future__ import annotations

import contextlib
import os
import queue
import threading
import time

from .plan import Plan


class FrameWriter:
    """Writes each rendered frame's EXR and PNG (and feeds ``video``) in a thread of its own."""

    def __init__(self, plan: Plan, video=None):
        self.plan = plan
        self.video = video
        self.error: BaseException | None = None
        self.cpu_seconds = 0.0  # CPU time of this thread
        self._q: queue.Queue = queue.Queue(maxsize=3)
        self._dropping = False  # close(): what is still queued is not written
        self._thread = threading.Thread(target=self._run, name="shakehead-writer", daemon=True)
        self._thread.start()

    def put(self, result) -> None:
        """Queue a :class:`~shakehead.render.renderer.FrameResult`; raises an earlier write's error."""
        if self.error is not None:
            raise self.error
        self._q.put(result)

    def drain(self) -> None:
        """Wait until every frame queued so far is written (the thread goes on); raises a write's error."""
        self._q.join()
        if self.error is not None:
            raise self.error

    def finish(self) -> None:
        """Wait until everything queued is written; raises a write's error."""
        self._q.put(None)
        self._thread.join()
        if self.error is not None:
            raise self.error

    def close(self, drop: bool = True) -> None:
        """Stop the thread and join it, on any path: the frame being written is finished (its files
        are renamed into place or not at all), and with ``drop`` the ones still queued are dropped.
        Raises nothing; idempotent."""
        if not self._thread.is_alive():
            return
        if drop:
            self._dropping = True
            with contextlib.suppress(queue.Empty):
                while True:
                    self._q.get_nowait()
                    self._q.task_done()
        self._q.put(None)
        self._thread.join()

    def _run(self) -> None:
        # Linux nice values are per thread; the encoder's threads inherit it
        if hasattr(os, "setpriority"):
            with contextlib.suppress(OSError):
                os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 10)
        while (result := self._q.get()) is not None:
            try:
                if self.error is None and not self._dropping:  # after a failure: only drained
                    t0 = time.thread_time()
                    srgb8 = self.plan.write_frame(result)
                    if self.video is not None:
                        self.video.write(srgb8)
                    self.cpu_seconds += time.thread_time() - t0
            except BaseException as err:  # re-raised in the main thread
                self.error = err
            finally:
                self._q.task_done()
