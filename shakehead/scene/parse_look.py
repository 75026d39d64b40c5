"""The look's tables of a scene file: [environment], [ground], and ``look = NAME`` filled in."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .checks import Ctx, check_keys, choice, number, section_table, triple
from .look import BACKGROUNDS, ENV_FOLLOW, ENVIRONMENT_PRESETS, GROUND_MODES, LOOKS, Environment, Ground


def parse_environment(ctx: Ctx, t: dict[str, Any], base: Path | None) -> Environment | None:
    """The [environment] table; None when it is empty (the lights alone light the object)."""
    check_keys(ctx, t, ("preset", "file", "rotation", "strength", "follow", "background", "color",
                        "mis_compensation"))
    if not t:
        return None
    d = Environment()
    if "preset" in t and "file" in t:
        raise ctx.fail("file", t["file"], "give preset or file, not both")
    path = None
    if "file" in t:
        if not isinstance(t["file"], str) or not t["file"]:
            raise ctx.fail("file", t["file"], "must be the path of a lat-long .exr or .hdr (relative to the scene "
                                              "file)")
        path = Path(t["file"]).expanduser()
        if not path.is_absolute() and base is not None:
            path = base / path
        if path.suffix.lower() not in (".exr", ".hdr"):
            raise ctx.fail("file", t["file"], "must be a lat-long .exr or .hdr image")
        if not path.is_file():
            raise ctx.fail("file", t["file"], f"environment file not found ({path})")
    preset = None if path is not None else choice(ctx, "preset", t.get("preset", d.preset), ENVIRONMENT_PRESETS)
    return Environment(
        preset=preset, file=path,
        rotation=number(ctx, "rotation", t.get("rotation", d.rotation), lo=-3600.0, hi=3600.0),
        strength=number(ctx, "strength", t.get("strength", d.strength), lo=0.0, hi=1e6, lo_open=True),
        follow=choice(ctx, "follow", t.get("follow", d.follow), ENV_FOLLOW),
        background=choice(ctx, "background", t.get("background", d.background), BACKGROUNDS),
        color=triple(ctx, "color", t.get("color", list(d.color)), lo=0.0),
        mis_compensation=_mis_compensation(ctx, t.get("mis_compensation", d.mis_compensation)),
    )


def _mis_compensation(ctx: Ctx, v: Any) -> bool | str:
    if v != "auto" and not isinstance(v, bool):
        raise ctx.fail("mis_compensation", v, 'must be true, false or "auto"')
    return v


def parse_ground(ctx: Ctx, t: dict[str, Any]) -> Ground:
    check_keys(ctx, t, ("mode", "color"))
    d = Ground()
    return Ground(mode=choice(ctx, "mode", t.get("mode", d.mode), GROUND_MODES),
                  color=triple(ctx, "color", t.get("color", list(d.color)), lo=0.0))


def apply_look(top: Ctx, raw: dict[str, Any]) -> str | None:
    """Fill what ``raw["look"]`` sets (environment, ground, background, view, denoiser) where raw says nothing."""
    look = raw.get("look")
    if look is None:
        return None
    look = choice(top, "look", look, tuple(LOOKS))
    for section, values in LOOKS[look].items():
        table = section_table(top, raw, section)
        if section == "environment" and "file" in table:  # a file of one's own replaces the preset's map
            values = {k: v for k, v in values.items() if k != "preset"}
        if section == "render" and table.get("integrator", "lights") != "lights":  # the indirect split is the
            values = {k: v for k, v in values.items() if k != "denoise"}  # lights integrator's: none for another
        raw[section] = {**values, **table}
    return look
