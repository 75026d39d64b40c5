"""Moving the instance without Mitsuba rebuilding the shapegroup's Embree BVH (llvm variants).

Mitsuba 3.9.1's ``Scene::parameters_changed`` calls ``EmbreeAccel::rebuild``
whenever a shape is dirty, and that releases and rebuilds the Embree scene of
*every* shapegroup: a full BVH build of the mesh per frame. A rigid motion
only needs the instance geometry's transform and a commit of the top-level
scene. :class:`FastInstanceUpdater` does that through the wheel's own
``libembree3.so``, and keeps the Mitsuba side in step: the instance's
``to_world`` through ``mi.traverse(instance)`` (only
``Instance::parameters_changed`` runs), the environment emitter's scene
bounds as ``Scene::parameters_changed`` would set them. :func:`choose` uses
it only on a Mitsuba version it was checked on and after :func:`self_check`
(a tiny render after a move, fast against standard) agrees bit for bit.
Imported only by :mod:`.renderer`; Mitsuba and Dr.Jit come in as arguments.
"""

from __future__ import annotations

import ctypes
import os
import time
from dataclasses import dataclass

import numpy as np

from .._faults import fault
from . import embree
from .embree import COL_MAJOR, FastUpdateUnavailable

CHECKED_VERSIONS = ("3.9.1",)  # mitsuba.__version__ values the fast path was validated on
MODE_ENV = "SHAKEHEAD_INSTANCE_UPDATE"  # auto (default) | fast (any version, self-check kept) | standard
MODES = ("auto", "fast", "standard")


def _rotation(axis, angle: float) -> np.ndarray:
    """4x4 rotation about ``axis`` by ``angle`` radians (Rodrigues)."""
    k = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    m = np.eye(4)
    m[:3, :3] = np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)
    return m


# the self-check's two poses: clearly different rotations, neither the identity
_POSES = (_rotation((0.0, 1.0, 0.0), 0.5), _rotation((1.0, 2.0, 0.5), 1.7))


@dataclass(frozen=True)
class Decision:
    """Which instance update a renderer runs, and why."""

    path: str  # "fast" or "standard"
    reason: str

    def to_json(self) -> dict:
        return {"path": self.path, "reason": self.reason}


