"""Interpolating cubic splines, vectorized over channels: the seed's algorithm.

On each interval [x_i, x_{i+1}] of width h_i the spline is

    S_i(x) = a_i + b_i t + c_i t^2 + d_i t^3,   t = x - x_i,

with a_i = y_i, c_i = m_i / 2, d_i = (m_{i+1} - m_i) / (6 h_i) and
b_i = (y_{i+1} - y_i) / h_i - h_i (2 m_i + m_{i+1}) / 6, where the second
derivatives m_i = S''(x_i) solve the tridiagonal system (interior rows)

    h_{i-1} m_{i-1} + 2 (h_{i-1} + h_i) m_i + h_i m_{i+1}
        = 6 [(y_{i+1} - y_i) / h_i - (y_i - y_{i-1}) / h_{i-1}].

Boundaries: ``natural`` (m_0 = m_n = 0), ``clamped`` (given end slopes) and
``periodic`` (y_n = y_0, the system closes on itself: C2 at the seam). The
tridiagonal system is solved by the Thomas algorithm, the cyclic one by
Sherman-Morrison on top of it. scipy.interpolate.CubicSpline is the oracle in
the tests, not a dependency.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _thomas(lower: np.ndarray, diag: np.ndarray, upper: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve a tridiagonal system; ``rhs`` is (n, C), the bands are (n,).

    ``lower[0]`` and ``upper[-1]`` are ignored. The systems built here are
    strictly diagonally dominant, so no pivoting is needed.
    """
    n = diag.shape[0]
    c = np.empty(n)
    d = np.empty_like(rhs, dtype=np.float64)
    c[0] = upper[0] / diag[0] if n > 1 else 0.0
    d[0] = rhs[0] / diag[0]
    for i in range(1, n):
        denom = diag[i] - lower[i] * c[i - 1]
        c[i] = upper[i] / denom if i < n - 1 else 0.0
        d[i] = (rhs[i] - lower[i] * d[i - 1]) / denom
    for i in range(n - 2, -1, -1):
        d[i] -= c[i] * d[i + 1]
    return d


def _cyclic(lower: np.ndarray, diag: np.ndarray, upper: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve a cyclic tridiagonal system (``lower[0]`` and ``upper[-1]`` wrap around)."""
    n = diag.shape[0]
    if n == 2:  # both wrap-around terms fall on the off-diagonal entries
        a = np.array([[diag[0], upper[0] + lower[0]], [lower[1] + upper[1], diag[1]]])
        return np.linalg.solve(a, rhs)
    gamma = -diag[0]
    diag2 = diag.copy()
    diag2[0] -= gamma
    diag2[-1] -= lower[0] * upper[-1] / gamma
    y = _thomas(lower, diag2, upper, rhs)
    u = np.zeros(n)
    u[0], u[-1] = gamma, upper[-1]
    q = _thomas(lower, diag2, upper, u[:, None])[:, 0]
    v0, vn = 1.0, lower[0] / gamma
    factor = (v0 * y[0] + vn * y[-1]) / (1.0 + v0 * q[0] + vn * q[-1])
    return y - q[:, None] * factor[None, :]


@dataclass(frozen=True, eq=False)
class CubicSpline:
    """A fitted piecewise cubic; call it to evaluate.

    Attributes
    ----------
    x : (n+1,) float64
        Strictly increasing knots.
    y : (n+1, C) float64
        Values at the knots.
    m : (n+1, C) float64
        Second derivatives at the knots.
    """

    x: np.ndarray
    y: np.ndarray
    m: np.ndarray

    def coefficients(self) -> np.ndarray:
        """(n, 4, C): per interval a, b, c, d of a + b t + c t^2 + d t^3, t = x - x_i."""
        h = np.diff(self.x)[:, None]
        y, m0, m1 = self.y, self.m[:-1], self.m[1:]
        return np.stack([y[:-1], (y[1:] - y[:-1]) / h - h * (2.0 * m0 + m1) / 6.0, m0 / 2.0,
                         (m1 - m0) / (6.0 * h)], axis=1)

    def __call__(self, t: np.ndarray, nu: int = 0) -> np.ndarray:
        """Evaluate the ``nu``-th derivative (0..3) at ``t``: (T,) -> (T, C).

        Points outside [x_0, x_n] are extrapolated with the end polynomials.
        """
        t = np.asarray(t, dtype=np.float64)
        i = segment_index(self.x, t)
        return evaluate(self.coefficients()[i], t - self.x[i], nu)


def segment_index(knots: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(T,) index i of the segment [knots[i], knots[i+1]) holding each time; the end segments
    extend to the outside (extrapolation)."""
    return np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(knots) - 2)


