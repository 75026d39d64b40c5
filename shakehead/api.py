"""The Python API: what the command lines do, as functions returning typed values.

    import shakehead
    scene = shakehead.load_scene("scenes/shakehead.toml", spp=16, size=[160, 120])
    track = shakehead.build_track(scene)            # the per-frame transform list
    image = shakehead.render_pose(scene, frame=10)  # (H, W, 3) float32 linear RGB
    report = shakehead.render_job(scene, out="out/demo", only=[0, 1, 2])
    result = shakehead.diff_folders("golden", "out/demo")

Every error a user can cause raises a :class:`shakehead.errors.ShakeheadError` with a one-line message.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .errors import UsageError
from .scene.look import DEFAULT_MESH_LOOK, ENVIRONMENT_PRESETS
from .scene.model import Scene

#: The command-line options that set scene keys, by their Python name.
OPTION_KEYS = {
    "frames": "animation.frames_per_key", "fps": "animation.fps", "loops": "animation.loops",
    "turntable": "animation.turntable", "turns": "animation.turns",
    "spp": "render.spp", "size": "render.size", "seed": "render.seed", "variant": "render.variant",
    "threads": "render.threads", "passes": "render.passes", "alpha": "render.alpha", "shutter": "render.shutter",
    "mesh": "mesh.path", "up": "mesh.up", "front": "mesh.front", "clay": "material.source",
    "sampler": "render.sampler", "integrator": "render.integrator",
    "denoise": "render.denoise", "denoise_quality": "render.denoise_quality",
    "look": "look", "env": "environment.preset", "env_rotation": "environment.rotation",
    "env_strength": "environment.strength", "ground": "ground.mode", "background": "environment.background",
    "view": "render.view", "exposure": "render.exposure", "adaptive": "render.adaptive",
    "noise_threshold": "render.noise_threshold", "min_spp": "render.min_spp", "max_spp": "render.max_spp"}

#: the default scene, package data (scenes/shakehead.toml in a checkout is the same file)
DEFAULT_SCENE = Path(__file__).resolve().parent / "data" / "scenes" / "shakehead.toml"


def default_scene() -> Path:
    """scenes/shakehead.toml in the working folder, else the one installed with the package."""
    here = Path("scenes") / DEFAULT_SCENE.name
    return here if here.is_file() else DEFAULT_SCENE


def option_overrides(**options: Any) -> dict[str, Any]:
    """Scene keys ("section.key") for the given options; None (and a False turntable or clay) means not given.

    ``mesh`` is a path relative to the working folder (made absolute here); ``clay = True`` is
    ``material.source = "scene"``.

    Raises
    ------
    UsageError
        On an unknown option name.
    """
    out = {}
    for name, value in options.items():
        if name not in OPTION_KEYS:
            raise UsageError(f"unknown option {name!r}; valid: {', '.join(OPTION_KEYS)}")
        if value is None or (name in ("turntable", "alpha", "clay") and value is False):
            continue
        if name == "passes" and isinstance(value, str):  # the command line's "depth,normal"
            value = [p.strip() for p in value.split(",") if p.strip()]
        elif name == "mesh":
            value = str(Path(value).expanduser().resolve())
        elif name == "env" and value not in ENVIRONMENT_PRESETS:  # a file of one's own, from the working folder
            out["environment.file"] = str(Path(value).expanduser().resolve())
            continue
        elif name == "clay":
            value = "scene"
        out[OPTION_KEYS[name]] = list(value) if name in ("size", "passes") else value
    return out


def load_scene(source: str | Path | Mapping[str, Any] | Scene | None = None,
               overrides: Mapping[str, Any] | None = None, **options: Any) -> Scene:
    """A validated scene from a TOML file, a mapping in the file's layout, or a Scene.

    Parameters
    ----------
    source : path, mapping or Scene, optional
        Default: the project's scenes/shakehead.toml; with a ``mesh`` option and no source,
        every default instead (the scene named after the mesh file, shown upright).
    overrides : mapping of "section.key" -> value, optional
        Any scene key, e.g. ``{"camera.fov": 25}``.
    **options
        The command-line options by name: frames, fps, loops, turntable, turns,
        spp, size, seed, variant, threads, passes, alpha, shutter, mesh, up, front, clay, sampler,
        integrator, denoise, denoise_quality, view, exposure, adaptive, noise_threshold, min_spp, max_spp.

    Raises
    ------
    SceneError, UsageError
    """
    from .scene.parse import derive, load_scene as load_file, parse_scene

    over = {**(overrides or {}), **option_overrides(**options)}
    if isinstance(source, Scene):
        return derive(source, over)
    if isinstance(source, Mapping):
        return parse_scene(source, overrides=over)
    if source is None and options.get("mesh") is not None:  # a bare mesh: not the head's scene file
        return parse_scene({"look": DEFAULT_MESH_LOOK}, overrides=over)
    return load_file(Path(source) if source is not None else default_scene(), over)


def build_track(scene: Scene):
    """The scene's per-frame transform list (:class:`shakehead.motion.track.Track`)."""
    from .motion.track import build_track as build

    return build(scene.name, scene.animation, scene.render.seed)


