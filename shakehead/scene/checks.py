"""Reading one scene-file value: type and range checks whose errors name the file, section and key.

Each reader takes a :class:`Ctx` (the file and the section being read) and raises the
:class:`~shakehead.errors.SceneError` that :func:`~shakehead.scene.parse.parse_scene` lets through:
``file: [section] key = value: what would be valid``. Pure Python.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..errors import SceneError
from .model import UP_AXES


class Ctx:
    """Where a value is read: the scene file and the section; :meth:`fail` makes the error naming both."""

    def __init__(self, file: str, section: str):
        self.file, self.section = file, section

    def fail(self, key: str, value: Any, what: str) -> SceneError:
        where = f"[{self.section}] " if self.section else ""
        err = SceneError(f"{self.file}: {where}{key} = {value!r}: {what}")
        section = self.section.split("[")[0]  # lights[0] -> lights
        err.key, err.reason = (f"{section}.{key}" if section and key else section or key), what
        return err


def is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def finite(v: Any) -> bool:
    """A number that is finite as a float (a huge TOML integer is not)."""
    try:
        return is_number(v) and math.isfinite(v)
    except OverflowError:
        return False


def number(ctx: Ctx, key: str, v: Any, lo: float | None = None, hi: float | None = None,
           lo_open: bool = False) -> float:
    ok = finite(v)
    ok = ok and (lo is None or (v > lo if lo_open else v >= lo)) and (hi is None or v <= hi)
    if not ok:
        rng = "" if lo is None else f" {'>' if lo_open else '>='} {lo}"
        rng += "" if hi is None else f" and <= {hi}"
        raise ctx.fail(key, v, f"must be a finite number{rng}")
    return float(v)


def integer(ctx: Ctx, key: str, v: Any, lo: int | None = None, hi: int | None = None) -> int:
    if not (isinstance(v, int) and not isinstance(v, bool)) or (lo is not None and v < lo) \
            or (hi is not None and v > hi):
        rng = "" if lo is None else f" >= {lo}"
        rng += "" if hi is None else f" and <= {hi}"
        raise ctx.fail(key, v, f"must be an integer{rng}")
    return v


def boolean(ctx: Ctx, key: str, v: Any) -> bool:
    if not isinstance(v, bool):
        raise ctx.fail(key, v, "must be true or false")
    return v


def choice(ctx: Ctx, key: str, v: Any, choices: tuple[str, ...]) -> str:
    if v not in choices:
        hint = difflib.get_close_matches(str(v), choices, n=1)
        tail = f"; did you mean '{hint[0]}'?" if hint else ""
        raise ctx.fail(key, v, f"must be one of {', '.join(choices)}{tail}")
    return v


def subset(ctx: Ctx, key: str, v: Any, choices: tuple[str, ...]) -> tuple[str, ...]:
    """A list of some of ``choices``: each checked, returned once each in the order of ``choices``."""
    if not isinstance(v, list):
        raise ctx.fail(key, v, f"must be a list of {', '.join(choices)}")
    given = {choice(ctx, f"{key}[{k}]", name, choices) for k, name in enumerate(v)}
    return tuple(name for name in choices if name in given)


def triple(ctx: Ctx, key: str, v: Any, lo: float | None = None) -> tuple[float, float, float]:
    """Three finite numbers; a single number is broadcast (for colours)."""
    if is_number(v) and lo is not None:
        v = [v, v, v]
    if not (isinstance(v, list) and len(v) == 3 and all(finite(x) for x in v)) \
            or (lo is not None and min(v) < lo):
        rng = "" if lo is None else f", each >= {lo}"
        raise ctx.fail(key, v, f"must be 3 finite numbers [x, y, z]{rng}")
    return (float(v[0]), float(v[1]), float(v[2]))


def check_keys(ctx: Ctx, table: Mapping[str, Any], known: tuple[str, ...]) -> None:
    for key in table:
        if key not in known:
            hint = difflib.get_close_matches(key, known, n=1)
            tail = f"; did you mean '{hint[0]}'?" if hint else f"; valid keys: {', '.join(known)}"
            where = f" in [{ctx.section}]" if ctx.section else " at the top level"
            raise SceneError(f"{ctx.file}: unknown key '{key}'{where}{tail}")


def section_table(ctx: Ctx, raw: Mapping[str, Any], key: str) -> dict[str, Any]:
    v = raw.get(key, {})
    if not isinstance(v, dict):
        raise ctx.fail(key, v, "must be a table ([" + key + "])")
    return v


def axis(ctx: Ctx, key: str, v: Any, degrees: bool) -> str | float:
    """auto or an axis (+x, -y, z = +z, any case), or with ``degrees`` a finite number (a yaw)."""
    if degrees and finite(v):
        return float(v)
    if isinstance(v, str):
        a = v.strip().lower()
        a = a if a == "auto" or a[:1] in "+-" else "+" + a
        if a in UP_AXES:
            return a
    what = "must be auto or an axis: " + ", ".join(UP_AXES[1:]) + (", or a yaw in degrees" if degrees else "")
    raise ctx.fail(key, v, what)


def set_dotted(raw: dict[str, Any], dotted: str, value: Any) -> None:
    """Set ``raw[section][key]`` for "section.key" (an override), ``raw[key]`` for a top-level "key"; a
    non-table section is left for its own error."""
    if "." not in dotted:
        raw[dotted] = value
        return
    section, key = dotted.split(".")
    table = raw.setdefault(section, {})
    if isinstance(table, dict):
        table[key] = value


def read_toml(path: Path) -> dict[str, Any]:
    """The TOML document in ``path``; a SceneError naming the file if it is missing, unreadable or not TOML."""
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError as err:
        raise SceneError(f"{path}: scene file not found") from err
    except IsADirectoryError as err:
        raise SceneError(f"{path}: is a folder, not a scene file (.toml)") from err
    except (OSError, UnicodeDecodeError) as err:
        raise SceneError(f"{path}: cannot read scene file: {err}") from err
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SceneError(f"{path}: TOML syntax error: {err}") from err
