"""The seed's extraction of A and H by acceleration differences (identification/extraction.py): exact on
an affine torque map whose A and H are known; equal to the seed's closed forms (29)-(32) on a map that is
not affine; the fallback (33); the extraction applied to arm2's exact inverse dynamics returns its mass
matrix (the issue's check, 1e-10); queries that make the differences singular are refused."""

from __future__ import annotations

import numpy as np
import pytest

import dyncodegen as dc
from dyncodegen.identification.extraction import H_spread, default_queries, exact_torques, extract, fallback

RNG = np.random.default_rng(5)


def _A(theta: np.ndarray) -> np.ndarray:
    """A known symmetric positive definite A(theta), (N, 2, 2)."""
    c = np.cos(theta[:, 1])
    return np.stack([np.stack([3 + 2 * c, 1 + c], -1), np.stack([1 + c, 1.5 + 0 * c], -1)], -2)


def _H(theta: np.ndarray, dtheta: np.ndarray) -> np.ndarray:
    return np.column_stack([np.sin(theta[:, 0]) * dtheta[:, 1] ** 2, np.cos(theta.sum(1)) + dtheta[:, 0]])


def affine(theta: np.ndarray, dtheta: np.ndarray, ddtheta: np.ndarray) -> np.ndarray:
    return np.einsum("nij,nj->ni", _A(theta), ddtheta) + _H(theta, dtheta)


def curved(theta: np.ndarray, dtheta: np.ndarray, ddtheta: np.ndarray) -> np.ndarray:
    """Not affine in the accelerations, as a learned map is not: joint 2 more than joint 1."""
    return affine(theta, dtheta, ddtheta) + np.column_stack([0.01 * ddtheta[:, 0] ** 2, 0.2 * ddtheta[:, 1] ** 2])


def _states(n: int = 30) -> tuple[np.ndarray, np.ndarray]:
    return RNG.uniform(0, np.pi, (n, 2)), RNG.normal(size=(n, 2))


def test_exact_on_an_affine_map() -> None:
    th, dth = _states()
    for queries in (default_queries(2, 1.0), RNG.normal(size=(3, 2)) * 5):
        ex = extract(affine, th, dth, queries)
        assert np.abs(ex.A - _A(th)).max() < 1e-12
        assert np.abs(ex.H - _H(th, dth)).max() < 1e-12
        assert ex.asymmetry.max() < 1e-12 and H_spread(ex.H_of(fallback(ex, [1.0, 2.0]))).max() < 1e-12


def test_the_seeds_closed_forms() -> None:
    """Eqs. (29)-(32) by Cramer's rule on the queries a, b, c, written out: the solve must agree on any map."""
    th, dth = _states()
    q = RNG.normal(size=(3, 2)) * 3
    ex = extract(curved, th, dth, q)
    (t1a, t2a), (t1b, t2b), (t1c, t2c) = q
    tau = [curved(th, dth, np.broadcast_to(a, th.shape).copy()) for a in q]
    den = t1a * (t2b - t2c) + t1b * (t2c - t2a) + t1c * (t2a - t2b)
    for j in range(2):
        ta, tb, tc = (x[:, j] for x in tau)
        Aj1 = (ta * (t2b - t2c) + tb * (t2c - t2a) + tc * (t2a - t2b)) / den
        Aj2 = (ta * (t1c - t1b) + tb * (t1a - t1c) + tc * (t1b - t1a)) / den
        assert np.abs(ex.A[:, j, 0] - Aj1).max() < 1e-10 * np.abs(Aj1).max()
        assert np.abs(ex.A[:, j, 1] - Aj2).max() < 1e-10 * np.abs(Aj2).max()
    assert ex.asymmetry.max() > 1e-3  # the map's curvature shows in A's asymmetry ...
    assert H_spread(ex.H_of()).max() < 1e-12  # ... not in H with the A of all n + 1 queries (by construction)
    assert H_spread(ex.H_of(fallback(ex, [0.1, 1.0]))).max() > 1e-3  # ... but with the fallback's


