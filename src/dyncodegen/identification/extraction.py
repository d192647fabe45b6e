"""The inertia matrix A(theta) and the rest H(theta, theta') from a torque map, by acceleration
differences: the second seed's eqs. (13)-(16) and, for two joints, (26)-(35).

A torque map is anything that returns the drive torques tau = A(theta) theta'' + H(theta, theta') for
rows of positions, rates and accelerations: the seed's learned ANFIS models, or a mechanism's exact
inverse dynamics (``exact_torques``). At one (theta, theta') it is queried at n + 1 accelerations
a_0 .. a_n. Since H does not depend on the acceleration, tau(a_0) - tau(a_i) = A (a_0 - a_i) for
i = 1 .. n, and each joint's map gives its own row of A:

    D A_j'  = dT_j,    D[i, :] = a_0 - a_i,    dT_j[i] = tau_j(a_0) - tau_j(a_i)

(for n = 2 and queries a, b, c, the seed's systems (27)-(28), solved in closed form in (29)-(32)).
A learned map is not exactly affine in theta'', so A is not exactly symmetric: A[0, 1] is the seed's
"A12 from joint 1", A[1, 0] its "A12 from joint 2" (its Table 1 lists both). H follows from each
query, eqs. (34)-(35), H_j = tau_j(a_k) - A_j a_k: with the fallback's A below, the spread over k shows
how far the map is from affine.

The seed's fallback, eq. (33): trust the joint whose map fits best (smallest RMSE), take its row of A
whole, mirror its off-diagonal entries, and solve each other joint's remaining entries by least squares over
the n differences (for n = 2 and a_0 = 0, a_i = s e_i: A22 from a_0 - a_2 alone, the seed's two queries).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

TorqueMap = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]  # (N, n) x 3 -> (N, n)
COND_LIMIT = 1e10  # the difference matrix D is refused above this condition number


@dataclass(frozen=True)
class Extraction:
    """A at each (theta, theta'): ``A`` (N, n, n), row j from joint j's map; ``torques`` (N, n + 1, n) the
    map's values at the queries, the accelerations a_0 .. a_n in ``queries`` (n + 1, n)."""

    A: np.ndarray
    torques: np.ndarray
    queries: np.ndarray

    @property
    def asymmetry(self) -> np.ndarray:
        """|A - A'| per sample, its largest entry: 0 for an exact map (the seed's symmetry check)."""
        return np.abs(self.A - self.A.transpose(0, 2, 1)).max(axis=(1, 2))

    def H_of(self, A: np.ndarray | None = None) -> np.ndarray:
        """H_j = tau_j(a_k) - A_j a_k from each query k, eqs. (34)-(35), (N, n, n + 1), with ``A`` (default:
        this extraction's). With this A the n + 1 values agree by construction (n + 1 points fix an affine
        map); with another, such as the fallback's, their spread measures how far the map is from affine."""
        A = self.A if A is None else A
        return self.torques.transpose(0, 2, 1) - np.einsum("njl,kl->njk", A, self.queries)

    @property
    def H(self) -> np.ndarray:
        """H averaged over the queries (N, n)."""
        return self.H_of().mean(axis=2)


def H_spread(H: np.ndarray) -> np.ndarray:
    """The largest difference of H_j between two queries (N, n), from ``Extraction.H_of``."""
    return H.max(axis=2) - H.min(axis=2)


def default_queries(n: int, step: float) -> np.ndarray:
    """a_0 = 0, a_i = step e_i: the differences are step times the identity, as well-conditioned as can be."""
    if not np.isfinite(step) or step == 0:
        raise ValueError(f"step: expected a finite nonzero acceleration, got {step!r}")
    return np.vstack([np.zeros(n), step * np.eye(n)])


def check_queries(queries: Any, n: int) -> np.ndarray:
    """n + 1 accelerations whose differences a_0 - a_i are a regular matrix, else ValueError."""
    a = np.asarray(queries, dtype=np.float64)
    if a.shape != (n + 1, n):
        raise ValueError(f"queries: expected n + 1 = {n + 1} accelerations of {n} joints, shape "
                         f"({n + 1}, {n}), got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError("queries: NaN or inf among the accelerations")
    D = a[0] - a[1:]
    cond = np.linalg.cond(D)
    if not cond < COND_LIMIT:
        raise ValueError(f"queries: the differences a_0 - a_i make a singular matrix (condition {cond:.3g}); "
                         "choose accelerations whose differences are linearly independent")
    return a


def _rows(x: Any, n: int, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 1 and n == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[1] != n:
        raise ValueError(f"{name}: expected shape (N, {n}) (rows: samples), got {np.shape(x)}")
    if not np.isfinite(a).all():
        raise ValueError(f"{name}: NaN or inf among the values")
    return a


def _query(torques: TorqueMap, theta: np.ndarray, dtheta: np.ndarray, queries: np.ndarray) -> np.ndarray:
    """tau at every sample and query, (N, n + 1, n)."""
    N, n = theta.shape
    out = np.empty((N, n + 1, n))
    for k, a in enumerate(queries):
        tau = np.asarray(torques(theta, dtheta, np.broadcast_to(a, (N, n)).copy()), dtype=np.float64)
        if tau.shape != (N, n):
            raise ValueError(f"torques: the map returned shape {tau.shape} for {N} samples, expected ({N}, {n})")
        out[:, k] = tau
    return out


def extract(torques: TorqueMap, theta: Any, dtheta: Any, queries: Any) -> Extraction:
    """A and H at each row of (theta, theta') from n + 1 queries of ``torques`` (eqs. 13-16, 34-35)."""
    theta = _rows(theta, np.shape(theta)[1] if np.ndim(theta) == 2 else 1, "theta")
    n = theta.shape[1]
    dtheta = _rows(dtheta, n, "dtheta")
    if len(dtheta) != len(theta):
        raise ValueError(f"dtheta: {len(dtheta)} samples, theta has {len(theta)}")
    a = check_queries(queries, n)
    T = _query(torques, theta, dtheta, a)                     # (N, n + 1, n)
    D = a[0] - a[1:]                                          # (n, n)
    dT = T[:, :1, :] - T[:, 1:, :]                            # (N, n, n): [sample, i, joint]
    A = np.linalg.solve(D, dT).transpose(0, 2, 1)             # row j: D^-1 dT[:, :, j]
    return Extraction(A, T, a)


def fallback(ex: Extraction, rmse: Sequence[float]) -> np.ndarray:
    """The seed's eq. (33): A from the best-fitting joints first, symmetric by construction (N, n, n)."""
    n = ex.A.shape[1]
    r = np.asarray(rmse, dtype=np.float64)
    if r.shape != (n,) or not np.isfinite(r).all():
        raise ValueError(f"rmse: expected {n} finite fitting errors (one per joint), got {rmse!r}")
    D = ex.queries[0] - ex.queries[1:]
    dT = ex.torques[:, :1, :] - ex.torques[:, 1:, :]   # (N, n, n): [sample, i, joint]
    out = np.full_like(ex.A, np.nan)
    known: list[int] = []
    for j in np.argsort(r, kind="stable"):
        free = [c for c in range(n) if c not in known]
        rhs = dT[:, :, j] - np.einsum("ic,nc->ni", D[:, known], out[:, j, known]) if known else dT[:, :, j]
        sub = D[:, free]
        if not np.linalg.cond(sub) < COND_LIMIT:
            raise ValueError(f"queries: the differences do not determine joint {j}'s remaining entries "
                             "(a singular matrix); choose other accelerations")
        out[:, j, free] = np.linalg.lstsq(sub, rhs.T, rcond=None)[0].T
        for c in free:  # mirror: the better joint's entries fix the others' by symmetry
            out[:, c, j] = out[:, j, c]
        known.append(int(j))
    return out


def exact_torques(m: Any) -> TorqueMap:
    """The mechanism's own inverse dynamics as a torque map on its independent coordinates (actuated
    ones: ``m.actuated`` must be ``m.independent``), through assembly and closure-consistent accelerations."""
    from .data import Motion, tree_states

    if list(m.actuated) != list(m.independent):
        raise ValueError(f"{m.name}: the extraction needs the drives to be the independent coordinates "
                         f"(actuated {m.actuated}, independent {m.independent})")

    def torques(theta: np.ndarray, dtheta: np.ndarray, ddtheta: np.ndarray) -> np.ndarray:
        Q, dQ, ddQ = tree_states(m, Motion(theta, dtheta, ddtheta, slice(0, len(theta)), None))
        return np.array([m.inverse(q, dq, ddq) for q, dq, ddq in zip(Q, dQ, ddQ, strict=True)])

    return torques
