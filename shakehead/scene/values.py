"""Validation helpers for scene files: each check takes a context naming the file and section.

Every failure is a :class:`~shakehead.errors.SceneError` naming the file, the
section and key, the value and what would be valid. Pure Python.
"""

from __future__ import annotations

import difflib
import math
from typing import Any, Mapping

from ..errors import SceneError
from .model import UP_AXES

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



def _axis(ctx: _Ctx, key: str, v: Any, degrees: bool) -> str | float:
    """auto or an axis (+x, -y, z = +z, any case), or with ``degrees`` a finite number (a yaw)."""
    if degrees and _finite(v):
        return float(v)
    if isinstance(v, str):
        a = v.strip().lower()
        a = a if a == "auto" or a[:1] in "+-" else "+" + a
        if a in UP_AXES:
            return a
    what = "must be auto or an axis: " + ", ".join(UP_AXES[1:]) + (", or a yaw in degrees" if degrees else "")
    raise ctx.fail(key, v, what)
