"""Measured motion in, the stacked regressor out: rates by differentiation, tree states by assembly.

Samples are rows: independent coordinates in ``m.independent`` order, drive torques in ``m.actuated``
order. With positions only, rates and accelerations come from one Savitzky-Golay fit per sample
(``scipy.signal.savgol_filter``): a least-squares polynomial of degree ``polyorder`` over a window of
samples, of which the value, the slope (``deriv=1``) and the second derivative (``deriv=2``) at the
window's centre are the smoothed position, the rate and the acceleration. Over 5 samples with degree 2
this is the second seed's parabola (its eq. 11); the acceleration is the same fit's second derivative
(``deriv=2``), not eq. 11 applied twice (its eq. 12), which would widen the stencil to 9 samples for the
same fit. The default, degree 4 over DEFAULT_SPAN seconds, was measured against noise and bias
(docs/identification.md); the half window at each end, where the fit is one-sided, is dropped.

Tree states: ``assemble`` gives (q, dq) from (q_ind, dq_ind). A closure-consistent acceleration is affine
in the independent ones with the same matrix as the rates, ddq = W ddq_ind + w(q, dq): W's columns are
the tree rates of unit independent rates, and w is the acceleration of any consistent motion with zero
independent acceleration, taken from ``forward`` at zero torque, corrected by W.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

POLYORDER = 4  # the default fit's degree; 2 is the seed's parabola (docs/identification.md)
DEFAULT_SPAN = 0.2  # s: the default window of the Savitzky-Golay fit (docs/identification.md)


@dataclass(frozen=True)
class Motion:
    """Independent coordinates, rates and accelerations (rows: samples) and the samples they keep."""

    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    keep: slice  # the rows of the input these are (differentiation drops the ends)
    window: int | None  # samples in the Savitzky-Golay window, None when the rates were given
    polyorder: int | None = None

    @property
    def n_input(self) -> int:
        """How many samples were given (the ends dropped are as many on both sides)."""
        return self.keep.start + self.keep.stop


def _integer(x: Any, name: str, low: int) -> int:
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)) or x < low:
        raise ValueError(f"{name}: expected an integer >= {low}, got {x!r}")
    return int(x)


def positive(x: Any, name: str, unit: str = "s") -> float:
    """A positive finite real number (not a bool), or ValueError naming it."""
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, float, np.integer, np.floating)) \
            or not np.isfinite(x) or x <= 0:
        raise ValueError(f"{name}: expected a positive number{f' of {unit}' if unit else ''}, got {x!r}")
    return float(x)


def window_for(dt: float, n: int, window: int | None = None, polyorder: int = POLYORDER) -> int:
    """The Savitzky-Golay window: ``window`` (odd, > polyorder + 1) or the odd count nearest DEFAULT_SPAN / dt."""
    least = polyorder + 3 if polyorder % 2 == 0 else polyorder + 2
    if window is None:
        span = DEFAULT_SPAN / dt
        if span > n:
            raise ValueError(f"q_ind: {n} samples every {dt:g} s span less than the default window of "
                             f"{DEFAULT_SPAN:g} s; give more samples or a window (odd, in samples)")
        window = max(least, 2 * int(round(span / 2)) + 1)
    else:
        window = _integer(window, "window", least)
        if window % 2 == 0:
            raise ValueError(f"window: expected an odd number of samples, got {window}")
    if n < window + 2:
        raise ValueError(f"q_ind: {n} samples; differentiating with a window of {window} needs at least {window + 2}")
    return window


def differentiate(q: np.ndarray, dt: float, window: int | None = None, polyorder: int = POLYORDER) -> Motion:
    """Smoothed positions, rates and accelerations of positions sampled every ``dt`` seconds."""
    from scipy.signal import savgol_filter

    dt = positive(dt, "dt")
    polyorder = _integer(polyorder, "polyorder", 2)
    w = window_for(dt, len(q), window, polyorder)
    fits = [savgol_filter(q, w, polyorder, deriv=d, delta=dt, axis=0, mode="interp") for d in (0, 1, 2)]
    h = w // 2
    keep = slice(h, len(q) - h)
    return Motion(*(f[keep] for f in fits), keep=keep, window=w, polyorder=polyorder)


def samples(m: Any, q_ind: Any, tau: Any, dq_ind: Any = None, ddq_ind: Any = None, dt: Any = None,
            window: int | None = None, polyorder: int = POLYORDER) -> tuple[Motion, np.ndarray]:
    """The independent motion and the torques, checked: rows are samples; either both rates or ``dt``."""
    q = _array(q_ind, m.ni, "q_ind", m.independent)
    t = _array(tau, m.nu, "tau", m.actuated)
    if len(t) != len(q):
        raise ValueError(f"tau: {len(t)} samples, q_ind has {len(q)}")
    if dq_ind is None and ddq_ind is None:
        if dt is None:
            raise ValueError("dq_ind, ddq_ind: not given; pass them, or dt (s) to differentiate q_ind")
        motion = differentiate(q, dt, window, polyorder)
        return motion, t[motion.keep]
    if dq_ind is None or ddq_ind is None:
        raise ValueError(f"{'dq_ind' if dq_ind is None else 'ddq_ind'}: missing; give both rates and "
                         "accelerations, or neither and dt")
    if dt is not None:
        raise ValueError("dt: give either the rates (dq_ind, ddq_ind) or dt to differentiate, not both")
    if window is not None:
        raise ValueError("window: differentiation only (with dt); the rates are given")
    dq = _array(dq_ind, m.ni, "dq_ind", m.independent)
    ddq = _array(ddq_ind, m.ni, "ddq_ind", m.independent)
    for name, a in (("dq_ind", dq), ("ddq_ind", ddq)):
        if len(a) != len(q):
            raise ValueError(f"{name}: {len(a)} samples, q_ind has {len(q)}")
    return Motion(q, dq, ddq, slice(0, len(q)), None), t


def rows_of(x: Any, width: int, name: str, columns: list[str], motion: Motion) -> np.ndarray:
    """A per-sample array given for the input's n samples (f_ext, weights), checked and cut as the motion was."""
    a = _array(x, width, name, columns)
    if len(a) != motion.n_input:
        raise ValueError(f"{name}: {len(a)} samples, q_ind has {motion.n_input}")
    return a[motion.keep]