class FastInstanceUpdater:
    """``upd(matrix)`` sets the instance's to_world (4x4 row-major) and recommits only the top scene.

    Raises :class:`FastUpdateUnavailable` when the layout is not the validated one. Scene
    bounds: the environment emitter (constant, envmap) is given the true bounds whenever they
    change, through a one-triangle proxy scene with exactly those bounds; directional lights
    and sensors keep their load-time bounds, as on the standard path, which also tells only
    the environment (``Scene::parameters_changed``, with the bounds from before its rebuild:
    one update late). ``scene.bbox()`` itself stays stale here: use :meth:`true_bbox`.
    Anything else that changes per frame must go through its own ``mi.traverse(object)``: an
    update of ``mi.traverse(scene)`` rebuilds everything (correct, as slow as the standard path).
    """

    def __init__(self, mi, scene, key: str = "object"):
        import drjit as dr

        self.mi, self.dr, self.scene = mi, dr, scene
        variant = mi.variant() or ""
        if not variant.startswith("llvm_"):
            raise FastUpdateUnavailable(f"{variant} has no Embree handle reachable from Python")
        shapes = list(scene.shapes())
        ids = [s.id() for s in shapes]
        if ids.count(key) != 1 or shapes[ids.index(key)].class_name() != "Instance":
            raise FastUpdateUnavailable(f"the scene has no single top-level instance {key!r}")
        self.geom_id = ids.index(key)  # EmbreeAccel attaches the top-level shapes in order
        self._instance = shapes[self.geom_id]
        self._rtc, self._top = embree.bind(mi, dr, scene)
        device = self._rtc["scene_device"](self._top)  # retains the device: keep a borrowed pointer
        if not device:
            raise FastUpdateUnavailable("rtcGetSceneDevice returned NULL")
        self._rtc["release_device"](device)
        self._device = device
        self._rtc["device_error"](device)  # clear a stale code
        self._iparams = mi.traverse(self._instance)
        self._buf = (ctypes.c_float * 16)()
        self._told = self._box(scene.bbox())  # the bounds the environment emitter was given
        self._proxy = None
        if scene.environment() is not None:  # now, so that its kernels are not a later frame's
            self._bounds_proxy(scene.bbox())
        self.tell_embree = True  # False only to test that the self-check catches a broken move
        self.verify()

    @staticmethod
    def _box(b) -> tuple:
        return tuple(float(v) for v in (*b.min, *b.max))

    def _geometry(self):
        geom = self._rtc["get_geometry"](self._top, self.geom_id)  # afresh: a rebuild makes new ones
        if not geom:
            raise FastUpdateUnavailable(f"rtcGetGeometry(scene, {self.geom_id}) returned NULL")
        return geom

    def _check(self, what: str) -> None:
        err = self._rtc["device_error"](self._device)
        if err:
            raise FastUpdateUnavailable(f"Embree error {err} after {what}")

    def mitsuba_transform(self) -> np.ndarray:
        """The instance's to_world as Mitsuba holds it (float32 values), 4x4 row-major."""
        return np.array(self._iparams["to_world"].matrix, dtype=np.float32).reshape(4, 4)

    def embree_transform(self) -> np.ndarray:
        """The instance geometry's transform as Embree holds it, 4x4 row-major."""
        self._rtc["get_transform"](self._geometry(), 0.0, COL_MAJOR, self._buf)
        self._check("rtcGetGeometryTransform")
        return np.frombuffer(self._buf, dtype=np.float32).reshape(4, 4).T.copy()

    def verify(self) -> None:
        """Embree's instance transform must be Mitsuba's, exactly (checks geometry id and format)."""
        if not np.array_equal(self.embree_transform()[:3], self.mitsuba_transform()[:3]):
            raise FastUpdateUnavailable(f"Embree geometry {self.geom_id} does not hold the instance's transform")

    def true_bbox(self):
        """The bounds ``Scene`` would compute now: the union of the top-level shapes' bboxes."""
        b = self.mi.ScalarBoundingBox3f()
        for s in self.scene.shapes():
            b.expand(s.bbox())
        return b

    def _bounds_proxy(self, b) -> None:
        """Give ``self._proxy`` (a one-triangle scene) the bbox ``b``, exactly; made on first use."""
        mi, lo, hi = self.mi, [float(v) for v in b.min], [float(v) for v in b.max]
        verts = mi.Float(lo + hi + [lo[0], hi[1], lo[2]])
        if self._proxy is None:
            mesh = mi.Mesh("shakehead_bounds", 3, 1)
            p = mi.traverse(mesh)
            p["vertex_positions"], p["faces"] = verts, mi.UInt32([0, 1, 2])
            p.update()
            self._proxy = mi.load_dict({"type": "scene", "b": mesh}, parallel=False, optimize=False)
            self._proxy_params = mi.traverse(self._proxy)
            self._proxy_key = next(k for k in self._proxy_params.keys() if k.endswith("vertex_positions"))
        else:
            self._proxy_params[self._proxy_key] = verts
            self._proxy_params.update()  # a one-triangle rebuild
        if self._box(self._proxy.bbox()) != self._box(b):
            raise FastUpdateUnavailable("the bounds proxy scene does not have the scene's bounds")

    def _sync_bounds(self) -> None:
        env = self.scene.environment()
        b = self.true_bbox()
        if env is None or self._box(b) == self._told:
            return
        self._bounds_proxy(b)
        env.set_scene(self._proxy)
        self._told = self._box(b)

    def __call__(self, matrix) -> None:
        mi, dr = self.mi, self.dr
        dr.sync_thread()  # nothing in flight may trace against the scene
        # Mitsuba side: Instance::parameters_changed only (recomputes the inverse, refreshes the
        # host copy used by bbox(), keeps to_world opaque: no new kernels); Scene is not told
        self._iparams["to_world"] = mi.Transform4f(np.asarray(matrix, dtype=np.float64).tolist())
        self._iparams.update()
        if self.tell_embree:  # Embree side: the float32 matrix Mitsuba now holds, column-major
            m = self.mitsuba_transform()
            m[3] = (0.0, 0.0, 0.0, 1.0)
            ctypes.memmove(self._buf, np.ascontiguousarray(m.T).ctypes.data, 64)
            dr.sync_thread()
            geom = self._geometry()
            self._rtc["set_transform"](geom, 0, COL_MAJOR, self._buf)
            self._rtc["commit_geometry"](geom)
            self._rtc["commit_scene"](self._top)  # top level only: the group's BVH is untouched
            self._check("rtcCommitScene")
        self._sync_bounds()


