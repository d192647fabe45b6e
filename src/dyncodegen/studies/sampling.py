"""Random states for a compiled ``Mechanism`` and the error measure of the issues: what the tests and
the benchmarks draw their states from (one definition, so both draw the same kind of state).

The independent coordinates are uniform in the recipe's workspace box, the rates normal with a
standard deviation per kind of coordinate (``rate_scale``); ``states`` assembles them through
``Mechanism.assemble`` and adds random drive torques and external loads. The draws are in a fixed
order (all coordinates, all rates, then torques and loads), so a seed gives the same states.
"""

from __future__ import annotations

from typing import Any

import numpy as np

DRIVE_RATE = 2.0  # rad/s or m/s, standard deviation of the drive rates (qa_*)
DEFLECTION_RATE = 0.01  # m/s, of the elastic deflection rates (qe_*)
PLATFORM_RATE = 0.3  # m/s or rad/s, of every other independent coordinate (the platform's)
TORQUE_SD = 2.0  # N m or N, of the random drive torques
LOAD_SD = 5.0  # N, of the random external loads


def rate_scale(name: str) -> float:
    """Standard deviation of random rates: drives 2 rad/s (or m/s), deflections 0.01 m/s,
    platform coordinates 0.3 m/s or rad/s."""
    if name.startswith("qa"):
        return DRIVE_RATE
    if name.startswith("qe"):
        return DEFLECTION_RATE
    return PLATFORM_RATE


def independent_states(m: Any, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """n independent (q_ind, dq_ind) pairs, uniform in m.workspace, rates ~N(0, rate_scale).
    For the five-bar: qa_1 in [1.8, 2.4], qa_2 in [0.7, 1.3], |qe| <= 5e-5, drive rates
    ~N(0, 2 rad/s), deflection rates ~N(0, 0.01 m/s), as the FIVE-BAR issue asks."""
    lo, hi = m.workspace[:, 0], m.workspace[:, 1]
    qi = rng.uniform(lo, hi, (n, m.ni))
    dqi = rng.normal(0.0, 1.0, (n, m.ni)) * np.array([rate_scale(k) for k in m.independent])
    return qi, dqi


def states(m: Any, n: int, seed: int = 0) -> tuple[np.ndarray, ...]:
    """Assembled (Q, dQ, TAU, F_EXT) arrays with random torques and external loads."""
    rng = np.random.default_rng(seed)
    qi, dqi = independent_states(m, n, rng)
    Q = np.empty((n, m.nq))
    dQ = np.empty((n, m.nq))
    for k in range(n):
        Q[k], dQ[k] = m.assemble(qi[k], dqi[k])
    return Q, dQ, rng.normal(0, TORQUE_SD, (n, m.nu)), rng.normal(0, LOAD_SD, (n, m.nf))


def rel_err(a: np.ndarray, b: np.ndarray) -> float:
    """max|a - b| / max(1, max|b|), the FIVE-BAR issue's error measure."""
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))
