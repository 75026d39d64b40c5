"""Small test assets made on the fly: figures whose up and front are known, textured and coloured files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

AXES = {"+x": (1, 0, 0), "-x": (-1, 0, 0), "+y": (0, 1, 0), "-y": (0, -1, 0), "+z": (0, 0, 1), "-z": (0, 0, -1)}


def figure(up: str = "+y", front: str = "+z") -> trimesh.Trimesh:
    """A standing figure: a body 2 tall, 1 wide, 0.5 deep, with a nose box on its front at the top.

    Built Y-up facing +Z, then turned so that its up is ``up`` and its front ``front``.
    """
    body = trimesh.creation.box(extents=[1.0, 2.0, 0.5])
    nose = trimesh.creation.box(extents=[0.3, 0.3, 0.4])
    nose.apply_translation([0.0, 0.6, 0.45])
    m = trimesh.util.concatenate([body, nose])
    u, f = np.array(AXES[up], float), np.array(AXES[front], float)
    r = np.eye(4)
    r[:3, :3] = np.stack([np.cross(u, f), u, f]).T  # columns: where x, y, z go
    m.apply_transform(r)
    return m


def write_figure(path: Path, up: str = "+y", front: str = "+z") -> Path:
    figure(up, front).export(path)
    return path