def frame_ranges(text: str) -> list[tuple[int, int]]:
    """Render-farm frame tokens as inclusive ranges, in order: '0-9,20' -> [(0, 9), (20, 20)]; none expanded.

    Raises
    ------
    UsageError
        On a token that is not a frame or an ascending range.
    """
    import re

    out = []
    for part in text.split(","):
        m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not m or (m.group(2) is not None and int(m.group(2)) < int(m.group(1))):
            raise UsageError(f"argument --only: {part!r} is not a frame or range like 0-9,20 (ascending)")
        a = int(m.group(1))
        out.append((a, int(m.group(2) or a)))
    return out


def parse_frames(text: str | Sequence[tuple[int, int]], count: int | None = None) -> list[int]:
    """Render-farm frame tokens: '0-9,20,30-32' -> [0..9, 20, 30, 31, 32] (or ranges from :func:`frame_ranges`).

    With ``count`` (the job's frame count) the ranges are checked against frames 0 .. count-1 before
    any is expanded: a huge range is an error at once, not a set of a billion frames first.

    Raises
    ------
    UsageError
        On a token that is not a frame or an ascending range, or (with ``count``) a frame outside the job.
    """
    ranges = frame_ranges(text) if isinstance(text, str) else list(text)
    if count is not None:
        # the smallest frame outside 0..count-1, as the frame-by-frame check names it
        bad = [max(a, count) for a, b in ranges if b >= count]
        if bad:
            raise UsageError(f"argument --only: frame {min(bad)} is outside this job's frames 0-{count - 1}")
    out: set[int] = set()
    for a, b in ranges:
        out.update(range(a, b + 1))
    return sorted(out)


def render_job(scene: Scene | str | Path | Mapping[str, Any] | None = None, *, out: str | Path | None = None,
               only: Sequence[int] | str | None = None, force: bool = False, video: bool = True,
               progress: bool = False, workers: int | None = None, scheduler: str | None = None,
               chunk: int = 8, retries: int = 2, shared_output: bool = False, golden_batches: int = 0,
               log: Callable[[str], None] | None = None, started: float | None = None, review: bool = True,
               **options: Any):
    """Render a job: frames (EXR + PNG), transforms, plots, the MP4 and report.json.

    Parameters
    ----------
    scene : Scene, path or mapping, optional
        As for :func:`load_scene`; ``**options`` (frames, spp, size, variant, ...) override it.
    out : path, optional
        Output folder; default out/<scene name>.
    only : frame indices or '0-9,20', optional
        Render just these frames (the rest of the job can follow later: resume).
    force : bool
        Render frames even if they are on disk with this job's record.
    workers, scheduler, chunk, retries, shared_output
        Render on a Dask cluster: ``workers`` local processes, or the cluster at
        ``scheduler`` (tcp://host:port); ``chunk`` frames a task, ``retries`` per task;
        ``shared_output``: the workers write the frames into ``out`` themselves.
    golden_batches : int
        Render reference frames for the diff (mean and variance of this many renders; 0: off).
    review : bool
        Write review.html beside the frames (with six small orientation views of frame 0).

    Returns
    -------
    RunReport
        Frozen: ``out_dir``, ``video`` (path or None), ``frames``, ``failed``, ``timing``, ...

    Raises
    ------
    ShakeheadError
        On bad input, before any frame is written; also when a live job or this track's frames on disk
        in ``out`` have other settings (unless ``force``).
    Interrupted
        On SIGINT or SIGTERM, once the frames rendered are written (exit_code 130 or 143).
    """
    from .job import loop, plan as planning

    started = time.perf_counter() if started is None else started
    scene = load_scene(scene, **options)
    if workers and scheduler:
        raise UsageError("arguments --scheduler and --workers: use one or the other")
    if golden_batches == 1:
        raise UsageError("argument --golden-batches: must be at least 2, got 1")
    backend = None
    if workers or scheduler:
        from .job.dask import DaskBackend

        backend = DaskBackend(scheduler=scheduler, workers=workers, chunk=chunk, retries=retries,
                              shared_output=shared_output)
    ranges = frame_ranges(only) if isinstance(only, str) else None  # bad tokens: an error before the plan
    frames = None if only is None or ranges is not None else [int(i) for i in only]
    out_dir = Path(out) if out is not None else Path("out") / scene.name
    p = planning.plan(scene, out_dir, golden_batches=golden_batches)
    if ranges is not None:
        frames = parse_frames(ranges, len(p.track))
    return loop.run(p, backend, video=video, progress=progress, frames=frames, force=force, log=log,
                    started=started, review=review)


