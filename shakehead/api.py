"""The Python API: what the command lines do, as functions returning typed values.

    import shakehead
    scene = shakehead.load_scene("scenes/shakehead.toml", spp=16, size=[160, 120])
    track = shakehead.build_track(scene)            # the per-frame transform list
    image = shakehead.render_pose(scene, frame=10)  # (H, W, 3) float32 linear RGB
    report = shakehead.render_job(scene, out="out/demo", only=[0, 1, 2])
    result = shakehead.diff_folders("golden", "out/demo")

The keyword options are the command lines' (``shakehead render --help``), by
the same names without the dashes: :data:`shakehead.options.OPTIONS` is the
one table of them, with the scene key each sets. An option given as None is
not given; False is a value (``turntable=False`` turns a scene's turntable
off).

Every error a user can cause raises a :class:`shakehead.errors.ShakeheadError`
with a one-line message naming the keyword (and the scene key it sets); the
command lines print that line and exit with code 2. SIGINT or SIGTERM during
:func:`render_job` raises :class:`shakehead.errors.Interrupted` once the
frames already rendered are written.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from . import library, signals
from .diff.compare import diff_folders as _diff_folders
from .errors import SceneError, ShakeheadError, UsageError
from .files import ensure_dir
from .job import loop
from .job.dask import DaskBackend  # imports Dask only when one is made (an optional extra)
from .job.plan import plan, scene_mesh
from .mesh.load import NormalizedMesh
from .motion import rotation
from .motion.track import Track, build_track as _build_track
from .options import OPTIONS, overrides as option_overrides, spelled
from .ranges import parse_frames, parse_ranges
from .render import variant
from .render.export import export_mitsuba as _export
from .render.renderer import Renderer
from .scene.look import DEFAULT_MESH_LOOK
from .scene.model import Scene
from .scene.parse import derive, load_scene as _load_file, parse_scene

__all__ = ["DEFAULT_SCENE", "build_track", "default_scene", "diff_folders", "export_mitsuba", "load_scene",
           "parse_frames", "render_job", "render_library", "render_pose"]

#: the default scene, package data (scenes/shakehead.toml in a checkout is the same file)
DEFAULT_SCENE = Path(__file__).resolve().parent / "data" / "scenes" / "shakehead.toml"


def default_scene() -> Path:
    """scenes/shakehead.toml in the working folder, else the one installed with the package."""
    here = Path("scenes") / DEFAULT_SCENE.name
    return here if here.is_file() else DEFAULT_SCENE


def _named(what: str, flags: bool) -> str:
    """How an error names a job argument: ``argument --only`` on a command line, ``only=`` in the API."""
    return f"argument --{what.replace('_', '-')}" if flags else f"{what}="


def load_scene(source: str | Path | Mapping[str, Any] | Scene | None = None,
               overrides: Mapping[str, Any] | None = None, *, _flags: bool = False, **options: Any) -> Scene:
    """A validated scene from a TOML file, a mapping in the file's layout, or a Scene.

    Parameters
    ----------
    source : path, mapping or Scene, optional
        Default: the project's scenes/shakehead.toml; with a ``mesh`` option and no source,
        every default instead (the scene named after the mesh file, under the studio look).
    overrides : mapping of "section.key" -> value, optional
        Any scene key, e.g. ``{"camera.fov": 25}``.
    **options
        Any option of :data:`shakehead.options.OPTIONS` by name (frames, spp, size, mesh, look, env,
        env_rotation, ground, ...): the command line's flags without their dashes. None: not given.

    Raises
    ------
    UsageError
        On an unknown option name, or an option's bad value (naming the option and its scene key).
    SceneError
        On a bad scene file, mapping or ``overrides`` key or value.
    """
    from_options = option_overrides(options, _flags)
    over = {**(overrides or {}), **from_options}
    try:
        if isinstance(source, Scene):
            return derive(source, over)
        if isinstance(source, Mapping):
            return parse_scene(source, overrides=over)
        if source is None and options.get("mesh") is not None:  # a bare mesh: not the head's scene file
            return parse_scene({"look": DEFAULT_MESH_LOOK}, overrides=over)
        return _load_file(Path(source) if source is not None else default_scene(), over)
    except SceneError as err:
        # a value that came from an option: name the option (and its key), not a line of a file
        name = next((n for n, v in options.items() if v is not None and n in OPTIONS
                     and err.key in (OPTIONS[n].key, "environment.file" if n == "env" else None)), None)
        if name is None:
            raise
        raise UsageError(f"{spelled(name, options[name], _flags)} ({err.key}): {err.reason}") from None


def build_track(scene: Scene) -> Track:
    """The scene's per-frame transform list (:class:`shakehead.motion.track.Track`)."""
    return _build_track(scene.name, scene.animation, scene.render.seed)


