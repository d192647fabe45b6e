"""Base parameters: the combinations of the standard parameters a regressor can identify (Gautier's
numerical method: QR with column pivoting of the regressor stacked over many states).

With W the stacked regressor (rows: samples of the drive torques and elastic rows; columns: pi, each
scaled to unit norm so that the threshold does not depend on the parameters' units) and W P = Q R its
QR decomposition with column pivoting (LAPACK dgeqp3 via scipy: at each step the remaining
column of largest norm, the first in pi's order among equal ones), the rank r is the number of |R_kk| above
RANK_TOL |R_00|. The first r pivoted columns are the base set; the others are, to rounding, combinations
of them, W_2 = W_1 beta with beta = R_11^-1 R_12, so W pi = W_1 (pi_1 + beta pi_2): the base parameters are
pi_b = K pi with K = [1, beta] in pi's column order. Base parameters are listed in pi's order of their
leading standard parameter; coefficients below COEF_TOL (between the scaled columns) are dropped.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg

RANK_TOL = 1e-8  # |R_kk| / |R_00| below this: the column adds nothing identifiable
COEF_TOL = 1e-9  # |coefficient| below this in a regrouping: rounding, dropped
SEED = 0
N_STATES = 200


@dataclass(frozen=True)
class BaseParameters:
    """The identifiable combinations pi_b = K pi of the standard parameters ``standard``."""

    standard: list[str]
    columns: list[int]  # the base set: each base parameter's leading standard parameter (index in pi)
    K: np.ndarray  # (rank, npi)
    rank: int
    singular_values: np.ndarray  # |R_kk| of the pivoted QR, relative to |R_00|

    @property
    def names(self) -> list[str]:
        """A readable name per base parameter: its combination, e.g. ``qa_1.Izz + 0.09 qp_1.m``."""
        return [self.describe(k) for k in range(self.rank)]

    def combination(self, k: int) -> dict[str, float]:
        """Base parameter k as {standard parameter: coefficient}, its leading one first."""
        lead = self.columns[k]
        out = {self.standard[lead]: float(self.K[k, lead])}
        for j in np.flatnonzero(self.K[k]):
            if j != lead:
                out[self.standard[j]] = float(self.K[k, j])
        return out

    def describe(self, k: int, terms: int = 4) -> str:
        """Base parameter k written out (at most ``terms`` terms, then '+ ...')."""
        parts = []
        for n, (name, c) in enumerate(self.combination(k).items()):
            if n == terms:
                parts.append("...")
                break
            coef = "" if abs(c - 1.0) < 1e-12 else ("-" if abs(c + 1.0) < 1e-12 else f"{c:.6g} ")
            parts.append(f"{coef}{name}")
        return " + ".join(parts).replace("+ -", "- ")

    def values(self, pi: Any) -> np.ndarray:
        """pi_b = K pi."""
        return self.K @ np.asarray(pi, dtype=float)


def base_from_stack(W: np.ndarray, standard: list[str], tol: float = RANK_TOL) -> BaseParameters:
    """The base parameters of a stacked regressor W (rows: samples, columns: the parameters ``standard``)."""
    W = np.asarray(W, dtype=float)
    if W.ndim != 2 or W.shape[1] != len(standard):
        raise ValueError(f"W: expected {len(standard)} columns, got shape {W.shape}")
    if not np.all(np.isfinite(W)):
        raise ValueError("W: contains NaN or inf")
    if W.shape[0] < W.shape[1]:
        raise ValueError(f"W: {W.shape[0]} rows for {W.shape[1]} parameters; stack more samples")
    # Columns scaled to unit norm first: parameters differ in unit by orders of magnitude (a stiffness
    # multiplies deflections of 1e-5 m), and an unscaled threshold would call such a column dependent.
    norms = np.linalg.norm(W, axis=0)
    scale = np.where(norms > 0.0, norms, 1.0)
    _, R, P = scipy.linalg.qr(W / scale, mode="economic", pivoting=True)
    d = np.abs(np.diag(R))
    if d[0] == 0.0:
        raise ValueError("W: the regressor is zero: nothing is identifiable")
    rel = d / d[0]
    r = int(np.sum(rel > tol))
    beta = scipy.linalg.solve_triangular(R[:r, :r], R[:r, r:]) if r < len(standard) else np.zeros((r, 0))
    beta[np.abs(beta) < COEF_TOL] = 0.0  # rounding, judged on the scaled columns
    beta = beta * scale[P[r:]][None, :] / scale[P[:r]][:, None]  # back to the parameters' own units
    K = np.zeros((r, len(standard)))
    K[np.arange(r), P[:r]] = 1.0
    K[:, P[r:]] = beta
    order = np.argsort(P[:r], kind="stable")  # pi's order of the leading parameters
    return BaseParameters(list(standard), [int(P[k]) for k in order], K[order], r, rel)


def base_parameters(m: Any, n_states: int = N_STATES, seed: int = SEED, tol: float = RANK_TOL) -> BaseParameters:
    """The base parameters of a Mechanism's closed-loop regressor, stacked over ``n_states`` random states
    (uniform in the workspace box, normal rates, accelerations from ``forward`` with random drive torques
    and loads), deterministic for a seed."""
    rng = np.random.default_rng(seed)
    lo, hi = m.workspace[:, 0], m.workspace[:, 1]
    names, _ = m.standard_parameters()
    rows = []
    for _ in range(n_states):
        q, dq = m.assemble(rng.uniform(lo, hi), rng.normal(0.0, 1.0, m.ni) * np.maximum(hi - lo, 1e-3))
        tau, fe = rng.normal(0.0, 1.0, m.nu), rng.normal(0.0, 1.0, m.nf)
        ddq = m.forward(m.direct_methods[0], q, dq, tau, fe)
        rows.append(m.regressor(q, dq, ddq, fe)[0])
    return base_from_stack(np.vstack(rows), names, tol)
