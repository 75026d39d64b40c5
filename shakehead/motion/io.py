"""The spline stage's files: transforms.json, euler.csv, euler.png and motion.png."""

from __future__ import annotations

import io
import json
from pathlib import Path

from ..files import write_text
from .track import Track


def euler_csv(track: Track) -> str:
    """frame, time, alpha, beta, gamma (radians); one row per frame, with a header row."""
    buf = io.StringIO()
    buf.write("frame,time,alpha,beta,gamma\n")
    for i in range(len(track)):
        a, b, g = track.euler[i]
        buf.write(f"{track.index[i]},{track.time[i]:.6f},{a:.9f},{b:.9f},{g:.9f}\n")
    return buf.getvalue()


def transforms_json(track: Track, camera=None, shutter: float = 0.0) -> dict:
    """transforms.json: the track's document, with the ``camera`` (a :class:`~shakehead.scene.camera.PinholeCamera`)
    in the header and each frame's ``shutter`` interval (seconds) when there is motion blur.

    ``content_hash`` is the motion's (the track's header and frames), with or without them.
    """
    doc = track.to_json()
    if camera is not None:
        doc = {**{k: v for k, v in doc.items() if k != "frames"}, "camera": camera.to_json(), "frames": doc["frames"]}
    if shutter > 0:
        fps = track.animation.fps
        for rec in doc["frames"]:
            rec["shutter"] = [(rec["index"] - shutter / 2) / fps, (rec["index"] + shutter / 2) / fps]
    return doc


def write_track(track: Track, out_dir: Path, camera=None, shutter: float = 0.0) -> None:
    """Write transforms.json, euler.csv, euler.png and motion.png into ``out_dir`` (each atomically)."""
    from .plot import plot_euler, plot_motion

    out_dir = Path(out_dir)
    write_text(out_dir / "transforms.json", json.dumps(transforms_json(track, camera, shutter), indent=1) + "\n")
    write_text(out_dir / "euler.csv", euler_csv(track))
    plot_euler(track, out_dir / "euler.png")
    plot_motion(track, out_dir / "motion.png")
