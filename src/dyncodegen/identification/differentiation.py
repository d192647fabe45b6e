"""Rates and accelerations from sampled positions, as the second seed computes them.

Two schemes, named after the seed's equations (Habumuremyi et al. 2008, section 3):

- ``central``, eqs. (7)-(8): dq(k) = (q(k+1) - q(k-1)) / (2 dt) and
  ddq(k) = (q(k+1) - 2 q(k) + q(k-1)) / dt^2, exact for parabolas and meant for noiseless data;
- ``parabola``, eqs. (9)-(12): a least-squares parabola through five samples, whose slope at the centre
  is eq. (11), dq(k) = (-2 q(k-2) - q(k-1) + q(k+1) + 2 q(k+2)) / (10 dt) (``scipy.signal.savgol_coeffs``
  with window 5, order 2, deriv 1 gives the same weights); the acceleration is eq. (11) applied to those
  rates, eq. (12): weights (4, 4, 1, -4, -10, -4, 1, 4, 4) / (100 dt^2) over nine samples.

Both return a ``data.Motion`` over the samples where every stencil fits (one dropped at each end for
``central``, four for ``parabola``), so its rows feed ``identify`` and the seed's maps alike.
``data.differentiate`` is the identification's own, tunable Savitzky-Golay fit.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .data import Motion, positive

SCHEMES = ("central", "parabola")
# eq. (11): the five-sample parabola's slope, weights on q(k-2) .. q(k+2), times 1/(10 dt)
SLOPE_5 = np.array([-2.0, -1.0, 0.0, 1.0, 2.0]) / 10.0
# eq. (12): eq. (11) applied twice, weights on q(k-4) .. q(k+4), times 1/(100 dt^2)
CURVATURE_9 = np.convolve(SLOPE_5, SLOPE_5)


def _positions(q: Any, least: int, scheme: str) -> np.ndarray:
    """Rows of positions (N, n) or (N,), finite, with at least ``least`` samples; else ValueError."""
    try:
        a = np.asarray(q, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"q: expected an array of numbers, got {type(q).__name__}") from None
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[1] == 0:
        raise ValueError(f"q: expected shape (N, n) or (N,) (rows: samples), got {np.shape(q)}")
    if len(a) < least:
        raise ValueError(f"q: {len(a)} samples; the {scheme} scheme's stencil needs at least {least}")
    bad = np.argwhere(~np.isfinite(a))
    if len(bad):
        raise ValueError(f"q: {len(bad)} values are NaN or inf, the first in row {bad[0][0]}")
    return a


def _stencil(a: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """sum_i weights[i] a[k - h + i] for every k with the whole stencil inside (h = len(weights) // 2)."""
    n, w = len(a), len(weights)
    return sum(wi * a[i:n - w + 1 + i] for i, wi in enumerate(weights))


def central(q: Any, dt: Any) -> Motion:
    """The seed's eqs. (7)-(8): central differences; drops one sample at each end."""
    dt = positive(dt, "dt")
    a = _positions(q, 3, "central")
    dq = _stencil(a, np.array([-0.5, 0.0, 0.5])) / dt
    ddq = _stencil(a, np.array([1.0, -2.0, 1.0])) / dt**2
    return Motion(a[1:-1], dq, ddq, slice(1, len(a) - 1), window=3, polyorder=2)


def parabola(q: Any, dt: Any) -> Motion:
    """The seed's eqs. (11)-(12): five-sample parabola slopes, and their slopes; drops four at each end."""
    dt = positive(dt, "dt")
    a = _positions(q, 9, "parabola")
    dq = _stencil(a, SLOPE_5)[2:-2] / dt
    ddq = _stencil(a, CURVATURE_9) / dt**2
    return Motion(a[4:-4], dq, ddq, slice(4, len(a) - 4), window=9, polyorder=2)


def rates(q: Any, dt: Any, scheme: str = "parabola") -> Motion:
    """``central`` or ``parabola`` by name (ValueError naming the schemes otherwise)."""
    if scheme not in SCHEMES:
        raise ValueError(f"scheme: {scheme!r} is not one of {', '.join(SCHEMES)}")
    return central(q, dt) if scheme == "central" else parabola(q, dt)
