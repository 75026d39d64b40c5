"""euler.png: the Euler angle - time diagram of a track, keyframes marked."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .files import atomic_path
from .track import Track


def plot_euler(track: Track, path: Path) -> None:
    """Plot alpha, beta, gamma (radians) against time (s), one marker per keyframe."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    a = track.animation
    fig = Figure(figsize=(8, 4), dpi=100)
    ax = fig.add_subplot()
    names = ("alpha", "beta", "gamma")
    key_frames = track.index[track.index % a.frames_per_key == 0]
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
