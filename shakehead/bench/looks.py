"""Equal quality under each look (``python -m shakehead.bench --quality --looks rig,studio,...``).

Each look is the default scene's frame 0 under that look (``look = NAME``),
or, with ``--assets``, each asset file's frame 5 of a 24-frame turntable
(as ``shakehead render --mesh FILE --turntable --frames 24`` renders it),
measured as :mod:`.quality` measures the default scene: against its own
converged reference, at several spp of the default integrator and sampler
(the product's default under the look, ``lights`` 16 spp with the look's
denoiser, is the row named ``default``: raw under the rig, ``indirect``
under the map-lit looks, beside them their raw ``lights 16`` row),
with the denoiser (on the whole picture, ``oidn``, and on what the camera ray's surface gathers by its
BSDF sample, ``indirect``), with adaptive sampling at two thresholds, and (for maps) with Mitsuba's
``mis_compensation`` the other way from the default (``"auto"``: off where the map's sun is a light of its
own, on elsewhere; the row is named ``lights 16 mis_compensation off`` or ``... on``). The
figure a user compares is the seconds per frame at which a look reaches the
error of the first look (the rig) at its default, and the spp that
take it there, both interpolated log-log between the nearest measured spp;
beside it, each look's default against the rig's: its relRMSE, FLIP and
flicker over the rig's, and its time a frame over the rig's. FLIP is given
twice: HDR FLIP of the linear frame (``flip67``), and LDR FLIP of the frame as
its PNG shows it, through the look's view transform (``flip67_shown``, see
:func:`.quality.flip_shown`). Beside them, the default's HDR FLIP once its
error is blurred by 5 pixels (``flip67_blurred``, see
:func:`.quality.flip_error_blurred`) over the rig's FLIP67: what a perfect
denoiser would leave, so above 1x no denoiser reaches the rig, only less
variance does.
"""

from __future__ import annotations

from typing import Any

from ..scene.look import look_denoise
from ..scene.parse import under_look
from .quality import BRIGHTER, ERROR_BLUR_PX, Option, at_error, bench_quality

MJ = "multijitter"
RIG_DEFAULT = Option("default: lights 16", "lights", MJ, 16)  # the product's default under the rig
#: with --assets: the pose measured, of a 24-frame turntable (as the issue of the looks' grain measured it)
ASSET_FRAMES, ASSET_FRAME = 24, 5
ADAPTIVE_THRESHOLDS = (0.05, 0.03)
#: the errors a look's default is set against the rig's by (FLIP twice: HDR, and the picture as shown)
ERRORS = ("relrmse", "flip67", "flip67_shown")


def look_default(look: str) -> Option:
    """The product's default under ``look``: lights 16 spp, with the look's denoiser (OIDN's fast preset)."""
    denoise = look_denoise(look)
    if denoise == "none":
        return RIG_DEFAULT
    return Option(f"default: lights 16 {denoise} fast", "lights", MJ, 16, denoise, "fast")


def look_options(has_map: bool, default: Option = RIG_DEFAULT) -> list[Option]:
    opts = [Option(f"lights {n}", "lights", MJ, n) for n in (4, 16, 32, 64)]
    if default is RIG_DEFAULT:
        opts[1] = RIG_DEFAULT
    else:
        opts.insert(1, default)
    opts += [Option(f"lights 16 {d} fast", "lights", MJ, 16, d, "fast") for d in ("oidn", "indirect")
             if d != default.denoise]
    # adaptive sampling at two thresholds: where its samples go (the object, or the shadow catcher too)
    opts += [Option(f"lights adaptive {t:g}", "lights", MJ, 16, threshold=t) for t in ADAPTIVE_THRESHOLDS]
    if has_map:  # the default's settings with the map's MIS compensation flipped
        opts.append(Option("lights 16 mis_compensation flipped", "lights", MJ, 16, default.denoise, "mis"))
    return opts


def _look_scene(scene, look: str, mis: bool = False):
    """``scene`` under ``look``; ``mis``: its map's ``mis_compensation`` the other way from the default's."""
    from ..render.mitsuba_scene import mis_compensation

    s = under_look(scene, look)
    return under_look(scene, look, environment={"mis_compensation": not mis_compensation(s)}) if mis else s


