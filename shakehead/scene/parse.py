"""Scene files: TOML in, a validated, frozen :class:`~shakehead.scene.model.Scene` out.

Every key has a default (docs/pages/scene-file.md lists them all); an unknown key, a value of the wrong type or out
of range raises :class:`~shakehead.errors.SceneError` naming the file, section, key and what would be valid.
Pure Python and numpy: nothing here imports Mitsuba.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..output.view import EXPOSURE_RANGE, VIEWS
from .checks import (
    Ctx,
    axis,
    boolean,
    check_keys,
    choice,
    integer,
    is_number,
    number,
    read_toml,
    section_table,
    set_dotted,
    subset,
    triple,
)
from .model import (
    DEFAULT_LIGHTS,
    DEFAULT_MESH,
    DENOISE_QUALITIES,
    DENOISERS,
    INTEGRATORS,
    LIGHT_TYPES,
    MATERIAL_SOURCES,
    MATERIALS,
    PASSES,
    SAMPLERS,
    VARIANTS,
    X264_PRESETS,
    Camera,
    Library,
    Light,
    Material,
    MeshSettings,
    RenderSettings,
    Scene,
    VideoSettings,
)
from .parse_animation import parse_animation
from .parse_look import apply_look, parse_environment, parse_ground
from .values import frozen_array

# --------------------------------------------------------------------------
# sections

_TOP = ("name", "look", "mesh", "animation", "camera", "lights", "material", "render", "video", "environment",
        "ground", "library")


def _parse_library(ctx: Ctx, t: dict[str, Any], base: Path | None) -> Library:
    """``[library] assets``: mesh files and folders (relative to the scene file), each of them there."""
    check_keys(ctx, t, ("assets",))
    assets = t.get("assets", [])
    if not isinstance(assets, list) or not all(isinstance(a, str) and a for a in assets):
        raise ctx.fail("assets", assets, "must be an array of mesh files and folders (relative to the scene file)")
    out = []
    for i, a in enumerate(assets):
        path = Path(a).expanduser()
        path = base / path if not path.is_absolute() and base is not None else path
        if not path.exists():
            raise ctx.fail(f"assets[{i}]", a, f"must be a mesh file or a folder of them ({path} is not there)")
        out.append(path)
    return Library(assets=tuple(out))


def _parse_mesh(ctx: Ctx, t: dict[str, Any], base: Path | None) -> MeshSettings:
    check_keys(ctx, t, ("path", "orientation", "smooth", "up", "front"))
    path = DEFAULT_MESH
    if "path" in t:
        if not isinstance(t["path"], str) or not t["path"]:
            raise ctx.fail("path", t["path"], "must be a file path (relative to the scene file)")
        path = Path(t["path"]).expanduser()
        if not path.is_absolute() and base is not None:
            path = base / path
    orient = triple(ctx, "orientation", t.get("orientation", [0.0, 0.0, 0.0]))
    return MeshSettings(path=path, orientation=frozen_array(orient, (3,)),
                        smooth=boolean(ctx, "smooth", t.get("smooth", True)),
                        up=axis(ctx, "up", t.get("up", "auto"), degrees=False),
                        front=axis(ctx, "front", t.get("front", "auto"), degrees=True))


def _parse_camera(ctx: Ctx, t: dict[str, Any]) -> Camera:
    check_keys(ctx, t, ("fov", "margin", "elevation", "azimuth"))
    d = Camera()
    return Camera(
        fov=number(ctx, "fov", t.get("fov", d.fov), lo=0.0, hi=170.0, lo_open=True),
        margin=number(ctx, "margin", t.get("margin", d.margin), lo=0.1, hi=100.0),
        elevation=number(ctx, "elevation", t.get("elevation", d.elevation), lo=-89.0, hi=89.0),
        azimuth=number(ctx, "azimuth", t.get("azimuth", d.azimuth)),
    )


def _parse_light(ctx: Ctx, t: Any) -> Light:
    if not isinstance(t, dict):
        raise ctx.fail("", t, "each light must be a table ([[lights]])")
    check_keys(ctx, t, ("type", "position", "target", "direction", "size", "radiance"))
    kind = choice(ctx, "type", t.get("type", "area"), LIGHT_TYPES)
    d = Light(type=kind)
    return Light(
        type=kind,
        position=triple(ctx, "position", t.get("position", list(d.position))),
        target=triple(ctx, "target", t.get("target", list(d.target))),
        direction=triple(ctx, "direction", t.get("direction", list(d.direction))),
        size=number(ctx, "size", t.get("size", d.size), lo=0.0, lo_open=True),
        radiance=triple(ctx, "radiance", t.get("radiance", list(d.radiance)), lo=0.0),
    )


def _parse_material(ctx: Ctx, t: dict[str, Any]) -> Material:
    check_keys(ctx, t, ("type", "color", "roughness", "source"))
    d = Material()
    return Material(
        source=choice(ctx, "source", t.get("source", d.source), MATERIAL_SOURCES),
        type=choice(ctx, "type", t.get("type", d.type), MATERIALS),
        color=triple(ctx, "color", t.get("color", list(d.color)), lo=0.0),
        roughness=number(ctx, "roughness", t.get("roughness", d.roughness), lo=0.001, hi=1.0),
    )


def _parse_render(ctx: Ctx, t: dict[str, Any]) -> RenderSettings:
    check_keys(ctx, t, ("size", "spp", "seed", "max_depth", "sampler", "variant", "threads", "passes", "alpha",
                        "shutter", "integrator", "denoise", "denoise_quality", "view", "exposure", "adaptive",
                        "noise_threshold", "min_spp", "max_spp"))
    d = RenderSettings()
    size = t.get("size", [d.width, d.height])
    if not (isinstance(size, list) and len(size) == 2
            and all(isinstance(s, int) and not isinstance(s, bool) and 1 <= s <= 16384 for s in size)):
        raise ctx.fail("size", size, "must be [width, height], two integers from 1 to 16384")
    depth = integer(ctx, "max_depth", t.get("max_depth", d.max_depth), lo=-1)
    if depth == 0:
        raise ctx.fail("max_depth", depth, "must be -1 (unlimited) or an integer >= 1")
    lo_spp = integer(ctx, "min_spp", t.get("min_spp", d.min_spp), lo=2, hi=1 << 16)
    hi_spp = integer(ctx, "max_spp", t.get("max_spp", d.max_spp), lo=1, hi=1 << 16)
    if hi_spp < lo_spp:
        raise ctx.fail("max_spp", hi_spp, f"must be at least render.min_spp ({lo_spp})")
    integrator_name = choice(ctx, "integrator", t.get("integrator", d.integrator), INTEGRATORS)
    denoise = choice(ctx, "denoise", t.get("denoise", d.denoise), DENOISERS)
    if denoise == "indirect" and integrator_name != "lights":
        raise ctx.fail("denoise", denoise, f'needs integrator = "lights" (integrator "{integrator_name}" does not '
                       'split its light); use "oidn" to denoise the whole picture')
    return RenderSettings(
        width=size[0], height=size[1],
        spp=integer(ctx, "spp", t.get("spp", d.spp), lo=1, hi=1 << 20),
        seed=integer(ctx, "seed", t.get("seed", d.seed), lo=0, hi=2**32 - 1),
        max_depth=depth,
        sampler=choice(ctx, "sampler", t.get("sampler", d.sampler), SAMPLERS),
        variant=choice(ctx, "variant", t.get("variant", d.variant), VARIANTS),
        threads=integer(ctx, "threads", t.get("threads", d.threads), lo=0, hi=1024),
        passes=subset(ctx, "passes", t.get("passes", []), PASSES),
        alpha=boolean(ctx, "alpha", t.get("alpha", d.alpha)),
        shutter=number(ctx, "shutter", t.get("shutter", d.shutter), lo=0.0, hi=1.0),
        integrator=integrator_name,
        denoise=denoise,
        denoise_quality=choice(ctx, "denoise_quality", t.get("denoise_quality", d.denoise_quality),
                               DENOISE_QUALITIES),
        view=choice(ctx, "view", t.get("view", d.view), VIEWS),
        exposure=number(ctx, "exposure", t.get("exposure", d.exposure), *EXPOSURE_RANGE),
        adaptive=boolean(ctx, "adaptive", t.get("adaptive", d.adaptive)),
        noise_threshold=number(ctx, "noise_threshold", t.get("noise_threshold", d.noise_threshold), lo=0.0,
                               hi=1.0, lo_open=True),
        min_spp=lo_spp, max_spp=hi_spp,
    )


def _parse_video(ctx: Ctx, t: dict[str, Any]) -> VideoSettings:
    check_keys(ctx, t, ("enabled", "crf", "preset"))
    d = VideoSettings()
    return VideoSettings(enabled=boolean(ctx, "enabled", t.get("enabled", d.enabled)),
                         crf=integer(ctx, "crf", t.get("crf", d.crf), lo=0, hi=51),
                         preset=choice(ctx, "preset", t.get("preset", d.preset), X264_PRESETS))


def parse_scene(raw: Mapping[str, Any], source: Path | None = None,
                overrides: Mapping[str, Any] | None = None) -> Scene:
    """Validate a scene mapping (as read from TOML) into a :class:`Scene`.

    Parameters
    ----------
    raw : mapping
        The TOML document.
    source : Path, optional
        The scene file, for messages and for resolving the relative mesh path.
    overrides : mapping of "section.key" -> value, optional
        Values that replace the file's (the command-line flags).

    Raises
    ------
    SceneError
        On an unknown key or an invalid value, naming both.
    """
    raw = {k: (dict(v) if isinstance(v, dict) else v) for k, v in raw.items()}
    for dotted, value in (overrides or {}).items():
        set_dotted(raw, dotted, value)
    fname = str(source) if source is not None else "<scene>"
    top = Ctx(fname, "")
    check_keys(top, raw, _TOP)
    env_raw = raw.get("environment")
    for given, other in (("environment.file", "preset"), ("environment.preset", "file")):
        if given in (overrides or {}) and isinstance(env_raw, dict):
            env_raw.pop(other, None)  # --env replaces the scene file's map, whichever way it was given
    look = apply_look(top, raw)
    mesh_raw = section_table(top, raw, "mesh")
    stem = Path(mesh_raw["path"]).stem if isinstance(mesh_raw.get("path"), str) else ""
    name = raw.get("name", source.stem if source is not None else (stem if stem and stem[0] != "." else "scene"))
    if not isinstance(name, str) or not name or any(c in name for c in "/\\\0") or name.startswith("."):
        raise top.fail("name", name, "must be a non-empty string usable as a file name")
    # a mesh of one's own with no keys and no orientation: the default motion starts from the mesh upright
    anim_raw = section_table(top, raw, "animation")
    orient = mesh_raw.get("orientation", [0.0, 0.0, 0.0])
    turned = not (isinstance(orient, list) and all(is_number(x) and x == 0 for x in orient))
    relative = "path" in mesh_raw and not turned and "keyframes" not in anim_raw
    animation = parse_animation(Ctx(fname, "animation"), anim_raw, relative)
    base = source.resolve().parent if source is not None else None
    environment = parse_environment(Ctx(fname, "environment"), section_table(top, raw, "environment"), base)
    # with an environment, the map lights the object: no default rig (a scene's own lights stay, but for
    # constant ones: Mitsuba has one environment per scene)
    lights_raw = raw.get("lights", [dict(x) for x in DEFAULT_LIGHTS] if environment is None else [])
    if not isinstance(lights_raw, list):
        raise top.fail("lights", lights_raw, "must be an array of tables ([[lights]])")
    lights = tuple(_parse_light(Ctx(fname, f"lights[{i}]"), t) for i, t in enumerate(lights_raw))
    if environment is not None:
        lights = tuple(x for x in lights if x.type != "constant")
    return Scene(
        name=name,
        source=source,
        mesh=_parse_mesh(Ctx(fname, "mesh"), mesh_raw, base),
        animation=animation,
        camera=_parse_camera(Ctx(fname, "camera"), section_table(top, raw, "camera")),
        lights=lights,
        material=_parse_material(Ctx(fname, "material"), section_table(top, raw, "material")),
        render=_parse_render(Ctx(fname, "render"), section_table(top, raw, "render")),
        video=_parse_video(Ctx(fname, "video"), section_table(top, raw, "video")),
        environment=environment,
        ground=parse_ground(Ctx(fname, "ground"), section_table(top, raw, "ground")),
        look=look,
        library=_parse_library(Ctx(fname, "library"), section_table(top, raw, "library"), base),
    )


def load_scene(path: str | Path, overrides: Mapping[str, Any] | None = None) -> Scene:
    """Read and validate a TOML scene file (see :func:`parse_scene`).

    Raises
    ------
    SceneError
        If the file is missing, unreadable, not valid TOML, or invalid.
    """
    path = Path(path)
    raw = read_toml(path)
    return parse_scene(raw, source=path, overrides=overrides)



def scene_raw(scene: Scene) -> dict[str, Any]:
    """``scene`` in the scene file's layout, as :func:`parse_scene` reads it: :meth:`Scene.to_dict`, with
    evenly spaced keys left without times (so that overriding frames_per_key or fps respaces them)."""
    raw = scene.to_dict()
    if scene.animation.key_times is None:
        for key in raw["animation"]["keyframes"]:
            del key["time"]
    return raw


def derive(scene: Scene, overrides: Mapping[str, Any]) -> Scene:
    """``scene`` with ``overrides`` ("section.key" -> value) applied, validated as a scene file is: the
    one way to a changed scene (``dataclasses.replace`` would skip every check).

    Raises
    ------
    SceneError
        On an unknown key or an invalid value, naming both.
    """
    if not overrides:
        return scene
    return parse_scene(scene_raw(scene), source=scene.source, overrides=overrides)


def under_look(scene: Scene, name: str, render: Mapping[str, Any] | None = None,
               environment: Mapping[str, Any] | None = None) -> Scene:
    """``scene`` with ``look = NAME`` in place of its own lights, environment, ground and view; ``render``
    and ``environment`` keys on top (the look fills the rest). Validated as :func:`derive` is."""
    raw = scene_raw(scene)
    for section in ("lights", "environment", "ground"):
        raw.pop(section, None)
    for key in ("view", "exposure"):
        raw["render"].pop(key, None)
    raw["render"].update(render or {})
    if environment:
        raw["environment"] = dict(environment)
    raw["look"] = name
    return parse_scene(raw, source=scene.source)
