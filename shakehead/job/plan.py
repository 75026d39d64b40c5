"""Planning a job: everything checked and loaded before the first frame, and which frames to render.

Everything a user can get wrong is checked here, before any frame file is
written: the scene, the mesh, the variant and the output folder. Each frame
has a hash of what made it (:func:`frame_hash`), stored in its EXR header; a
frame on disk whose hash matches this job's is done and is not rendered again
(resume).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..errors import UsageError
from ..files import ensure_dir, json_digest
from ..mesh.load import NormalizedMesh, load_mesh
from ..motion.track import Track, build_track
from ..output import frames as frames_io, view
from ..render import shutter as blur, variant
from ..scene.model import Scene


def render_settings(scene: Scene, mesh: NormalizedMesh, variant_name: str, golden_batches: int = 0) -> dict:
    """Everything but the motion that decides a frame's pixels (its digest is :func:`render_key`)."""
    d = scene.to_dict()
    render = {k: d["render"][k] for k in ("size", "spp", "max_depth", "sampler")}
    render.update({k: d["render"][k] for k in ("passes", "alpha", "shutter") if d["render"][k]})  # when set
    # the view transform changes the PNGs, not the EXRs; recorded when not the default, so that frames made
    # before it existed (and the golden frames) keep their hashes
    render.update({k: d["render"][k] for k, default in (("view", "standard"), ("exposure", 0.0))
                   if d["render"][k] != default})
    if d["render"]["integrator"] != "path":  # the keys that make the old pictures keep their old records
        render["integrator"] = d["render"]["integrator"]
    if d["render"]["adaptive"]:  # frames of fixed spp keep their records
        render.update({k: d["render"][k] for k in ("adaptive", "noise_threshold", "min_spp", "max_spp")})
    if d["render"]["denoise"] != "none":
        render.update(denoise=d["render"]["denoise"], denoise_quality=d["render"]["denoise_quality"])
    # material.source acts through the mesh digest (which holds the asset's materials only when they are used)
    material = {k: v for k, v in d["material"].items() if k != "source"}
    return {"camera": d["camera"], "lights": d["lights"], "material": material, "render": render,
            "variant": variant_name, "mesh": mesh.digest, "golden_batches": golden_batches, "version": __version__}


def render_key(scene: Scene, mesh: NormalizedMesh, variant_name: str, golden_batches: int = 0) -> str:
    """sha256 (hex) of everything but the motion that decides a frame's pixels."""
    return json_digest(render_settings(scene, mesh, variant_name, golden_batches))


def frame_hash(key: str, track: Track, i: int, motion: dict[str, Any] | None = None) -> str:
    """sha256 (hex) of one frame's record: the render key, its transform and its seed, and ``motion``
    (what else of the track its pixels depend on, see :func:`frame_motion`) when there is any."""
    record = {"key": key, "matrix": track.matrix[i].tolist(), "seed": int(track.seed[i])}
    return json_digest({**record, **motion} if motion else record)


def frame_motion(scene: Scene, track: Track, i: int, poses: tuple[int, Any] | None = None) -> dict[str, Any]:
    """What of the track beyond frame ``i``'s own matrix its pixels depend on; {} for a sharp frame
    without flow (so such frames keep the records they always had).

    - ``render.shutter``: the sub-frame poses' (n, 4, 4) matrices and ``n`` (chosen from the whole track);
    - ``flow`` among the passes: the next and previous frames' matrices (wrapping on loops; None off
      an open track's ends), as the renderer's forward and backward flow use them.

    ``poses`` is :func:`shakehead.render.shutter.job_poses` of the job, when computed already.
    """
    out: dict[str, Any] = {}
    r = scene.render
    if r.shutter > 0:
        n, sample = poses if poses is not None else blur.job_poses(scene, track)
        out["shutter_poses"] = {"n": n, "matrices": blur.sub_frame_matrices(sample, i, n, r.shutter).tolist()}
    if "flow" in r.passes:
        n, loop = len(track), track.animation.loop or track.animation.turntable
        out["flow"] = [track.matrix[j % n].tolist() if loop or 0 <= j < n else None for j in (i + 1, i - 1)]
    return out