def bench_looks(scene, looks: list[str], rounds: int = 2, ref_spp: int = 1024, log=print,
                frame: int = 0) -> dict[str, Any]:
    """Per look: its rows (see :func:`.quality.bench_quality`) at the pose of ``frame``, the seconds and spp
    at the first look's error, and its default's figures over the first look's default."""
    out: dict[str, Any] = {"looks": {}, "scene": scene.name, "frame": frame}
    target = None
    for look in looks:
        s = _look_scene(scene, look)
        default = look_default(look)
        opts = look_options(s.environment is not None, default)
        plain = [o for o in opts if o.quality != "mis"]
        res = bench_quality(s, rounds=rounds, ref_spp=ref_spp, options=plain, log=log, base_option=default,
                            frame=frame)
        mis = [o for o in opts if o.quality == "mis"]
        if mis:  # the same map, its warp built with the mean: another scene (the reference is the same picture)
            flipped = _look_scene(scene, look, mis=True)
            options = [Option(default.label, "lights", MJ, 16, default.denoise, default.quality)]
            m = bench_quality(flipped, rounds=rounds, ref_spp=ref_spp,
                              options=options, log=log, base_option=options[0], frame=frame)
            on = "on" if flipped.environment.mis_compensation else "off"
            den = "" if default.denoise == "none" else f" {default.denoise}"
            row = dict(m["rows"][0], label=f"lights 16{den} mis_compensation {on}")
            res["rows"].append(row)
        rows = {r["label"]: r for r in res["rows"]}
        d = rows[default.label]
        if target is None:  # the first look is the yardstick: the rig at its default
            target = {**{m: d[m] for m in (*ERRORS, "flicker", "seconds")}, "look": look, "label": default.label}
        family = [r for r in res["rows"] if r["denoise"] == "none" and r["family"] == f"lights {MJ}"
                  and "mis" not in r["label"] and r["noise_threshold"] is None]
        entry = {"rows": res["rows"], "settings": res["settings"], "brighter": res["brighter"]}
        for metric in ERRORS:
            sec, extra = at_error([(r["seconds"], r[metric]) for r in family], target[metric])
            spp, _ = at_error([(float(r["spp"]), r[metric]) for r in family], target[metric])
            entry[f"at_rig_{metric}"] = {"seconds": round(sec, 4), "spp": round(spp, 1),
                                         "time_ratio": round(sec / target["seconds"], 3), "extrapolated": extra}
        entry["default"] = default.label
        entry["default_over_rig"] = {m: round(d[m] / target[m], 3) for m in (*ERRORS, "flicker", "seconds")}
        # the default's frame with its error blurred (a perfect denoiser, .quality.flip_error_blurred) against the
        # yardstick's own FLIP67: above 1 no denoiser of that width is enough, only less variance is
        entry["default_over_rig"]["flip67_blurred"] = round(d["flip67_blurred"] / target["flip67"], 3)
        out["looks"][look] = entry
    out["target"] = target
    return out


def format_looks(res: dict[str, Any]) -> str:
    t = res["target"]
    label = t.get("label", RIG_DEFAULT.label).removeprefix("default: ")
    lines = [f"{res.get('scene', '')} (frame {res.get('frame', 0)}): the yardstick is {t['look']} at its default "
             f"({label}): relRMSE {t['relrmse']:.4f}, FLIP67 {t['flip67']:.4f}, shown {t['flip67_shown']:.4f}, "
             f"{t['seconds']:.3f} s a frame", "",
             f"{'look':<10}{'option':<36}{'spp':>5}{'s/frame':>9}{'relRMSE':>9}{'FLIP67':>8}{'shown':>8}{'flicker':>9}"]
    for look, e in res["looks"].items():
        for r in e["rows"]:
            lines.append(f"{look:<10}{r['label']:<36}{r['spp']:>5}{r['seconds']:>9.3f}{r['relrmse']:>9.4f}"
                         f"{r['flip67']:>8.4f}{r['flip67_shown']:>8.4f}{r['flicker']:>9.4f}")
    lines += ["", "at the yardstick's error (lights, multijitter; * = extrapolated):"]
    for look, e in res["looks"].items():
        parts = []
        for m in ERRORS:
            a = e[f"at_rig_{m}"]
            parts.append(f"{m} {a['spp']:.0f} spp, {a['seconds']:.3f} s ({a['time_ratio']:.2f}x the rig)"
                         f"{'*' if a['extrapolated'] else ''}")
        lines.append(f"  {look:<10}" + "; ".join(parts))
    lines += ["", f"each look's default over {t['look']}'s default (relRMSE, FLIP67, its shown picture's, flicker: "
              "lower is better; time):"]
    for look, e in res["looks"].items():
        q = e["default_over_rig"]
        lines.append(f"  {look:<10}relRMSE {q['relrmse']:.2f}x, FLIP67 {q['flip67']:.2f}x, "
                     f"shown {q['flip67_shown']:.2f}x, flicker {q['flicker']:.2f}x, time {q['seconds']:.2f}x; "
                     f"FLIP67 after a perfect {ERROR_BLUR_PX:g}-pixel denoiser {q['flip67_blurred']:.2f}x")
    lines += ["", f"for scale, each look's reference made {(BRIGHTER - 1) * 100:g}% brighter everywhere reads "
                  "(against itself):"]
    for look, e in res["looks"].items():
        b = e["brighter"]
        lines.append(f"  {look:<10}FLIP67 {b['flip67']:.4f}, shown {b['flip67_shown']:.4f}")
    return "\n".join(lines)
