"""Weighted least squares of the base parameters from samples of motion and drive torques.

The stacked regressor's rows are the samples' drive torques and elastic balances (targets [tau; 0] - y0);
its columns, those of the base parameters (``m.base_parameters()``: the structural base, from random
states). Without ``weights``, two steps (Gautier): ordinary least squares, then each row kind (a drive's
torque, an elastic coordinate's balance) weighted by the inverse of its residual RMS, floored at
SIGMA_FLOOR of the row's size so that noise-free data keep finite weights. ``weights`` replaces the
second step: one positive number per row kind, or one per sample and row kind, multiplying the rows
(the inverse of their standard deviations).

Reported: the estimate, its standard errors (sigma^2 (A'A)^-1 of the whitened system A, sigma^2 the
whitened residuals' variance) and relative standard deviations, the condition number of the stacked
base regressor (unweighted), the residual RMS per row kind, and the same on held-out samples (the last
``holdout`` fraction, not used in the fit).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg

from . import data as _data
from .base import BaseParameters
from .consistent import Consistent, consistent_fit

SIGMA_FLOOR = 1e-10  # relative to a row's size: the smallest residual RMS a weight is taken from
HOLDOUT = 0.2
EXCITE_TOL = 1e-8  # |R_kk| / |R_00| of the column-scaled base regressor below this: not excited


@dataclass
class Identification:
    """What ``identify`` found. ``base`` are the values of the base parameters ``names`` (combinations of
    the standard parameters, ``basis.K``); ``standard()`` is a physically consistent set of standard
    parameters with (nearly) those base values, ``mechanism()`` the recipe's standard-parameter build bound
    to it."""

    m: Any = field(repr=False)
    basis: BaseParameters = field(repr=False)
    names: list[str]
    base: np.ndarray
    std: np.ndarray
    cond: float
    rms: np.ndarray  # residual RMS per row kind (drives, then elastic balances), fitted samples
    validation_rms: np.ndarray  # the same on the held-out samples (NaN without any)
    validation_rel: float  # ||tau predicted - tau|| / ||tau|| on the held-out samples
    rows: list[str]  # the row kinds: actuated then elastic coordinate names
    sigma: np.ndarray  # the standard deviation assumed per row kind (the weights' inverse)
    n_fit: int
    n_holdout: int
    window: int | None
    polyorder: int | None
    seconds: float
    _fit: tuple[np.ndarray, np.ndarray] = field(repr=False, default=None)  # R, z of the whitened base fit
    _consistent: Consistent | None = field(repr=False, default=None)

    @property
    def rel_std(self) -> np.ndarray:
        """Standard errors relative to the values (percent), inf where a value is zero."""
        with np.errstate(divide="ignore"):
            return 100.0 * self.std / np.abs(self.base)

    @property
    def standard_names(self) -> list[str]:
        return list(self.basis.standard)

    def consistent(self) -> Consistent:
        """The consistent fit (computed on first use)."""
        if self._consistent is None:
            R, z = self._fit
            _, pi0 = self.m.standard_parameters()
            self._consistent = consistent_fit(self.basis.standard, self.basis.K, R, z, pi0)
        return self._consistent

    def standard(self) -> np.ndarray:
        """Physically consistent standard parameters (``m.standard_parameters()`` order) fitting the data."""
        return self.consistent().values.copy()

    def mechanism(self, log: Any = None) -> Any:
        """The recipe's ``"standard"`` runtime build (a shipped one, else built once) bound to ``standard()``."""
        return standard_variant(self.m, log).with_parameters(standard=self.standard())

    def predict(self, q_ind: Any, dq_ind: Any = None, ddq_ind: Any = None, dt: Any = None,
                f_ext: Any = None) -> np.ndarray:
        """Drive torques the base estimate predicts for a motion (rows: samples, as ``identify`` takes them;
        with ``dt``, for the samples the differentiation keeps)."""
        q = _data._array(q_ind, self.m.ni, "q_ind", self.m.independent)
        motion, _ = _data.samples(self.m, q, np.zeros((len(q), self.m.nu)), dq_ind, ddq_ind, dt,
                                  self.window if dt is not None else None, self.polyorder or _data.POLYORDER)
        fe = None if f_ext is None else _data.rows_of(f_ext, self.m.nf, "f_ext", self.m.loads, motion)
        Y, target = _data.stack(self.m, *_data.tree_states(self.m, motion), np.zeros((len(motion.q), self.m.nu)), fe)
        return Y[:, : self.m.nu, self.basis.columns] @ self.base - target[:, : self.m.nu]

    def table(self) -> str:
        """The estimate as a text table."""
        rates = "" if self.window is None else f", rates by a {self.window}-sample fit of degree {self.polyorder}"
        lines = [f"{self.m.name}: {len(self.names)} base parameters from {self.n_fit} samples "
                 f"({self.n_holdout} held out){rates}; cond {self.cond:.3g}; {self.seconds:.2f} s",
                 f"{'base parameter':<44} {'value':>14} {'std':>11} {'std %':>8}"]
        for n, v, s, r in zip(self.names, self.base, self.std, self.rel_std, strict=True):
            lines.append(f"{n[:44]:<44} {v:>14.7g} {s:>11.3g} {r:>8.3g}")
        lines.append("residual RMS: " + ", ".join(f"{k} {v:.3g}" for k, v in zip(self.rows, self.rms, strict=True)))
        if self.n_holdout:
            lines.append("held out:     " + ", ".join(f"{k} {v:.3g}"
                                                      for k, v in zip(self.rows, self.validation_rms, strict=True))
                         + f"; relative torque error {self.validation_rel:.3g}")
        return "\n".join(lines)