def test_fallback_uses_the_better_joint() -> None:
    """Eq. (33): with joint 1 the better fit, A12 = A21 is joint 1's, and A22 comes from joint 2's first
    difference with that A12 held: a_0 - a_1 = (-s, 0) probes only A21, so A22 from a_0 - a_2."""
    th, dth = _states()
    queries = np.array([[0.0, 0.0], [0.5, 0.0], [0.0, 0.5]])
    ex = extract(curved, th, dth, queries)
    A = fallback(ex, rmse=[0.1, 1.0])
    assert np.array_equal(A[:, 0, :], ex.A[:, 0, :]) and np.array_equal(A[:, 1, 0], A[:, 0, 1])
    assert np.abs(A[:, 0] - _A(th)[:, 0]).max() < 0.01 * 0.5 + 1e-12   # joint 1's curvature 0.01 a^2
    # joint 2's diagonal from its first usable difference: solved with joint 1's A12 held
    t0 = curved(th, dth, np.zeros_like(th))[:, 1]
    t2 = curved(th, dth, np.broadcast_to(queries[2], th.shape).copy())[:, 1]
    assert np.abs(A[:, 1, 1] - (t0 - t2) / -0.5).max() < 1e-12  # a_0 - a_2 = (0, -0.5), its A21 term is zero
    # which joint is trusted matters (queries off the axes, so each row sees the other joint's curvature)
    skew = extract(curved, th, dth, np.array([[0.0, 0.0], [0.5, 0.2], [0.1, 0.5]]))
    B1, B2 = fallback(skew, rmse=[0.1, 1.0]), fallback(skew, rmse=[1.0, 0.1])
    assert np.abs(B1[:, 0, :] - skew.A[:, 0, :]).max() < 1e-12 and np.abs(B2[:, 1, :] - skew.A[:, 1, :]).max() < 1e-12
    assert np.array_equal(B2[:, 0, 1], B2[:, 1, 0]) and np.abs(B1 - B2).max() > 1e-3
    # on the exact map the fallback is A itself, whichever joint is trusted
    exact = extract(affine, th, dth, queries)
    for r in ([1.0, 0.1], [0.1, 1.0]):
        assert np.abs(fallback(exact, r) - _A(th)).max() < 1e-12


def test_on_arm2s_exact_inverse_dynamics() -> None:
    """The issue's check: the extraction on the model's own inverse dynamics is its mass matrix, 1e-10."""
    m = dc.load("arm2")
    th, dth = RNG.uniform(0, np.pi, (40, 2)), RNG.uniform(-2, 2, (40, 2))
    ex = extract(exact_torques(m), th, dth, default_queries(2, 1.0))
    M = np.array([m.mass_matrix(q) for q in th])
    assert np.abs(ex.A - M).max() <= 1e-10 * np.abs(M).max()
    H_model = np.array([m.inverse(q, dq, np.zeros(2)) for q, dq in zip(th, dth, strict=True)])
    assert np.abs(ex.H - H_model).max() <= 1e-10 * np.abs(H_model).max()


def test_bad_input() -> None:
    th, dth = _states(4)
    with pytest.raises(ValueError, match="singular"):
        extract(affine, th, dth, [[0, 0], [1, 1], [2, 2]])
    with pytest.raises(ValueError, match=r"queries: expected n \+ 1 = 3"):
        extract(affine, th, dth, [[0, 0], [1, 0]])
    with pytest.raises(ValueError, match="dtheta: expected shape"):
        extract(affine, th, dth[:, :1], default_queries(2, 1.0))
    with pytest.raises(ValueError, match="dtheta: 3 samples"):
        extract(affine, th, dth[:3], default_queries(2, 1.0))
    with pytest.raises(ValueError, match="the map returned shape"):
        extract(lambda a, b, c: a[:, 0], th, dth, default_queries(2, 1.0))
    with pytest.raises(ValueError, match="step"):
        default_queries(2, 0.0)
    with pytest.raises(ValueError, match="rmse"):
        fallback(extract(affine, th, dth, default_queries(2, 1.0)), [1.0])
