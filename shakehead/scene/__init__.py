"""The scene stage: a TOML scene file (or a mapping) -> a validated, frozen :class:`Scene`.

:mod:`.model` holds the frozen values, :mod:`.parse` reads and checks them.
Pure Python and numpy: nothing here imports Mitsuba.
"""

from .model import (
    EULER_ORDERS,
    ORIGINAL_KEYFRAMES,
    RELATIVE_KEYFRAMES,
    VARIANTS,
    Animation,
    Camera,
    Light,
    Material,
    MeshSettings,
    RenderSettings,
    Scene,
    VideoSettings,
)
from .parse import load_scene, parse_scene

__all__ = ["EULER_ORDERS", "ORIGINAL_KEYFRAMES", "RELATIVE_KEYFRAMES", "VARIANTS", "Animation", "Camera", "Light",
           "Material", "MeshSettings", "RenderSettings", "Scene", "VideoSettings", "load_scene", "parse_scene"]
