"""euler.png and motion.png: a track's Euler angles, speed and acceleration against time.

Drawn on a bare matplotlib ``Figure`` (no pyplot, no backend switch), so that
importing shakehead never changes the plotting backend of the program using it.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..files import atomic_path

if TYPE_CHECKING:
    from .track import Track


def plot_euler(track: Track, path: Path) -> None:
    """Plot alpha, beta, gamma (radians) against time (s), one marker per keyframe."""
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
    ax.set_title(f"{track.scene}: Euler angles ({a.euler_order}, {a.boundary} spline, "
                 f"{a.frames_per_key} frames per key, {a.fps:g} fps)", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_xlim(0.0, max(float(np.max(track.time)), 1.0 / a.fps))
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")


def plot_motion(track: Track, path: Path) -> None:
    """Angular speed and acceleration (and distance to gimbal lock) against time."""
    from matplotlib.figure import Figure

    a = track.animation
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
    axes[0].set_title(f"{track.scene}: motion ({'turntable' if a.turntable else a.rotation})", fontsize=10)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