def _array(x: Any, n: int, name: str, columns: list[str]) -> np.ndarray:
    """Rows of n real numbers, finite, or ValueError naming the argument, the row and the column."""
    try:
        raw = np.asarray(x)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name}: expected an array of numbers, got {type(x).__name__}") from None
    if raw.dtype.kind not in "iuf":
        what = {"c": "complex numbers", "b": "booleans", "O": "objects", "U": "text", "S": "bytes"}.get(
            raw.dtype.kind, f"values of type {raw.dtype}")
        raise ValueError(f"{name}: expected real numbers, got {what}")
    a = raw.astype(np.float64)
    if a.ndim == 1 and n == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[1] != n:
        raise ValueError(f"{name}: expected shape (N, {n}) (columns {', '.join(columns)}), got {a.shape}")
    bad = np.argwhere(~np.isfinite(a))
    if len(bad):
        r, c = bad[0]
        raise ValueError(f"{name}: {len(bad)} values are NaN or inf, the first in row {r}, column {columns[c]}")
    return a


def tree_states(m: Any, motion: Motion) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tree coordinates, rates and accelerations consistent with the closure (see the module docstring)."""
    from ..errors import StatusError

    try:
        Q, dQ = m.assemble_batch(motion.q, motion.dq)
        n = len(Q)
        W = np.empty((n, m.nq, m.ni))
        for k in range(m.ni):
            unit = np.zeros((n, m.ni))
            unit[:, k] = 1.0
            W[:, :, k] = m.assemble_batch(motion.q, unit)[1]
        ddQ0 = m.forward_batch(m.direct_methods[0], Q, dQ, np.zeros((n, m.nu)))
    except StatusError as exc:
        k = "" if exc.index is None else f" {exc.index + motion.keep.start}"
        raise ValueError(f"q_ind: sample{k} is not a state {m.name} can take ({exc.message})") from None
    ind = [m.coordinates.index(c) for c in m.independent]
    ddQ = ddQ0 + np.einsum("nij,nj->ni", W, motion.ddq - ddQ0[:, ind])
    return Q, dQ, ddQ


def stack(m: Any, Q: np.ndarray, dQ: np.ndarray, ddQ: np.ndarray, tau: np.ndarray,
          f_ext: Any = None) -> tuple[np.ndarray, np.ndarray]:
    """The regressor rows (N, NU + NE, NPI) and their targets (N, NU + NE): Y pi = [tau; 0] - y0."""
    Y, y0 = m.regressor_batch(Q, dQ, ddQ, f_ext)
    target = -y0
    target[:, : m.nu] += tau
    return Y, target


def prismatic(m: Any) -> np.ndarray:
    """Which independent coordinates are translations (m), the others angles (rad): from the joints."""
    mech = m.parts()
    kinds = {j.name: j.kind for ch in mech.chains for j in ch.joints}
    if mech.platform.kind != "point":
        kinds.update({j.name: j.kind for j in mech.platform.as_chain().joints})
    return np.array([kinds[c] == "prismatic" for c in m.independent])

