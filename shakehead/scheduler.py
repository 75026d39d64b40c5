"""Render a job's frames on a Dask distributed cluster (optional extra: ``pip install shakehead[dask]``).

Frames are independent tasks, sent in chunks of ``--chunk`` frames. A worker
builds the scene once (per job) and renders many chunks; it writes the
frames itself, atomically, into the shared output folder, and only small
records travel back. A failed chunk is retried (``--retries``; a worker that
dies counts as a failure and is replaced by its nanny); what still fails is
reported by frame number with its error. The client rebuilds the video and
the report from the frames on disk.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import socket
import sys
import time
from pathlib import Path
from typing import Any, Sequence

from . import job
from .errors import RenderError

DASK_HINT = "Dask is not installed: pip install 'shakehead[dask]' (dask and distributed)"

#: testing hook: "FRAME:MARKER" makes the worker that is about to write FRAME exit hard, once
FAULT_ENV = "SHAKEHEAD_FAULT_EXIT_ONCE"

_WORKER: dict[str, Any] = {}  # per worker process: the one job it has loaded


def _worker_job(spec: dict[str, Any]):
    """(plan, renderer) of ``spec``'s job in this worker process, built on first use."""
    if _WORKER.get("id") != spec["id"]:
        from .renderer import Renderer
        from .scene import parse_scene

        _WORKER.clear()
        # the client's variant, not each worker's own choice: one job, one frame record
        scene = parse_scene(spec["settings"], overrides={"render.threads": spec["threads"],
                                                         "render.variant": spec["variant"]})
        p = job.plan(scene, Path(spec["out_dir"]), make_output=False, golden_batches=spec["golden_batches"])
        _WORKER.update(id=spec["id"], plan=p, renderer=Renderer(scene, p.mesh, p.choice))
    return _WORKER["plan"], _WORKER["renderer"]


def _maybe_fail(index: int) -> None:
    hook = os.environ.get(FAULT_ENV)
    if hook:
        frame, marker = hook.split(":", 1)
        if int(frame) == index and not os.path.exists(marker):
            Path(marker).write_text(str(os.getpid()))
            os._exit(17)  # a crash, not an exception: the nanny replaces the worker


def render_chunk(spec: dict[str, Any], indices: Sequence[int]) -> list[dict[str, Any]]:
    """Dask task: render and write ``indices`` of the job; returns one small record per frame."""
    p, renderer = _worker_job(spec)
    who = f"{socket.gethostname()}:{os.getpid()}"
    out = []
    for result in renderer.render_frames(p.track, list(indices), p.golden_batches):
        _maybe_fail(result.index)
        p.write(result, renderer.spp)
        out.append({"index": result.index, "render_seconds": round(result.seconds, 6),
                    "kernels_compiled": result.kernels_compiled, "worker": who, "spp": renderer.spp})
    return out


def _client(scheduler: str | None, workers: int | None):
    from distributed import Client, LocalCluster

    logging.getLogger("distributed").setLevel(logging.ERROR)
    if workers:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.ERROR)
        return Client(cluster), cluster
    try:
        return Client(scheduler, timeout="15s"), None
    except (OSError, TimeoutError, ValueError) as err:
        raise RenderError(f"--scheduler {scheduler}: cannot reach the Dask scheduler ({err})") from err


def run_dask(p: job.Plan, scheduler: str | None = None, workers: int | None = None, chunk: int = 8,
             retries: int = 2, video: bool = True, progress: bool = True, frames: Sequence[int] | None = None,
             force: bool = False, started: float | None = None, log=None) -> dict[str, Any]:
    """Render ``p`` on a Dask cluster (an existing one at ``scheduler``, or ``workers`` local processes)."""
    try:
        import dask
        from distributed import as_completed
    except ImportError as err:
        raise RenderError(DASK_HINT) from err
    started = time.perf_counter() if started is None else started
    log = log or (lambda s: print(s, file=sys.stderr))
    todo = job.prepare(p, frames, force, log)
    threads = p.scene.render.threads
    if workers and not threads:  # local workers share this machine's cores
        threads = max(1, (os.cpu_count() or 1) // workers)
    settings = p.scene.to_dict()
    spec = {"settings": settings, "out_dir": str(p.out_dir.resolve()), "golden_batches": p.golden_batches,
            "threads": threads, "variant": p.choice.variant}
    spec["id"] = hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:16]
    records: dict[int, dict[str, Any]] = {}
    failed: dict[int, str] = {}
    with dask.config.set({"distributed.scheduler.allowed-failures": retries}):
        client, cluster = _client(scheduler, workers)
        try:
            where = f"{len(client.scheduler_info()['workers'])} Dask workers at {client.scheduler.address}"
            log(f"shakehead: {len(todo)} frames in chunks of {chunk} on {where}")
            startup = time.perf_counter() - started
            t_loop = time.perf_counter()
            chunks = [todo[k:k + chunk] for k in range(0, len(todo), chunk)]
            futures = {client.submit(render_chunk, spec, c, retries=retries, pure=False,
                                     key=f"shakehead-{spec['id']}-{c[0]}"): c for c in chunks}
            with job.progress_bar(len(todo), p.scene.name, progress) as bar:
                for fut in as_completed(futures):
                    try:
                        for rec in fut.result():
                            records[rec["index"]] = rec
                    except Exception as err:  # the task's error after its retries
                        for i in futures[fut]:
                            failed[i] = f"{type(err).__name__}: {err}".strip()
                    bar.update(len(futures[fut]))
            loop_seconds = time.perf_counter() - t_loop
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    video_path = job.encode_from_disk(p, set(records)) if video and p.scene.video.enabled else None
    spp = next(iter(records.values()))["spp"] if records else None
    timing = {"spp": spp, "startup_seconds": round(startup, 4), "loop_seconds": round(loop_seconds, 4),
              "total_seconds": round(time.perf_counter() - started, 4)}
    extra = {"scheduler": scheduler or f"LocalCluster({workers} workers)", "chunk": chunk, "retries": retries,
             "failed_frames": [{"index": i, "error": e} for i, e in sorted(failed.items())]}
    return job.finish(p, records, timing, video_path.name if video_path else None, extra)
