"""A look is data: the environment map, the ground, the background and the view, as frozen values.

``--look NAME`` fills these (and ``render.view``) from :data:`LOOKS`; the scene
file's and the flags' own keys win. Pure Python: nothing here imports Mitsuba.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

ENV_FOLLOW = ("camera", "object")
BACKGROUNDS = ("color", "environment", "blurred", "transparent")
GROUND_MODES = ("shadow", "visible", "none")
#: bundled environment maps: procedural (studio, product: soft boxes on a gradient; flat: even light), the
#: sky baked from Mitsuba's sunsky with a sun (outdoor), and CC0 photographs from Blender's studio lights
ENVIRONMENT_PRESETS = ("studio", "product", "flat", "outdoor", "forest", "city", "courtyard", "sunset")
#: --look NAME: environment, ground, background, view and denoiser together; the scene file's and the flags' keys
#: win. The map-lit looks denoise what the camera ray's surface gathers by its BSDF sample (render.denoise =
#: "indirect"): on trimesh's duck and milk truck it lowered relRMSE, FLIP and flicker under each of them
#: (python -m shakehead.bench --quality --looks, docs/pages/looks.md)
LOOKS: dict[str, dict[str, dict[str, Any]]] = {
    "studio": {"environment": {"preset": "studio", "background": "color", "color": [0.045, 0.045, 0.05]},
               "ground": {"mode": "shadow"}, "render": {"view": "neutral", "denoise": "indirect"}},
    "product": {"environment": {"preset": "product", "background": "color", "color": [0.8, 0.8, 0.8]},
                "ground": {"mode": "shadow"}, "render": {"view": "neutral", "denoise": "indirect"}},
    "outdoor": {"environment": {"preset": "outdoor", "background": "blurred"},
                "ground": {"mode": "shadow"}, "render": {"view": "agx", "denoise": "indirect"}},
    "flat": {"environment": {"preset": "flat", "background": "color", "color": [0.5, 0.5, 0.5]},
             "ground": {"mode": "none"}, "render": {"view": "standard"}},
    "rig": {},  # no environment: the scene's lights (the default key, fill and rim rig), as before looks
}
#: what a bare ``--mesh FILE`` (no scene file) is rendered with (see docs/pages/looks.md)
DEFAULT_MESH_LOOK = "studio"


def look_denoise(name: str) -> str:
    """The denoiser look ``name`` renders with where the scene names none (``render.denoise``)."""
    return LOOKS[name].get("render", {}).get("denoise", "none")


@dataclass(frozen=True)
class Environment:
    """Image-based lighting: a lat-long map (a bundled preset or a file) around the object.

    ``rotation`` is degrees of yaw about the up axis (+Y); ``follow`` "camera" keeps the map fixed to
    the camera (the object turns through the light), "object" turns it with the object's yaw.
    ``background`` is what the camera sees behind the object: ``color``, the map itself
    (``environment``), the map blurred (``blurred``) or nothing (``transparent``, alpha).
    """

    preset: str | None = "studio"  # a bundled map (ENVIRONMENT_PRESETS); None when file is given
    file: Path | None = None  # a lat-long .exr / .hdr, relative to the scene file
    rotation: float = 0.0  # degrees
    strength: float = 1.0
    follow: str = "camera"
    background: str = "color"
    color: tuple[float, float, float] = (0.05, 0.05, 0.05)  # linear RGB of background = "color"
    # Mitsuba's envmap warp built without the map's mean (light samples go to the bright parts, BSDF samples
    # find the rest): true or false, or "auto": less error in less time on a map with its sun in it
    # (docs/pages/quality.md), so false where the sun is a light of its own (the outdoor look, a photograph's
    # sun taken out) and the sky left is smooth (bench --looks: relRMSE 0.0292 -> 0.0279 and FLIP67 0.0161 ->
    # 0.0145 on the outdoor duck, 0.0238 -> 0.0230 and 0.0099 -> 0.0092 on the milk truck, 256x192, the same
    # time), true elsewhere
    mis_compensation: bool | str = "auto"

    def __post_init__(self) -> None:
        if (self.preset is None) == (self.file is None):
            raise ValueError("environment: give one of preset or file")

    def describe(self) -> str:
        return f"environment {self.preset or self.file}"


@dataclass(frozen=True)
class Ground:
    """A plane under the object's lowest point over the whole track: ``shadow`` (a shadow catcher:
    only the object's shadow and contact darkening show), ``visible`` (a floor of ``color``), ``none``."""

    mode: str = "none"
    color: tuple[float, float, float] = (0.5, 0.5, 0.5)  # linear albedo of a visible floor