def identify(m: Any, q_ind: Any, tau: Any, dq_ind: Any = None, ddq_ind: Any = None, dt: Any = None,
             weights: Any = None, f_ext: Any = None, holdout: float = HOLDOUT, window: int | None = None,
             polyorder: int = _data.POLYORDER, basis: BaseParameters | None = None) -> Identification:
    """Base parameters of ``m`` from samples (rows) of its independent coordinates and drive torques, with
    their rates (``dq_ind``, ``ddq_ind``) or ``dt`` to differentiate (``identification.data``). ``f_ext``
    and per-sample ``weights`` have a row per sample given (the differentiation's trim applies to them)."""
    t0 = time.perf_counter()
    if isinstance(holdout, (bool, np.bool_)) or not isinstance(holdout, (int, float, np.integer, np.floating)) \
            or not 0.0 <= holdout < 1.0:
        raise ValueError(f"holdout: expected a fraction in [0, 1), got {holdout!r}")
    if basis is not None and not isinstance(basis, BaseParameters):
        raise ValueError(f"basis: expected the BaseParameters of m.base_parameters(), got {type(basis).__name__}")
    motion, tau_s = _data.samples(m, q_ind, tau, dq_ind, ddq_ind, dt, window, polyorder)
    fe = None if f_ext is None else _data.rows_of(f_ext, m.nf, "f_ext", m.loads, motion)
    basis = basis if basis is not None else m.base_parameters()
    n = len(motion.q)
    n_hold = int(np.floor(holdout * n))
    n_fit = n - n_hold
    nr = m.nu + m.ne
    if n_fit * nr < 2 * basis.rank:
        raise ValueError(f"q_ind: {n_fit} samples to fit ({nr} rows each) for {basis.rank} base parameters; "
                         f"give at least {-(-2 * basis.rank // nr)} (many more for a useful estimate)")
    Q, dQ, ddQ = _data.tree_states(m, motion)
    Y, target = _data.stack(m, Q, dQ, ddQ, tau_s, fe)
    Wb = Y[:, :, basis.columns]  # (n, nr, r): W pi = W_b pi_b
    rows = list(m.actuated) + list(m.elastic)
    w = _weights(weights, motion, nr, rows)
    fit = slice(0, n_fit)
    _check_excited(Wb[fit].reshape(-1, basis.rank), basis)
    size = _row_size(Y[fit], target[fit], m.standard_parameters()[1])
    if w is None:
        x, _ = _solve(Wb[fit], target[fit], np.ones((n_fit, nr)))
        resid = np.einsum("nrk,k->nr", Wb[fit], x) - target[fit]
        sigma = np.maximum(np.sqrt(np.mean(resid ** 2, axis=0)), SIGMA_FLOOR * size)
        w = np.broadcast_to(1.0 / sigma, (n, nr))
    else:
        sigma = 1.0 / np.sqrt(np.mean(w ** 2, axis=0))
    x, (Rz, std) = _solve(Wb[fit], target[fit], w[fit], with_std=True)
    resid = np.einsum("nrk,k->nr", Wb, x) - target
    rms = np.sqrt(np.mean(resid[fit] ** 2, axis=0))
    if n_hold:
        held = slice(n_fit, n)
        v_rms = np.sqrt(np.mean(resid[held] ** 2, axis=0))
        v_rel = float(np.linalg.norm(resid[held, : m.nu]) / max(np.linalg.norm(tau_s[held]), 1e-300))
    else:
        v_rms, v_rel = np.full(nr, np.nan), float("nan")
    cond = float(np.linalg.cond(Wb[fit].reshape(-1, basis.rank)))
    return Identification(m, basis, basis.names, x, std, cond, rms, v_rms, v_rel, rows, sigma, n_fit, n_hold,
                          motion.window, motion.polyorder, time.perf_counter() - t0, Rz)