def render_job(scene: Scene | str | Path | Mapping[str, Any] | None = None, *, out: str | Path | None = None,
               only: Sequence[int] | str | None = None, force: bool = False, video: bool = True,
               progress: bool = False, workers: int | None = None, scheduler: str | None = None,
               chunk: int = 8, retries: int = 2, shared_output: bool = False, golden_batches: int = 0,
               log: Callable[[str], None] | None = None, started: float | None = None, review: bool = True,
               replace_stale: bool = False, _flags: bool = False, _backend: DaskBackend | None = None,
               _mesh: Callable[[], NormalizedMesh] | None = None, **options: Any):
    """Render a job: frames (EXR + PNG), transforms, plots, the MP4, report.json and review.html.

    Parameters
    ----------
    scene : Scene, path or mapping, optional
        As for :func:`load_scene`; ``**options`` (frames, spp, size, variant, ...) override it.
    out : path, optional
        Output folder; default out/<scene name>.
    only : frame indices or '0-9,20', optional
        Render just these frames (the rest of the job can follow later: resume). Checked against the
        job's frames before any is expanded.
    force : bool
        Render frames even if they are on disk with this job's record, and replace frames on disk
        that were rendered with other settings.
    workers, scheduler, chunk, retries, shared_output
        Render on a Dask cluster: ``workers`` local processes, or the cluster at
        ``scheduler`` (tcp://host:port); ``chunk`` frames a task, ``retries`` per task;
        ``shared_output``: the workers write the frames into ``out`` themselves.
    golden_batches : int
        Render reference frames for the diff (mean and variance of this many renders; 0: off, else at
        least 2).
    review : bool
        Write review.html beside the frames (with six small orientation views of frame 0).
    replace_stale : bool
        Render again the frames on disk that other settings made, instead of refusing the job (what
        :func:`render_library` does for an asset whose file or settings changed); ``force`` renders
        every frame.

    Returns
    -------
    RunReport
        Frozen: ``out_dir``, ``video`` (path or None), ``frames``, ``failed``, ``timing``, ...

    Raises
    ------
    ShakeheadError
        On bad input, before any frame is written; also when a live job or this track's frames on disk
        in ``out`` have other settings (unless ``force``). The command line prints its one line and
        exits with code 2.
    Interrupted
        On SIGINT or SIGTERM, once the frames already rendered are written (``exit_code`` 130 or 143).
    """
    started = time.perf_counter() if started is None else started
    scene = load_scene(scene, _flags=_flags, **options)
    signals.check()  # a signal during start-up (see shakehead.signals) ends the job here
    if golden_batches == 1:
        raise UsageError(f"{_named('golden_batches', _flags)}: must be at least 2, got 1")
    backend = _backend or _dask(workers, scheduler, chunk, retries, shared_output, _flags)
    what = _named("only", _flags).rstrip("=")
    ranges = parse_ranges(only, what) if isinstance(only, str) else None  # bad tokens: an error before the plan
    frames = None if only is None or ranges is not None else [int(i) for i in only]
    out_dir = Path(out) if out is not None else Path("out") / scene.name
    p = plan(scene, out_dir, golden_batches=golden_batches, mesh=None if _mesh is None else _mesh())
    signals.check()
    frames = parse_frames(ranges if ranges is not None else [(i, i) for i in frames], len(p.track), what) \
        if frames is not None or ranges is not None else None
    return loop.run(p, backend, video=video, progress=progress, frames=frames, force=force, log=log,
                    started=started, review=review, replace_stale=replace_stale)


