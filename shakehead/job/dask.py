"""The Dask backend: a job's frames rendered on a Dask distributed cluster.

Optional extra: ``pip install 'shakehead[dask]'``. Frames are independent
tasks, sent in chunks of ``chunk`` frames. The client ships the job to the
workers once, as a worker plugin holding the resolved scene settings and the
normalized mesh: every worker gets it when it joins (a replacement for a dead
worker too), and a worker needs neither the mesh file nor the client's
folders. A worker builds the scene once per job and renders many chunks; by
default the pixels travel back and the client writes the frames (atomically,
in its own output folder); with ``shared_output`` the workers write them into
the output folder themselves (it must be at the same path on every worker)
and only small records travel back. A failed chunk is retried (``retries``;
a worker that dies counts as a failure and is replaced by its nanny); what
still fails is reported by frame number with its error.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Callable, Iterator, Sequence
from dataclasses import replace
from typing import Any

from .. import signals
from ..errors import RenderError
from ..files import json_digest, owner_token
from .plan import Plan
from .report import FailedFrame, FrameRecord

DASK_HINT = "Dask is not installed: pip install 'shakehead[dask]' (dask and distributed)"

class DaskBackend:
    """Frames rendered on a Dask cluster: an existing one at ``scheduler``, or ``workers`` local processes.

    ``keep``: the client (and a local cluster) stays up from one job to the next, for a library's
    assets: the workers start, and compile their kernels, once; :meth:`close` ends a job (its plugin),
    :meth:`shutdown` the cluster.
    """

    ordered = False  # chunks finish in any order: the video is encoded from disk afterwards

    def __init__(self, scheduler: str | None = None, workers: int | None = None, chunk: int = 8,
                 retries: int = 2, shared_output: bool = False, keep: bool = False):
        try:
            import dask  # noqa: F401
            import distributed  # noqa: F401
        except ImportError as err:
            raise RenderError(DASK_HINT) from err
        self.scheduler, self.workers, self.chunk, self.retries = scheduler, workers, chunk, retries
        self.writes_frames, self.keep = shared_output, keep
        self._client = self._cluster = self._config = self._plugin = None

    def describe(self) -> dict[str, Any]:
        return {"scheduler": self.scheduler or f"LocalCluster({self.workers} workers)", "chunk": self.chunk,
                "retries": self.retries, "shared_output": self.writes_frames}

    def start(self, plan: Plan, todo: Sequence[int], log: Callable[[str], None]) -> None:
        import dask

        logging.getLogger("distributed").setLevel(logging.ERROR)
        self._config = dask.config.set({"distributed.scheduler.allowed-failures": self.retries})
        self._config.__enter__()
        if self._client is None:  # else kept from the library's last asset
            self._connect()
        threads = plan.scene.render.threads
        if self.workers and not threads:  # local workers share this machine's cores
            threads = max(1, (os.cpu_count() or 1) // self.workers)
        # the job value goes as it is; with shared_output the workers write into the folder at its absolute path
        job = replace(plan, out_dir=plan.out_dir.resolve())
        spec = {"key": plan.key, "track": plan.track.content_hash, "out_dir": str(job.out_dir),
                "golden_batches": plan.golden_batches, "threads": threads, "shared_output": self.writes_frames,
                "local": bool(self.workers), "token": owner_token()}
        spec["id"] = json_digest(spec)[:16]
        self._spec = spec
        from .dask_worker import JobPlugin  # imports distributed (an optional extra)

        self._plugin = JobPlugin(spec, job)
        self._client.register_plugin(self._plugin)
        where = f"{len(self._client.scheduler_info()['workers'])} Dask workers at {self._client.scheduler.address}"
        log(f"shakehead: {len(todo)} frames in chunks of {self.chunk} on {where}")

    def _connect(self) -> None:
        from distributed import Client, LocalCluster

        if self.workers:
            # the local workers are this job's children, in its process group: a terminal's Ctrl-C (or a
            # SIGTERM/SIGHUP to the group) must reach this process alone, which stops the job between frames
            # and closes the cluster. Started with the signals blocked, the workers and the cluster's thread
            # inherit the mask (a signal meanwhile waits for this thread); the job plugin ignores them too.
            with signals.blocked():
                self._cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                             dashboard_address=None, silence_logs=logging.ERROR)
            self._client = Client(self._cluster)
        else:
            try:
                self._client = Client(self.scheduler, timeout="15s")
            except (OSError, TimeoutError, ValueError) as err:
                raise RenderError(f"--scheduler {self.scheduler}: cannot reach the Dask scheduler ({err})") from err

    def frames(self, plan: Plan, todo: Sequence[int]) -> Iterator[tuple[FrameRecord, Any] | FailedFrame]:
        from distributed import as_completed

        from .dask_worker import render_chunk

        todo = list(todo)  # claims every frame now: chunks are sent at once
        chunks = [list(todo[k:k + self.chunk]) for k in range(0, len(todo), self.chunk)]
        futures = {self._client.submit(render_chunk, self._spec["id"], c, retries=self.retries, pure=False,
                                       key=f"shakehead-{self._spec['id']}-{c[0]}"): c for c in chunks}
        for fut in as_completed(futures):
            try:
                results = fut.result()
            except Exception as err:  # the task's error after its retries
                for i in futures[fut]:
                    yield FailedFrame(i, f"{type(err).__name__}: {err}".strip())
                continue
            yield from results

    def close(self) -> None:
        """The job's end: its plugin leaves the workers (they drop its scene); the cluster too unless kept."""
        if self._client is not None and self._plugin is not None:
            with contextlib.suppress(Exception):  # the cluster may be gone already
                self._client.unregister_worker_plugin(self._plugin.name)
        self._plugin = None
        if self._config is not None:
            self._config.__exit__(None, None, None)
        self._config = None
        if not self.keep:
            self.shutdown()

    def shutdown(self) -> None:
        """Close the client and a local cluster (a kept backend's, after the library's last asset)."""
        if self._client is not None:
            with contextlib.suppress(Exception):
                self._client.close()
        if self._cluster is not None:
            with contextlib.suppress(Exception):
                self._cluster.close()
        self._client = self._cluster = None
