"""Right side up: which way an asset's up and front point, and the rotation that stands it upright.

The renderer's world is Y-up with the camera on +Z looking at the origin, so
an upright mesh has its up on +Y and its front on +Z (facing the camera).
``up = "auto"`` goes by the file format: glTF/GLB are +Y up by the spec,
OBJ, PLY and OFF follow the graphics convention (+Y), STL and 3MF come from
CAD (+Z). The front defaults to +Z for a Y-up asset and -Y for a Z-up one
(CAD's front view looks along +Y). Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

AXES = {"+x": (1, 0, 0), "-x": (-1, 0, 0), "+y": (0, 1, 0), "-y": (0, -1, 0), "+z": (0, 0, 1), "-z": (0, 0, -1)}

#: up axis and why, by file extension
UP_BY_FORMAT = {
    "glb": ("+y", "glTF is +Y up by its spec"), "gltf": ("+y", "glTF is +Y up by its spec"),
    "obj": ("+y", "OBJ files are +Y up by convention"), "ply": ("+y", "PLY files are +Y up by convention"),
    "off": ("+y", "OFF files are +Y up by convention"),
    "stl": ("+z", "STL comes from CAD, which is +Z up"), "3mf": ("+z", "3MF comes from CAD, which is +Z up"),
}


@dataclass(frozen=True, eq=False)
class Upright:
    """The asset's resolved up and front and the rotation taking them to +Y and +Z.

    Attributes
    ----------
    up : str
        The asset's up axis, e.g. "+z".
    front : str
        The asset's front: an axis, or "+z yawed 30 deg" style text for a yaw.
    matrix : (3, 3) float64
        Rotation (det +1) with ``matrix @ up = (0, 1, 0)`` and ``matrix @ front = (0, 0, 1)``.
    reason : str
        Why, in words (report.json and the terminal line).
    """

    up: str
    front: str
    matrix: np.ndarray
    reason: str

    @property
    def is_identity(self) -> bool:
        return bool(np.array_equal(self.matrix, np.eye(3)))

    def to_json(self) -> dict:
        return {"up": self.up, "front": self.front, "matrix": self.matrix.tolist(), "reason": self.reason}

    def describe(self) -> str:
        """One line for the terminal."""
        return f"up {self.up.upper()}, front {self.front.upper()} ({self.reason})"


def _default_front(up: str) -> str:
    return "-y" if up[1] == "z" else "+z"


def resolve(path: Path | str, up: str = "auto", front: str | float = "auto", as_stored: bool = False) -> Upright:
    """The asset's up and front (``mesh.up``, ``mesh.front``) resolved for ``path``'s format.

    Parameters
    ----------
    up : "auto" or an axis ("+x" ... "-z")
    front : "auto", an axis, or a yaw in degrees (counter-clockwise seen from above) from the default front
    as_stored : bool
        The scene turns the mesh itself (a non-zero ``mesh.orientation``): "auto" then means +Y up,
        +Z front, i.e. no rotation, as before these keys existed.

    Raises
    ------
    ValueError
        If the front lies along the up axis.
    """
    ext = Path(path).suffix.lower().lstrip(".")
    why = []
    if up != "auto":
        why.append("up set by mesh.up")
    elif as_stored:
        up = "+y"
        why.append("mesh.orientation is set, so the mesh is taken as stored")
    else:
        up, because = UP_BY_FORMAT.get(ext, ("+y", f"'.{ext}' is taken as +Y up"))
        why.append(because)
    u = np.array(AXES[up], dtype=np.float64)
    default = _default_front(up)
    if front == "auto":
        front_name, f = default, np.array(AXES[default], dtype=np.float64)
        if not as_stored:
            why.append(f"front {default.upper()} is the default for {up[1].upper()}-up assets")
    elif isinstance(front, str):
        front_name, f = front, np.array(AXES[front], dtype=np.float64)
        why.append("front set by mesh.front")
        if abs(f @ u) > 0.5:
            raise ValueError(f"mesh.front = {front!r} lies along mesh.up = {up!r}; pick an axis across it")
    else:  # yaw: turn the default front about the up axis (Rodrigues, u is a unit axis and d is across it)
        d = np.array(AXES[default], dtype=np.float64)
        t = np.radians(float(front))
        f = d * np.cos(t) + np.cross(u, d) * np.sin(t)
        f = np.where(np.abs(f) < 1e-15, 0.0, f)
        front_name = f"{default} yawed {float(front):g} deg"
        why.append(f"front yawed {float(front):g} deg from {default.upper()} by mesh.front")
    y, z = u, f
    x = np.cross(y, z)
    matrix = np.stack([x, y, z]) + 0.0  # + 0.0: no -0.0 in report.json
    matrix.setflags(write=False)
    return Upright(up=up, front=front_name, matrix=matrix, reason="; ".join(why))
