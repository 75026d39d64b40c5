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

from . import __version__, frames as frames_io, variant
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


def render_key(scene: Scene, mesh: NormalizedMesh, variant_name: str, spp: int, golden_batches: int = 0) -> str:
    """sha256 (hex) of everything but the motion that decides a frame's pixels."""
    d = scene.to_dict()
    key = {"camera": d["camera"], "lights": d["lights"], "material": d["material"],
           "render": {k: d["render"][k] for k in ("size", "max_depth", "sampler")}, "spp": spp,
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


def plan(scene: Scene, out_dir: Path, make_output: bool = True) -> Plan:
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
    return Plan(scene, track, mesh, choice, out_dir)


@dataclass
class _Writer:
    """Writes frames and feeds the encoder in a thread of its own, in frame order."""

    plan: Plan
    video: Any = None
    spp: int = 0
    golden_batches: int = 0
    error: BaseException | None = None
    seconds: list[float] = field(default_factory=list)  # CPU seconds of this thread per frame

    def __post_init__(self) -> None:
        self._q: queue.Queue = queue.Queue(maxsize=3)
        self._digits = frames_io.frame_digits(len(self.plan.track))
        self._hash = self.plan.track.content_hash
        self._key = render_key(self.plan.scene, self.plan.mesh, self.plan.choice.variant, self.spp,
                               self.golden_batches)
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
                self._write(result)
                self.seconds.append(time.thread_time() - t0)
            except BaseException as err:  # re-raised in the main thread
                self.error = err

    def _write(self, result) -> None:
        p, tr, i = self.plan, self.plan.track, result.index
        stem = p.out_dir / "frames" / frames_io.frame_stem(i, self._digits)
        attrs = {
            "frame": i, "time": float(tr.time[i]), "euler": tr.euler[i], "quaternion": tr.quaternion[i],
            "matrix": tr.matrix[i], "seed": int(tr.seed[i]), "spp": self.spp,
            "variant": p.choice.variant, "scene": p.scene.name, "track_hash": self._hash,
            "frame_hash": frame_hash(self._key, tr, i), "golden_batches": self.golden_batches,
            "version": __version__,
        }
        frames_io.write_exr(stem.with_suffix(".exr"), result.rgb, attrs, result.variance)
        srgb8 = frames_io.to_srgb8(result.rgb)
        frames_io.write_png(stem.with_suffix(".png"), srgb8)
        if self.video is not None:
            self.video.write(srgb8)


def _progress(total: int, name: str, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc=name, unit="frame", file=sys.stderr, mininterval=1.0,
                disable=not enabled, dynamic_ncols=True,
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} frames "
                           "[{elapsed}<{remaining}, {rate_fmt}]")


def run(p: Plan, video: bool = True, progress: bool = True, started: float | None = None,
        frames: Sequence[int] | None = None, log: Callable[[str], None] | None = None,
        golden_batches: int = 0) -> dict[str, Any]:
    """Render the job planned in ``p``; returns the report (also written as report.json).

    Parameters
    ----------
    video : bool
        Encode <name>.mp4 (needs every frame of the track).
    started : float, optional
        ``time.perf_counter()`` when the job started (imports included), for
        the start-up figure; defaults to now.
    frames : sequence of int, optional
        The frame indices to render; all of them by default.
    golden_batches : int
        0 for ordinary frames; K > 1 renders reference frames for ``shakehead.diff``:
        the mean of K renders at the scene's spp and their per-pixel variance.
    """
    from .renderer import Renderer
    from .video import VideoWriter

    started = time.perf_counter() if started is None else started
    log = log or (lambda s: print(s, file=sys.stderr))
    scene, track = p.scene, p.track
    frames = list(range(len(track))) if frames is None else list(frames)
    log(f"shakehead: variant {p.choice.variant} ({p.choice.reason})")
    write_track(track, p.out_dir)
    renderer = Renderer(scene, p.mesh, p.choice)
    startup = time.perf_counter() - started

    video_path = p.out_dir / f"{scene.name}.mp4"
    encoder = None
    if video and scene.video.enabled:
        encoder = VideoWriter(video_path, scene.render.width, scene.render.height,
                              scene.animation.fps, scene.video.crf)
    writer = _Writer(p, video=encoder, spp=renderer.spp, golden_batches=golden_batches)
    per_frame: list[dict[str, Any]] = []
    compiled: list[int] = []
    t_loop = last = time.perf_counter()
    try:
        with _progress(len(frames), scene.name, progress) as bar:
            for result in renderer.render_frames(track, frames, golden_batches):
                writer.put(result)
                now = time.perf_counter()
                per_frame.append({"index": result.index, "render_seconds": round(result.seconds, 6),
                                  "wall_seconds": round(now - last, 6)})
                compiled.append(result.kernels_compiled)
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
    total = time.perf_counter() - started
    report = {
        "shakehead": __version__,
        "scene_file": str(scene.source) if scene.source else None,
        "settings": scene.to_dict(),
        "variant": p.choice.variant,
        "variant_reason": p.choice.reason,
        "spp": renderer.spp,
        "golden_batches": golden_batches,
        "render_key": render_key(scene, p.mesh, p.choice.variant, renderer.spp, golden_batches),
        "versions": package_versions(),
        "mesh": {"path": str(p.mesh.source), "vertices": len(p.mesh.vertices), "faces": len(p.mesh.faces),
                 "center": p.mesh.center.tolist(), "scale": p.mesh.scale},
        "track_hash": track.content_hash,
        "frame_count": len(frames),
        "frames": per_frame,
        "startup_seconds": round(startup, 4),
        "first_frame_seconds": per_frame[0]["render_seconds"] if per_frame else None,
        "kernels_compiled_first_frame": compiled[0] if compiled else 0,
        "kernels_compiled_after_first_frame": sum(compiled[1:]),
        "render_seconds": round(sum(f["render_seconds"] for f in per_frame), 4),
        "write_cpu_seconds": round(sum(writer.seconds), 4),
        "loop_seconds": round(loop_seconds, 4),
        "total_seconds": round(total, 4),
        "fps": round(len(frames) / loop_seconds, 4) if loop_seconds > 0 else None,
        "outputs": {"frames": "frames/", "transforms": "transforms.json", "euler_csv": "euler.csv",
                    "euler_plot": "euler.png", "video": video_path.name if encoder else None},
    }
    write_text(p.out_dir / "report.json", json.dumps(report, indent=1) + "\n")
    return report


def export(p: Plan, path: Path) -> Path:
    """Write frame 0's Mitsuba scene (XML + PLY) to ``path``; returns the PLY path."""
    from .export import export_mitsuba

    ensure_dir(Path(path).parent)
    mi = variant.activate(p.choice, p.scene.render.threads)
    return export_mitsuba(p.scene, p.mesh, p.track.matrix[0], int(p.track.seed[0]), path, mi)


def render_scene(scene: Scene, out_dir: Path, **kwargs) -> dict[str, Any]:
    """plan() then run(): the whole job from a validated scene."""
    return run(plan(scene, out_dir), **kwargs)
