"""The options table: every command-line option that sets a scene key, declared once.

Each :class:`Option` is a row: its name (the Python API's keyword, the flag
without its dashes), the scene key it sets, how a flag's text is read, its
choices, its help. The command lines' parsers (:func:`add_arguments`) and the
API's keyword overrides (:func:`overrides`) are both made from
:data:`OPTIONS`; a new setting is one row here (and its scene key). Pure
Python: nothing here imports Mitsuba.

An option not given is None (the scene file's value, or the default, stays);
False is a value (``turntable=False`` turns the scene's turntable off).
"""

from __future__ import annotations

import argparse
import difflib
import re
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .errors import UsageError
from .output.view import EXPOSURE_RANGE, VIEWS
from .scene.look import BACKGROUNDS, ENVIRONMENT_PRESETS, GROUND_MODES, LOOKS
from .scene.model import DENOISE_QUALITIES, DENOISERS, INTEGRATORS, PASSES, SAMPLERS, UP_AXES, VARIANTS

# -- how a flag's text is read (argparse types: one line naming what would be valid) ------------------------


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return float("nan")


def _plain(v: float) -> float | int:
    """A whole number as an int (``180``, not ``180.0``) where it is one a person would write."""
    return int(v) if v.is_integer() and abs(v) < 1e15 else v


def positive_int(text: str) -> int:
    if not re.fullmatch(r"\+?\d+", text.strip()) or int(text) < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return int(text)


def nonnegative_int(text: str) -> int:
    if not re.fullmatch(r"\+?\d+", text.strip()):
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text!r}")
    return int(text)


def positive_number(text: str) -> float:
    v = _number(text)
    if not 0 < v < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return _plain(v)


def finite_number(text: str) -> float:
    v = _number(text)
    if not abs(v) < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return _plain(v)


def fraction(text: str) -> float:
    v = _number(text)
    if not 0.0 <= v <= 1.0:
        raise argparse.ArgumentTypeError(f"must be a number from 0 to 1, got {text!r}")
    return v


def exposure(text: str) -> float:
    """EV within :data:`shakehead.output.view.EXPOSURE_RANGE` (render.exposure)."""
    v = _number(text)
    lo, hi = EXPOSURE_RANGE
    if not lo <= v <= hi:
        raise argparse.ArgumentTypeError(f"must be a number of EV from {lo:g} to {hi:g}, got {text!r}")
    return v


def size(text: str) -> list[int]:
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not m or int(m.group(1)) < 1 or int(m.group(2)) < 1 or max(int(m.group(1)), int(m.group(2))) > 16384:
        raise argparse.ArgumentTypeError(f"must be WxH with positive integers up to 16384 (e.g. 320x240), got {text!r}")
    return [int(m.group(1)), int(m.group(2))]


def axis(text: str) -> str:
    a = text.strip().lower()
    a = a if a == "auto" or a[:1] in "+-" else "+" + a
    if a not in UP_AXES:
        raise argparse.ArgumentTypeError(f"must be auto or an axis: +x, -x, +y, -y, +z, -z; got {text!r}")
    return a


def axis_or_degrees(text: str) -> str | float:
    try:
        v = float(text)
    except ValueError:
        return axis(text)
    if not abs(v) < float("inf"):
        raise argparse.ArgumentTypeError(f"must be an axis or a finite number of degrees, got {text!r}")
    return v


def seed(text: str) -> int:
    v = nonnegative_int(text)
    if v >= 2**32:
        raise argparse.ArgumentTypeError(f"must be below 2**32, got {text}")
    return v


def pass_list(text: str) -> list[str]:
    """``depth,normal`` -> ["depth", "normal"] (each checked by the scene file's rules)."""
    return [p.strip() for p in text.split(",") if p.strip()]


# -- the table -------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Option:
    """One option: ``--NAME`` on the command line (underscores as dashes), ``NAME=`` in the Python API.

    ``key`` is the scene key it sets; ``switch`` options take no value on the command line (given: True;
    ``negatable`` ones have a ``--no-NAME`` too, False); ``type`` reads a flag's text; ``commands`` are the
    command lines that have it.
    """

    name: str
    key: str
    help: str
    type: Callable[[str], Any] | None = None
    choices: tuple[str, ...] | None = None
    metavar: str | None = None
    switch: bool = False
    negatable: bool = False
    commands: tuple[str, ...] = ("render",)
    nargs: str | None = None  # "+": the command line takes one or more (``--mesh A.glb B.obj models/``)

    @property
    def flag(self) -> str:
        return "--" + self.name.replace("_", "-")


