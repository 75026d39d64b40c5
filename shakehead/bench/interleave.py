"""The limit measured frame by frame inside the real loop (``python -m shakehead.bench``).

These machines speed up and slow down by some 10% over seconds, so a run of
limit frames and a run of loop frames taken a few seconds apart differ by
that much whatever the loop costs. Here the real loop (:func:`shakehead.job.loop.run`
with the local backend: the instance update, EXR, PNG, the streamed video)
renders its frames as always, and after each of them the still scene
renders the same pose, timed alone:

1. the loop's frame i renders while the writer thread writes frame i-1;
2. the writer is waited for (a frame's files not yet written when the next
   render is over are the loop's time, and are counted to it);
3. the still scene renders pose i, nothing else running (its pose set untimed);
4. the loop gets frame i and hands it to the writer.

The loop's frame time is then its wall time between frames less step 3, and
each of its frames has a limit frame of the same pose next to it in time.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator

import numpy as np

from ..job import loop
from ..job.local import LocalBackend


@contextlib.contextmanager
def recorded_writers() -> Iterator[list]:
    """The run loop's writer threads made inside, listed as they are made."""
    made: list = []
    base = loop.FrameWriter

    class Recorded(base):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            made.append(self)

    loop.FrameWriter = Recorded
    try:
        yield made
    finally:
        loop.FrameWriter = base


class InterleavedLimit(LocalBackend):
    """The local backend; after each frame it renders, ``still`` renders the same pose alone (timed).

    ``limit[i]`` is that render's seconds; ``aside[i]`` the seconds to subtract from the loop's frame i
    (the limit render and its untimed pose), ``waited[i]`` the seconds spent waiting for the writer
    (the loop's own time).
    """

    def __init__(self, still, writers: list):
        super().__init__()
        self.still, self.writers = still, writers
        self.limit: dict[int, float] = {}
        self.aside: dict[int, float] = {}
        self.waited: dict[int, float] = {}

    def frames(self, plan, todo):
        mi, still, track = self.still.mi, self.still, plan.track
        for record, result in super().frames(plan, todo):
            i = record.index
            t0 = time.perf_counter()
            if self.writers:
                self.writers[-1].drain()
            t1 = time.perf_counter()
            still.set_pose(track.matrix[i])
            t2 = time.perf_counter()
            np.array(mi.render(still.mi_scene, seed=int(track.seed[i]), spp=still.spp))
            t3 = time.perf_counter()
            self.waited[i], self.limit[i], self.aside[i] = t1 - t0, t3 - t2, t3 - t1
            yield record, result


def run(plan, still, video: bool = True) -> tuple[list[float], list[float], list[float], dict]:
    """The real loop over ``plan`` with a limit frame after each of its frames: (the loop's frame
    seconds, the limit's frame seconds, the seconds waited for the writer, the loop's report as JSON).

    The loop's last frame also carries what the loop does after it (the writer's last files, the
    encoder's flush).
    """
    with recorded_writers() as writers:
        backend = InterleavedLimit(still, writers)
        rep = loop.run(plan, backend=backend, video=video, progress=False, log=lambda s: None,
                       review=False).to_json()
    idx = [f["index"] for f in rep["frames"]]
    walls = [f["wall_seconds"] - backend.aside[i] for f, i in zip(rep["frames"], idx, strict=True)]
    walls[-1] += rep["loop_seconds"] - sum(f["wall_seconds"] for f in rep["frames"])
    return walls, [backend.limit[i] for i in idx], [backend.waited[i] for i in idx], rep