def _dask(workers: int | None, scheduler: str | None, chunk: int = 8, retries: int = 2, shared_output: bool = False,
          flags: bool = False, keep: bool = False) -> DaskBackend | None:
    """The Dask backend that ``workers`` or ``scheduler`` ask for, None for neither (this process renders)."""
    if workers and scheduler:
        raise UsageError(f"{_named('scheduler', flags)} and {_named('workers', flags)}: use one or the other")
    if not (workers or scheduler):
        return None
    return DaskBackend(scheduler=scheduler, workers=workers, chunk=chunk, retries=retries,
                       shared_output=shared_output, keep=keep)


def render_library(meshes: Sequence[str | Path] | str | Path | None = None,
                   scene: Scene | str | Path | Mapping[str, Any] | None = None, *, out: str | Path | None = None,
                   log: Callable[[str], None] | None = None, started: float | None = None, _flags: bool = False,
                   **options: Any) -> library.LibraryReport:
    """Render an asset library: every mesh file of ``meshes`` (files, or folders searched for every format
    shakehead reads) as its own job, in this process, into ``out/<name>/`` (see :mod:`shakehead.library`),
    and the gallery ``out/index.html``. An asset whose frames on disk match its file and settings is kept;
    one whose file or settings changed is rendered again (``replace_stale``).

    Parameters
    ----------
    meshes : paths, optional
        Mesh files and folders; default the scene's ``[library] assets``.
    scene : Scene, path or mapping, optional
        The settings every asset is rendered with (as for :func:`load_scene`; default: a bare mesh's, the
        studio look); ``**options`` are :func:`render_job`'s keywords and the scene options. Each asset's
        job is named after its folder.
    out : path, optional
        The library's folder; default out/<scene name> for the scene's own assets, else out/library.

    Returns
    -------
    shakehead.library.LibraryReport
        Per asset its exit code or its one-line error; ``exit_code`` 1 when one is broken.

    Raises
    ------
    UsageError
        On bad input to the command (a path that is not there, a folder without meshes, a bad option, no
        meshes at all), before any frame is written.
    Interrupted
        On SIGINT or SIGTERM, once the asset being rendered has written its frames and the gallery is written.
    """
    if "mesh" in options:
        raise UsageError(f"{_named('mesh', _flags)}: give the library's files as meshes")
    settings = {k: v for k, v in options.items() if k in OPTIONS}
    jobs = {k: v for k, v in options.items() if k not in OPTIONS}
    default_out = Path("out") / "library"
    if meshes is None:
        listed = load_scene(scene, _flags=_flags, **settings)
        if not listed.library.assets:
            raise UsageError(f"{listed.source or 'the scene'}: no [library] assets, and no meshes given")
        meshes, default_out = listed.library.assets, Path("out") / listed.name
    files = library.find_assets([meshes] if isinstance(meshes, (str, Path)) else meshes)

    def asset_scene(path: Path, name: str) -> Scene:  # the library's settings on one asset, named after it
        return load_scene(scene, {"name": name, "library.assets": []}, _flags=_flags, mesh=path, **settings)

    asset_scene(files[0], "library")  # the settings, checked once: bad input to the command, before any asset
    out_dir = Path(out) if out is not None else default_out
    say = log or (lambda line: print(line, file=sys.stderr))
    first = [started]
    # one cluster for every asset: its workers start, and compile their kernels, once
    dask = {k: options[k] for k in ("chunk", "retries", "shared_output") if k in options}
    cluster = _dask(options.get("workers"), options.get("scheduler"), flags=_flags, keep=True, **dask)
    # the next asset's mesh is read (trimesh, numpy: no Mitsuba) while this one renders
    reader = ThreadPoolExecutor(max_workers=1, thread_name_prefix="shakehead-next-mesh")
    loads: dict[Path, Future] = {}
    after = dict(zip(files, files[1:], strict=False))

    def load(path: Path) -> Future | None:
        if path not in loads:
            try:
                loads[path] = reader.submit(scene_mesh, asset_scene(path, "next"))
            except ShakeheadError:  # its own turn says it
                return None
        return loads[path]

    def one(path: Path, folder: Path) -> int:
        read = load(path)
        if path in after:
            load(after[path])
        loads.pop(path, None)
        report = render_job(asset_scene(path, folder.name), out=folder, log=log, started=first.pop() if first else None,
                            _flags=_flags, replace_stale=True, _backend=cluster,
                            _mesh=None if read is None else read.result, **jobs)
        n, t = report.frame_count, report.timing
        say(f"shakehead: {n} frames in {t.total_seconds:.1f} s -> {report.video or report.out_dir}")
        return report.exit_code

    try:
        return library.render_library(files, out_dir, one, log=say)
    finally:
        reader.shutdown(wait=False, cancel_futures=True)
        if cluster is not None:
            cluster.shutdown()