def self_check(mi, tiny, seed: int = 7) -> float:
    """Move the instance of the ``tiny`` scene both ways and compare renders; seconds it took.

    Standard move to pose A (render), fast move to B, standard move to B, fast move back to A
    (after that rebuild): the fast renders must equal the standard ones bit for bit, and A must
    look different from B. Raises :class:`FastUpdateUnavailable` otherwise.
    """
    t0 = time.perf_counter()
    params = mi.traverse(tiny)

    def standard(m):
        params["object.to_world"] = mi.Transform4f(m.tolist())
        params.update()

    def shot():
        return np.array(mi.render(tiny, seed=seed), dtype=np.float32)

    a, b = _POSES
    standard(a)
    std_a = shot()
    upd = FastInstanceUpdater(mi, tiny)  # its read-back check runs at pose A, not the identity
    upd.tell_embree = fault("fastpath_mismatch") is None  # the test suite's failing self-check
    upd(b)
    fast_b = shot()
    standard(b)
    std_b = shot()
    upd(a)
    fast_a = shot()
    if np.array_equal(std_a, std_b):
        raise FastUpdateUnavailable("self-check inconclusive: the move is not visible in the tiny render")
    for fast, std in ((fast_b, std_b), (fast_a, std_a)):
        if not np.array_equal(fast, std):
            diff = float(np.max(np.abs(fast.astype(np.float64) - std)))
            raise FastUpdateUnavailable(f"self-check failed: the fast path's tiny render differs (max {diff:.3g})")
    upd.verify()
    return time.perf_counter() - t0


def scene_kind(description: dict) -> tuple:
    """What of a Mitsuba scene description the self-check's outcome can depend on: its entries' names,
    plugin types and flags (strings and booleans), nested, in order; sizes, counts and transforms left out."""
    out = []
    for k, v in description.items():
        if isinstance(v, dict):
            out.append((k, scene_kind(v)))
        elif isinstance(v, (str, bool)):
            out.append((k, v))
        elif not isinstance(v, (int, float, list, tuple)):
            out.append((k, type(v).__name__))  # a Mitsuba object (a mesh, a transform)
    return tuple(out)


#: self-check outcomes in this process, by (variant, version, fault, scene kind): ("fast", seconds) or
#: ("standard", reason). A library job builds a renderer per asset, view and look: the outcome of one
#: scene kind is the outcome of the next (the job's own scene is still read back after its first move).
_CHECKED: dict[tuple, tuple[str, float | str]] = {}


def choose(mi, scene, make_tiny, mode: str | None = None, kind: tuple | None = None):
    """(updater or None, Decision) for ``scene``; ``make_tiny()`` builds the self-check's scene.

    ``mode``: auto (the default, or the env ``SHAKEHEAD_INSTANCE_UPDATE``), fast (also on an
    unchecked Mitsuba version; the self-check still decides) or standard. ``kind``
    (:func:`scene_kind` of ``scene``'s description): a self-check of the same kind earlier in this
    process decides for this scene too; None checks again.
    """
    mode = mode or os.environ.get(MODE_ENV) or "auto"
    if mode not in MODES:
        raise ValueError(f"{MODE_ENV}={mode!r}: must be one of {', '.join(MODES)}")
    if mode == "standard":
        return None, Decision("standard", f"{MODE_ENV}=standard")
    variant = mi.variant() or ""
    if variant.startswith("cuda_"):
        return None, Decision("standard", f"{variant} traces with OptiX, not Embree")
    if not variant.startswith("llvm_"):
        return None, Decision("standard", f"{variant} has no Embree handle reachable from Python")
    if mode == "auto" and mi.__version__ not in CHECKED_VERSIONS:
        return None, Decision("standard", f"Mitsuba {mi.__version__} is not one the fast path was checked "
                                          f"on ({', '.join(CHECKED_VERSIONS)}); {MODE_ENV}=fast tries it")
    key = None if kind is None else (mi.variant(), mi.__version__, fault("fastpath_mismatch"), kind)
    earlier = _CHECKED.get(key) if key is not None else None
    try:
        if earlier is None:
            try:
                outcome: tuple[str, float | str] = ("fast", self_check(mi, make_tiny()))
            except FastUpdateUnavailable as err:  # a definite answer for this kind of scene
                outcome = ("standard", str(err))
            if key is not None:
                _CHECKED[key] = outcome
        else:
            outcome = earlier
        if outcome[0] == "standard":
            return None, Decision("standard", str(outcome[1]))
        upd = FastInstanceUpdater(mi, scene)
    except Exception as err:  # noqa: BLE001 -- any surprise: the standard path is always correct
        reason = str(err) if isinstance(err, FastUpdateUnavailable) else f"{type(err).__name__}: {err}"
        return None, Decision("standard", reason)
    how = "" if earlier is None else " (earlier in this process, on a scene of the same kind)"
    return upd, Decision("fast", f"self-check passed in {1000 * float(outcome[1]):.0f} ms{how}")
