"""The one run loop: plan -> resume -> frames -> video -> report, whatever renders the frames.

A backend (:class:`~.local.LocalBackend`, this process; or
:class:`~.dask.DaskBackend`, a Dask cluster) only turns the frames to render
into records, with the pixels when the loop is to write them. Everything
else (which frames to render, the partial files of a killed run, the writer
thread, the video, the report) happens here, once, for every backend.

The video is streamed while rendering when every frame of the track is
rendered now and the backend delivers them in order; otherwise it is encoded
afterwards from the frames on disk, and only when each of them was made by
this job.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Protocol

from .. import signals
from ..errors import Interrupted, RenderError, ShakeheadError
from ..motion.io import write_track
from ..output.video import VideoWriter
from ..ranges import format_ranges
from ..render.samples import sampling_note
from ..review.looks import render_look_sheet
from ..review.page import write_page
from ..review.views import render_views
from ..scene.camera import pinhole
from .claims import SharedFolder
from .interrupt import noted_signals
from .local import LocalBackend
from .plan import Plan, disk_conflict, select_frames
from .report import FailedFrame, FrameRecord, RunReport, Timing, collect_frames
from .writer import FrameWriter


class Backend(Protocol):
    ordered: bool  # frames come in the order asked
    writes_frames: bool  # the backend writes the frame files itself (a shared output folder)

    def describe(self) -> dict: ...
    def start(self, plan: Plan, todo: Sequence[int], log: Callable[[str], None]) -> None: ...
    def frames(self, plan: Plan, todo: Sequence[int]) -> Iterator[tuple[FrameRecord, object] | FailedFrame]: ...
    def close(self) -> None: ...


def progress_bar(total: int, name: str, enabled: bool, initial: int = 0):
    """A tqdm bar on stderr: frames done, frames per second, time left (updated once a second)."""
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=name, unit="frame", file=sys.stderr, mininterval=1.0,
                disable=not enabled, dynamic_ncols=True,
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} frames "
                           "[{elapsed}<{remaining}, {rate_fmt}]")


def _open_video(p: Plan):
    r = p.scene.render
    v = p.scene.video
    return VideoWriter(p.video_path, r.width, r.height, p.scene.animation.fps, v.crf, v.preset)


def not_ready(p: Plan, fresh: set[int]) -> str:
    """Why the frames on disk make no video: which are missing, which were rendered with other settings."""
    missing, other = [], []
    for i in range(len(p.track)):
        if i in fresh or p.is_done(i):
            continue
        (other if p.stem(i).with_suffix(".exr").is_file() else missing).append(i)
    parts = []
    if missing:
        parts.append(f"frames {format_ranges(missing)} of {len(p.track)} are not rendered yet")
    if other:
        parts.append(f"frames {format_ranges(other)} on disk were rendered with other settings (render them again "
                     "with these: --force --only " + format_ranges(other) + ")")
    return "; ".join(parts) or "every frame is on disk"


def encode_from_disk(p: Plan, fresh: set[int]) -> Path | None:
    """Encode the video from the PNGs on disk; None (and no file) unless every frame is either
    ``fresh`` (rendered by this run) or on disk with this job's record."""
    if not all(i in fresh or p.is_done(i) for i in range(len(p.track))):
        return None
    with _open_video(p) as v:
        for i in range(len(p.track)):
            try:
                v.write(p.video_frame(i))
            except OSError as err:
                raise RenderError(f"cannot encode the video: {err}") from err
    return p.video_path


