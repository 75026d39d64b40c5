"""The frame's render call recorded once per job: Dr.Jit's frozen functions.

``mi.render`` traces the integrator into Dr.Jit's graph on every call, in
Python for the ``lights`` integrator (a few milliseconds a frame, holding the
GIL while the writer thread wants it). Frozen (``dr.freeze``), the first call
records the kernels it launches and every later call replays them with the
scene's current state (the moved instance, new vertex buffers) and the
frame's seed as inputs: no tracing. It pays from about
:data:`MIN_FRAMES` frames (the recording is a kernel of its own). A scene
that Dr.Jit cannot record renders unfrozen. The seed is passed opaque, so that one
recording serves every frame; the scene is rendered once before (its first
render sets state up that would otherwise make the second call record
again). The pictures are the unfrozen call's, bit for bit (tests compare
them). ``SHAKEHEAD_FREEZE=0`` renders unfrozen (the bench compares both).
Every frozen call runs with Python's cyclic garbage collector paused
(:func:`collector_paused`): a call may record, and a recording cannot
survive a Mitsuba object being freed in it.
"""

from __future__ import annotations

import contextlib
import gc
import os
from collections.abc import Callable, Iterator

import numpy as np

#: 1: always freeze, 0: never; unset: jobs of at least MIN_FRAMES frames
ENV = "SHAKEHEAD_FREEZE"
#: the recording is a kernel of its own (compiled once per machine and settings, a second or so cold, 0.2-1 s
#: warm) and saves the trace: 6 ms a frame on the default head, 7-13 ms under the rig and 20-37 ms under a look
#: on trimesh's duck and milk truck (256x192). Whole 50-frame turntables (the default) of those assets under the
#: rig and under studio took 0.78-1.0x the traced job's time frozen (docs/pages/performance.md): from this many
MIN_FRAMES = 48


def enabled(variant: str, frames: int) -> bool:
    """Whether a renderer of a ``frames``-frame track on ``variant`` freezes its render call."""
    if variant.startswith("scalar"):
        return False
    mode = os.environ.get(ENV, "")
    return mode == "1" or (mode != "0" and frames >= MIN_FRAMES)


@contextlib.contextmanager
def collector_paused() -> Iterator[None]:
    """Python's cyclic garbage collector off for the block (as it was after it), around every call of a frozen
    function: any call may record, and a Mitsuba object that the collector frees during a recording (another
    renderer's scene, left in a reference cycle: a test suite's, a library job's) frees its memory by a host
    function, which a recording cannot take. Dr.Jit then aborts the process (``RecordThreadState::
    enqueue_host_func(): this function cannot be recorded!``), no exception. The garbage is collected after."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def freeze(mi, fn: Callable) -> Callable:
    """``dr.freeze(fn)`` whose recording takes every BSDF alive among its inputs.

    A frozen function's inputs are what Dr.Jit finds by traversing its arguments, and the objects of a
    registry domain (Mitsuba's shapes, emitters, BSDFs) that a virtual call dispatches to are among them only
    where a pointer array of that domain is. The scene's arrays name its shapes and emitters, none its BSDFs:
    whether a recording found the BSDFs' textures depended on what else the process held (seen: a glTF
    asset's textured principled BSDF after the fast path's self-check scene, with its diffuse BSDF, was freed:
    "validate(): The frozen function included a virtual function call ... no such object instance was found in
    the function's inputs", and every frame was traced). A null BSDF pointer in the state adds the domain, so
    that Dr.Jit traverses every registered BSDF (its ``state_fn``)."""
    import drjit as dr

    return dr.freeze(fn, state_fn=lambda *args, **kwargs: (dr.zeros(mi.BSDFPtr, 1),))


def render_call(mi, mi_scene, spp: int) -> Callable[[int], np.ndarray]:
    """``seed -> (H, W, C) float32``: ``mi.render(mi_scene, seed=seed, spp=spp)``, frozen. Its ``failed``
    holds the error of a recording that failed (every call is traced from then on): empty while frozen."""
    import drjit as dr

    def render(scene, seed):
        return mi.render(scene, seed=seed, spp=spp)

    recorded = freeze(mi, render)
    failed: list[str] = []

    def call(seed: int) -> np.ndarray:
        if not failed:
            try:
                with collector_paused():
                    out = recorded(mi_scene, dr.opaque(mi.UInt32, int(seed)))
                return np.array(out, dtype=np.float32)
            except RuntimeError as err:  # a scene Dr.Jit cannot record (seen: another scene's lights alive)
                failed.append(str(err))
        return np.array(mi.render(mi_scene, seed=int(seed), spp=spp), dtype=np.float32)

    call.failed = failed
    return call
