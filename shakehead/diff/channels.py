"""The diff of a frame's extra channels: alpha and the passes (depth, normals, mask, flow, albedo, uv).

The exact geometry passes (Z, mask, flow.*, back.*) do not depend on the
seed: they must match exactly (NaN, invalid flow, matches NaN). Alpha and the
AOV passes (N.*, albedo.*, uv.*) are averages over a pixel's samples: bit for
bit when the settings are identical, otherwise within the noise, taken here
as a mean absolute difference of at most ``AOV_TOLERANCE``.
"""

from __future__ import annotations

import numpy as np

from ..output.frames import RAW_CHANNELS, VARIANCE_CHANNELS

EXACT_PREFIXES = ("Z", "mask", "flow.", "back.")
AOV_TOLERANCE = 0.01
COLOUR_CHANNELS = ("R", "G", "B", *VARIANCE_CHANNELS, *RAW_CHANNELS)  # the colour tests cover these


def extra(channels: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The channels other than the colour (and a golden frame's variance, a denoised frame's raw render)."""
    return {k: v for k, v in channels.items() if k not in COLOUR_CHANNELS}


def _exact(name: str) -> bool:
    return any(name == p or (p.endswith(".") and name.startswith(p)) for p in EXACT_PREFIXES)


def compare(golden: dict[str, np.ndarray], test: dict[str, np.ndarray], identical: bool,
            mask=None) -> list[str]:
    """Failure messages for the extra channels of one frame (empty: they pass).

    ``mask(name)``: the (H, W) bool pixels of channel ``name`` that count for nothing.
    """
    g, t = extra(golden), extra(test)
    if set(g) != set(t):
        return [f"channels differ: only in GOLDEN {sorted(set(g) - set(t)) or 'none'}, "
                f"only in TEST {sorted(set(t) - set(g)) or 'none'}"]
    out = []
    for name in sorted(g):
        a, b = g[name], t[name]
        if mask is not None and a.shape == b.shape and a.ndim == 2:
            keep = ~mask(name)
            a, b = a[keep], b[keep]
        if identical or _exact(name):
            if not np.array_equal(a, b, equal_nan=True):
                n = int(np.count_nonzero(~((a == b) | (np.isnan(a) & np.isnan(b)))))
                out.append(f"channel {name}: {n} pixels differ (must match exactly)")
        else:
            diff = float(np.nanmean(np.abs(a.astype(np.float64) - b))) if a.size else 0.0
            if diff > AOV_TOLERANCE:
                out.append(f"channel {name}: mean difference {diff:.4f} (noise allows {AOV_TOLERANCE})")
    return out
