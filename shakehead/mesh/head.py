"""The default scene's head: a procedural, head-like mesh made without any download.

An icosphere (5,120 faces) is shaped by smooth radial bumps into a head:
skull, jaw and chin, nose, brow, eye sockets with eyes, lips and ears. It is
stored y up, facing +z, in metres, with its origin at the base of the skull
(the scene's auto-framing takes care of units and origin).

    python -m shakehead.headmesh [FILE]

Without FILE it rewrites the package's copy (shakehead/data/scenes/head.ply)
and, in a checkout, scenes/head.ply beside it: the two stay the same file.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

_PACKAGE = Path(__file__).resolve().parent.parent
DEFAULT_PATH = _PACKAGE / "data" / "scenes" / "head.ply"  # the package's copy, what the default scene renders
CHECKOUT_PATH = _PACKAGE.parent / "scenes" / "head.ply"  # a checkout's user-facing copy



def _bump(d: np.ndarray, center, sigma, height: float) -> np.ndarray:
    """Anisotropic Gaussian of the unit directions ``d`` about ``center``."""
    c = np.asarray(center, dtype=np.float64)
    c = c / np.linalg.norm(c)
    s = np.asarray(sigma, dtype=np.float64)
    return height * np.exp(-np.sum(((d - c) / s) ** 2, axis=1))


def head_vertices(d: np.ndarray) -> np.ndarray:
    """Unit directions (V, 3) -> head surface points (V, 3), y up, face toward +z."""
    x, y, z = d.T
    r = np.ones(len(d))
    # skull and jaw: wider at the temples, narrower towards the chin
    r += _bump(d, (0, 0.55, -0.3), (0.9, 0.6, 0.8), 0.10)
    r -= 0.12 * np.clip(-y, 0, 1) ** 1.5 * (np.abs(x) + 0.3)
    r += _bump(d, (0, -0.75, 0.65), (0.25, 0.22, 0.3), 0.10)  # chin
    r += _bump(d, (0, 0.33, 0.94), (0.45, 0.07, 0.2), 0.05)  # brow ridge
    r += _bump(d, (0, 0.02, 1.0), (0.09, 0.22, 0.3), 0.30)  # nose
    r += _bump(d, (0, -0.12, 1.0), (0.16, 0.07, 0.3), 0.08)  # nostrils
    r += _bump(d, (0, -0.38, 0.92), (0.20, 0.07, 0.3), 0.07)  # lips
    r -= _bump(d, (0, -0.30, 0.95), (0.18, 0.03, 0.3), 0.03)  # mouth line
    for side in (-1.0, 1.0):
        r -= _bump(d, (side * 0.36, 0.18, 0.92), (0.14, 0.09, 0.3), 0.10)  # eye socket
        r += _bump(d, (side * 0.34, 0.17, 0.93), (0.07, 0.05, 0.3), 0.07)  # eye
        r += _bump(d, (side * 0.55, -0.15, 0.8), (0.2, 0.18, 0.3), 0.04)  # cheek
        r += _bump(d, (side * 1.0, 0.0, -0.08), (0.12, 0.22, 0.12), 0.22)  # ear
    p = d * r[:, None]
    p *= np.array([0.075, 0.115, 0.095])  # half width, height, depth in metres
    p[:, 1] += 0.12
    return p


def make_head(subdivisions: int = 4):
    """A trimesh.Trimesh of the head (subdivisions=4 gives 5,120 faces)."""
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    d = np.asarray(sphere.vertices, dtype=np.float64)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return trimesh.Trimesh(vertices=head_vertices(d), faces=np.asarray(sphere.faces), process=False)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    outs = [Path(argv[0])] if argv else [DEFAULT_PATH, *([CHECKOUT_PATH] if CHECKOUT_PATH.parent.is_dir() else [])]
    head = make_head()
    for out in outs:
        head.export(out)
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
