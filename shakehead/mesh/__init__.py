"""The mesh stage: any mesh file trimesh reads -> a normalized mesh in the unit sphere.

:mod:`.load` reads, checks and auto-frames; :mod:`.head` makes the default
scene's procedural head (``python -m shakehead.headmesh``). No Mitsuba here.
"""

from .load import FORMATS, NormalizedMesh, load_mesh

__all__ = ["FORMATS", "NormalizedMesh", "load_mesh"]
