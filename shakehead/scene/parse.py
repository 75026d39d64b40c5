"""Scene files: TOML in, a validated, frozen :class:`~shakehead.scene.model.Scene` out.

Every key has a default (the README lists them all); an unknown key, a value
of the wrong type or out of range raises :class:`~shakehead.errors.SceneError`
whose message names the file, the section and key, and what would be valid.
Pure Python and numpy: nothing here imports Mitsuba.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from pathlib import Path
from typing import Any, Mapping

from ..errors import SceneError
from .model import (BOUNDARIES, DEFAULT_LIGHTS, DEFAULT_MESH, DENOISE_QUALITIES, DENOISERS, EASES, EULER_ORDERS,
                    INTEGRATORS, INTERPOLATIONS, LIGHT_TYPES, MATERIALS, ORIGINAL_KEYFRAMES, ROTATIONS, SAMPLERS,
                    VARIANTS, Animation, Camera, Light, Material, MeshSettings, RenderSettings, Scene, VideoSettings,
                    frozen_array)

# --------------------------------------------------------------------------
# validation helpers: each takes the context string "file: [section] key"

class _Ctx:
    def __init__(self, file: str, section: str):
        self.file, self.section = file, section

    def fail(self, key: str, value: Any, what: str) -> SceneError:
        where = f"[{self.section}] " if self.section else ""
        return SceneError(f"{self.file}: {where}{key} = {value!r}: {what}")


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _finite(v: Any) -> bool:
    """A number that is finite as a float (a huge TOML integer is not)."""
    try:
        return _is_number(v) and math.isfinite(v)
    except OverflowError:
        return False


def _number(ctx: _Ctx, key: str, v: Any, lo: float | None = None, hi: float | None = None,
            lo_open: bool = False) -> float:
    ok = _finite(v)
    ok = ok and (lo is None or (v > lo if lo_open else v >= lo)) and (hi is None or v <= hi)
    if not ok:
        rng = "" if lo is None else f" {'>' if lo_open else '>='} {lo}"
        rng += "" if hi is None else f" and <= {hi}"
        raise ctx.fail(key, v, f"must be a finite number{rng}")
    return float(v)


def _integer(ctx: _Ctx, key: str, v: Any, lo: int | None = None, hi: int | None = None) -> int:
    if not (isinstance(v, int) and not isinstance(v, bool)) or (lo is not None and v < lo) \
            or (hi is not None and v > hi):
        rng = "" if lo is None else f" >= {lo}"
        rng += "" if hi is None else f" and <= {hi}"
        raise ctx.fail(key, v, f"must be an integer{rng}")
    return v


def _boolean(ctx: _Ctx, key: str, v: Any) -> bool:
    if not isinstance(v, bool):
        raise ctx.fail(key, v, "must be true or false")
    return v


def _choice(ctx: _Ctx, key: str, v: Any, choices: tuple[str, ...]) -> str:
    if v not in choices:
        hint = difflib.get_close_matches(str(v), choices, n=1)
        tail = f"; did you mean '{hint[0]}'?" if hint else ""
        raise ctx.fail(key, v, f"must be one of {', '.join(choices)}{tail}")
    return v


def _triple(ctx: _Ctx, key: str, v: Any, lo: float | None = None) -> tuple[float, float, float]:
    """Three finite numbers; a single number is broadcast (for colours)."""
    if _is_number(v) and lo is not None:
        v = [v, v, v]
    if not (isinstance(v, list) and len(v) == 3 and all(_finite(x) for x in v)) \
            or (lo is not None and min(v) < lo):
        rng = "" if lo is None else f", each >= {lo}"
        raise ctx.fail(key, v, f"must be 3 finite numbers [x, y, z]{rng}")
    return (float(v[0]), float(v[1]), float(v[2]))


def _check_keys(ctx: _Ctx, table: Mapping[str, Any], known: tuple[str, ...]) -> None:
    for key in table:
        if key not in known:
            hint = difflib.get_close_matches(key, known, n=1)
            tail = f"; did you mean '{hint[0]}'?" if hint else f"; valid keys: {', '.join(known)}"
            where = f" in [{ctx.section}]" if ctx.section else " at the top level"
            raise SceneError(f"{ctx.file}: unknown key '{key}'{where}{tail}")


def _table(ctx: _Ctx, raw: Mapping[str, Any], key: str) -> dict[str, Any]:
    v = raw.get(key, {})
    if not isinstance(v, dict):
        raise ctx.fail(key, v, "must be a table ([" + key + "])")
    return v


# --------------------------------------------------------------------------
# sections

_TOP = ("name", "mesh", "animation", "camera", "lights", "material", "render", "video")


def _parse_mesh(ctx: _Ctx, t: dict[str, Any], base: Path | None) -> MeshSettings:
    _check_keys(ctx, t, ("path", "orientation", "smooth"))
    path = DEFAULT_MESH
    if "path" in t:
        if not isinstance(t["path"], str) or not t["path"]:
            raise ctx.fail("path", t["path"], "must be a file path (relative to the scene file)")
        path = Path(t["path"]).expanduser()
        if not path.is_absolute() and base is not None:
            path = base / path
    orient = _triple(ctx, "orientation", t.get("orientation", [0.0, 0.0, 0.0]))
    return MeshSettings(path=path, orientation=frozen_array(orient, (3,)),
                        smooth=_boolean(ctx, "smooth", t.get("smooth", True)))


def _parse_keyframes(ctx: _Ctx, v: Any, fps: float, fpk: int, default_interp: str):
    """Keys as [alpha, beta, gamma] or {euler = [...], time = s | frame = n, interpolation = ...}."""
    what = "must be a list of at least 2 keyframes, each 3 finite numbers [alpha, beta, gamma] in radians"
    if not isinstance(v, list) or len(v) < 2:
        raise ctx.fail("keyframes", v, what)
    eulers, times, interps = [], [], []
    for i, k in enumerate(v):
        name = f"keyframes[{i}]"
        table = k if isinstance(k, dict) else {"euler": k}
        _check_keys(_Ctx(ctx.file, f"{ctx.section}.{name}"), table, ("euler", "time", "frame", "interpolation"))
        e = table.get("euler")
        if not (isinstance(e, list) and len(e) == 3 and all(_finite(x) for x in e)):
            raise ctx.fail(name, k, "each keyframe must be 3 finite numbers [alpha, beta, gamma] in radians "
                                    "(or a table with euler = [alpha, beta, gamma])")
        if "time" in table and "frame" in table:
            raise ctx.fail(name, k, "give time (seconds) or frame, not both")
        t = None
        if "time" in table:
            t = _number(ctx, f"{name}.time", table["time"], lo=0.0)
        elif "frame" in table:
            t = _integer(ctx, f"{name}.frame", table["frame"], lo=0, hi=10**9) / fps
        eulers.append(e)
        times.append(t)
        interps.append(_choice(ctx, f"{name}.interpolation", table.get("interpolation", default_interp),
                               INTERPOLATIONS))
    key_times = None
    if any(t is not None for t in times):
        key_times = []
        for i, t in enumerate(times):  # unspecified keys follow the previous one by frames_per_key
            t = (0.0 if i == 0 else key_times[-1] + fpk / fps) if t is None else t
            if i and not t > key_times[-1]:
                raise ctx.fail(f"keyframes[{i}]", v[i], f"its time {t:g} s must come after keyframes[{i - 1}]'s "
                                                        f"{key_times[-1]:g} s")
            key_times.append(t)
        key_times = frozen_array(key_times, (len(key_times),))
    return frozen_array(eulers, (len(eulers), 3)), key_times, tuple(interps)


def _parse_animation(ctx: _Ctx, t: dict[str, Any]) -> Animation:
    _check_keys(ctx, t, ("keyframes", "frames_per_key", "loop", "loops", "boundary", "euler_order", "fps",
                         "end_slopes", "rotation", "interpolation", "ease", "turntable", "turns"))
    fps = _number(ctx, "fps", t.get("fps", 30), lo=0.0, hi=1000.0, lo_open=True)
    fpk = _integer(ctx, "frames_per_key", t.get("frames_per_key", 50), lo=1, hi=10**6)
    default_interp = _choice(ctx, "interpolation", t.get("interpolation", "cubic"), INTERPOLATIONS)
    keys, key_times, interps = _parse_keyframes(
        ctx, t.get("keyframes", [list(k) for k in ORIGINAL_KEYFRAMES]), fps, fpk, default_interp)
    loop = _boolean(ctx, "loop", t.get("loop", True))
    boundary = _choice(ctx, "boundary", t.get("boundary", "periodic" if loop else "natural"), BOUNDARIES)
    if boundary == "periodic" and not loop and not (keys[0] == keys[-1]).all():
        raise ctx.fail("boundary", boundary, "a periodic open track needs its last keyframe equal to "
                       "its first; set loop = true or use natural or clamped")
    slopes = t.get("end_slopes", [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    if not (isinstance(slopes, list) and len(slopes) == 2):
        raise ctx.fail("end_slopes", slopes, "must be [[start slopes x3], [end slopes x3]] in radians per second")
    slopes = [_triple(ctx, f"end_slopes[{i}]", s) for i, s in enumerate(slopes)]
    ease = _choice(ctx, "ease", t.get("ease", "none"), EASES)
    if ease != "none" and loop:
        raise ctx.fail("ease", ease, "easing applies to the ends of an open track; set loop = false")
    rotation = _choice(ctx, "rotation", t.get("rotation", "euler"), ROTATIONS)
    if ease != "none" and rotation == "quaternion":
        raise ctx.fail("ease", ease, "easing is for rotation = \"euler\"; quaternion tracks end at their "
                       "end segments' rates")
    return Animation(
        keyframes=keys, frames_per_key=fpk, loop=loop,
        loops=_integer(ctx, "loops", t.get("loops", 1), lo=1, hi=10**5),
        boundary=boundary,
        euler_order=_choice(ctx, "euler_order", t.get("euler_order", "xyz"), EULER_ORDERS),
        fps=fps, end_slopes=frozen_array(slopes, (2, 3)), key_times=key_times, interpolation=interps,
        rotation=rotation, ease=ease,
        turntable=_boolean(ctx, "turntable", t.get("turntable", False)),
        turns=_integer(ctx, "turns", t.get("turns", 1), lo=1, hi=10**4),
    )


def _parse_camera(ctx: _Ctx, t: dict[str, Any]) -> Camera:
    _check_keys(ctx, t, ("fov", "margin", "elevation", "azimuth"))
    d = Camera()
    return Camera(
        fov=_number(ctx, "fov", t.get("fov", d.fov), lo=0.0, hi=170.0, lo_open=True),
        margin=_number(ctx, "margin", t.get("margin", d.margin), lo=0.1, hi=100.0),
        elevation=_number(ctx, "elevation", t.get("elevation", d.elevation), lo=-89.0, hi=89.0),
        azimuth=_number(ctx, "azimuth", t.get("azimuth", d.azimuth)),
    )


def _parse_light(ctx: _Ctx, t: Any) -> Light:
    if not isinstance(t, dict):
        raise ctx.fail("", t, "each light must be a table ([[lights]])")
    _check_keys(ctx, t, ("type", "position", "target", "direction", "size", "radiance"))
    kind = _choice(ctx, "type", t.get("type", "area"), LIGHT_TYPES)
    d = Light(type=kind)
    return Light(
        type=kind,
        position=_triple(ctx, "position", t.get("position", list(d.position))),
        target=_triple(ctx, "target", t.get("target", list(d.target))),
        direction=_triple(ctx, "direction", t.get("direction", list(d.direction))),
        size=_number(ctx, "size", t.get("size", d.size), lo=0.0, lo_open=True),
        radiance=_triple(ctx, "radiance", t.get("radiance", list(d.radiance)), lo=0.0),
    )


def _parse_material(ctx: _Ctx, t: dict[str, Any]) -> Material:
    _check_keys(ctx, t, ("type", "color", "roughness"))
    d = Material()
    return Material(
        type=_choice(ctx, "type", t.get("type", d.type), MATERIALS),
        color=_triple(ctx, "color", t.get("color", list(d.color)), lo=0.0),
        roughness=_number(ctx, "roughness", t.get("roughness", d.roughness), lo=0.001, hi=1.0),
    )


def _parse_render(ctx: _Ctx, t: dict[str, Any]) -> RenderSettings:
    _check_keys(ctx, t, ("size", "spp", "seed", "max_depth", "sampler", "variant", "threads", "integrator",
                        "denoise", "denoise_quality"))
    d = RenderSettings()
    size = t.get("size", [d.width, d.height])
    if not (isinstance(size, list) and len(size) == 2
            and all(isinstance(s, int) and not isinstance(s, bool) and 1 <= s <= 16384 for s in size)):
        raise ctx.fail("size", size, "must be [width, height], two integers from 1 to 16384")
    depth = _integer(ctx, "max_depth", t.get("max_depth", d.max_depth), lo=-1)
    if depth == 0:
        raise ctx.fail("max_depth", depth, "must be -1 (unlimited) or an integer >= 1")
    return RenderSettings(
        width=size[0], height=size[1],
        spp=_integer(ctx, "spp", t.get("spp", d.spp), lo=1, hi=1 << 20),
        seed=_integer(ctx, "seed", t.get("seed", d.seed), lo=0, hi=2**32 - 1),
        max_depth=depth,
        sampler=_choice(ctx, "sampler", t.get("sampler", d.sampler), SAMPLERS),
        variant=_choice(ctx, "variant", t.get("variant", d.variant), VARIANTS),
        threads=_integer(ctx, "threads", t.get("threads", d.threads), lo=0, hi=1024),
        integrator=_choice(ctx, "integrator", t.get("integrator", d.integrator), INTEGRATORS),
        denoise=_choice(ctx, "denoise", t.get("denoise", d.denoise), DENOISERS),
        denoise_quality=_choice(ctx, "denoise_quality", t.get("denoise_quality", d.denoise_quality),
                                DENOISE_QUALITIES),
    )


def _parse_video(ctx: _Ctx, t: dict[str, Any]) -> VideoSettings:
    _check_keys(ctx, t, ("enabled", "crf"))
    return VideoSettings(enabled=_boolean(ctx, "enabled", t.get("enabled", True)),
                         crf=_integer(ctx, "crf", t.get("crf", 18), lo=0, hi=51))


def _set_dotted(raw: dict[str, Any], dotted: str, value: Any) -> None:
    section, key = dotted.split(".")
    table = raw.setdefault(section, {})
    if isinstance(table, dict):  # else the section's own error is reported when it is read
        table[key] = value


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
        _set_dotted(raw, dotted, value)
    fname = str(source) if source is not None else "<scene>"
    top = _Ctx(fname, "")
    _check_keys(top, raw, _TOP)
    name = raw.get("name", source.stem if source is not None else "scene")
    if not isinstance(name, str) or not name or any(c in name for c in "/\\\0") or name.startswith("."):
        raise top.fail("name", name, "must be a non-empty string usable as a file name")
    animation = _parse_animation(_Ctx(fname, "animation"), _table(top, raw, "animation"))
    lights_raw = raw.get("lights", [dict(x) for x in DEFAULT_LIGHTS])
    if not isinstance(lights_raw, list):
        raise top.fail("lights", lights_raw, "must be an array of tables ([[lights]])")
    base = source.resolve().parent if source is not None else None
    return Scene(
        name=name,
        source=source,
        mesh=_parse_mesh(_Ctx(fname, "mesh"), _table(top, raw, "mesh"), base),
        animation=animation,
        camera=_parse_camera(_Ctx(fname, "camera"), _table(top, raw, "camera")),
        lights=tuple(_parse_light(_Ctx(fname, f"lights[{i}]"), t) for i, t in enumerate(lights_raw)),
        material=_parse_material(_Ctx(fname, "material"), _table(top, raw, "material")),
        render=_parse_render(_Ctx(fname, "render"), _table(top, raw, "render")),
        video=_parse_video(_Ctx(fname, "video"), _table(top, raw, "video")),
    )


def load_scene(path: str | Path, overrides: Mapping[str, Any] | None = None) -> Scene:
    """Read and validate a TOML scene file (see :func:`parse_scene`).

    Raises
    ------
    SceneError
        If the file is missing, unreadable, not valid TOML, or invalid.
    """
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError as err:
        raise SceneError(f"{path}: scene file not found") from err
    except IsADirectoryError as err:
        raise SceneError(f"{path}: is a folder, not a scene file (.toml)") from err
    except (OSError, UnicodeDecodeError) as err:
        raise SceneError(f"{path}: cannot read scene file: {err}") from err
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SceneError(f"{path}: TOML syntax error: {err}") from err
    return parse_scene(raw, source=path, overrides=overrides)

