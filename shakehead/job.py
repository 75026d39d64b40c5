"""One render job: scene -> track files -> frames (EXR + PNG) -> MP4 -> report.json.

Everything a user can get wrong is checked before the first frame file is
written: the scene, the mesh, the variant and the output folder. Frames are
rendered in the main thread; writing the EXR and PNG and encoding the video
happen in a writer thread, overlapped with the next frame's render, through a
short queue (memory stays flat however long the job).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import platform
import queue
import sys
import threading
import time
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from . import __version__, frames as frames_io, motion, variant
from .errors import RenderError, UsageError
from .files import ensure_dir, write_text
from .mesh import NormalizedMesh, load_mesh
from .scene import Scene
from .track import Track, build_track, write_track

PACKAGES = ("mitsuba", "drjit", "numpy", "trimesh", "OpenImageIO", "av", "matplotlib")


def package_versions() -> dict[str, str]:
    out = {"python": platform.python_version(), "shakehead": __version__}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def render_key(scene: Scene, mesh: NormalizedMesh, variant_name: str, golden_batches: int = 0) -> str:
    """sha256 (hex) of everything but the motion that decides a frame's pixels."""
    d = scene.to_dict()
    key = {"camera": d["camera"], "lights": d["lights"], "material": d["material"],
           "render": {k: d["render"][k] for k in ("size", "spp", "max_depth", "sampler")},
           "variant": variant_name, "mesh": mesh.digest, "golden_batches": golden_batches, "version": __version__}
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()


def frame_hash(key: str, track: Track, i: int) -> str:
    """sha256 (hex) of one frame's record: the render key, its transform and its seed."""
    rec = {"key": key, "matrix": track.matrix[i].tolist(), "seed": int(track.seed[i])}
    return hashlib.sha256(json.dumps(rec, sort_keys=True).encode()).hexdigest()


@dataclass
class Plan:
    """Everything checked and loaded, nothing rendered yet."""

    scene: Scene
    track: Track
    mesh: NormalizedMesh
    choice: variant.Choice
    out_dir: Path
    golden_batches: int = 0

    def __post_init__(self) -> None:
        self.key = render_key(self.scene, self.mesh, self.choice.variant, self.golden_batches)
        self.digits = frames_io.frame_digits(len(self.track))

    def stem(self, i: int) -> Path:
        return self.out_dir / "frames" / frames_io.frame_stem(i, self.digits)

    def attrs(self, i: int, spp: int) -> dict[str, Any]:
        """The EXR header record of frame ``i``: what made it, and its hash (for resume and diff)."""
        tr = self.track
        return {"frame": i, "time": float(tr.time[i]), "euler": tr.euler[i], "quaternion": tr.quaternion[i],
                "matrix": tr.matrix[i], "seed": int(tr.seed[i]), "spp": spp, "variant": self.choice.variant,
                "scene": self.scene.name, "track_hash": tr.content_hash, "frame_hash": frame_hash(self.key, tr, i),
                "golden_batches": self.golden_batches, "version": __version__}

    def is_done(self, i: int) -> bool:
        """Frame ``i`` is on disk, complete, and was made by exactly this job's settings."""
        stem = self.stem(i)
        if not stem.with_suffix(".png").is_file() or not stem.with_suffix(".exr").is_file():
            return False
        attrs = frames_io.read_attrs(stem.with_suffix(".exr"))
        return attrs is not None and attrs.get("frame_hash") == frame_hash(self.key, self.track, i)

    def write(self, result, spp: int) -> np.ndarray:
        """Write one rendered frame's EXR and PNG (atomically); returns the 8-bit sRGB pixels."""
        stem = self.stem(result.index)
        frames_io.write_exr(stem.with_suffix(".exr"), result.rgb, self.attrs(result.index, spp), result.variance)
        srgb8 = frames_io.to_srgb8(result.rgb)
        frames_io.write_png(stem.with_suffix(".png"), srgb8)
        return srgb8


def plan(scene: Scene, out_dir: Path, make_output: bool = True, golden_batches: int = 0) -> Plan:
    """Validate and load everything a job needs; writes nothing but the output folder.

    Raises
    ------
    ShakeheadError
        On a bad mesh, an unusable variant or an output folder that cannot be made.
    """
    track = build_track(scene.name, scene.animation, scene.render.seed)
    mesh = load_mesh(scene.mesh.path, scene.mesh.orientation, scene.animation.euler_order, scene.mesh.smooth)
    choice = variant.choose(scene.render.variant)
    if make_output:
        ensure_dir(out_dir / "frames")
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


