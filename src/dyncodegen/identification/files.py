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
        z = np.load(p, allow_pickle=False)
        if not isinstance(z, np.lib.npyio.NpzFile):
            raise ValueError(f"--data: {p}: one array (.npy), not an .npz of named arrays")
        with z:
            data = {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise ValueError(f"--data: {p}: no such file") from None
    except IsADirectoryError:
        raise ValueError(f"--data: {p}: is a folder, not an .npz file") from None
    except ValueError as exc:
        if str(exc).startswith("--data"):
            raise
        raise ValueError(f"--data: {p}: not a readable .npz file ({exc})") from None
    except (OSError, zipfile.BadZipFile, EOFError) as exc:
        raise ValueError(f"--data: {p}: not a readable .npz file ({type(exc).__name__})") from None
    for key in ("q_ind", "tau"):
        if key not in data:
            raise ValueError(f"--data: {p}: no '{key}' array (have: {', '.join(sorted(data)) or 'none'})")
    out: dict[str, Any] = {"q_ind": data["q_ind"], "tau": data["tau"], "columns": data.get("independent")}
    if "f_ext" in data:
        out["f_ext"] = data["f_ext"]
    given = [k for k in ("dq_ind", "ddq_ind") if k in data]
    if len(given) == 1 and not positions_only:
        raise ValueError(f"--data: {p}: '{given[0]}' without '{({'dq_ind', 'ddq_ind'} - set(given)).pop()}'; "
                         "give both, or --positions-only to differentiate q_ind")
    if len(given) == 2 and not positions_only:
        out["dq_ind"], out["ddq_ind"] = data["dq_ind"], data["ddq_ind"]
        return out
    out["dt"] = _dt(p, data, len(np.atleast_1d(data["q_ind"])))
    return out


def _number(p: Path, data: dict[str, np.ndarray], key: str) -> np.ndarray:
    a = data[key]
    if a.dtype.kind not in "iuf":
        raise ValueError(f"--data: {p}: '{key}' must hold real numbers (seconds), not {a.dtype}")
    return a.astype(float)


def _dt(p: Path, data: dict[str, np.ndarray], n: int) -> float:
    dt = None
    if "dt" in data:
        d = _number(p, data, "dt")
        if d.shape != () or not np.isfinite(d) or d <= 0:
            raise ValueError(f"--data: {p}: 'dt' must be one positive number of seconds")
        dt = float(d)
    if "t" in data:
        t = _number(p, data, "t").ravel()
        if len(t) != n:
            raise ValueError(f"--data: {p}: 't' has {len(t)} times, q_ind {n} samples")
        steps = np.diff(t)
        if len(t) < 2 or not np.all(np.isfinite(steps)) or steps.min() <= 0 or np.ptp(steps) > 1e-6 * steps.mean():
            raise ValueError(f"--data: {p}: 't' is not increasing with a uniform step; differentiating needs one")
        if dt is not None and abs(steps.mean() - dt) > 1e-6 * dt:
            raise ValueError(f"--data: {p}: 'dt' ({dt:g} s) disagrees with the step of 't' ({steps.mean():g} s)")
        dt = float(steps.mean())
    if dt is None:
        raise ValueError(f"--data: {p}: no rates (dq_ind, ddq_ind) and no 'dt' or 't' to differentiate q_ind by")
    return dt


def check_columns(path: Path | str, columns: Any, m: Any) -> None:
    """A file that names its columns (``independent``, as ``excite`` writes) must name the recipe's."""
    if columns is not None and [str(c) for c in np.atleast_1d(columns)] != list(m.independent):
        raise ValueError(f"--data: {path}: its columns are {', '.join(map(str, np.atleast_1d(columns)))}; "
                         f"{m.name}'s independent coordinates are {', '.join(m.independent)}")


def write(path: Path, m: Any, exc: Any, samples: dict[str, np.ndarray], dt: float) -> None:
    """An excitation and its samples, written atomically to exactly ``path``."""
    from ..outputs import write_with

    traj = exc.trajectory
    write_with(path, lambda fh: np.savez(fh, **samples, dt=dt, recipe=m.name, independent=np.array(m.independent),
                                         actuated=np.array(m.actuated), period=traj.period, c=traj.c, a=traj.a,
                                         b=traj.b, cond=exc.cond, cond_pose=exc.cond_pose, cond_max=exc.cond_max),
               "--out")