def evaluate(coeff: np.ndarray, u: np.ndarray, nu: int = 0) -> np.ndarray:
    """The ``nu``-th derivative (0..3) of a + b u + c u^2 + d u^3.

    Parameters
    ----------
    coeff : (T, 4, C) float
        Per point, its segment's a, b, c, d (rows of :meth:`CubicSpline.coefficients`).
    u : (T,) float
        Offsets from the segments' starts.

    Returns
    -------
    (T, C) float64

    Raises
    ------
    ValueError
        If ``nu`` is not 0, 1, 2 or 3.
    """
    a, b, c, d = np.moveaxis(np.asarray(coeff, dtype=np.float64), 1, 0)
    u = np.asarray(u, dtype=np.float64)[:, None]
    if nu == 0:
        return a + u * (b + u * (c + u * d))
    if nu == 1:
        return b + u * (2.0 * c + 3.0 * d * u)
    if nu == 2:
        return 2.0 * c + 6.0 * d * u
    if nu == 3:
        return np.broadcast_to(6.0 * d, a.shape).copy()
    raise ValueError(f"derivative order must be 0..3, got {nu}")


def fit(x: np.ndarray, y: np.ndarray, boundary: str = "natural",
        end_slopes: np.ndarray | None = None) -> CubicSpline:
    """Fit an interpolating cubic spline through (x, y).

    Parameters
    ----------
    x : (n+1,) float
        Strictly increasing knots, n >= 1.
    y : (n+1, C) or (n+1,) float
        Values; for ``periodic``, ``y[-1]`` must equal ``y[0]``.
    boundary : {"natural", "periodic", "clamped"} or (start, end)
        A tuple sets the two ends apart, each "natural" or "clamped".
    end_slopes : (2, C) float, optional
        First derivatives at x_0 and x_n for ``clamped`` (zero if omitted).

    Raises
    ------
    ValueError
        On bad shapes, non-increasing knots, an unknown boundary, or a
        periodic fit whose ends differ.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if y.ndim == 1:
        y = y[:, None]
    if x.ndim != 1 or y.ndim != 2 or len(x) != len(y) or len(x) < 2:
        raise ValueError(f"need x (n+1,) and y (n+1, C) with n >= 1, got {x.shape} and {y.shape}")
    h = np.diff(x)
    if not np.all(h > 0) or not np.all(np.isfinite(x)):
        raise ValueError("knots must be finite and strictly increasing")
    n = len(h)
    slope = np.diff(y, axis=0) / h[:, None]  # (n, C)

    if boundary == "periodic":
        if not np.allclose(y[0], y[-1], rtol=0.0, atol=1e-12):
            raise ValueError("a periodic spline needs y[-1] == y[0]")
        if n == 1:  # a constant: both ends equal, zero curvature everywhere
            return CubicSpline(x, y, np.zeros_like(y))
        # unknowns m_0 .. m_{n-1}; row i couples m_{i-1}, m_i, m_{i+1} cyclically
        h_prev = np.roll(h, 1)  # h_{i-1}, with h_{-1} = h_{n-1}
        s_prev = np.roll(slope, 1, axis=0)
        m = _cyclic(h_prev, 2.0 * (h_prev + h), h.copy(), 6.0 * (slope - s_prev))
        m = np.vstack([m, m[:1]])
    elif boundary in ("natural", "clamped") or (isinstance(boundary, tuple) and len(boundary) == 2
                                                  and set(boundary) <= {"natural", "clamped"}):
        start, end = (boundary, boundary) if isinstance(boundary, str) else boundary
        lower = np.concatenate([[0.0], h])  # coefficient of m_{i-1} in row i
        upper = np.concatenate([h, [0.0]])  # coefficient of m_{i+1} in row i
        diag = np.empty(n + 1)
        diag[1:-1] = 2.0 * (h[:-1] + h[1:])
        rhs = np.zeros_like(y)
        rhs[1:-1] = 6.0 * (slope[1:] - slope[:-1])
        s = np.zeros((2, y.shape[1])) if end_slopes is None else np.asarray(end_slopes, np.float64)
        if s.shape != (2, y.shape[1]):
            raise ValueError(f"end_slopes must be (2, {y.shape[1]}), got {s.shape}")
        if start == "natural":  # row 0 reads m_0 = 0
            diag[0], upper[0] = 1.0, 0.0
        else:
            diag[0], rhs[0] = 2.0 * h[0], 6.0 * (slope[0] - s[0])
        if end == "natural":  # row n reads m_n = 0
            diag[-1], lower[-1] = 1.0, 0.0
        else:
            diag[-1], rhs[-1] = 2.0 * h[-1], 6.0 * (s[1] - slope[-1])
        m = _thomas(lower, diag, upper, rhs)
    else:
        raise ValueError(f"unknown boundary {boundary!r}; use natural, periodic or clamped")
    return CubicSpline(x, y, m)
