"""The local backend: this process renders the frames, in the order asked."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence

from ..render import kernel_cache, variant
from ..render.pipeline import FramePipeline
from ..render.renderer import Renderer
from .plan import Plan
from .report import FrameRecord


class LocalBackend:
    """One Mitsuba scene in this process, built on :meth:`start`, rendering frames in order."""

    ordered = True  # yields frames in the order asked: the video can be streamed
    writes_frames = False  # the run loop writes the frames

    def __init__(self) -> None:
        self._pipeline: FramePipeline | None = None
        self._update = None  # the renderer's instance-update Decision (fast or standard path, why)

    def describe(self) -> dict:
        if self._pipeline is not None:
            self._update = self._pipeline.renderer.instance_update
        return {"instance_update": self._update.to_json()} if self._update else {}

    def start(self, plan: Plan, todo: Sequence[int], log: Callable[[str], None]) -> None:
        line = kernel_cache.first_run_line(plan.choice.variant)  # said before the seconds of compiling
        if line:
            log(line)
        variant.activate(plan.choice, plan.scene.render.threads)  # as the Renderer does; Dr.Jit first set up
        with kernel_cache.watch() as compiled:
            self._pipeline = FramePipeline(Renderer(plan))
        if line is None and compiled.none_cached:  # a cache that held other kernels only: an upgrade
            log(kernel_cache.compiled_line(compiled.count))
        self._update = self._pipeline.renderer.instance_update
        if self._update.path != "fast":
            log(f"shakehead: standard instance update ({self._update.reason})")

    def frames(self, plan: Plan, todo: Sequence[int]) -> Iterator[tuple[FrameRecord, object]]:
        """(record, FrameResult) per frame of ``todo``, in order."""
        for result in self._pipeline.frames(todo):
            yield FrameRecord.rendered(result), result

    def close(self) -> None:
        if self._pipeline is not None:
            self._update = self._pipeline.renderer.instance_update  # the fast path may have given up mid-run
        self._pipeline = None
