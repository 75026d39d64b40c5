"""What a run did: per-frame records and the frozen :class:`RunReport`, written as report.json."""

from __future__ import annotations

import json
import platform
from dataclasses import dataclass, field, replace
from importlib import metadata
from pathlib import Path
from typing import Any

from ..files import write_text
from ..motion import checks
from ..version import __version__
from .plan import Plan

PACKAGES = ("mitsuba", "drjit", "numpy", "trimesh", "OpenImageIO", "av", "matplotlib")


def package_versions() -> dict[str, str]:
    out = {"python": platform.python_version(), "shakehead": __version__}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


@dataclass(frozen=True)
class FrameRecord:
    """One frame of a run: rendered now (seconds, compiles, who) or kept from an earlier run."""

    index: int
    render_seconds: float | None = None  # the render alone; None for a kept frame
    wall_seconds: float | None = None  # from the previous frame's arrival to this one's
    kernels_compiled: int = 0
    worker: str | None = None  # host:pid of the Dask worker that rendered it
    spp: int | None = None  # samples per pixel taken (adaptive sampling: their mean, rounded)
    spp_stats: dict[str, float] | None = None  # adaptive sampling: the per-pixel spp's min, mean and max
    reused: bool = False  # on disk from an earlier run with this job's record
    angular_speed: float | None = None  # rad/s
    angular_acceleration: float | None = None  # rad/s^2
    gimbal_distance: float | None = None  # radians (Euler tracks)

    @classmethod
    def rendered(cls, result, worker: str | None = None) -> FrameRecord:
        """The record of a frame just rendered (a :class:`shakehead.render.frame.FrameResult`)."""
        return cls(index=result.index, render_seconds=round(result.seconds, 6),
                   kernels_compiled=result.kernels_compiled, worker=worker, spp=result.spp,
                   spp_stats=result.spp_stats)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"index": self.index, "render_seconds": self.render_seconds}
        if self.reused:
            out["reused"] = True
        else:
            out.update(wall_seconds=self.wall_seconds, kernels_compiled=self.kernels_compiled)
            if self.spp_stats is not None:
                out["spp_stats"] = self.spp_stats
            if self.worker is not None:
                out["worker"] = self.worker
        out.update(angular_speed=self.angular_speed, angular_acceleration=self.angular_acceleration,
                   gimbal_distance=self.gimbal_distance)
        return out


@dataclass(frozen=True)
class FailedFrame:
    index: int
    error: str


@dataclass(frozen=True)
class Timing:
    startup_seconds: float  # from the start of the job (imports included) to the first frame's render
    loop_seconds: float  # the render loop, writing and encoding included
    total_seconds: float
    write_cpu_seconds: float = 0.0  # CPU time of the writer thread (EXR, PNG, video)


