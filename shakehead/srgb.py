"""The sRGB transfer curve (IEC 61966-2-1), both ways, in one place.

Linear light goes to sRGB for PNG frames and previews; sRGB-encoded texture
pixels and vertex colours come back to linear for the renderer.
"""

from __future__ import annotations

import numpy as np

_A, _GAMMA, _SLOPE = 0.055, 2.4, 12.92
_LINEAR_KNEE = 0.0031308  # where the linear toe meets the power curve, in linear units
_ENCODED_KNEE = 0.04045  # the same point in sRGB-encoded units


def from_linear(c: np.ndarray) -> np.ndarray:
    """Linear values in [0, 1] -> sRGB-encoded values in [0, 1] (no clipping here)."""
    return np.where(c <= _LINEAR_KNEE, _SLOPE * c, (1 + _A) * np.power(c, 1.0 / _GAMMA) - _A)


def to_linear(c: np.ndarray) -> np.ndarray:
    """sRGB-encoded values in [0, 1] -> linear, float64."""
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= _ENCODED_KNEE, c / _SLOPE, ((c + _A) / (1 + _A)) ** _GAMMA)
