"""euler.png and motion.png: a track's Euler angles, speed and acceleration against time.

Drawn on a bare matplotlib ``Figure`` (no pyplot, no backend switch), so that
importing shakehead never changes the plotting backend of the program using it.
A figure is laid out with its scene's name left out of the title (the layout
is the motion's alone) and kept: the next track with the same motion (the
next asset of a library) only changes the title's text and saves it again,
the same picture that drawing it anew gives.
"""

from __future__ import annotations

import hashlib
import threading
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..files import atomic_path

if TYPE_CHECKING:
    from .track import Track

#: per plot: (the motion's key, its Agg canvas, the canvas drawn without a title, the title artist), the last
#: one drawn in this process
_LAST: dict[str, tuple[str, Any, Any, Any]] = {}
_LOCK = threading.Lock()  # a figure is drawn by one thread at a time


def _motion_key(track: Track) -> str:
    """A digest of everything a plot shows but the scene's name."""
    h = hashlib.sha256(repr((track.animation, track.period)).encode())
    for a in (track.index, track.time, track.euler, track.knot_times, track.angular_speed,
              track.angular_acceleration, track.gimbal_distance):
        h.update(b"-" if a is None else np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def _save(plot: str, track: Track, draw: Callable[[Track], tuple[Any, Any]], title: str, path: Path) -> None:
    """Save ``plot`` of ``track`` to ``path``, titled "<scene>: ``title``"; ``draw(track)`` makes (figure,
    title artist) only when the last figure of this plot showed another motion."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from PIL import Image

    key = _motion_key(track)
    with _LOCK:
        if plot not in _LAST or _LAST[plot][0] != key:
            fig, text = draw(track)
            canvas = FigureCanvasAgg(fig)
            text.set_text(f": {title}")
            fig.tight_layout()  # laid out without the name: the same layout for every scene of this motion
            text.set_text("")
            canvas.draw()  # everything but the title, kept
            _LAST[plot] = (key, canvas, canvas.copy_from_bbox(fig.bbox), text)
        _, canvas, untitled, text = _LAST[plot]
        canvas.restore_region(untitled)
        text.set_text(f"{track.scene}: {title}")
        canvas.figure.draw_artist(text)  # the title alone, over the rest
        with atomic_path(path) as tmp:
            Image.fromarray(np.asarray(canvas.buffer_rgba())).save(tmp, format="png")


def plot_euler(track: Track, path: Path) -> None:
    """Plot alpha, beta, gamma (radians) against time (s), one marker per keyframe."""
    a = track.animation
    _save("euler", track, _euler_figure,
          f"Euler angles ({a.euler_order}, {a.boundary} spline, "
          f"{a.frames_per_key} frames per key, {a.fps:g} fps)", path)


def _euler_figure(track: Track):
    from matplotlib.figure import Figure

    a = track.animation
    fig = Figure(figsize=(8, 4), dpi=100)
    ax = fig.add_subplot()
    names = ("alpha", "beta", "gamma")
    knot_frames = np.round(track.knot_times * a.fps).astype(np.int64) % max(track.period, 1)
    key_frames = track.index[np.isin(track.index % max(track.period, 1), knot_frames)]
    for c, name in enumerate(names):
        (line,) = ax.plot(track.time, track.euler[:, c], label=f"{name} ({a.euler_order[c]})", lw=1.5)
        ax.plot(key_frames / a.fps, track.euler[key_frames, c], "o", color=line.get_color(), ms=4)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("angle (rad)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_xlim(0.0, max(float(np.max(track.time)), 1.0 / a.fps))
    return fig, ax.set_title("", fontsize=10)


def plot_motion(track: Track, path: Path) -> None:
    """Angular speed and acceleration (and distance to gimbal lock) against time."""
    a = track.animation
    _save("motion", track, _motion_figure,
          f"motion ({'turntable' if a.turntable else a.rotation})", path)


def _motion_figure(track: Track):
    from matplotlib.figure import Figure

    rows = 3 if track.gimbal_distance is not None else 2
    fig = Figure(figsize=(8, 2.2 * rows), dpi=100)
    axes = fig.subplots(rows, 1, sharex=True)
    axes[0].plot(track.time, track.angular_speed, lw=1.5)
    axes[0].set_ylabel("speed (rad/s)")
    axes[1].plot(track.time, track.angular_acceleration, lw=1.5, color="tab:orange")
    axes[1].set_ylabel("accel. (rad/s²)")
    for ax, v in ((axes[0], track.angular_speed), (axes[1], track.angular_acceleration)):
        top = float(np.max(v))
        if np.ptp(v) <= 1e-6 * max(1.0, top):  # constant (a turntable): from 0, no 1e-11 offset axis
            ax.set_ylim(0.0, 1.2 * top + 1e-3)
    if track.gimbal_distance is not None:
        axes[2].plot(track.time, np.degrees(track.gimbal_distance), lw=1.5, color="tab:green")
        axes[2].set_ylabel("to gimbal lock (°)")
        axes[2].set_ylim(bottom=0)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        for t in track.knot_times:
            ax.axvline(t, color="0.6", lw=0.6, ls=":")
    axes[-1].set_xlabel("time (s)")
    return fig, axes[0].set_title("", fontsize=10)
