"""The [animation] table of a scene file: keyframes (as angles or tables with times), timing, boundary."""

from __future__ import annotations

from typing import Any

from .checks import Ctx, boolean, check_keys, choice, finite, integer, number, triple
from .model import (
    BOUNDARIES,
    EASES,
    EULER_ORDERS,
    INTERPOLATIONS,
    ORIGINAL_KEYFRAMES,
    RELATIVE_KEYFRAMES,
    ROTATIONS,
    Animation,
)
from .values import frozen_array


def _parse_keyframes(ctx: Ctx, v: Any, fps: float, fpk: int, default_interp: str):
    """Keys as [alpha, beta, gamma] or {euler = [...], time = s | frame = n, interpolation = ...}."""
    what = "must be a list of at least 2 keyframes, each 3 finite numbers [alpha, beta, gamma] in radians"
    if not isinstance(v, list) or len(v) < 2:
        raise ctx.fail("keyframes", v, what)
    eulers, times, interps = [], [], []
    for i, k in enumerate(v):
        name = f"keyframes[{i}]"
        table = k if isinstance(k, dict) else {"euler": k}
        check_keys(Ctx(ctx.file, f"{ctx.section}.{name}"), table, ("euler", "time", "frame", "interpolation"))
        e = table.get("euler")
        if not (isinstance(e, list) and len(e) == 3 and all(finite(x) for x in e)):
            raise ctx.fail(name, k, "each keyframe must be 3 finite numbers [alpha, beta, gamma] in radians "
                                    "(or a table with euler = [alpha, beta, gamma])")
        if "time" in table and "frame" in table:
            raise ctx.fail(name, k, "give time (seconds) or frame, not both")
        t = None
        if "time" in table:
            t = number(ctx, f"{name}.time", table["time"], lo=0.0)
        elif "frame" in table:
            t = integer(ctx, f"{name}.frame", table["frame"], lo=0, hi=10**9) / fps
        eulers.append(e)
        times.append(t)
        interps.append(choice(ctx, f"{name}.interpolation", table.get("interpolation", default_interp),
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


def parse_animation(ctx: Ctx, t: dict[str, Any], relative: bool = False) -> Animation:
    """``relative``: default to :data:`RELATIVE_KEYFRAMES` (frame 0 upright) instead of the original's."""
    check_keys(ctx, t, ("keyframes", "frames_per_key", "loop", "loops", "boundary", "euler_order", "fps",
                         "end_slopes", "rotation", "interpolation", "ease", "turntable", "turns"))
    fps = number(ctx, "fps", t.get("fps", 30), lo=0.0, hi=1000.0, lo_open=True)
    fpk = integer(ctx, "frames_per_key", t.get("frames_per_key", 50), lo=1, hi=10**6)
    default_interp = choice(ctx, "interpolation", t.get("interpolation", "cubic"), INTERPOLATIONS)
    keys, key_times, interps = _parse_keyframes(
        ctx, t.get("keyframes", [list(k) for k in (RELATIVE_KEYFRAMES if relative else ORIGINAL_KEYFRAMES)]),
        fps, fpk, default_interp)
    loop = boolean(ctx, "loop", t.get("loop", True))
    boundary = choice(ctx, "boundary", t.get("boundary", "periodic" if loop else "natural"), BOUNDARIES)
    if boundary == "periodic" and not loop and not (keys[0] == keys[-1]).all():
        raise ctx.fail("boundary", boundary, "a periodic open track needs its last keyframe equal to "
                       "its first; set loop = true or use natural or clamped")
    slopes = t.get("end_slopes", [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    if not (isinstance(slopes, list) and len(slopes) == 2):
        raise ctx.fail("end_slopes", slopes, "must be [[start slopes x3], [end slopes x3]] in radians per second")
    slopes = [triple(ctx, f"end_slopes[{i}]", s) for i, s in enumerate(slopes)]
    ease = choice(ctx, "ease", t.get("ease", "none"), EASES)
    if ease != "none" and loop:
        raise ctx.fail("ease", ease, "easing applies to the ends of an open track; set loop = false")
    rotation = choice(ctx, "rotation", t.get("rotation", "euler"), ROTATIONS)
    if ease != "none" and rotation == "quaternion":
        raise ctx.fail("ease", ease, "easing is for rotation = \"euler\"; quaternion tracks end at their "
                       "end segments' rates")
    return Animation(
        keyframes=keys, frames_per_key=fpk, loop=loop,
        loops=integer(ctx, "loops", t.get("loops", 1), lo=1, hi=10**5),
        boundary=boundary,
        euler_order=choice(ctx, "euler_order", t.get("euler_order", "xyz"), EULER_ORDERS),
        fps=fps, end_slopes=frozen_array(slopes, (2, 3)), key_times=key_times, interpolation=interps,
        rotation=rotation, ease=ease,
        turntable=boolean(ctx, "turntable", t.get("turntable", False)),
        turns=integer(ctx, "turns", t.get("turns", 1), lo=1, hi=10**4),
    )