@dataclass(frozen=True)
class RunReport:
    """The result of a render job; ``report.json`` is its :meth:`to_json`.

    ``frames`` lists every frame of the track that is on disk now (rendered by
    this run, or ``reused``), in frame order; ``failed`` the frames that could
    not be rendered; ``video`` the MP4, or None when it was not (yet) written.
    """

    plan: Plan = field(repr=False)
    spp: int | None
    frames: tuple[FrameRecord, ...]
    timing: Timing
    video: Path | None
    failed: tuple[FailedFrame, ...] = ()
    backend: dict[str, Any] = field(default_factory=dict)  # how frames were rendered (Dask: scheduler, chunk)
    held: tuple[int, ...] = ()  # frames of this job left to another job that is stopped: nobody renders them

    @property
    def exit_code(self) -> int:
        """The command line's: 1 when frames failed, 3 when frames are held by a stopped job (no one renders
        them), else 0 (every frame on disk, or another live job completing the folder)."""
        return 1 if self.failed else 3 if self.held else 0

    @property
    def out_dir(self) -> Path:
        return self.plan.out_dir

    @property
    def rendered(self) -> tuple[FrameRecord, ...]:
        return tuple(f for f in self.frames if not f.reused)

    @property
    def frame_count(self) -> int:
        """Frames rendered by this run."""
        return len(self.rendered)

    @property
    def frames_reused(self) -> int:
        return len(self.frames) - self.frame_count

    @property
    def render_seconds(self) -> float:
        return round(sum(f.render_seconds for f in self.rendered), 4)

    @property
    def fps(self) -> float | None:
        loop = self.timing.loop_seconds
        return round(self.frame_count / loop, 4) if loop > 0 else None

    def frame_paths(self) -> list[Path]:
        """The EXR of every frame on disk."""
        return [self.plan.stem(f.index).with_suffix(".exr") for f in self.frames]

    def to_json(self) -> dict[str, Any]:
        p, track = self.plan, self.plan.track
        rendered = self.rendered
        compiled = [f.kernels_compiled for f in rendered]
        return {
            "shakehead": __version__,
            "scene_file": str(p.scene.source) if p.scene.source else None,
            "settings": p.scene.to_dict(),
            "variant": p.choice.variant,
            "variant_reason": p.choice.reason,
            "spp": self.spp,
            "spp_stats": _spp_stats(rendered),
            "golden_batches": p.golden_batches,
            "render_key": p.key,
            "versions": package_versions(),
            "mesh": {"path": str(p.mesh.source), "vertices": len(p.mesh.vertices), "faces": len(p.mesh.faces),
                     "center": p.mesh.center.tolist(), "scale": p.mesh.scale,
                     "orientation": p.mesh.upright.to_json() if p.mesh.upright is not None else None,
                     "stats": p.mesh.stats, "warnings": list(p.mesh.warnings),
                     "materials": [{"name": m.name, "textures": len(m.textures), "alpha_mode": m.alpha_mode,
                                    "double_sided": m.double_sided, "emissive": list(m.emissive)}
                                   for m in p.mesh.materials]},
            "track_hash": track.content_hash,
            "track_frames": len(track),
            "motion": {**checks.summary(track), "continuity": [c.to_json() for c in track.continuity]},
            "frame_count": self.frame_count,
            "frames_on_disk": len(self.frames),
            "frames_reused": self.frames_reused,
            "frames": [f.to_json() for f in self.frames],
            "first_frame_seconds": rendered[0].render_seconds if rendered else None,
            "kernels_compiled_first_frame": compiled[0] if compiled else 0,
            "kernels_compiled_after_first_frame": sum(compiled[1:]),
            "render_seconds": self.render_seconds,
            "startup_seconds": round(self.timing.startup_seconds, 4),
            "loop_seconds": round(self.timing.loop_seconds, 4),
            "write_cpu_seconds": round(self.timing.write_cpu_seconds, 4),
            "total_seconds": round(self.timing.total_seconds, 4),
            "fps": self.fps,
            **self.backend,
            "failed_frames": [{"index": f.index, "error": f.error} for f in self.failed],
            **({"held_by_stopped_jobs": list(self.held)} if self.held else {}),
            "outputs": {"frames": "frames/", "transforms": "transforms.json", "euler_csv": "euler.csv",
                        "euler_plot": "euler.png", "motion_plot": "motion.png",
                        "video": self.video.name if self.video else None, "review": "review.html"},
        }

    def write(self) -> Path:
        """Write report.json (atomically) into the output folder; returns its path."""
        path = self.out_dir / "report.json"
        write_text(path, json.dumps(self.to_json(), indent=1) + "\n")
        return path


def _spp_stats(frames: tuple[FrameRecord, ...]) -> dict[str, float] | None:
    """Adaptive sampling: the per-pixel spp's min, mean and max over the frames rendered (None without)."""
    st = [f.spp_stats for f in frames if f.spp_stats is not None]
    if not st:
        return None
    return {"min": min(x["min"] for x in st), "mean": round(sum(x["mean"] for x in st) / len(st), 3),
            "max": max(x["max"] for x in st)}


def collect_frames(p: Plan, records: dict[int, FrameRecord]) -> tuple[FrameRecord, ...]:
    """This run's ``records`` and the frames on disk from earlier runs, in frame order, with their motion."""
    track, out = p.track, []
    for i in range(len(track)):
        rec = records.get(i)
        if rec is None:
            if not p.is_done(i):
                continue
            rec = FrameRecord(index=i, reused=True)
        out.append(replace(rec, angular_speed=float(track.angular_speed[i]),
                           angular_acceleration=float(track.angular_acceleration[i]),
                           gimbal_distance=None if track.gimbal_distance is None
                           else float(track.gimbal_distance[i])))
    return tuple(out)