@dataclass(frozen=True, eq=False)
class Plan:
    """A job with everything checked and loaded, nothing rendered yet."""

    scene: Scene
    track: Track
    mesh: NormalizedMesh
    choice: variant.Choice
    out_dir: Path
    golden_batches: int = 0
    settings: dict = field(init=False)  # render_settings of the job
    key: str = field(init=False)  # render_key of the job: the digest of settings
    digits: int = field(init=False)  # zero-padding of the frame file names

    def __post_init__(self) -> None:
        object.__setattr__(self, "out_dir", Path(self.out_dir))
        settings = render_settings(self.scene, self.mesh, self.choice.variant, self.golden_batches)
        object.__setattr__(self, "settings", settings)
        object.__setattr__(self, "key", json_digest(settings))
        object.__setattr__(self, "digits", frames_io.frame_digits(len(self.track)))

    @property
    def video_path(self) -> Path:
        return self.out_dir / f"{self.scene.name}.mp4"

    @cached_property
    def _poses(self) -> tuple[int, Any] | None:
        """Motion blur's (poses per frame, pose sampler), worked out once per job; None without blur."""
        return blur.job_poses(self.scene, self.track) if self.scene.render.shutter > 0 else None

    def frame_hash(self, i: int) -> str:
        """:func:`frame_hash` of frame ``i`` in this job, covering all the motion its pixels depend on."""
        return frame_hash(self.key, self.track, i, frame_motion(self.scene, self.track, i, self._poses))

    def stem(self, i: int) -> Path:
        """frames/NNNN (no suffix) of frame ``i``."""
        return self.out_dir / "frames" / frames_io.frame_stem(i, self.digits)

    def attrs(self, i: int, spp: int) -> dict[str, Any]:
        """The EXR header record of frame ``i``: what made it, and its hash (for resume and diff)."""
        tr = self.track
        return {"frame": i, "time": float(tr.time[i]), "euler": tr.euler[i], "quaternion": tr.quaternion[i],
                "matrix": tr.matrix[i], "seed": int(tr.seed[i]), "spp": spp, "variant": self.choice.variant,
                "scene": self.scene.name, "track_hash": tr.content_hash, "frame_hash": self.frame_hash(i),
                "golden_batches": self.golden_batches, "version": __version__, "render_key": self.key,
                "settings": self.settings}

    def is_done(self, i: int) -> bool:
        """Frame ``i`` is on disk, complete, and was made by exactly this job's settings."""
        stem = self.stem(i)
        if not stem.with_suffix(".png").is_file() or not stem.with_suffix(".exr").is_file():
            return False
        attrs = frames_io.read_attrs(stem.with_suffix(".exr"))
        return attrs is not None and attrs.get("frame_hash") == self.frame_hash(i)

    def display8(self, rgb: np.ndarray) -> np.ndarray:
        """(H, W, 3) linear -> uint8 sRGB through the scene's view transform and exposure."""
        r = self.scene.render
        return view.display8(rgb, r.view, r.exposure)

    def video_frame(self, i: int) -> np.ndarray:
        """Frame ``i`` on disk as the video shows it: (H, W, 3) uint8 sRGB (RGBA frames over the backdrop)."""
        if not self.scene.render.alpha:
            return frames_io.read_png(self.stem(i).with_suffix(".png"))
        channels, _ = frames_io.read_channels(self.stem(i).with_suffix(".exr"))
        rgb = np.stack([channels[c] for c in "RGB"], axis=2)
        return self.display8(frames_io.over(rgb, channels["A"], self.scene.backdrop()))

    def write_frame(self, result) -> np.ndarray:
        """Write one rendered frame's EXR (linear) and PNG (through the view transform), each atomically;
        returns the 8-bit sRGB pixels the video shows.

        ``result`` is a :class:`shakehead.render.renderer.FrameResult`.
        """
        stem = self.stem(result.index)
        attrs = self.attrs(result.index, result.spp)
        if result.shutter is not None:
            attrs["shutter"] = list(result.shutter)
        if result.spp_stats is not None:  # adaptive sampling: the per-pixel spp's min, mean and max
            attrs["spp_stats"] = result.spp_stats
        extra = dict(result.passes)
        if result.raw is not None:  # the render before denoising
            extra.update(zip(frames_io.RAW_CHANNELS, np.moveaxis(result.raw, 2, 0), strict=True))
        frames_io.write_exr(stem.with_suffix(".exr"), result.rgb, attrs, result.variance, result.alpha, extra)
        if result.alpha is None:
            srgb8 = self.display8(result.rgb)
            frames_io.write_png(stem.with_suffix(".png"), srgb8)
            return srgb8
        r = self.scene.render
        frames_io.write_png(stem.with_suffix(".png"),
                            frames_io.straight_srgb8(result.rgb, result.alpha, r.view, r.exposure))
        return self.display8(frames_io.over(result.rgb, result.alpha, result.background))  # the video


def plan(scene: Scene, out_dir: Path, make_output: bool = True, golden_batches: int = 0) -> Plan:
    """Validate and load everything a job needs; writes nothing but the output folder.

    Raises
    ------
    ShakeheadError
        On a bad mesh, an unusable variant or an output folder that cannot be made.
    """
    track = build_track(scene.name, scene.animation, scene.render.seed)
    m = scene.mesh
    mesh = load_mesh(m.path, m.orientation, scene.animation.euler_order, m.smooth, m.up, m.front,
                     materials=scene.material.source == "asset")
    choice = variant.choose(scene.render.variant)
    if make_output:
        ensure_dir(Path(out_dir) / "frames")
    return Plan(scene, track, mesh, choice, out_dir, golden_batches)


def select_frames(p: Plan, only: Sequence[int] | None = None, force: bool = False) -> tuple[list[int], list[int]]:
    """(frames to render, frames already done) among ``only`` (default: all); ``force`` renders all.

    Raises
    ------
    UsageError
        If ``only`` names a frame the track does not have.
    """
    n = len(p.track)
    wanted = list(range(n)) if only is None else list(only)
    bad = [i for i in wanted if not 0 <= i < n]
    if bad:
        raise UsageError(f"argument --only: frame {bad[0]} is outside this job's frames 0-{n - 1}")
    if force:
        return wanted, []
    done = [i for i in wanted if p.is_done(i)]
    skip = set(done)
    return [i for i in wanted if i not in skip], done


def disk_conflict(p: Plan) -> str | None:
    """Why the frames on disk forbid this job, or None: a frame of this very track rendered with
    other settings (another render key) would be overwritten. Frames of another track (an edited
    keyframe, another seed) or of an older version without a recorded key are simply rendered again."""
    from .claims import differences

    for i in range(len(p.track)):
        exr = p.stem(i).with_suffix(".exr")
        if not exr.is_file():
            continue
        attrs = frames_io.read_attrs(exr)
        if not attrs or attrs.get("track_hash") != p.track.content_hash or attrs.get("render_key") in (None, p.key):
            continue
        diff = differences(p.settings, attrs.get("settings") or {}) or ["the render settings"]
        return f"frames on disk ({exr.name} ...) were rendered with other settings ({'; '.join(diff[:3])})"
    return None
