"""The symbolic solvers (``symbolic/linalg.py``) against numpy, results and condition estimates.

Each estimate is checked against its definition computed independently: LDL's max(D)/min(D) from
numpy's Cholesky factor (D_j = L_jj^2), the adjugate inverse's ||A||_F ||A^-1||_F, QR's
max|R_ii|/min|R_ii| from numpy's QR (|R_ii| does not depend on the reflections' signs). The
matrices are random, with the smallest pivot placed first, last and in between, so an estimate
that skips a pivot shows. (Found by the mutation lane: the condition estimates were checked only
through the singular-pose tests, which a lost pivot passed.)
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from dyncodegen.symbolic import linalg


def _evaluate(solver, A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, list[float]]:
    """The solver on symbols, evaluated at (A, B): X and the condition estimate(s)."""
    sa, sb = ca.SX.sym("A", *A.shape), ca.SX.sym("B", *B.shape)
    X, cond = solver(sa, sb)
    conds = cond if isinstance(cond, list) else [cond]
    f = ca.Function("f", [sa, sb], [X, *conds])
    out = f(A, B)
    return np.array(out[0]), [float(c) for c in out[1:]]


def _spd(n: int, rng: np.random.Generator, small_at: int) -> np.ndarray:
    """A random SPD matrix whose LDL pivot ``small_at`` is the smallest, by 1e-3 of the others."""
    L = np.eye(n) + np.tril(rng.normal(size=(n, n)), -1)
    d = rng.uniform(1.0, 3.0, n)
    d[small_at] = 1e-3
    return L @ np.diag(d) @ L.T


@pytest.mark.parametrize("n", [1, 2, 3, 6])
def test_ldl_solve_and_its_estimate(n: int) -> None:
    rng = np.random.default_rng(90 + n)
    for small_at in sorted({0, n // 2, n - 1}):
        A, B = _spd(n, rng, small_at), rng.normal(size=(n, 2))
        X, (cond,) = _evaluate(linalg.ldl_solve, A, B)
        assert np.allclose(A @ X, B, rtol=0, atol=1e-9 * np.abs(B).max())
        D = np.diag(np.linalg.cholesky(A)) ** 2
        assert cond == pytest.approx(D.max() / D.min(), rel=1e-9), small_at


def test_ldl_estimate_is_negative_when_not_positive_definite() -> None:
    A = np.diag([2.0, -1.0, 3.0])
    _, (cond,) = _evaluate(linalg.ldl_solve, A, np.ones((3, 1)))
    assert cond < 0


@pytest.mark.parametrize("n", [1, 2, 3])
def test_small_inverse_and_its_estimate(n: int) -> None:
    rng = np.random.default_rng(70 + n)
    for _ in range(5):
        A = rng.normal(size=(n, n))
        sa = ca.SX.sym("A", n, n)
        inv, cond = linalg.small_inverse(sa)
        got_inv, got_cond = (np.array(v) for v in ca.Function("f", [sa], [inv, cond])(A))
        want = np.linalg.inv(A)
        assert np.allclose(got_inv, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
        assert got_cond.item() == pytest.approx(np.linalg.norm(A) * np.linalg.norm(want), rel=1e-10)


@pytest.mark.parametrize("n", [4, 6])
def test_qr_solve_and_its_estimate(n: int) -> None:
    rng = np.random.default_rng(50 + n)
    for _ in range(4):
        A, B = rng.normal(size=(n, n)), rng.normal(size=(n, 3))
        X, (cond,) = _evaluate(linalg.qr_solve, A, B)
        assert np.allclose(X, np.linalg.solve(A, B), rtol=1e-10, atol=1e-10 * np.abs(X).max())
        r = np.abs(np.diag(np.linalg.qr(A)[1]))
        assert cond == pytest.approx(r.max() / r.min(), rel=1e-10)


def test_block_inverse_solve_by_blocks() -> None:
    """A 2x2 and a 4x4 block, interleaved by a permutation: each block solved on its own (an estimate
    each: adjugate for the small one, QR for the large), the whole as numpy solves it."""
    rng = np.random.default_rng(33)
    A = np.zeros((6, 6))
    A[np.ix_([0, 3], [1, 4])] = rng.normal(size=(2, 2))
    big = [1, 2, 4, 5]
    A[np.ix_(big, [0, 2, 3, 5])] = rng.normal(size=(4, 4))
    B = rng.normal(size=(6, 2))
    sa, sb = ca.SX(A), ca.SX.sym("B", 6, 2)  # numeric entries: the sparsity gives the blocks
    X, conds = linalg.block_inverse_solve(sa, sb)
    got = np.array(ca.Function("f", [sb], [X])(B))
    assert np.allclose(got, np.linalg.solve(A, B), rtol=1e-10, atol=1e-10)
    assert len(conds) == 2
    assert [len(r) for r, _ in linalg.blocks(sa)] in ([2, 4], [4, 2])


def test_sym_product_is_wt_m_w() -> None:
    rng = np.random.default_rng(21)
    W, M = rng.normal(size=(5, 3)), rng.normal(size=(5, 5))
    M = M + M.T
    sw, sm = ca.SX.sym("W", 5, 3), ca.SX.sym("M", 5, 5)
    got = np.array(ca.Function("f", [sw, sm], [linalg.sym_product(sw, sm)])(W, M))
    assert np.allclose(got, W.T @ M @ W, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_qr_solve_of_a_triangular_matrix(sign: float) -> None:
    """Columns that are already reflected (zeros below the diagonal, either sign on it): the Householder
    vector must still be x - alpha e1 with alpha of the opposite sign to x_0, never zero. The mutation lane
    found a dropped sign there surviving every dense test."""
    rng = np.random.default_rng(8)
    A = np.triu(rng.normal(size=(5, 5))) + sign * 3.0 * np.eye(5)
    B = rng.normal(size=(5, 2))
    X, (cond,) = _evaluate(linalg.qr_solve, A, B)
    assert np.all(np.isfinite(X)) and np.allclose(X, np.linalg.solve(A, B), rtol=1e-12, atol=1e-12)
    assert np.isfinite(cond)


def test_qr_estimate_sees_the_first_pivot() -> None:
    """The smallest |R_ii| first: the estimate max|R_ii| / min|R_ii| must include it (the mutation lane
    found an estimate starting from the second pivot surviving)."""
    rng = np.random.default_rng(9)
    A = rng.normal(size=(4, 4))
    A[:, 0] *= 1e-6
    X, (cond,) = _evaluate(linalg.qr_solve, A, np.eye(4))
    r = np.abs(np.diag(np.linalg.qr(A)[1]))
    assert r.argmin() == 0 and cond == pytest.approx(r.max() / r.min(), rel=1e-9)


@pytest.mark.parametrize("empty", ["row", "column"])
def test_blocks_refuse_a_structurally_singular_matrix(empty: str) -> None:
    """A structurally empty row or column leaves a block that is not square: refused with a ValueError
    (the mutation lane found a lone column's group read past its end). Dropping the lone row's group alone
    is equivalent: the rows and columns left over then form a block with more columns than rows."""
    x = ca.SX.sym("x", 3)
    A = ca.SX(3, 3)
    A[0, 0], A[1, 0], A[1, 2], A[2, 2] = x[0], x[1], x[2], x[0]  # column 1 empty
    with pytest.raises(ValueError, match="structurally singular"):
        linalg.blocks(A if empty == "column" else A.T)