def _weights(weights: Any, motion: _data.Motion, nr: int, rows: list[str]) -> np.ndarray | None:
    """One weight per row kind, or per sample given and row kind (cut as the motion was); scaled to a
    largest of 1 (the estimate and its standard errors do not depend on their scale)."""
    if weights is None:
        return None
    n = len(motion.q)
    if np.ndim(weights) == 1:
        w = np.broadcast_to(_data._array(np.atleast_1d(weights)[None, :], nr, "weights", rows), (n, nr))
    elif np.ndim(weights) == 2:
        w = _data.rows_of(weights, nr, "weights", rows, motion)
    else:
        raise ValueError(f"weights: expected {nr} numbers (one per row kind: {', '.join(rows)}) or shape "
                         f"({motion.n_input}, {nr}), got shape {np.shape(weights)}")
    if np.any(w <= 0):
        raise ValueError("weights: must be positive (the inverse of each row's standard deviation)")
    return w / w.max()


def _row_size(Y: np.ndarray, target: np.ndarray, pi0: np.ndarray) -> np.ndarray:
    """A size per row kind for the weights' floor: the RMS of the targets, or of |Y| |pi_0| for rows whose
    target is zero (the elastic balances)."""
    t = np.sqrt(np.mean(target ** 2, axis=0))
    y = np.sqrt(np.mean((np.abs(Y) @ np.abs(pi0)) ** 2, axis=0))
    return np.where(t > 0, t, np.where(y > 0, y, 1.0))


def _solve(Wb: np.ndarray, target: np.ndarray, w: np.ndarray, with_std: bool = False) -> Any:
    """Least squares of the rows weighted by w; with ``with_std`` also (R, z) of the whitened system
    and the standard errors."""
    A = (Wb * w[:, :, None]).reshape(-1, Wb.shape[2])
    b = (target * w).reshape(-1)
    Qm, R = scipy.linalg.qr(A, mode="economic")
    z = Qm.T @ b
    x = scipy.linalg.solve_triangular(R, z)
    if not with_std:
        return x, None
    dof = max(A.shape[0] - A.shape[1], 1)
    s2 = float(np.sum((A @ x - b) ** 2)) / dof
    Rinv = scipy.linalg.solve_triangular(R, np.eye(R.shape[0]))
    std = np.sqrt(s2 * np.sum(Rinv ** 2, axis=1))
    return x, ((R, z), std)


def _check_excited(A: np.ndarray, basis: BaseParameters) -> None:
    """ValueError naming the base parameters the samples do not excite (column-scaled pivoted QR)."""
    norms = np.linalg.norm(A, axis=0)
    dead = [k for k in range(basis.rank) if norms[k] == 0.0]
    if not dead:
        _, R, P = scipy.linalg.qr(A / norms, mode="economic", pivoting=True)
        d = np.abs(np.diag(R))
        r = int(np.sum(d > EXCITE_TOL * d[0]))
        dead = sorted(int(k) for k in P[r:])
    if dead:
        names = "; ".join(basis.names[k] for k in dead[:6]) + ("; ..." if len(dead) > 6 else "")
        raise ValueError(f"q_ind: the motion does not excite {len(dead)} of the {basis.rank} base parameters "
                         f"({names}): the stacked regressor has rank {basis.rank - len(dead)}; move every "
                         "coordinate, e.g. along `dyncodegen excite`'s trajectory")


def standard_variant(m: Any, log: Any = None) -> Any:
    """``m`` itself when it takes the standard parameters, else the shipped recipe that is ``m``'s with
    ``runtime_parameters = "standard"``, else that recipe made here and built (once; cached)."""
    from ..recipe import load_recipe, recipe_names
    from ..runtime.mechanism import load_recipe_object

    if m.runtime is not None and m.runtime["mode"] == "standard":
        return m
    r = m.recipe
    for name in recipe_names():
        try:
            c = load_recipe(name)
        except Exception:  # a user's broken recipe on the search path is not ours to report here
            continue
        if (c.runtime == "standard" and c.mechanism == r.mechanism and c.elastic == r.elastic
                and c.parameters == r.parameters):
            return load_recipe_object(c, log)
    from ..recipe import NAME_MAX

    derived = dataclasses.replace(r, name=f"{r.name[: NAME_MAX - 9]}_standard", runtime="standard",
                                  description=f"{r.name} taking its standard parameters at run time")
    return load_recipe_object(derived, log)