def clean_partials(out_dir: Path) -> int:
    """Remove the hidden partial files an earlier, killed run left behind; returns how many."""
    n = 0
    for d in (out_dir, out_dir / "frames"):
        for f in d.glob(".*.partial-*"):
            with contextlib.suppress(OSError):
                f.unlink()
                n += 1
    return n


@dataclass
class _Writer:
    """Writes frames and feeds the encoder in a thread of its own, in frame order."""

    plan: Plan
    spp: int
    video: Any = None
    error: BaseException | None = None
    seconds: list[float] = field(default_factory=list)  # CPU seconds of this thread per frame

    def __post_init__(self) -> None:
        self._q: queue.Queue = queue.Queue(maxsize=3)
        self._thread = threading.Thread(target=self._run, name="shakehead-writer", daemon=True)
        self._thread.start()

    def put(self, result) -> None:
        if self.error is not None:
            raise self.error
        self._q.put(result)

    def finish(self) -> None:
        self._q.put(None)
        self._thread.join()
        if self.error is not None:
            raise self.error

    def _run(self) -> None:
        # below the render threads: the writing fills the gaps between their bursts instead of
        # slowing them (Linux nice values are per thread; the encoder's threads inherit it)
        if hasattr(os, "setpriority"):
            with contextlib.suppress(OSError):
                os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 10)
        while (result := self._q.get()) is not None:
            if self.error is not None:
                continue  # drain after a failure
            try:
                t0 = time.thread_time()
                srgb8 = self.plan.write(result, self.spp)
                if self.video is not None:
                    self.video.write(srgb8)
                self.seconds.append(time.thread_time() - t0)
            except BaseException as err:  # re-raised in the main thread
                self.error = err


def progress_bar(total: int, name: str, enabled: bool, initial: int = 0):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=name, unit="frame", file=sys.stderr, mininterval=1.0,
                disable=not enabled, dynamic_ncols=True,
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} frames "
                           "[{elapsed}<{remaining}, {rate_fmt}]")


def _video_path(p: Plan) -> Path:
    return p.out_dir / f"{p.scene.name}.mp4"


def encode_from_disk(p: Plan, fresh: set[int]) -> Path | None:
    """Encode the video from the PNGs on disk; None (and no file) unless every frame is either
    ``fresh`` (rendered by this run) or on disk with this job's record."""
    from .video import VideoWriter

    if not all(i in fresh or p.is_done(i) for i in range(len(p.track))):
        return None
    r = p.scene.render
    with VideoWriter(_video_path(p), r.width, r.height, p.scene.animation.fps, p.scene.video.crf) as v:
        for i in range(len(p.track)):
            try:
                v.write(frames_io.read_png(p.stem(i).with_suffix(".png")))
            except OSError as err:
                raise RenderError(f"cannot encode the video: {err}") from err
    return _video_path(p)


def prepare(p: Plan, frames: Sequence[int] | None, force: bool, log: Callable[[str], None]) -> list[int]:
    """Before rendering: drop a killed run's partial files, pick the frames to render (resume),
    write the track files. Returns the frames to render."""
    clean_partials(p.out_dir)
    todo, done = select_frames(p, frames, force)
    if done:
        log(f"shakehead: {len(done)} frames already rendered with these settings, {len(todo)} to go")
    write_track(p.track, p.out_dir)
    return todo