def render_pose(scene: Scene | str | Path | Mapping[str, Any] | None = None, *, frame: int | None = None,
                euler: Sequence[float] | None = None, matrix: np.ndarray | None = None, seed: int | None = None,
                **options: Any) -> np.ndarray:
    """Render one pose of the scene's mesh; (H, W, 3) float32 linear RGB. Writes no file.

    Give one of ``frame`` (a frame of the track, with its seed), ``euler``
    (3 angles, radians, the scene's euler_order) or ``matrix`` ((4, 4)
    row-major to-world transform); default frame 0. With ``render.alpha`` the colour is premultiplied
    by coverage (the alpha itself is dropped).

    Raises
    ------
    ShakeheadError
        On bad input: a bad scene or option, a frame outside the track, a matrix that is not a finite
        (4, 4) array.
    """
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
            raise UsageError(f"render_pose: frame={k} is outside the track's frames 0-{len(track) - 1}")
        matrix, seed = track.matrix[k], int(track.seed[k]) if seed is None else seed
    matrix = np.asarray(matrix, dtype=np.float64)
    if matrix.shape != (4, 4) or not np.all(np.isfinite(matrix)):
        raise UsageError(f"render_pose: matrix must be a finite (4, 4) array, got shape {matrix.shape}")
    # the passes' channels are not part of the picture (and cost an AOV render): the beauty alone
    renderer = Renderer(p.derive({"render.passes": []}), stills=1)
    stack = renderer.render(matrix, int(track.seed[0]) if seed is None else seed)
    return np.ascontiguousarray(renderer.layout.split(stack).rgb)


def export_mitsuba(scene: Scene | str | Path | Mapping[str, Any] | None, path: str | Path, **options: Any) -> Path:
    """Write frame 0's Mitsuba scene as XML (``path``) with a PLY beside it; returns the PLY's path."""
    scene = load_scene(scene, **options)
    p = plan(scene, Path("."), make_output=False)
    path = Path(path)
    ensure_dir(path.parent)
    mi = variant.activate(p.choice, scene.render.threads)
    return _export(scene, p.mesh, p.track.matrix[0], int(p.track.seed[0]), path, mi)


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
    if isinstance(only, str):
        parse_ranges(only, "only")  # a bad token: an error before the folders are read
    return _diff_folders(Path(golden), Path(test), only if only is None or isinstance(only, str)
                         else [int(i) for i in only])
