"""Planning a job: everything checked and loaded before the first frame, and which frames to render.

Everything a user can get wrong is checked here, before any frame file is
written: the scene, the mesh, the variant and the output folder. Each frame
has a hash of what made it (:func:`frame_hash`), stored in its EXR header; a
frame on disk whose hash matches this job's is done and is not rendered again
(resume).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SceneError
from ..files import ensure_dir, json_digest
from ..mesh.load import NormalizedMesh, load_mesh
from ..motion.track import Track, build_track
from ..output import frames as frames_io, view
from ..ranges import check, frame_digits, frame_stem
from ..render import shutter as blur, variant
from ..scene.model import Scene
from ..scene.parse import derive
from ..version import __version__
from .key import BUILD_ENTRIES, differences, frame_hash, frame_motion, render_settings


@dataclass(frozen=True, eq=False)
class Plan:
    """One job, everything checked, loaded and derived once: the job value.

    The scene as parsed (its look applied), the normalized mesh, the variant chosen, the track (the
    per-frame transform list), motion blur's sub-frame poses and the render key. The renderer, the
    writer, the review page, the look sheet and the Dask workers (to whom it is pickled) read it as it
    is; nothing downstream builds the track again or parses the scene again. Make one with
    :func:`plan` (from a scene) or :func:`job` (from a scene, a mesh and a variant already loaded);
    :meth:`derive` is the one way to another scene for the same motion and mesh.
    """

    scene: Scene
    track: Track
    mesh: NormalizedMesh
    choice: variant.Choice
    out_dir: Path
    golden_batches: int = 0
    poses: blur.SubFrames | None = field(init=False)  # motion blur's sub-frame poses; None without a shutter
    settings: dict = field(init=False)  # what the render key digests (shakehead.job.key.render_settings)
    key: str = field(init=False)  # the render key: the digest of settings
    digits: int = field(init=False)  # zero-padding of the frame file names

    def __post_init__(self) -> None:
        object.__setattr__(self, "out_dir", Path(self.out_dir))
        poses = blur.sub_frames(self.scene, self.track) if self.scene.render.shutter > 0 else None
        object.__setattr__(self, "poses", poses)
        try:
            settings = render_settings(self.scene, self.mesh.digest, self.choice.variant, self.golden_batches,
                                       self.mesh.open_in_scene_material)
        except OSError as err:  # the environment file, found when the scene was parsed, is gone or unreadable
            raise SceneError(f"{self.scene.environment.file}: cannot read the environment map "
                             f"({err.strerror or err})") from err
        object.__setattr__(self, "settings", settings)
        object.__setattr__(self, "key", json_digest(settings))
        object.__setattr__(self, "digits", frame_digits(len(self.track)))

    def derive(self, overrides: Mapping[str, Any]) -> Plan:
        """This job with ``overrides`` ("section.key" -> value) applied to its scene through the scene
        file's validation (:func:`shakehead.scene.parse.derive`): the same mesh, variant and track.

        Raises
        ------
        SceneError
            On a bad key or value.
        ValueError
            If the overrides would change the motion or the mesh (that is another job: :func:`plan`).
        """
        return self.with_scene(derive(self.scene, overrides))

    def with_scene(self, scene: Scene) -> Plan:
        """This job with another validated ``scene`` (a look applied: :func:`shakehead.scene.parse.under_look`)
        of the same motion and mesh: the track, mesh and variant are kept.

        Raises
        ------
        ValueError
            If ``scene`` has another motion or mesh (that is another job: :func:`plan`).
        """
        s = self.scene
        if scene.animation != s.animation or scene.render.seed != s.render.seed or scene.mesh != s.mesh \
                or scene.material.source != s.material.source:
            raise ValueError("Plan.with_scene: the scene has another motion or mesh; plan a new job")
        return replace(self, scene=scene)

    @property
    def video_path(self) -> Path:
        return self.out_dir / f"{self.scene.name}.mp4"

    def frame_hash(self, i: int) -> str:
        """:func:`frame_hash` of frame ``i`` in this job, covering all the motion its pixels depend on."""
        return frame_hash(self.key, self.track, i, frame_motion(self.scene, self.track, i, self.poses))

    def stem(self, i: int) -> Path:
        """frames/NNNN (no suffix) of frame ``i``."""
        return self.out_dir / "frames" / frame_stem(i, self.digits)

    def attrs(self, i: int, spp: int) -> dict[str, Any]:
        """The EXR header record of frame ``i``: what made it, and its hash (for resume and diff)."""
        tr = self.track
        return {"frame": i, "time": float(tr.time[i]), "euler": tr.euler[i], "quaternion": tr.quaternion[i],
                "matrix": tr.matrix[i], "seed": int(tr.seed[i]), "spp": spp, "variant": self.choice.variant,
                "scene": self.scene.name, "track_hash": tr.content_hash, "frame_hash": self.frame_hash(i),
                "golden_batches": self.golden_batches, "version": __version__, "render_key": self.key,
                "settings": self.settings}

    def is_done(self, i: int) -> bool:
        """Frame ``i`` is on disk, complete, and made by exactly this job's settings: its EXR and its PNG
        both carry this job's frame hash (a kill between their renames leaves one of another render)."""
        stem = self.stem(i)
        if not stem.with_suffix(".png").is_file() or not stem.with_suffix(".exr").is_file():
            return False
        want = self.frame_hash(i)
        for suffix in (".exr", ".png"):
            attrs = frames_io.read_attrs(stem.with_suffix(suffix))
            if attrs is None or attrs.get("frame_hash") != want:
                return False
        return True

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
        png = {"frame": result.index, "frame_hash": attrs["frame_hash"]}  # the EXR's: one render, both files
        if result.alpha is None:
            srgb8 = self.display8(result.rgb)
            frames_io.write_png(stem.with_suffix(".png"), srgb8, png)
            return srgb8
        r = self.scene.render
        frames_io.write_png(stem.with_suffix(".png"),
                            frames_io.straight_srgb8(result.rgb, result.alpha, r.view, r.exposure), png)
        return self.display8(frames_io.over(result.rgb, result.alpha, result.background))  # the video


