"""The render key and the frame hash: what decides whether a frame on disk is this job's.

The render key is the digest of the whole scene (:meth:`Scene.to_dict`, every
section, nested tables and all) with the few parts that cannot change a pixel
left out by name (:data:`KEY_EXCLUDED`, each with its reason), plus what the
scene file only points to: the normalized mesh's digest, the environment
file's content digest, the variant chosen, the golden batch count and the
version. It is a deny-list on purpose: a setting added to the scene is in the
key the day it is added (``tests/job/test_key.py`` walks every field of the
Scene and fails on one that neither changes the key nor is excluded here).

A frame's hash is the key, the frame's own matrix and seed, and whatever else
of the track its pixels depend on (:func:`frame_motion`).
"""

from __future__ import annotations

import copy
import hashlib
import json
from pathlib import Path
from typing import Any

from ..files import json_digest
from ..motion.track import Track
from ..render import shutter as blur
from ..render.adaptive import progressive
from ..render.integrator import sky_split
from ..scene.model import Scene
from ..version import __version__

#: the layout of what the key digests: frames on disk recorded under another (an older shakehead's allow-list
#: of settings) are rendered again once, never refused as "other settings" (see job.plan.disk_conflict)
KEY_SCHEMA = 2
#: the looks' lighting as built (2: the procedural maps' soft boxes as rectangle lights, the shadow catcher a
#: floor as bright as the picture shows it; 3: the catcher's and the boxes' extra light samples in branches of
#: their own, which draw other random numbers; 4: the outdoor look's sky map without MIS compensation; 5: a
#: photograph's sun a disc light of its own, a sun's disc sending the sky behind it too, one sample of it at
#: the camera ray's vertex; 6: the shadow catcher's light samples in strips of their sample square; 7: the soft
#: boxes' light samples at the camera ray's vertex with a control variate, their diffuse light in closed
#: form; 8: the soft boxes cut to their part above the ground, the map black where the ground hides it; 9: the
#: ground seen down to the frame's lower edge and out to its far side, the camera's clip range no longer the
#: object's); scenes with an environment or a ground key on it, the rig's alone do not
LOOK_LIGHTING = 9
#: the denoiser as built (2: its picture laid over the raw render by the aux pass's coverage, so that what no
#: camera ray met stays exact; 3: and what no camera ray met of the object, the shadow catcher's unshaded
#: ground too; 4: OIDN on the object's box, not the frame); denoised scenes key on it
DENOISER = 4
#: the key's entries that record how shakehead builds a picture, not a setting: frames on disk whose record
#: differs in one are rendered again, once, never refused as "other settings" (see job.plan.disk_conflict)
BUILD_ENTRIES = ("key_schema", "look_lighting", "denoiser", "sky_split", "two_sided", "adaptive_sequence")
#: adaptive sampling's samples as built (1: each pixel's passes one progressive sequence, render.sobol);
#: adaptive jobs under the ``lights`` integrator key on it, those of Mitsuba's samplers do not
ADAPTIVE_SEQUENCE = 1
#: the scene's material on an open mesh as built (1: two-sided, render.mitsuba_scene.mesh_bsdf); jobs of such
#: a mesh key on it, those of a closed one do not (their frames are the one-sided material's, as before)
TWO_SIDED = 1
#: What of the scene (dotted paths into :meth:`Scene.to_dict`, a table and all under it) the key leaves out.
KEY_EXCLUDED = {
    "name": "names the output folder and the video, never a pixel",
    "source": "where the scene file lies; its contents are the rest of the scene",
    "animation": "the motion: each frame's hash holds its own matrix and seed (and the shutter's and flow's poses)",
    "render.seed": "the frames' seeds, derived from it, are in each frame's hash",
    "render.threads": "the same seed gives the same frame on any number of threads (tests/job/test_dask.py)",
    "render.variant": "the request (auto); the variant chosen is in the key",
    "video": "how the MP4 is encoded, not the frames",
    "library": "which assets a library scene renders; each asset's job has its own mesh in the key",
    "mesh.path": "the file's normalized mesh (its geometry and the materials used) is in the key by its digest",
    "environment.file": "the map's content is in the key by its digest (a path says nothing of what is in it)",
}