def run(p: Plan, backend: Backend | None = None, video: bool = True, progress: bool = True,
        frames: Sequence[int] | None = None, force: bool = False, log: Callable[[str], None] | None = None,
        started: float | None = None, review: bool = True, replace_stale: bool = False) -> RunReport:
    """Render the job planned in ``p``; returns the report (also written as report.json).

    Other jobs may render the same folder at the same time (see :mod:`.claims`): each frame is
    claimed before it is rendered, frames that a live job holds are left to it, and the last job
    to leave the folder writes the video, report.json and the review page.

    Parameters
    ----------
    backend : Backend, optional
        What renders the frames; this process (:class:`~.local.LocalBackend`) by default.
    video : bool
        Encode <name>.mp4 (once every frame of the track exists).
    frames : sequence of int, optional
        The frame indices to render (``--only``); all of them by default.
    force : bool
        Render the frames even if they are on disk with this job's record, and even if the folder
        holds frames or a live job of other settings.
    started : float, optional
        ``time.perf_counter()`` when the job started (imports included), for
        the start-up figure; defaults to now.
    review : bool
        Write review.html (and render its orientation views) after the report; not for golden frames.
    replace_stale : bool
        Frames on disk of other settings are rendered again, not refused (a library's asset whose file
        or settings changed); frames of these settings are kept, a live job of others still refused.

    Raises
    ------
    RenderError
        If the folder holds frames of this track, or a live job, with other settings (unless ``force``;
        frames, unless ``replace_stale``).
    Interrupted
        On SIGINT or SIGTERM, once the frames already rendered are written (the one in flight is
        dropped, the streamed video too).
    """
    started = time.perf_counter() if started is None else started
    log = log or (lambda s: print(s, file=sys.stderr))
    backend = backend or LocalBackend()
    scene, track = p.scene, p.track
    todo, done = select_frames(p, frames, force)
    folder = SharedFolder(p, log=log)
    folder.join(force=force, conflict=None if replace_stale else lambda: disk_conflict(p))  # refuses before any write
    log(f"shakehead: variant {p.choice.variant} ({p.choice.reason})")
    if p.mesh.upright is not None:
        log(f"shakehead: mesh {p.mesh.source.name}: {p.mesh.upright.describe()}")
    for warning in p.mesh.warnings:
        log(f"shakehead: warning: {warning}")
    note = sampling_note(scene.render, p.choice.variant)
    if note:
        log(note)
    records: dict[int, FrameRecord] = {}
    failed: list[FailedFrame] = []
    left: list[int] = []  # frames another live job held, or finished, when this one came to them
    want_video = video and scene.video.enabled
    stream = want_video and backend.ordered and not backend.writes_frames and todo == list(range(len(track)))
    spp = None
    encoder = writer = None
    finished = False  # the frames' part ran to its end: the job goes on to the folder's last files
    with noted_signals() as stop:  # a signal is noted, and acted on between frames
        try:
            if done:
                log(f"shakehead: {len(done)} frames already rendered with these settings, {len(todo)} to go")
            try:
                write_track(track, p.out_dir, camera=pinhole(scene), shutter=scene.render.shutter)
            except OSError as err:  # a full or read-only disk: the user's one line
                raise RenderError(f"{p.out_dir}: cannot write transforms.json and the plots "
                                  f"({err.strerror or err})") from None
            if todo and not stop:  # nothing to render (or a signal at start-up): no scene build
                backend.start(p, todo, log)
            startup = time.perf_counter() - started
            encoder = _open_video(p) if stream else None
            writer = FrameWriter(p, video=encoder)
            t_loop = last = time.perf_counter()
            with progress_bar(len(todo), scene.name, progress) as bar:
                claimed = _claimed(p, folder, todo, stop, left, force)
                for item in (backend.frames(p, claimed) if todo and not stop else ()):
                    if stop:  # the frame in flight may have been cut short: dropped
                        break
                    if isinstance(item, FailedFrame):
                        failed.append(item)
                        bar.update(1)
                        continue
                    record, result = item
                    if result is not None:
                        writer.put(result)
                    spp = record.spp
                    now = time.perf_counter()
                    records[record.index] = replace(record, wall_seconds=round(now - last, 6))
                    last = now
                    bar.update(1)
                writer.finish()
            if encoder is not None:
                if stop or left or len(records) != len(track):
                    encoder.abort()
                else:
                    encoder.close()
            loop_seconds = time.perf_counter() - t_loop
            finished = not stop
        except BaseException:
            if encoder is not None:
                encoder.abort()
            raise
        finally:
            if writer is not None:
                writer.close()
            backend.close()
            others = folder.leave(rendered=bool(records), finishing=finished)
        try:
            if stop:
                raise _interrupted(stop, len(done) + len(records), len(done) + len(todo))
            if left:
                log(f"shakehead: {len(left)} frames left to the other jobs in this folder (claimed or done by them)")
            stuck = folder.held_by_stopped([i for i in left if not p.is_done(i)])
            for rec, frames_held in stuck.values():
                log(f"shakehead: frames {format_ranges(frames_held)} are held by {rec.describe()}, which is stopped: "
                    "nobody renders them until it goes on (SIGCONT) or ends; then run again")
            if others:
                doing = "finishing" if all(o.finishing for o in others) else "still rendering"
                log(f"shakehead: {others[0].describe()} is {doing} this folder: the last job to finish writes "
                    "the video and report.json")
            if encoder is not None and encoder.done:
                video_path = p.video_path
            else:
                video_path = encode_from_disk(p, set(records)) if want_video and not others else None
            if want_video and video_path is None and not others:
                log(f"shakehead: video not written: {not_ready(p, set(records))}")
            timing = Timing(startup_seconds=startup, loop_seconds=loop_seconds,
                            write_cpu_seconds=writer.cpu_seconds, total_seconds=time.perf_counter() - started)
            report = RunReport(plan=p, spp=spp, frames=collect_frames(p, records), timing=timing, video=video_path,
                               failed=tuple(sorted(failed, key=lambda f: f.index)), backend=backend.describe(),
                               held=tuple(sorted(i for _, fr in stuck.values() for i in fr)))
            if not others:
                report.write()
                if review and not p.golden_batches:
                    write_review(p, log)
            if stop:  # during the video, report or review page: they are complete
                raise _interrupted(stop, len(done) + len(records), len(done) + len(todo))
            return report
        finally:
            if not others and finished:
                folder.done()


def _interrupted(stop, written: int, total: int) -> Interrupted:
    signum = stop.signum
    signals.take()  # acted on: a program that goes on after this job starts afresh
    return Interrupted(f"interrupted: {written} of {total} frames written; run again to resume", signum)


def _claimed(p: Plan, folder: SharedFolder, todo: Sequence[int], stop, left: list[int], force: bool) -> Iterator[int]:
    """The frames of ``todo`` that this job claims, each just before it is rendered; stops on a signal."""
    done = (lambda i: False) if force else p.is_done
    for i in todo:
        if stop:
            return
        if folder.claim(i, done):
            yield i
        else:
            left.append(i)


def write_review(p: Plan, log: Callable[[str], None]) -> Path | None:
    """The orientation views (rendered here, small) and review.html; a failure is a note, not an error."""
    for what, make in (("orientation views", render_views), ("look sheet", render_look_sheet)):
        try:
            make(p)
        except Exception as err:  # the frames are done; the review page says what is missing
            log(f"shakehead: note: {what} not rendered ({type(err).__name__}: {err})")
    try:
        return write_page(p.out_dir)
    except (OSError, ShakeheadError) as err:
        log(f"shakehead: note: review.html not written ({err})")
        return None
