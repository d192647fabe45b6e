"""Random states in the five-bar's workspace, as the FIVE-BAR issue specifies them."""

from __future__ import annotations

import numpy as np


def independent_states(m, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """n independent (q_ind, dq_ind) pairs: qa_1 in [1.8, 2.4], qa_2 in [0.7, 1.3], |qe| <= 5e-5,
    drive rates ~N(0, 2 rad/s), deflection rates ~N(0, 0.01 m/s)."""
    qi = np.empty((n, m.ni))
    dqi = np.empty((n, m.ni))
    for k, name in enumerate(m.independent):
        if name == "qa_1":
            qi[:, k] = rng.uniform(1.8, 2.4, n)
        elif name == "qa_2":
            qi[:, k] = rng.uniform(0.7, 1.3, n)
        else:
            qi[:, k] = rng.uniform(-5e-5, 5e-5, n)
        dqi[:, k] = rng.normal(0, 2.0 if name.startswith("qa") else 0.01, n)
    return qi, dqi


def states(m, n: int, seed: int = 0) -> tuple[np.ndarray, ...]:
    """Assembled (Q, dQ, TAU, F_EXT) arrays with random torques and external forces."""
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