_BOTH = ("render", "spline")

OPTIONS: dict[str, Option] = {o.name: o for o in (
    # the motion (shakehead render and shakehead spline)
    Option("frames", "animation.frames_per_key", "frames per keyframe interval (default 50)", positive_int,
           metavar="N", commands=_BOTH),
    Option("fps", "animation.fps", "frames per second", positive_number, metavar="N", commands=_BOTH),
    Option("loops", "animation.loops", "passes over a looping track", positive_int, metavar="N", commands=_BOTH),
    Option("turntable", "animation.turntable",
           "turn about the vertical axis in even steps, --frames frames a turn (a seamless loop)", switch=True,
           commands=_BOTH),
    Option("turns", "animation.turns", "turns of a turntable (default 1)", positive_int, metavar="N",
           commands=_BOTH),
    # the asset
    Option("mesh", "mesh.path", "the mesh file to render; without a SCENE, every other setting is the default; "
           "several files or folders: a library, each asset in OUT/<name>/ and a gallery, OUT/index.html",
           Path, metavar="PATH", nargs="+"),
    Option("up", "mesh.up", "the mesh's up axis: auto, +x, -x, +y, -y, +z, -z (auto: +Y for glTF, OBJ, PLY, OFF, "
           "+Z for STL, 3MF)", axis, metavar="AXIS"),
    Option("front", "mesh.front", "the mesh's front: an axis, or a yaw in degrees from the default front",
           axis_or_degrees, metavar="AXIS|DEG"),
    Option("clay", "material.source", "the scene's material everywhere, not the mesh's own (\"scene\"; "
           "--no-clay: \"asset\")", switch=True, negatable=True),
    # the render
    Option("spp", "render.spp", "samples per pixel", positive_int, metavar="N"),
    Option("size", "render.size", "frame size in pixels", size, metavar="WxH"),
    Option("seed", "render.seed", "scene seed (below 2**32)", seed, metavar="N"),
    Option("variant", "render.variant", "Mitsuba variant (default auto)", choices=VARIANTS),
    Option("threads", "render.threads", "render threads, 0 = all cores", nonnegative_int, metavar="N"),
    Option("passes", "render.passes", f"extra EXR channels, any of {','.join(PASSES)}", pass_list, metavar="LIST"),
    Option("alpha", "render.alpha", "transparent background: RGBA frames", switch=True, negatable=True),
    Option("shutter", "render.shutter", "motion blur: shutter open for this fraction of a frame, 0..1; "
           "0.5 = 180 degrees", fraction, metavar="S"),
    Option("adaptive", "render.adaptive", "adaptive sampling: more samples where the noise is, fewer where it "
           "is not; --no-adaptive: render.spp in every pixel", switch=True, negatable=True),
    Option("noise_threshold", "render.noise_threshold", "adaptive: the frame's relative error to stop at",
           positive_number, metavar="E"),
    Option("min_spp", "render.min_spp", "adaptive: samples every pixel gets first, at least 2", positive_int,
           metavar="N"),
    Option("max_spp", "render.max_spp", "adaptive: the most samples a pixel gets", positive_int, metavar="N"),
    Option("sampler", "render.sampler", "Mitsuba sampler", choices=SAMPLERS),
    Option("integrator", "render.integrator", "lights: every light sampled at each vertex (default); path: "
           "Mitsuba's", choices=INTEGRATORS),
    Option("denoise", "render.denoise", "denoiser (OIDN): oidn the whole picture; indirect only what the camera "
           "ray's surface gathers by its BSDF sample (bounce light, reflections), its light samples kept as "
           "rendered", choices=DENOISERS),
    Option("denoise_quality", "render.denoise_quality", "OIDN preset", choices=DENOISE_QUALITIES),
    Option("view", "render.view", "view transform of the PNG frames, video and review page: standard (sRGB "
           "clip), agx, filmic (ACES fit), neutral (Khronos PBR Neutral); EXR frames stay linear", choices=VIEWS),
    Option("exposure", "render.exposure", "exposure in stops before the view transform, -10 to 10", exposure,
           metavar="EV"),
    # the look
    Option("look", "look", "environment, ground, background, view and denoiser together (the scene's and the flags' "
           "own keys win)", choices=tuple(LOOKS)),
    Option("env", "environment.preset", f"environment map: a preset ({', '.join(ENVIRONMENT_PRESETS)}) or a "
           "lat-long .exr/.hdr (environment.file)", metavar="NAME|PATH"),
    Option("env_rotation", "environment.rotation", "yaw of the environment about the up axis, degrees",
           finite_number, metavar="DEG"),
    Option("env_strength", "environment.strength", "the environment's brightness factor", positive_number,
           metavar="X"),
    Option("ground", "ground.mode", "shadow: a shadow catcher under the object; visible: a floor; none",
           choices=GROUND_MODES),
    Option("background", "environment.background", "behind the object: color, environment, blurred or "
           "transparent", choices=BACKGROUNDS),
)}