def finish(p: Plan, records: dict[int, dict[str, Any]], timing: dict[str, Any], video: str | None,
           extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """Write report.json from the frames on disk and this run's ``records``; returns the report."""
    scene, track = p.scene, p.track
    frames = []
    for i in range(len(track)):
        if i in records:
            rec = dict(records[i])
        elif p.is_done(i):
            rec = {"index": i, "render_seconds": None, "reused": True}
        else:
            continue
        rec.update({k: v for k, v in track.frame_record(i).items()
                    if k in ("angular_speed", "angular_acceleration", "gimbal_distance")})
        frames.append(rec)
    rendered = [f for f in frames if not f.get("reused")]
    compiled = [f.get("kernels_compiled", 0) for f in rendered]
    loop = timing.get("loop_seconds") or 0.0
    report = {
        "shakehead": __version__,
        "scene_file": str(scene.source) if scene.source else None,
        "settings": scene.to_dict(),
        "variant": p.choice.variant,
        "variant_reason": p.choice.reason,
        "spp": timing.get("spp"),
        "golden_batches": p.golden_batches,
        "render_key": p.key,
        "versions": package_versions(),
        "mesh": {"path": str(p.mesh.source), "vertices": len(p.mesh.vertices), "faces": len(p.mesh.faces),
                 "center": p.mesh.center.tolist(), "scale": p.mesh.scale},
        "track_hash": track.content_hash,
        "track_frames": len(track),
        "motion": {**motion.summary(track), "continuity": list(track.continuity)},
        "frame_count": len(rendered),
        "frames_on_disk": len(frames),
        "frames_reused": len(frames) - len(rendered),
        "frames": frames,
        "first_frame_seconds": rendered[0]["render_seconds"] if rendered else None,
        "kernels_compiled_first_frame": compiled[0] if compiled else 0,
        "kernels_compiled_after_first_frame": sum(compiled[1:]),
        "render_seconds": round(sum(f["render_seconds"] for f in rendered), 4),
        **timing,
        "fps": round(len(rendered) / loop, 4) if loop > 0 else None,
        **(extra or {}),
        "outputs": {"frames": "frames/", "transforms": "transforms.json", "euler_csv": "euler.csv",
                    "euler_plot": "euler.png", "motion_plot": "motion.png", "video": video},
    }
    write_text(p.out_dir / "report.json", json.dumps(report, indent=1) + "\n")
    return report


def run(p: Plan, video: bool = True, progress: bool = True, started: float | None = None,
        frames: Sequence[int] | None = None, log: Callable[[str], None] | None = None,
        force: bool = False) -> dict[str, Any]:
    """Render the job planned in ``p`` in this process; returns the report (also report.json).

    Frames already on disk with this job's record are kept (resume) unless
    ``force``; the video is streamed while rendering when every frame is
    rendered now, in order, else encoded from the frames on disk afterwards.

    Parameters
    ----------
    video : bool
        Encode <name>.mp4 (once every frame of the track exists).
    started : float, optional
        ``time.perf_counter()`` when the job started (imports included), for
        the start-up figure; defaults to now.
    frames : sequence of int, optional
        The frame indices to render (``--only``); all of them by default.
    """
    from .renderer import Renderer
    from .video import VideoWriter

    started = time.perf_counter() if started is None else started
    log = log or (lambda s: print(s, file=sys.stderr))
    scene, track = p.scene, p.track
    log(f"shakehead: variant {p.choice.variant} ({p.choice.reason})")
    todo = prepare(p, frames, force, log)
    renderer = Renderer(scene, p.mesh, p.choice) if todo else None  # nothing to render: no scene build
    spp = renderer.spp if renderer else None
    startup = time.perf_counter() - started

    want_video = video and scene.video.enabled
    encoder = None
    if want_video and todo == list(range(len(track))):
        encoder = VideoWriter(_video_path(p), scene.render.width, scene.render.height,
                              scene.animation.fps, scene.video.crf)
    writer = _Writer(p, spp or 0, video=encoder)
    records: dict[int, dict[str, Any]] = {}
    t_loop = last = time.perf_counter()
    try:
        with progress_bar(len(todo), scene.name, progress) as bar:
            for result in (renderer.render_frames(track, todo, p.golden_batches) if renderer else ()):
                writer.put(result)
                now = time.perf_counter()
                records[result.index] = {"index": result.index, "render_seconds": round(result.seconds, 6),
                                         "wall_seconds": round(now - last, 6),
                                         "kernels_compiled": result.kernels_compiled}
                last = now
                bar.update(1)
            writer.finish()
        if encoder is not None:
            encoder.close()
    except BaseException:
        if encoder is not None:
            encoder.abort()
        raise
    loop_seconds = time.perf_counter() - t_loop
    video_path = _video_path(p) if encoder is not None else (encode_from_disk(p, set(records)) if want_video else None)
    if want_video and video_path is None:
        log(f"shakehead: video not written: some of the {len(track)} frames are not rendered yet")
    timing = {"spp": spp, "startup_seconds": round(startup, 4), "loop_seconds": round(loop_seconds, 4),
              "write_cpu_seconds": round(sum(writer.seconds), 4),
              "total_seconds": round(time.perf_counter() - started, 4)}
    return finish(p, records, timing, video_path.name if video_path else None)


def export(p: Plan, path: Path) -> Path:
    """Write frame 0's Mitsuba scene (XML + PLY) to ``path``; returns the PLY path."""
    from .export import export_mitsuba

    ensure_dir(Path(path).parent)
    mi = variant.activate(p.choice, p.scene.render.threads)
    return export_mitsuba(p.scene, p.mesh, p.track.matrix[0], int(p.track.seed[0]), path, mi)

