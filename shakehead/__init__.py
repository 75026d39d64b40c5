"""shakehead: keyframed poses of a mesh -> cubic-spline motion -> Mitsuba frames -> MP4.

The pipeline, a subpackage per stage: :mod:`~shakehead.scene` (TOML -> frozen
Scene), :mod:`~shakehead.motion` (splines -> Track, the per-frame transform
list), :mod:`~shakehead.mesh`, :mod:`~shakehead.render` (Mitsuba),
:mod:`~shakehead.output` (EXR/PNG, MP4), :mod:`~shakehead.job` (one run loop,
local or Dask), :mod:`~shakehead.diff` and :mod:`~shakehead.bench`. The scene
and motion stages are pure numpy and never import Mitsuba.

The Python API (:mod:`shakehead.api`)::

    import shakehead
    scene = shakehead.load_scene(spp=16, size=[160, 120])
    report = shakehead.render_job(scene, out="out/demo")
"""

from .version import __version__

_API = ("load_scene", "build_track", "render_job", "render_library", "render_pose", "diff_folders", "export_mitsuba",
        "parse_frames", "default_scene")
__all__ = ["__version__", *_API]


def __getattr__(name: str):
    if name in _API:
        from . import api

        return getattr(api, name)
    raise AttributeError(f"module 'shakehead' has no attribute {name!r}")