def options_of(command: str) -> list[Option]:
    """The options of one command line (``render`` or ``spline``), in the table's order."""
    return [o for o in OPTIONS.values() if command in o.commands]


def add_arguments(parser: argparse.ArgumentParser, command: str) -> None:
    """Add ``command``'s options to ``parser``: each flag's help ends with the scene key it sets."""
    for o in options_of(command):
        help_ = f"{o.help} ({o.key})"
        if o.switch:
            action = argparse.BooleanOptionalAction if o.negatable else "store_true"
            parser.add_argument(o.flag, action=action, default=None, help=help_)
        else:
            parser.add_argument(o.flag, type=o.type, choices=o.choices, metavar=o.metavar, help=help_,
                                **({"nargs": o.nargs} if o.nargs else {}))


def given(args: argparse.Namespace, command: str) -> dict[str, Any]:
    """The options of ``command`` a parsed command line gave (not None), by name."""
    return {o.name: getattr(args, o.name) for o in options_of(command) if getattr(args, o.name) is not None}


def unknown(name: str, valid: Iterable[str]) -> UsageError:
    """``unknown option 'frams'; did you mean 'frames'?`` (or the valid names)."""
    valid = list(valid)
    hint = difflib.get_close_matches(name, valid, n=1)
    return UsageError(f"unknown option {name!r}; " + (f"did you mean {hint[0]!r}?" if hint
                                                       else f"valid: {', '.join(valid)}"))


def overrides(options: Mapping[str, Any], flags: bool = False) -> dict[str, Any]:
    """Scene keys ("section.key" -> value) for the options given by name; None means not given.

    ``mesh`` and a file given to ``env`` are paths relative to the working folder (made absolute here);
    ``env`` that names a preset sets ``environment.preset``, else ``environment.file``; ``clay`` True is
    ``material.source = "scene"``, False ``"asset"``; ``passes`` may be the command line's "depth,normal".

    Raises
    ------
    UsageError
        On an unknown option name; an ``env`` that is neither a preset nor an .exr/.hdr file (``flags``:
        the message names the command line's flag, else the keyword).
    """
    out: dict[str, Any] = {}
    for name, value in options.items():
        if name not in OPTIONS:
            raise unknown(name, OPTIONS)
        if value is None:
            continue
        key = OPTIONS[name].key
        if name == "passes":
            value = pass_list(value) if isinstance(value, str) else list(value)
        elif name == "size":
            value = list(value)
        elif name == "mesh":
            value = str(Path(value).expanduser().resolve())
        elif name == "env" and value not in ENVIRONMENT_PRESETS:  # a file of one's own, from the working folder
            path = Path(value).expanduser()
            if path.suffix.lower() not in (".exr", ".hdr") and not path.exists():
                raise UsageError(f"{spelled(name, value, flags)}: neither a preset ({', '.join(ENVIRONMENT_PRESETS)}) "
                                 "nor a lat-long .exr or .hdr file")
            key, value = "environment.file", str(path.resolve())
        elif name == "clay":
            value = "scene" if value else "asset"
        out[key] = value
    return out


def spelled(name: str, value: Any, flags: bool) -> str:
    """How an error names an option: ``--spp 0`` on a command line, ``spp=0`` in the API."""
    return f"{OPTIONS[name].flag} {value}" if flags else f"{name}={value!r}"
