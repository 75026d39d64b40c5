"""The worker side of the Dask backend: the job plugin and the chunk task (imports distributed)."""

from __future__ import annotations

import os
import socket
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from distributed import WorkerPlugin

from .._faults import fault
from .plan import Plan
from .report import FrameRecord

_JOBS: dict[str, tuple[dict[str, Any], Any]] = {}  # per worker process: job id -> (spec, mesh), by the plugin
_WORKER: dict[str, Any] = {}  # per worker process: the one job whose scene it has built
# One Mitsuba scene per worker process, and a frame is set_pose + render on it: a worker with several
# threads would interleave two tasks' poses (wrong pixels under right records). Chunks take turns.
_LOCK = threading.Lock()


class JobPlugin(WorkerPlugin):
    """A Dask worker plugin carrying one job (its spec and normalized mesh) to every worker."""

    def __init__(self, spec: dict[str, Any], mesh):
        self.name = f"shakehead-{spec['id']}"
        self.spec, self.mesh = spec, mesh

    def setup(self, worker=None) -> None:
        _JOBS[self.spec["id"]] = (self.spec, self.mesh)

    def teardown(self, worker=None) -> None:
        _JOBS.pop(self.spec["id"], None)
        if _WORKER.get("id") == self.spec["id"]:
            _WORKER.clear()


def _worker_job(job_id: str):
    """(spec, plan, renderer) of the job in this worker process, the scene built on first use."""
    spec, mesh = _JOBS[job_id]
    if _WORKER.get("id") != job_id:
        from ..motion.track import build_track
        from ..render import variant
        from ..render.renderer import Renderer
        from ..scene.parse import parse_scene

        _WORKER.clear()
        # the client's variant, not each worker's own choice: one job, one frame record
        scene = parse_scene(spec["settings"], overrides={"render.threads": spec["threads"],
                                                         "render.variant": spec["variant"]})
        track = build_track(scene.name, scene.animation, scene.render.seed)
        p = Plan(scene, track, mesh, variant.choose(spec["variant"]), Path(spec["out_dir"]), spec["golden_batches"])
        _WORKER.update(id=job_id, plan=p, renderer=Renderer(scene, mesh, p.choice))
    return spec, _WORKER["plan"], _WORKER["renderer"]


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
        spec, p, renderer = _worker_job(job_id)
        for result in renderer.render_frames(p.track, list(indices), p.golden_batches):
            _maybe_fail(result.index)
            rec = FrameRecord(index=result.index, render_seconds=round(result.seconds, 6),
                              kernels_compiled=result.kernels_compiled, worker=who, spp=result.spp,
                              spp_stats=result.spp_stats)
            if spec["shared_output"]:
                p.write_frame(result)
                out.append((rec, None))
            else:
                out.append((rec, result))
    return out
