"""The regression diff: did a change alter the pictures, or is it noise?

GOLDEN and TEST are render output folders. Per frame:

- identical settings (the same per-frame hash: scene content, mesh,
  transform, seed, spp, size, variant, version): the pixels must match bit
  for bit;
- otherwise GOLDEN must be a reference set (``render --golden``) and the
  frame goes through the noise-aware tests of :mod:`shakehead.stats`;
- the motion itself: a frame whose transform differs from GOLDEN's fails;
- over time: the change of the mean residual from frame to frame (flicker);
- severity (reported, never the verdict): NVIDIA FLIP and OpenImageIO's
  compare statistics.

Exit 0 when every frame passes, 1 on a regression, 2 on a usage or input
error (missing, unreadable or differently sized frames, different frame
sets). ``--update`` re-renders (or copies) only the golden frames that failed
or are new.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import UsageError
from ..files import ensure_dir, write_text
from ..output import frames as frames_io
from ..ranges import format_ranges, parse_frames
from . import channels, stats
from .ci import write_frame_images
from .config import Config, load_config
from .folder import Folder, check_sequences, load_folder
from .html import write_report

SCHEMA = 2  # of the JSON summary; 2 added schema and, per result, rule, masked_fraction and seconds


@dataclass
class FrameDiff:
    index: int
    mode: str  # identical | statistical | new | missing (in TEST)
    failures: list[str] = field(default_factory=list)
    fail_fraction: float = 0.0
    max_block_z: float = 0.0
    global_z: float = 0.0
    temporal_z: float = 0.0
    flip_mean: float = 0.0
    compare: dict[str, float] = field(default_factory=dict)
    rule: str = "default"  # the rule (diff.toml) whose thresholds judged the frame
    masked_fraction: float = 0.0  # of the frame's pixels, ignored by a [[mask]]
    seconds: float = 0.0  # the time the frame's diff took
    images: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    _stats: Any = field(default=None, repr=False)

    @property
    def passed(self) -> bool:
        return not self.failures and self.mode != "new"

    def severity(self) -> float:
        return (0 if self.passed else 1e6) + abs(self.global_z) + self.max_block_z + 100 * self.fail_fraction

    def to_json(self) -> dict[str, Any]:
        return {"index": self.index, "passed": self.passed, "mode": self.mode, "failures": self.failures,
                "pixel_fail_fraction": self.fail_fraction, "max_block_z": self.max_block_z,
                "global_z": self.global_z, "temporal_z": self.temporal_z, "flip_mean": self.flip_mean,
                "compare": self.compare, "rule": self.rule, "masked_fraction": self.masked_fraction,
                "seconds": self.seconds}


def _read(path: Path, role: str):
    """(rgb, variance or None, attributes, every channel by name) of one frame."""
    try:
        channels, attrs = frames_io.read_channels(path)
    except OSError as err:
        raise UsageError(f"{role} frame {path}: unreadable ({err})") from err
    if not all(c in channels for c in "RGB"):
        raise UsageError(f"{role} frame {path}: unreadable (no R, G, B channels)")
    rgb = np.stack([channels[c] for c in "RGB"], axis=2)
    var = (np.stack([channels[c] for c in frames_io.VARIANCE_CHANNELS], axis=2)
           if all(c in channels for c in frames_io.VARIANCE_CHANNELS) else None)
    return rgb, var, attrs, channels


def _severity(mu: np.ndarray, x: np.ndarray, ignored: np.ndarray) -> tuple[float, dict[str, float], np.ndarray]:
    import OpenImageIO as oiio

    a, b = oiio.ImageBuf(np.ascontiguousarray(mu)), oiio.ImageBuf(np.ascontiguousarray(x))
    flip = oiio.ImageBufAlgo.FLIP_diff(a, b).get_pixels(oiio.FLOAT)[..., 0]
    c = oiio.ImageBufAlgo.compare(a, b, 1e-3, 1e-4)
    psnr = float(c.PSNR) if math.isfinite(c.PSNR) else 999.0
    flip_mean = float(flip[~ignored].mean()) if np.any(~ignored) else 0.0
    return flip_mean, {"mean": float(c.meanerror), "rms": float(c.rms_error), "psnr": psnr,
                                "max": float(c.maxerror)}, flip


def _rotation_deg(a, b) -> float:
    """Degrees between two poses' rotations: atan2(sin, cos) of the relative rotation, exact near zero (the
    arccos of its trace turns a rounding error of 1e-16 into 1e-6 degrees, and equal poses into a change)."""
    ra, rb = np.asarray(a, np.float64)[:3, :3], np.asarray(b, np.float64)[:3, :3]
    r = ra.T @ rb
    sin = 0.5 * math.hypot(r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1])
    return math.degrees(math.atan2(sin, (np.trace(r) - 1) / 2))


def diff(golden: Folder, test: Folder, only: str | list[int] | None = None, allow_new: bool = False,
         config: Config | None = None, only_what: str = "only") -> list[FrameDiff]:
    """Compare the frames of ``test`` with ``golden`` (see the module docstring), under ``config``'s
    masks and rules (:mod:`shakehead.diff.config`). ``only``: frame indices, or frame tokens ('0-9,20')
    checked against the folders' frames before any range is expanded (``only_what`` names it in errors).

    Raises
    ------
    UsageError
        On different frame sets, sizes, missing or unreadable frames, or a
        GOLDEN without variance where settings differ.
    """
    expected = check_sequences(golden, test, allow_new)
    if isinstance(only, str):
        only = parse_frames(only, (max(expected) + 1) if expected else 0, only_what)
    if only is not None:
        missing = [i for i in only if i not in expected]
        if missing:
            raise UsageError(f"TEST {test.path}: frames {format_ranges(missing)} asked for with --only are missing")
        indices = only
    else:
        indices = expected
    g_tr = {f["index"]: f for f in (golden.transforms or {}).get("frames", [])}
    t_tr = {f["index"]: f for f in (test.transforms or {}).get("frames", [])}
    config = config or Config()
    out: list[FrameDiff] = []
    prev: FrameDiff | None = None
    flicker_limit = stats.critical_z(stats.sidak(stats.ALPHA, 3 * len(indices)))
    for i in indices:
        t0 = time.perf_counter()
        th = config.thresholds(i)
        if i not in test.frames or i not in golden.frames:  # a failure of that frame, not of the diff
            side, mode = ("TEST", "missing") if i not in test.frames else ("GOLDEN", "new")
            why = "new frame: not in GOLDEN" if mode == "new" else f"missing in TEST: no frames/{i:04d}.exr"
            out.append(FrameDiff(i, mode, [f"{why} [rule: {th.rule}]"], rule=th.rule))
            prev = None
            continue
        mu, var, ga, g_ch = _read(golden.frames[i], "GOLDEN")
        x, _, ta, t_ch = _read(test.frames[i], "TEST")
        if mu.shape != x.shape:
            raise UsageError(f"frame {i}: GOLDEN is {mu.shape[1]}x{mu.shape[0]}, TEST is {x.shape[1]}x{x.shape[0]}")
        d = FrameDiff(i, "statistical", rule=th.rule)
        h, w = mu.shape[:2]
        cmask = np.stack([config.mask(i, h, w, c) for c in "RGB"], axis=2)
        ignored = np.all(cmask, axis=2)
        if ignored.all():
            raise UsageError(f"{config.path}: the masks cover every pixel of frame {i}: nothing would be tested; "
                             "narrow them, or leave the frame out with --only or the mask's frames")
        d.masked_fraction = float(np.mean(ignored))
        if config.masks:
            d.images["mask"] = np.any(cmask, axis=2)
        if ga.get("frame_hash") and ga.get("frame_hash") == ta.get("frame_hash"):
            d.mode = "identical"
            differ = np.any((mu != x) & ~cmask, axis=2)
            n = int(np.count_nonzero(differ))
            if n:
                d.failures.append(f"identical settings but {n} pixels differ (must match bit for bit)")
            d.fail_fraction = n / max(int(np.count_nonzero(~ignored)), 1)
            d.images["fail"] = differ
        else:
            if var is None:
                raise UsageError(f"GOLDEN frame {golden.frames[i]}: has no variance and TEST's settings differ; "
                                 f"render GOLDEN with python -m shakehead.render --golden")
            st = stats.frame_stats(x, mu, var, int(ga.get("golden_batches") or 2), int(ga.get("spp") or 1),
                                   int(ta.get("spp") or 1), frames_tested=len(indices), mask=cmask,
                                   allowed_fraction=th.pixel_fail_fraction, mean_z=th.mean_z)
            d.failures += st.failures
            d.fail_fraction, d.max_block_z = st.pixel_fail_fraction, st.max_block_z
            d.global_z = max(st.global_z, key=abs)
            d.images.update(fail=st.pixel_fail_mask, z=st.pixel_z)
            d._stats = st
            if prev is not None and prev._stats is not None and prev.index == i - 1:
                d.temporal_z = stats.temporal_z(prev._stats, st)
                # a jump out of a frame that failed on its own is that frame's failure, not flicker
                if abs(d.temporal_z) > (th.flicker_z or flicker_limit) and prev.passed:
                    d.failures.append(f"flicker: the mean residual jumps from frame {i - 1} (z = {d.temporal_z:+.1f})")
        masker = (lambda c, i=i, h=h, w=w: config.mask(i, h, w, c)) if config.masks else None
        d.failures += channels.compare(g_ch, t_ch, identical=d.mode == "identical", mask=masker)
        if i in g_tr and i in t_tr:
            deg = _rotation_deg(g_tr[i]["matrix"], t_tr[i]["matrix"])
            if deg > 1e-6:
                d.failures.append(f"motion: the object is turned {deg:.3f} degrees from GOLDEN's pose")
        d.flip_mean, d.compare, flip = _severity(mu, x, ignored)
        if th.flip_mean is not None and d.flip_mean > th.flip_mean:
            d.failures.append(f"FLIP mean {d.flip_mean:.4f} (at most {th.flip_mean:g} allowed)")
        d.failures = [f"{f} [rule: {th.rule}]" for f in d.failures]
        d.images.update(golden=mu, test=x, flip=flip)
        d.seconds = time.perf_counter() - t0
        out.append(d)
        prev = d
    return out


def table(results: list[FrameDiff]) -> str:
    rows = [f"{'frame':>6}  {'verdict':<7} {'mode':<11} {'px fail':>8} {'block z':>8} {'mean z':>8} "
            f"{'flicker z':>9} {'FLIP':>7} {'PSNR':>7}  reason"]
    for d in sorted(results, key=lambda d: -d.severity()):
        rows.append(f"{d.index:>6}  {'pass' if d.passed else 'FAIL':<7} {d.mode:<11} "
                    f"{100 * d.fail_fraction:>7.2f}% {d.max_block_z:>8.1f} {d.global_z:>+8.1f} {d.temporal_z:>+9.1f} "
                    f"{d.flip_mean:>7.4f} {d.compare.get('psnr', 0):>7.1f}  {'; '.join(d.failures)}")
    return "\n".join(rows)


def summary(golden: Folder, test: Folder, results: list[FrameDiff], config: Path | None = None) -> dict[str, Any]:
    failed = [d.index for d in results if not d.passed]
    return {"schema": SCHEMA, "golden": str(golden.path), "test": str(test.path), "passed": not failed,
            "config": None if config is None else str(config),
            "frames": len(results), "failed_frames": failed,
            "results": [d.to_json() for d in sorted(results, key=lambda d: -d.severity())]}


@dataclass(frozen=True)
class DiffResult:
    """The verdict of a diff: per-frame results (worst first in :meth:`table`) and the summary."""

    golden: Folder
    test: Folder
    frames: tuple[FrameDiff, ...]
    config: Path | None = None  # the diff.toml whose masks and rules applied

    @property
    def failed_frames(self) -> list[int]:
        return [d.index for d in self.frames if not d.passed]

    @property
    def passed(self) -> bool:
        return not self.failed_frames

    def summary(self) -> dict[str, Any]:
        return summary(self.golden, self.test, list(self.frames), self.config)

    def table(self) -> str:
        return table(list(self.frames))

    def write_report(self, folder: Path) -> Path:
        """Write the self-contained HTML page (index.html) and summary.json into ``folder``."""
        folder = ensure_dir(folder)
        summ = self.summary()
        write_text(folder / "summary.json", json.dumps(summ, indent=1) + "\n")
        write_report(folder / "index.html", summ, list(self.frames))
        write_frame_images(folder, self.frames)
        return folder / "index.html"


def diff_folders(golden: Path, test: Path, only: str | list[int] | None = None, allow_new: bool = False,
                 config: Path | None = None, only_what: str = "only") -> DiffResult:
    """Load both folders and the rules (``config``, else GOLDEN's diff.toml) and diff them (see :func:`diff`)."""
    g, t = load_folder(Path(golden), "GOLDEN"), load_folder(Path(test), "TEST")
    cfg = load_config(config, g.path)
    return DiffResult(g, t, tuple(diff(g, t, only, allow_new=allow_new, config=cfg, only_what=only_what)), cfg.path)
