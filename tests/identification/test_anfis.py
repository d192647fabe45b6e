"""ANFIS (identification/anfis.py): exact where the model class holds the answer (a linear map; a
quadratic in one input, which two hat memberships with linear consequents represent), the premises'
gradient against central differences, training that lowers a nonlinear fit's error with the memberships
kept ordered and covering, the kept epoch, determinism, and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from dyncodegen.identification import anfis

RNG = np.random.default_rng(11)


def test_a_linear_map_is_fitted_exactly() -> None:
    X = RNG.uniform(-1, 2, (300, 2))
    y = 2 * X[:, 0] - 3 * X[:, 1] + 0.5
    m = anfis.fit(X, y, epochs=15)
    assert max(t for t, _ in m.history) < 1e-12
    Xn = RNG.uniform(-1, 2, (50, 2))
    assert np.abs(m(Xn) - (2 * Xn[:, 0] - 3 * Xn[:, 1] + 0.5)).max() < 1e-12


def test_a_quadratic_in_one_input_is_fitted_exactly() -> None:
    """With the hats (1 - x, x), (1 - x)(p1 x + q1) + x (p2 x + q2) spans every quadratic on [0, 1]."""
    x = RNG.uniform(0, 1, (60, 1))
    y = 3 * x[:, 0] ** 2 - x[:, 0] + 0.2
    m = anfis.fit(x, y, epochs=1)
    assert np.abs(m(x) - y).max() < 1e-12


def _premises_moved() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    x = RNG.uniform(0, 1, (200, 2))
    y = np.sin(3 * x[:, 0]) * np.cos(2 * x[:, 1])
    p = anfis._project(anfis._initial_premises(2) + RNG.uniform(-0.1, 0.1, (2, 2, 3)))
    wbar = anfis._normalised(x, p, anfis._membership(x, p)[0])
    return x, y, p, anfis._consequents(x, wbar, y)


def test_premise_gradient_against_central_differences() -> None:
    x, y, p, cons = _premises_moved()
    E, g = anfis._gradient(x, y, p, cons)
    num = np.zeros_like(p)
    h = 1e-6
    for idx in np.ndindex(p.shape):
        dp = np.zeros_like(p)
        dp[idx] = h
        num[idx] = (anfis._gradient(x, y, p + dp, cons)[0] - anfis._gradient(x, y, p - dp, cons)[0]) / (2 * h)
    assert np.abs(g - num).max() <= 1e-6 * np.abs(g).max()
    assert np.abs(g).max() > 1e-3  # the check can fail


def test_training_lowers_the_error_and_keeps_the_memberships_valid() -> None:
    X = RNG.uniform(0, 3, (500, 2))
    y = np.sin(X[:, 0]) * np.cos(X[:, 1])
    Xv = RNG.uniform(0, 3, (200, 2))
    yv = np.sin(Xv[:, 0]) * np.cos(Xv[:, 1])
    seen: list[tuple[int, float, float]] = []
    m = anfis.fit(X, y, epochs=60, X_val=Xv, y_val=yv, progress=lambda e, t, v: seen.append((e, t, v)))
    train0, val0 = m.history[0]
    assert m.history[m.best_epoch][1] < 0.8 * val0 and min(t for t, _ in m.history) < 0.8 * train0
    assert [e for e, _, _ in seen] == list(range(1, 61))
    # the kept epoch is the one with the least validation error, and the model is that epoch's
    assert m.best_epoch == int(np.argmin([v for _, v in m.history]))
    assert np.sqrt(np.mean((m(Xv) - yv) ** 2)) == pytest.approx(m.history[m.best_epoch][1], rel=1e-12)
    a, b, c = m.premises[..., 0], m.premises[..., 1], m.premises[..., 2]
    assert (a < b).all() and (b < c).all()
    assert (m.premises[:, 0, 0] < 0).all() and (m.premises[:, 1, 2] > 1).all()
    assert (m.premises[:, 1, 0] < m.premises[:, 0, 2]).all()  # the two overlap: every point is covered
    # deterministic
    again = anfis.fit(X, y, epochs=60, X_val=Xv, y_val=yv)
    assert np.array_equal(again.premises, m.premises) and np.array_equal(again.consequents, m.consequents)


def test_bad_input() -> None:
    X = RNG.uniform(0, 1, (100, 2))
    with pytest.raises(ValueError, match="expected 100 outputs"):
        anfis.fit(X, np.zeros(99))
    with pytest.raises(ValueError, match="expected inputs of shape"):
        anfis.fit(np.zeros(100), np.zeros(100))
    with pytest.raises(ValueError, match="need at least 12"):
        anfis.fit(X[:10], np.zeros(10))
    with pytest.raises(ValueError, match="at most 10 inputs"):
        anfis.fit(np.zeros((5000, 11)), np.zeros(5000))
    with pytest.raises(ValueError, match="entries in the least squares"):
        anfis.fit(np.zeros((100_000, 9)), np.zeros(100_000))
    with pytest.raises(ValueError, match="epochs"):
        anfis.fit(X, X[:, 0], epochs=0)
    with pytest.raises(ValueError, match="NaN"):
        anfis.fit(np.where(X == X[3, 1], np.nan, X), X[:, 0])
    m = anfis.fit(X, X[:, 0], epochs=1)
    with pytest.raises(ValueError, match=r"X: expected shape \(N, 2\)"):
        m(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="outside every rule's support"):
        m(np.array([[0.5, 5.0]]))


def test_jangs_step_size_rule() -> None:
    """x1.1 after four decreases in a row, x0.9 after two up-down alternations, counted afresh after each change."""
    assert anfis._adapt(1.0, [5, 4, 3, 2, 1], 0) == (pytest.approx(1.1), 4)
    assert anfis._adapt(1.0, [5, 4, 3, 2, 1], 1) == (1.0, 1)  # fewer than five errors since the last change
    assert anfis._adapt(1.0, [1, 2, 1, 2, 1], 0) == (pytest.approx(0.9), 4)
    assert anfis._adapt(1.0, [1, 2, 3, 2, 1], 0) == (1.0, 0)
