"""Adaptive sampling against fixed spp (``python -m shakehead.bench --quality --scenes ...``).

Three scenes, each with the fixed-spp family of today's default (``lights``,
``multijitter``) at three counts and the adaptive family at three noise
thresholds, run through :func:`shakehead.bench.quality.bench_quality`:

- ``default``: the default scene (its key/fill/rim rig and dim backdrop);
- ``matched``: the head in diffuse grey under one point light (at the key's
  place) and a constant grey environment, one indirect bounce (max_depth 3),
  2 threads: the scene on which shakehead was timed against Blender Cycles;
  the table gives each family's seconds at relRMSE 0.0070 there;
- ``hdri``: the head in diffuse 0.7 lit only by the bundled ``city`` map (no
  lights, no ground), one indirect bounce, 2 threads: the matched scene of a
  photographic map, on which shakehead is timed against Blender Cycles;
- ``studio``: the studio look (an HDRI environment, a shadow catcher).
"""

from __future__ import annotations

from typing import Any

from ..scene.parse import derive, under_look
from .quality import NEW_DEFAULT, OLD_DEFAULT, Option, bench_quality

SCENES = ("default", "matched", "hdri", "studio")
#: relRMSE at which the families are compared on the matched scene (Cycles' 32 spp there)
MATCHED_TARGET = 0.0070


def matched_scene(scene):
    """The point-light scene (see the module doc) from the default ``scene`` (its size and variant kept)."""
    lights = [{"type": "point", "position": [-2.5, 2.0, 4.0], "radiance": [3.0, 3.0, 3.0]},
              {"type": "constant", "radiance": [1.0, 1.0, 1.0]}]
    return derive(scene, {"lights": lights, "material.type": "diffuse", "material.color": [0.5, 0.5, 0.5],
                          "render.max_depth": 3, "render.threads": 2})


def hdri_scene(scene):
    """The photographic-map scene (see the module doc) from the default ``scene`` (its size and variant kept)."""
    return derive(scene, {"lights": [], "environment": {"preset": "city"}, "ground.mode": "none",
                          "material.type": "diffuse", "material.color": [0.7, 0.7, 0.7], "render.max_depth": 3,
                          "render.threads": 2})


def options(name: str) -> list[Option]:
    """The options benched on scene ``name``: fixed spp, then adaptive at three thresholds."""
    mj = "multijitter"
    counts = {"default": (16, 36, 64), "matched": (16, 36, 64), "hdri": (16, 36, 64), "studio": (16, 64, 144)}[name]
    thresholds = {"default": (0.03, 0.02, 0.013), "matched": (0.02, 0.015, 0.01), "hdri": (0.02, 0.015, 0.01),
                  "studio": (0.05, 0.03, 0.02)}[name]
    out = [NEW_DEFAULT if n == NEW_DEFAULT.spp else Option(f"lights {n}", "lights", mj, n) for n in counts]
    out += [Option(f"adaptive {t:g}", "lights", mj, NEW_DEFAULT.spp, threshold=t) for t in thresholds]
    return ([OLD_DEFAULT] if name == "default" else []) + out


def bench_scenes(scene, names, rounds: int, ref_spp: int, log) -> dict[str, Any]:
    """:func:`bench_quality` of every scene in ``names``, against today's default (lights 16, fixed)."""
    out = {}
    for name in names:
        s = {"default": scene, "matched": matched_scene(scene), "hdri": hdri_scene(scene)}.get(name) \
            or under_look(scene, name)
        log(f"shakehead.bench: --quality on the {name} scene")
        out[name] = bench_quality(s, rounds=rounds, ref_spp=ref_spp, options=options(name), log=log,
                                  base_option=NEW_DEFAULT, target=MATCHED_TARGET if name == "matched" else None)
    return out
