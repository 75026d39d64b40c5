"""One rendered frame, as the renderer hands it to the writer."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, eq=False)
class FrameResult:
    """One rendered frame: (H, W, 3) float32 linear RGB, the seconds it took, its JIT compiles."""

    index: int
    rgb: np.ndarray
    seconds: float
    spp: int  # samples per pixel taken (adaptive sampling: their mean, rounded)
    kernels_compiled: int = 0  # JIT kernels not found in Dr.Jit's cache: compiled for this frame
    variance: np.ndarray | None = None  # golden frames: (H, W, 3) variance of one render at this spp
    alpha: np.ndarray | None = None  # render.alpha: (H, W) coverage; rgb is then premultiplied by it
    passes: dict[str, np.ndarray] = field(default_factory=dict)  # EXR channel name -> (H, W) float32
    shutter: tuple[float, float] | None = None  # motion blur: the (open, close) times in seconds
    background: tuple[float, float, float] = (0.0, 0.0, 0.0)  # what shows through where alpha < 1
    raw: np.ndarray | None = None  # denoised frames: (H, W, 3) the render before denoising
    spp_stats: dict[str, float] | None = None  # adaptive sampling: min, mean and max of the per-pixel spp


def spp_stats(spp_map: np.ndarray) -> dict[str, float]:
    """min, mean and max of an (H, W) samples-per-pixel map (the EXR header's and report.json's record)."""
    return {"min": int(spp_map.min()), "mean": round(float(spp_map.mean()), 3), "max": int(spp_map.max())}