def _drop(d: dict[str, Any], dotted: str) -> None:
    head, _, rest = dotted.partition(".")
    if head not in d:
        return
    if rest:
        if isinstance(d[head], dict):
            _drop(d[head], rest)
    else:
        del d[head]


def file_digest(path: str | Path) -> str:
    """sha256 (hex) of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def render_settings(scene: Scene, mesh_digest: str, variant_name: str, golden_batches: int = 0,
                    open_mesh: bool = False) -> dict[str, Any]:
    """What the render key digests: the scene's dict but :data:`KEY_EXCLUDED`, and the mesh's and the
    environment file's digests, the variant chosen, the golden batch count and the version; ``open_mesh``:
    the scene's material goes two-sided on the mesh (``NormalizedMesh.open_in_scene_material``).

    Raises
    ------
    OSError
        When the environment file cannot be read.
    """
    d = copy.deepcopy(scene.to_dict())
    for dotted in KEY_EXCLUDED:
        _drop(d, dotted)
    env = scene.environment
    extra = {"key_schema": KEY_SCHEMA, "mesh_digest": mesh_digest, "variant": variant_name,
             "golden_batches": golden_batches,
             "environment_file": None if env is None or env.file is None else file_digest(env.file),
             "version": __version__}
    if scene.composited or scene.ground.mode != "none":  # frames of an earlier build of the looks' lighting
        # or of its ground are not this one's
        extra["look_lighting"] = LOOK_LIGHTING
    if scene.render.denoise != "none":  # frames denoised by an earlier build of the denoiser are not this one's
        extra["denoiser"] = DENOISER
    if open_mesh:  # the scene's material two-sided on an open mesh: frames of a one-sided build are not these
        extra["two_sided"] = TWO_SIDED
    if scene.render.adaptive and progressive(scene.render):  # frames of per-pass sample sets are not these
        extra["adaptive_sequence"] = ADAPTIVE_SEQUENCE
    split = sky_split(scene)
    if split:  # a sky split at the camera ray's vertex (render.integrator.sky_split): other noise
        extra["sky_split"] = split
    assert not set(extra) & set(d), "a scene section named like one of the key's own entries"
    return {**d, **extra}


def frame_hash(key: str, track: Track, i: int, motion: dict[str, Any] | None = None) -> str:
    """sha256 (hex) of one frame's record: the render key, its transform and its seed, and ``motion``
    (what else of the track its pixels depend on, see :func:`frame_motion`) when there is any."""
    record = {"key": key, "matrix": track.matrix[i].tolist(), "seed": int(track.seed[i])}
    return json_digest({**record, **motion} if motion else record)


def frame_motion(scene: Scene, track: Track, i: int, poses: blur.SubFrames | None) -> dict[str, Any]:
    """What of the track beyond frame ``i``'s own matrix its pixels depend on; {} for a sharp frame
    without flow.

    - ``render.shutter``: the sub-frame poses' (n, 4, 4) matrices and ``n`` (chosen from the whole track);
    - ``flow`` among the passes: the next and previous frames' matrices (wrapping on loops; None off
      an open track's ends), as the renderer's forward and backward flow use them.

    ``poses`` is the job's :class:`shakehead.render.shutter.SubFrames`, None without a shutter.
    """
    out: dict[str, Any] = {}
    if poses is not None:
        out["shutter_poses"] = {"n": poses.n, "matrices": poses.matrices(i).tolist()}
    if "flow" in scene.render.passes:
        n, loop = len(track), track.animation.loop or track.animation.turntable
        out["flow"] = [track.matrix[j % n].tolist() if loop or 0 <= j < n else None for j in (i + 1, i - 1)]
    return out


def differences(ours: dict[str, Any], theirs: dict[str, Any], prefix: str = "") -> list[str]:
    """``key: X here, Y there`` for every leaf where two settings dicts differ (dotted keys, sorted)."""
    out = []
    for k in sorted(set(ours) | set(theirs)):
        a, b = ours.get(k), theirs.get(k)
        name = f"{prefix}{k}"
        if isinstance(a, dict) and isinstance(b, dict):
            out += differences(a, b, name + ".")
        elif a != b:
            if name == "mesh_digest":  # a digest says nothing to a person
                out.append("mesh: another mesh (file, orientation or materials)")
            elif name == "environment_file":
                out.append("environment.file: another map")
            else:
                out.append(f"{name}: {json.dumps(a)} here, {json.dumps(b)} there")
    return out
