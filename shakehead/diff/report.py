"""The figures and images of the diff report, per frame: what :mod:`shakehead.diff.html` lays out.

The figures are calibrated: the failing pixels and blocks are set against
the number the z-test would flag by chance in pure noise (its per-test alpha
times the tests made) and against the number the verdict allows; the mean
and flicker z against their limits. A raw maximum z is not shown: a block
of near-zero variance (a black background) reaches z in the thousands from
float rounding alone.

The images are PNG data URIs: golden and test in sRGB, the FLIP map, the
per-pixel |z| map and its failing pixels, an optional mask as a translucent
overlay, and |test - golden| log-encoded (8 bits a channel over 2^-20 .. 2^8)
so that the page can scale it by 2^EV in a canvas (the frames are HDR).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..output.frames import png_data_uri, to_srgb8
from . import stats
from .ci import accept_command

LOG_MIN, LOG_SPAN = -20.0, 28.0  # |difference| encoded as 2^(LOG_MIN + LOG_SPAN * (b - 1) / 254), b = 0: zero


def uri(px8: np.ndarray) -> str:
    return png_data_uri(px8)


def heat(v: np.ndarray) -> np.ndarray:
    """[0, 1] -> a black-red-yellow-white ramp, (H, W, 3) uint8."""
    v = np.clip(v, 0.0, 1.0)
    rgb = np.stack([np.clip(3 * v, 0, 1), np.clip(3 * v - 1, 0, 1), np.clip(3 * v - 2, 0, 1)], axis=-1)
    return (rgb * 255 + 0.5).astype(np.uint8)


def log_encode(d: np.ndarray) -> np.ndarray:
    """(H, W, 3) |difference| >= 0 -> uint8, decoded by the page as 2^(LOG_MIN + LOG_SPAN * (b - 1) / 254)."""
    d = np.nan_to_num(np.abs(np.asarray(d, dtype=np.float64)), nan=0.0, posinf=2.0 ** (LOG_MIN + LOG_SPAN))
    with np.errstate(divide="ignore"):
        b = np.round((np.log2(np.maximum(d, 2.0 ** (LOG_MIN - 1))) - LOG_MIN) / LOG_SPAN * 254) + 1
    b = np.clip(b, 1, 255)
    b[d < 2.0 ** LOG_MIN] = 0
    return b.astype(np.uint8)


def frame_mask(d, shape: tuple[int, int]) -> np.ndarray | None:
    """The frame's mask (True: ignored) from an optional ``mask`` array or ``mask_rects`` [x, y, w, h] list."""
    m = getattr(d, "mask", None)
    if m is None:
        m = d.images.get("mask")
    out = None if m is None else np.asarray(m, dtype=bool).reshape(shape)
    rects = getattr(d, "mask_rects", None) or []
    if rects:
        out = np.zeros(shape, bool) if out is None else out.copy()
        for x, y, w, h in rects:
            out[max(int(y), 0): int(y) + int(h), max(int(x), 0): int(x) + int(w)] = True
    return out


