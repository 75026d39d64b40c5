"""The worker side of the Dask backend: the job plugin and the chunk task (imports distributed)."""

from __future__ import annotations

import logging
import os
import socket
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from distributed import WorkerPlugin

from .. import signals
from .._faults import fault
from ..files import set_owner_token
from ..render.pipeline import FramePipeline
from ..render.renderer import Renderer
from .plan import Plan
from .report import FrameRecord

_JOBS: dict[str, tuple[dict[str, Any], Plan]] = {}  # per worker process: job id -> (spec, job value), by the plugin
_WORKER: dict[str, Any] = {}  # per worker process: the one job whose scene it has built
# One Mitsuba scene per worker process, and a frame is set_pose + render on it: a worker with several
# threads would interleave two tasks' poses (wrong pixels under right records). Chunks take turns.
_LOCK = threading.Lock()


class JobPlugin(WorkerPlugin):
    """A Dask worker plugin carrying one job to every worker: its small spec (id, threads, whether the
    workers write the frames) and the job value itself, pickled (the scene, the normalized mesh, the
    variant, the track and the poses as the client planned them: nothing is parsed or built again)."""

    def __init__(self, spec: dict[str, Any], plan: Plan):
        self.name = f"shakehead-{spec['id']}"
        self.spec, self.plan = spec, plan

    def setup(self, worker=None) -> None:
        _JOBS[self.spec["id"]] = (self.spec, self.plan)
        if self.spec.get("local"):  # a worker of the job's own LocalCluster: the job's signals are not its
            signals.ignore()
            logging.getLogger("distributed.worker").addFilter(_closing_scheduler)

    def teardown(self, worker=None) -> None:
        _JOBS.pop(self.spec["id"], None)
        if _WORKER.get("id") == self.spec["id"]:
            _WORKER.clear()


def _closing_scheduler(record: logging.LogRecord) -> bool:
    """False for the error (and its traceback) a local worker logs when its heartbeat meets the scheduler that
    the job is closing (after Ctrl-C or at its end, a race): the job's one line says what happened."""
    return not record.getMessage().startswith("Failed to communicate with scheduler during heartbeat")


def _worker_job(job_id: str) -> tuple[dict[str, Any], Plan, FramePipeline]:
    """(spec, job value, frame pipeline) of the job in this worker process, the scene built on first use."""
    spec, plan = _JOBS[job_id]
    if _WORKER.get("id") != job_id:
        _WORKER.clear()
        set_owner_token(spec["token"])  # its partial files in a shared output folder are the client job's
        # the client's variant (in the plan), not each worker's own choice: one job, one frame record
        _WORKER.update(id=job_id, plan=plan, pipeline=FramePipeline(Renderer(plan, threads=spec["threads"])))
    return spec, _WORKER["plan"], _WORKER["pipeline"]


def _maybe_fail(index: int) -> None:
    """The test suite's dying worker (:mod:`shakehead._faults`, ``worker_exit=FRAME:MARKER``)."""
    hook = fault("worker_exit")
    if hook:
        frame, marker = hook.split(":", 1)  # the format _faults checked
        if int(frame) == index and not os.path.exists(marker):
            Path(marker).write_text(str(os.getpid()))
            os._exit(17)  # a crash, not an exception: the nanny replaces the worker


def render_chunk(job_id: str, indices: Sequence[int]) -> list[tuple[FrameRecord, Any]]:
    """Dask task: render ``indices`` of the job; (record, FrameResult or None if written here) per frame.

    Serialized per worker process (any number of worker threads): one chunk renders at a time.
    """
    who = f"{socket.gethostname()}:{os.getpid()}"
    out = []
    with _LOCK:  # the scene build too: two first tasks would build two scenes, one of them lost
        spec, p, pipeline = _worker_job(job_id)
        for result in pipeline.frames(list(indices)):
            _maybe_fail(result.index)
            rec = FrameRecord.rendered(result, worker=who)
            if spec["shared_output"]:
                p.write_frame(result)
                out.append((rec, None))
            else:
                out.append((rec, result))
    return out