def job(scene: Scene, mesh: NormalizedMesh, choice: variant.Choice, out_dir: str | Path = ".",
        golden_batches: int = 0) -> Plan:
    """The job value of a scene whose mesh and variant are loaded already: the track is built here."""
    return Plan(scene, build_track(scene.name, scene.animation, scene.render.seed), mesh, choice, Path(out_dir),
                golden_batches)


def scene_mesh(scene: Scene) -> NormalizedMesh:
    """The scene's mesh, read and normalized as its settings say."""
    m = scene.mesh
    return load_mesh(m.path, m.orientation, scene.animation.euler_order, m.smooth, m.up, m.front,
                     materials=scene.material.source == "asset")


def plan(scene: Scene, out_dir: str | Path, make_output: bool = True, golden_batches: int = 0,
         mesh: NormalizedMesh | None = None) -> Plan:
    """Validate and load everything a job needs; writes nothing but the output folder. ``mesh``: the
    scene's mesh loaded already (:func:`scene_mesh`, a library's next asset read while one renders).

    Raises
    ------
    ShakeheadError
        On a bad mesh, an unusable variant or an output folder that cannot be made.
    """
    mesh = scene_mesh(scene) if mesh is None else mesh
    choice = variant.choose(scene.render.variant)
    p = job(scene, mesh, choice, out_dir, golden_batches)
    if make_output:
        ensure_dir(p.out_dir / "frames")
    return p


def select_frames(p: Plan, only: Sequence[int] | None = None, force: bool = False) -> tuple[list[int], list[int]]:
    """(frames to render, frames already done) among ``only`` (default: all); ``force`` renders all.

    Raises
    ------
    UsageError
        If ``only`` names a frame the track does not have.
    """
    n = len(p.track)
    wanted = list(range(n)) if only is None else list(only)
    check([(i, i) for i in wanted], n)
    if force:
        return wanted, []
    done = [i for i in wanted if p.is_done(i)]
    skip = set(done)
    return [i for i in wanted if i not in skip], done


def disk_conflict(p: Plan) -> str | None:
    """Why the frames on disk forbid this job, or None: a frame of this very track rendered with
    other settings (another render key) would be overwritten. Frames of another track (an edited
    keyframe, another seed), or of an older version (no recorded key, or a key whose
    :data:`~shakehead.job.key.BUILD_ENTRIES` differ from this one's), are simply rendered again."""
    for i in range(len(p.track)):
        exr = p.stem(i).with_suffix(".exr")
        if not exr.is_file():
            continue
        attrs = frames_io.read_attrs(exr)
        if not attrs or attrs.get("track_hash") != p.track.content_hash or attrs.get("render_key") in (None, p.key):
            continue
        old = attrs.get("settings") or {}
        if any(old.get(k) != p.settings.get(k) for k in BUILD_ENTRIES):
            continue  # an older build's record (key layout, looks' lighting, denoiser, sky split): rendered again
        diff = differences(p.settings, attrs.get("settings") or {}) or ["the render settings"]
        return f"frames on disk ({exr.name} ...) were rendered with other settings ({'; '.join(diff[:3])})"
    return None
