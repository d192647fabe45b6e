"""Random states inside a mechanism's workspace, and the error measure of the issues."""

from __future__ import annotations

import numpy as np


def rate_scale(name: str) -> float:
    """Standard deviation of random rates: drives 2 rad/s (or m/s), deflections 0.01 m/s,
    platform coordinates 0.3 m/s or rad/s."""
    if name.startswith("qa"):
        return 2.0
    if name.startswith("qe"):
        return 0.01
    return 0.3


def independent_states(m, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """n independent (q_ind, dq_ind) pairs, uniform in m.workspace, rates ~N(0, rate_scale).
    For the five-bar: qa_1 in [1.8, 2.4], qa_2 in [0.7, 1.3], |qe| <= 5e-5, drive rates
    ~N(0, 2 rad/s), deflection rates ~N(0, 0.01 m/s), as the FIVE-BAR issue asks."""
    lo, hi = m.workspace[:, 0], m.workspace[:, 1]
    qi = rng.uniform(lo, hi, (n, m.ni))
    dqi = rng.normal(0.0, 1.0, (n, m.ni)) * np.array([rate_scale(k) for k in m.independent])
    return qi, dqi


def states(m, n: int, seed: int = 0) -> tuple[np.ndarray, ...]:
    """Assembled (Q, dQ, TAU, F_EXT) arrays with random torques and external loads."""
    rng = np.random.default_rng(seed)
    qi, dqi = independent_states(m, n, rng)
    Q = np.empty((n, m.nq))
    dQ = np.empty((n, m.nq))
    for k in range(n):
        Q[k], dQ[k] = m.assemble(qi[k], dqi[k])
    return Q, dQ, rng.normal(0, 2.0, (n, m.nu)), rng.normal(0, 5.0, (n, m.nf))


def rel_err(a: np.ndarray, b: np.ndarray) -> float:
    """max|a - b| / max(1, max|b|), the FIVE-BAR issue's error measure."""
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))