def _figures(d, frames_tested: int) -> tuple[list[dict[str, Any]], float]:
    """The calibrated figures of one frame and its score (observed / limit, worst test; >= 1 fails)."""
    st = d._stats
    figs: list[dict[str, Any]] = []
    ratios = [1.0] if not d.passed else [0.0]
    if st is not None:
        h, w = st.pixel_fail_mask.shape
        n_px = h * w
        n_fail = int(np.count_nonzero(st.pixel_fail_mask))
        a_px = stats.sidak(stats.ALPHA, n_px * 3)
        allowed_px = math.floor((1 - stats.PASS_FRACTION) * n_px)
        figs.append({"name": "pixels outside the noise", "value": f"{n_fail} of {n_px}",
                     "chance": f"{n_px * 3 * a_px:.2g}", "limit": f"≤ {allowed_px}",
                     "bad": n_fail / n_px > 1 - stats.PASS_FRACTION})
        ratios.append(d.fail_fraction / (1 - stats.PASS_FRACTION))
        if st.blocks_tested:
            a_blk = stats.sidak(stats.ALPHA, st.blocks_tested * 3)
            figs.append({"name": f"blocks ({'/'.join(f'{b}x{b}' for b in stats.BLOCKS)}) outside the noise",
                         "value": f"{st.block_fails} of {st.blocks_tested}",
                         "chance": f"{st.blocks_tested * 3 * a_blk:.2g}", "limit": f"≤ {st.block_allowed}",
                         "bad": st.block_fails > st.block_allowed})
            ratios.append(st.block_fails / (st.block_allowed + 1))
        gz = max(st.global_z, key=abs)
        figs.append({"name": "image mean shift (z)", "value": f"{gz:+.1f}", "chance": "|z| ~ 1",
                     "limit": f"|z| ≤ {st.global_z_crit:.1f}", "bad": abs(gz) > st.global_z_crit})
        ratios.append(abs(gz) / st.global_z_crit)
        flim = stats.critical_z(stats.sidak(stats.ALPHA, 3 * frames_tested))
        flicker = any(f.startswith("flicker") for f in d.failures)
        if d.temporal_z:
            note = "" if flicker or abs(d.temporal_z) <= flim else " (the frame before failed)"
            figs.append({"name": "flicker from the frame before (z)", "value": f"{d.temporal_z:+.1f}",
                         "chance": "|z| ~ 1", "limit": f"|z| ≤ {flim:.1f}{note}", "bad": flicker})
            if flicker or abs(d.temporal_z) <= flim:
                ratios.append(abs(d.temporal_z) / flim)
    if d.compare:
        figs.append({"name": "FLIP mean (severity)", "value": f"{d.flip_mean:.4f}", "chance": "", "limit": "",
                     "bad": False})
        figs.append({"name": "PSNR", "value": f"{d.compare.get('psnr', 0):.1f} dB", "chance": "", "limit": "",
                     "bad": False})
    score = max(ratios)
    return figs, (max(score, 1.0) if not d.passed else min(score, 0.999))


def frame_data(d, summ: dict[str, Any], frames_tested: int) -> dict[str, Any]:
    """Everything the page shows of one frame (images as data URIs)."""
    figs, score = _figures(d, frames_tested)
    accept = None if d.passed else accept_command(summ["golden"], summ["test"], [d.index], summ.get("config"))
    out: dict[str, Any] = {"index": d.index, "passed": d.passed, "mode": d.mode, "failures": list(d.failures),
                           "figures": figs, "score": score, "images": {}, "accept": accept}
    if "golden" not in d.images:
        return out
    g, t = d.images["golden"], d.images["test"]
    h, w = g.shape[:2]
    im = out["images"]
    im.update(golden=uri(to_srgb8(g)), test=uri(to_srgb8(t)), diff=uri(log_encode(t - g)),
              flip=uri(heat(d.images["flip"])))
    fail = d.images.get("fail")
    if d.images.get("z") is not None:
        zc = (d._stats.pixel_z_crit if d._stats is not None else 0.0) or stats.critical_z(
            stats.sidak(stats.ALPHA, h * w * 3))
        im["z"] = uri(heat(np.log1p(d.images["z"]) / math.log1p(4 * zc)))
    if fail is not None:
        dim = to_srgb8(g) // 3
        dim[np.asarray(fail, bool)] = (255, 40, 40)
        im["fail"] = uri(dim)
    mask = frame_mask(d, (h, w))
    if mask is not None and mask.any():
        rgba = np.zeros((h, w, 4), np.uint8)
        rgba[mask] = (40, 140, 255, 120)
        im["mask"] = uri(rgba)
        out["masked_fraction"] = float(mask.mean())
    out["size"] = [w, h]
    big = float(np.percentile(np.abs(t - g), 99)) if g.size else 0.0
    out["ev"] = int(np.clip(round(-math.log2(big)) if big > 0 else 0, -8, 16))  # the 99th percentile near white
    return out


def page_data(summ: dict[str, Any], results: list) -> dict[str, Any]:
    """The page's data: the verdict, every frame (failures first, worst first) and the accept-all command."""
    order = sorted(results, key=lambda d: -d.severity())
    frames = [frame_data(d, summ, len(results)) for d in order]
    failed = sorted(d.index for d in results if not d.passed)
    return {"golden": str(summ["golden"]), "test": str(summ["test"]), "passed": not failed,
            "frames": frames, "failed": failed,
            "accept_all": accept_command(summ["golden"], summ["test"], failed, summ.get("config")) if failed else None,
            "log": [LOG_MIN, LOG_SPAN]}
