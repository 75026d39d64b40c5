"""Equal-quality figures (``python -m shakehead.bench --quality``): error per second, not samples per second.

One scene and pose (the default scene's frame 0, or another), every option rendered in
this process:

- reference: the converged picture, the mean of ``ref_spp`` samples per pixel
  of the ``lights`` integrator with the independent sampler (unbiased, so the
  same picture ``path`` converges to), rendered in batches of 256 spp;
  cached under the system's temporary folder by its settings;
- per option: the wall time of a frame (render, aux pass and denoising, as the
  render loop does them), the fastest of the rounds (the rounds interleave the
  options; other load on a shared machine only ever adds time), with the
  median, the median of its per-round ratio to the old default and the
  process's CPU time beside it; and against the
  reference relRMSE (sqrt of the mean of (x - ref)^2 / (ref^2 + 0.01) over
  pixels and channels) and NVIDIA FLIP (OpenImageIO, HDR, at 30 and 67
  pixels per degree), each averaged over the rounds (each round another seed);
  beside them the shown picture's FLIP (``flip67_shown``): LDR FLIP at 67
  pixels per degree of the frame as its PNG shows it, through the scene's view
  transform and exposure, against the reference shown the same way. HDR FLIP
  also looks at each picture up to 2.5 stops brighter than it is shown
  (OpenImageIO's exposures for a peak of 2.0 and a median of 0.18), so that
  the noise of a dark floor, which the shown frame keeps dark, weighs in it
  as on a mid-grey one; and ``flip67_blurred``: FLIP67 of the reference plus the
  frame's own error blurred by a Gaussian of ``ERROR_BLUR_PX`` pixels, what a
  perfect denoiser of that width (one that knew the picture) would leave. It
  takes the error's fine grain away and keeps its coarse part, which at 67
  pixels per degree is most of what FLIP sees: where it stays above a target,
  no denoiser of that reach brings the frame there, only less variance; and
  for scale (``brighter``), the FLIP67 and shown FLIP67 of the reference
  itself made ``BRIGHTER`` (0.1%) brighter everywhere;
- flicker: a short, slow turn (``FLICKER_FRAMES`` frames, 0.5 degrees a frame,
  each frame its own seed as in a job): the relative RMS of each interior
  frame's second difference in time, x_t - (x_{t-1} + x_{t+1}) / 2, scaled by
  sqrt(2/3) so that white noise reads as its per-frame relRMSE. The picture's
  own change is linear in so small a step and drops out; what remains is
  noise that moves from frame to frame;
- speed-up at equal error: for each family (one integrator and denoiser, spp
  varied), the seconds at which it reaches the old default's error,
  interpolated in log-log between its two nearest spp (extrapolated past the
  ends, and marked so), against the old default's seconds.
"""

from __future__ import annotations

import gc
import math
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..files import json_digest
from ..job.plan import plan
from ..motion.track import frame_seeds
from ..render.pipeline import FramePipeline
from ..render.renderer import Renderer

FLICKER_FRAMES = 6
FLICKER_STEP_DEG = 0.5
#: ``flip67_blurred``: the width (Gaussian sigma, pixels) of the perfect denoiser it stands for
ERROR_BLUR_PX = 5.0
#: for scale: the FLIP of the reference made this much brighter everywhere (``brighter``)
BRIGHTER = 1.001


@dataclass(frozen=True)
class Option:
    label: str
    integrator: str
    sampler: str
    spp: int
    denoise: str = "none"
    quality: str = "fast"
    threshold: float = 0.0  # > 0: adaptive sampling at this render.noise_threshold (spp is then not used)

    @property
    def family(self) -> str:
        den = "" if self.denoise == "none" else f" + {self.denoise} {self.quality}"
        return f"{self.integrator} {self.sampler}{' adaptive' if self.threshold else ''}{den}"


OLD_DEFAULT = Option("old default: path 64", "path", "ldsampler", 64)
NEW_DEFAULT = Option("new default: lights 16", "lights", "multijitter", 16)


def default_options() -> list[Option]:
    mj = "multijitter"
    opts = [Option("path 16", "path", "ldsampler", 16), OLD_DEFAULT, Option("path 256", "path", "ldsampler", 256),
            Option("path 64 multijitter", "path", mj, 64)]
    opts += [Option(f"lights {n} ldsampler", "lights", "ldsampler", n) for n in (4, 16, 64)]
    opts += [Option("lights 4", "lights", mj, 4), NEW_DEFAULT, Option("lights 64", "lights", mj, 64)]
    opts += [Option(f"lights {n} oidn {q}", "lights", mj, n, "oidn", q) for q in ("fast", "high") for n in (4, 16)]
    opts += [Option("path 16 oidn fast", "path", "ldsampler", 16, "oidn", "fast")]
    opts += [Option(f"lights {n} indirect fast", "lights", mj, n, "indirect", "fast") for n in (4, 16)]
    return opts