def render_pose(scene: Scene | str | Path | Mapping[str, Any] | None = None, *, frame: int | None = None,
                euler: Sequence[float] | None = None, matrix: np.ndarray | None = None, seed: int | None = None,
                **options: Any) -> np.ndarray:
    """Render one pose of the scene's mesh; (H, W, 3) float32 linear RGB. Writes no file.

    Give one of ``frame`` (a frame of the track, with its seed), ``euler``
    (3 angles, radians, the scene's euler_order) or ``matrix`` ((4, 4)
    row-major to-world transform); default frame 0.
    """
    from .job.plan import plan
    from .motion import rotation
    from .render.renderer import Renderer

    scene = load_scene(scene, **options)
    if sum(x is not None for x in (frame, euler, matrix)) > 1:
        raise UsageError("render_pose: give one of frame, euler or matrix")
    p = plan(scene, Path("."), make_output=False)
    track = p.track
    if euler is not None:
        q = rotation.euler_to_quaternion(np.asarray(euler, dtype=np.float64)[None], scene.animation.euler_order)
        matrix = rotation.to_homogeneous(rotation.quaternion_to_matrix(q))[0]
    if matrix is None:
        k = 0 if frame is None else int(frame)
        if not 0 <= k < len(track):
            raise UsageError(f"render_pose: frame {k} is outside the track's frames 0-{len(track) - 1}")
        matrix, seed = track.matrix[k], int(track.seed[k]) if seed is None else seed
    matrix = np.asarray(matrix, dtype=np.float64)
    if matrix.shape != (4, 4) or not np.all(np.isfinite(matrix)):
        raise UsageError(f"render_pose: matrix must be a finite (4, 4) array, got shape {matrix.shape}")
    # the passes' channels are not part of the picture (and cost an AOV render): the beauty alone
    renderer = Renderer(p.derive({"render.passes": []}))
    stack = renderer.render(matrix, int(track.seed[0]) if seed is None else seed)
    return np.ascontiguousarray(renderer.layout.split(stack).rgb)  # with alpha: premultiplied, alpha dropped


def export_mitsuba(scene: Scene | str | Path | Mapping[str, Any] | None, path: str | Path, **options: Any) -> Path:
    """Write frame 0's Mitsuba scene as XML (``path``) with a PLY beside it; returns the PLY's path."""
    from .files import ensure_dir
    from .job.plan import plan
    from .render import variant
    from .render.export import export_mitsuba as export

    scene = load_scene(scene, **options)
    p = plan(scene, Path("."), make_output=False)
    path = Path(path)
    ensure_dir(path.parent)
    mi = variant.activate(p.choice, scene.render.threads)
    return export(scene, p.mesh, p.track.matrix[0], int(p.track.seed[0]), path, mi)


def diff_folders(golden: str | Path, test: str | Path, only: Sequence[int] | str | None = None):
    """Regression-diff two render output folders (see :mod:`shakehead.diff`).

    Returns
    -------
    DiffResult
        Frozen: ``passed``, ``frames`` (per-frame results), ``failed_frames``;
        ``write_report(dir)`` writes the HTML page.

    Raises
    ------
    UsageError
        On missing or unreadable folders or frames, different frame sets or sizes.
    """
    from .diff.compare import diff_folders as run_diff

    frames = parse_frames(only) if isinstance(only, str) else (None if only is None else [int(i) for i in only])
    return run_diff(Path(golden), Path(test), frames)
