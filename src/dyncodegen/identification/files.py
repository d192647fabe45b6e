"""Samples on disk: the ``.npz`` files ``dyncodegen excite`` writes and ``dyncodegen identify`` reads.

Keys (rows are samples): ``q_ind`` (N, NI) and ``tau`` (N, NU), required; ``dq_ind`` and ``ddq_ind``
(N, NI) for given rates; ``dt`` (s) or ``t`` (N, uniform) to differentiate positions instead;
``f_ext`` (N, NF) for a known load. ``excite`` adds ``recipe``, ``independent``, ``actuated``, the
Fourier series (``period``, ``c``, ``a``, ``b``) and its figures (``cond``, ``cond_pose``, ``cond_max``).
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any

import numpy as np

ARRAYS = ("q_ind", "tau", "dq_ind", "ddq_ind", "t", "f_ext")


def read(path: Path | str, positions_only: bool = False) -> dict[str, Any]:
    """The samples of an .npz file as ``identify``'s keyword arguments; with ``positions_only`` the rates
    in the file are ignored and the positions differentiated (dt from ``dt`` or ``t``)."""
    p = Path(path)
    try:
        with np.load(p, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise ValueError(f"--data: {p}: no such file") from None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise ValueError(f"--data: {p}: not a readable .npz file ({type(exc).__name__})") from None
    for key in ("q_ind", "tau"):
        if key not in data:
            raise ValueError(f"--data: {p}: no '{key}' array (have: {', '.join(sorted(data)) or 'none'})")
    out: dict[str, Any] = {"q_ind": data["q_ind"], "tau": data["tau"]}
    if "f_ext" in data:
        out["f_ext"] = data["f_ext"]
    rates = "dq_ind" in data and "ddq_ind" in data
    if rates and not positions_only:
        out["dq_ind"], out["ddq_ind"] = data["dq_ind"], data["ddq_ind"]
        return out
    out["dt"] = _dt(p, data)
    return out


def _dt(p: Path, data: dict[str, np.ndarray]) -> float:
    if "dt" in data:
        dt = np.asarray(data["dt"], dtype=float)
        if dt.shape != () or not np.isfinite(dt) or dt <= 0:
            raise ValueError(f"--data: {p}: 'dt' must be one positive number of seconds")
        return float(dt)
    if "t" not in data:
        raise ValueError(f"--data: {p}: no rates (dq_ind, ddq_ind) and no 'dt' or 't' to differentiate q_ind by")
    t = np.asarray(data["t"], dtype=float).ravel()
    steps = np.diff(t)
    if len(t) < 2 or not np.all(np.isfinite(steps)) or steps.min() <= 0 or np.ptp(steps) > 1e-6 * steps.mean():
        raise ValueError(f"--data: {p}: 't' is not increasing with a uniform step; differentiating needs one")
    return float(steps.mean())


def write(path: Path, m: Any, exc: Any, samples: dict[str, np.ndarray], dt: float) -> None:
    """An excitation and its samples, written atomically to exactly ``path``."""
    from ..outputs import write_with

    traj = exc.trajectory
    write_with(path, lambda fh: np.savez(fh, **samples, dt=dt, recipe=m.name, independent=np.array(m.independent),
                                         actuated=np.array(m.actuated), period=traj.period, c=traj.c, a=traj.a,
                                         b=traj.b, cond=exc.cond, cond_pose=exc.cond_pose, cond_max=exc.cond_max),
               "--out")