def relrmse(x: np.ndarray, ref: np.ndarray) -> float:
    """sqrt(mean((x - ref)^2 / (ref^2 + 0.01))) over pixels and channels."""
    x, ref = np.asarray(x, np.float64), np.asarray(ref, np.float64)
    return float(np.sqrt(np.mean((x - ref) ** 2 / (ref * ref + 1e-2))))


def flip(x: np.ndarray, ref: np.ndarray, ppd: float, hdr: bool = True) -> float:
    """Mean FLIP error of ``x`` against ``ref`` at ``ppd`` pixels per degree (OpenImageIO): HDR, or LDR (values
    in [0, 1])."""
    import OpenImageIO as oiio

    a = oiio.ImageBuf(np.ascontiguousarray(ref, dtype=np.float32))
    b = oiio.ImageBuf(np.ascontiguousarray(x, dtype=np.float32))
    diff = oiio.ImageBufAlgo.FLIP_diff(a, b, hdr=int(hdr), ppd=float(ppd))
    return float(diff.get_pixels(oiio.FLOAT)[..., 0].mean())


def flip_shown(x: np.ndarray, ref: np.ndarray, ppd: float, view: str, exposure: float) -> float:
    """Mean LDR FLIP of ``x`` against ``ref`` at ``ppd`` pixels per degree, each as the 8-bit pictures show
    it: through ``view`` at ``exposure`` EV (:func:`shakehead.output.view.display`: display-linear, in [0, 1])."""
    from ..output.view import display

    return flip(display(x, view, exposure), display(ref, view, exposure), ppd, hdr=False)


def flip_error_blurred(x: np.ndarray, ref: np.ndarray, ppd: float, sigma: float = ERROR_BLUR_PX) -> float:
    """HDR FLIP of ``ref`` plus ``x``'s error against it blurred by a Gaussian of ``sigma`` pixels (each channel):
    the error a perfect denoiser of that width would leave."""
    from scipy.ndimage import gaussian_filter

    ref64 = np.asarray(ref, np.float64)
    return flip(ref64 + gaussian_filter(np.asarray(x, np.float64) - ref64, (sigma, sigma, 0), mode="nearest"), ref, ppd)


def flicker(frames: list[np.ndarray], ref: np.ndarray) -> float:
    """Relative RMS of the interior frames' second differences in time, scaled to per-frame noise."""
    f = np.asarray(frames, np.float64)
    d2 = f[1:-1] - 0.5 * (f[:-2] + f[2:])
    return float(np.sqrt(np.mean(d2 ** 2 / (np.asarray(ref, np.float64) ** 2 + 1e-2)) * 2.0 / 3.0))


def at_error(points: list[tuple[float, float]], target: float) -> tuple[float, bool]:
    """Seconds at which (seconds, error) points reach ``target`` error, log-log; (seconds, extrapolated)."""
    pts = sorted(points)
    if len(pts) == 1:  # error ~ 1/sqrt(time) for plain Monte Carlo
        s, e = pts[0]
        return s * (e / target) ** 2, True
    le = [math.log(e) for _, e in pts]
    ls = [math.log(s) for s, _ in pts]
    k = 0
    while k < len(pts) - 2 and not (min(le[k], le[k + 1]) <= math.log(target) <= max(le[k], le[k + 1])):
        k += 1
    inside = min(le[k], le[k + 1]) <= math.log(target) <= max(le[k], le[k + 1])
    if le[k + 1] == le[k]:
        return float(np.exp(ls[k])), not inside
    t = (math.log(target) - le[k]) / (le[k + 1] - le[k])
    return float(math.exp(ls[k] + t * (ls[k + 1] - ls[k]))), not inside


def _turn(matrix: np.ndarray, deg: float) -> np.ndarray:
    a = math.radians(deg)
    r = np.eye(4)
    r[0, 0], r[0, 2], r[2, 0], r[2, 2] = math.cos(a), math.sin(a), -math.sin(a), math.cos(a)
    return r @ matrix


def _reference(job, matrix, seed: int, ref_spp: int, log) -> tuple[np.ndarray, bool]:
    batch = min(256, ref_spp)
    ref_job = job.derive({"render.integrator": "lights", "render.sampler": "independent", "render.spp": batch,
                          "render.denoise": "none", "render.adaptive": False})
    key = json_digest({"key": ref_job.key, "matrix": np.asarray(matrix).tolist(), "seed": seed, "spp": ref_spp})[:16]
    cache = Path(tempfile.gettempdir()) / f"shakehead-quality-reference-{key}.npy"
    if cache.is_file():
        return np.load(cache), True
    r = FramePipeline(Renderer(ref_job))
    n = max(1, ref_spp // batch)
    total = np.zeros((job.scene.render.height, job.scene.render.width, 3))
    t0 = time.perf_counter()
    for k, s in enumerate(frame_seeds(seed + 1, np.arange(n))):
        total += r.picture(matrix, int(s))
        if k == 0:
            log(f"shakehead.bench: reference {n * batch} spp, about {n * (time.perf_counter() - t0):.0f} s")
    ref = (total / n).astype(np.float32)
    np.save(cache, ref)
    return ref, False


def bench_quality(scene, rounds: int = 3, ref_spp: int = 4096, options: list[Option] | None = None,
                  log=print, base_option: Option = OLD_DEFAULT, target: float | None = None,
                  frame: int = 0) -> dict[str, Any]:
    """Every option's seconds per frame, error and flicker against a converged reference (see module doc),
    at the pose of the scene's ``frame``."""
    options = options or default_options()
    job = plan(scene, ".", make_output=False)
    matrix = job.track.matrix[frame]
    ref, cached = _reference(job, matrix, int(job.track.seed[frame]), ref_spp, log)
    turn = [_turn(matrix, FLICKER_STEP_DEG * t) for t in range(FLICKER_FRAMES)]
    turn_seeds = frame_seeds(scene.render.seed, np.arange(FLICKER_FRAMES))
    seeds = frame_seeds(scene.render.seed + 7, np.arange(rounds))
    acc: dict[Option, dict[str, list[float]]] = {
        o: {"s": [], "cpu": [], "rel": [], "f30": [], "f67": [], "shown": [], "blur": [], "spp": []} for o in options}
    turns: dict[Option, list[np.ndarray]] = {}
    for k in range(rounds):
        for o in options if k % 2 == 0 else options[::-1]:
            # one Mitsuba scene alive at a time, as in a job: with many loaded, each render pays for all
            r = FramePipeline(Renderer(job.derive({
                "render.integrator": o.integrator, "render.sampler": o.sampler, "render.spp": o.spp,
                "render.denoise": o.denoise, "render.denoise_quality": o.quality, "render.adaptive": o.threshold > 0,
                "render.noise_threshold": o.threshold or scene.render.noise_threshold})))
            r.picture(matrix, 1)  # untimed: the first render after a load (a compile in round 0)
            c0, t0 = time.process_time(), time.perf_counter()
            img = r.picture(matrix, int(seeds[k]))
            acc[o]["s"].append(time.perf_counter() - t0)
            acc[o]["cpu"].append(time.process_time() - c0)
            acc[o]["spp"].append(r.renderer.spp if r.renderer.spp_map is None else float(r.renderer.spp_map.mean()))
            acc[o]["rel"].append(relrmse(img, ref))
            acc[o]["f30"].append(flip(img, ref, 30))
            acc[o]["f67"].append(flip(img, ref, 67))
            acc[o]["shown"].append(flip_shown(img, ref, 67, scene.render.view, scene.render.exposure))
            acc[o]["blur"].append(flip_error_blurred(img, ref, 67))
            if k == 0:
                turns[o] = [r.picture(m, int(s)) for m, s in zip(turn, turn_seeds, strict=True)]
            del r
            gc.collect()
    rows = []
    base_s = np.asarray(acc[base_option]["s"])
    for o in options:
        frames = turns[o]
        a = acc[o]
        # other load on a shared machine only ever adds time: a frame's seconds are the fastest round's;
        # the median of the per-round ratios to the old default (same round) is kept as a check
        ratio = float(np.median(np.asarray(a["s"]) / base_s))
        rows.append({"label": o.label, "family": o.family, "integrator": o.integrator, "sampler": o.sampler,
                     "spp_asked": o.spp, "spp": round(float(np.mean(a["spp"])), 2), "denoise": o.denoise,
                     "quality": o.quality, "noise_threshold": o.threshold or None,
                     "seconds": round(float(np.min(a["s"])), 4), "median_seconds": round(float(np.median(a["s"])), 4),
                     "median_ratio": round(ratio, 4), "cpu_seconds": round(float(np.min(a["cpu"])), 4),
                     "relrmse": round(float(np.mean(a["rel"])), 5),
                     "flip30": round(float(np.mean(a["f30"])), 5), "flip67": round(float(np.mean(a["f67"])), 5),
                     "flip67_shown": round(float(np.mean(a["shown"])), 5),
                     "flip67_blurred": round(float(np.mean(a["blur"])), 5),
                     "flicker": round(flicker(frames, ref), 5)})
    base = next(x for x in rows if x["label"] == base_option.label)
    speedups = []
    for fam in dict.fromkeys(x["family"] for x in rows):
        pts = [x for x in rows if x["family"] == fam]
        entry = {"family": fam}
        for m in ("relrmse", "flip30", "flip67"):
            sec, extra = at_error([(x["seconds"], x[m]) for x in pts], base[m])
            cpu, _ = at_error([(x["cpu_seconds"], x[m]) for x in pts], base[m])
            entry[m] = {"seconds": round(sec, 4), "speedup": round(base["seconds"] / sec, 3),
                        "cpu_speedup": round(base["cpu_seconds"] / cpu, 3), "extrapolated": extra}
        if target is not None:  # each family's seconds at a given relRMSE, against the base option's family
            sec, extra = at_error([(x["seconds"], x["relrmse"]) for x in pts], target)
            entry["at_target"] = {"seconds": sec, "extrapolated": extra}
        speedups.append(entry)
    if target is not None:
        base_t = next(e for e in speedups if e["family"] == base_option.family)["at_target"]["seconds"]
        for e in speedups:
            e["at_target"]["ratio"] = round(e["at_target"]["seconds"] / base_t, 3)
            e["at_target"]["seconds"] = round(e["at_target"]["seconds"], 6)
    return {"settings": {"size": [scene.render.width, scene.render.height], "max_depth": scene.render.max_depth,
                         "threads": scene.render.threads, "variant": job.choice.variant, "rounds": rounds,
                         "reference_spp": ref_spp, "reference_cached": cached, "lights": len(scene.lights),
                         "flicker_frames": FLICKER_FRAMES, "flicker_step_deg": FLICKER_STEP_DEG,
                         "base": base_option.label, "target_relrmse": target, "frame": frame},
            "rows": rows, "speedup_at_equal_error": speedups,
            "brighter": {"factor": BRIGHTER, "flip67": round(flip(ref * BRIGHTER, ref, 67), 5),
                         "flip67_shown": round(flip_shown(ref * BRIGHTER, ref, 67, scene.render.view,
                                                          scene.render.exposure), 5)}}


def format_quality(res: dict[str, Any]) -> str:
    lines = [f"{'option':<24}{'spp':>7}{'s/frame':>9}{'median':>8}{'CPU s':>7}{'relRMSE':>9}{'FLIP30':>8}"
             f"{'FLIP67':>8}{'flicker':>9}"]
    for x in res["rows"]:
        lines.append(f"{x['label']:<24}{x['spp']:>7.1f}{x['seconds']:>9.3f}{x['median_seconds']:>8.3f}"
                     f"{x['cpu_seconds']:>7.3f}{x['relrmse']:>9.4f}{x['flip30']:>8.4f}{x['flip67']:>8.4f}"
                     f"{x['flicker']:>9.4f}")
    lines += ["", f"speed-up at the error of {res['settings'].get('base', OLD_DEFAULT.label)}, log-log "
                  "interpolated (* = extrapolated):"]
    for e in res["speedup_at_equal_error"]:
        parts = [f"{m} {e[m]['speedup']:.2f}x{'*' if e[m]['extrapolated'] else ''} (CPU {e[m]['cpu_speedup']:.2f}x)"
                 for m in ("relrmse", "flip30", "flip67")]
        lines.append(f"  {e['family']:<32}" + ", ".join(parts))
    target = res["settings"].get("target_relrmse")
    if target:
        lines += ["", f"seconds per frame at relRMSE {target:g} (* = extrapolated), against "
                      f"{res['settings']['base']}'s family:"]
        lines += [f"  {e['family']:<32}{e['at_target']['seconds']:.4f} s{'*' if e['at_target']['extrapolated'] else ''}"
                  f", {e['at_target']['ratio']:.3f} of its time" for e in res["speedup_at_equal_error"]]
    rows = {x["label"]: x for x in res["rows"]}
    old, new = rows.get(OLD_DEFAULT.label), rows.get(NEW_DEFAULT.label)
    if old and new:
        lines.append(f"new default against the old: {new['seconds'] / old['seconds']:.3f} of its time per frame "
                     f"(median of the rounds' ratios {new['median_ratio']:.3f}, "
                     f"CPU {new['cpu_seconds'] / old['cpu_seconds']:.3f}); "
                     f"relRMSE {new['relrmse'] / old['relrmse']:.3f}, FLIP30 {new['flip30'] / old['flip30']:.3f}, "
                     f"FLIP67 {new['flip67'] / old['flip67']:.3f}, flicker {new['flicker'] / old['flicker']:.3f} "
                     f"of the old's")
    return "\n".join(lines)
