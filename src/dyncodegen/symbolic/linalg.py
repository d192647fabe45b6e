"""Symbolic linear algebra that keeps the operation count low and reports conditioning.

Every solver returns, besides its result, a condition estimate (an SX scalar) that the
generated C compares with ``<PREFIX>_COND_MAX``: the relative error of a solve grows
like cond * machine epsilon, so a large estimate means the result has lost accuracy.

- ``ldl_solve``: LDL^T without pivoting for symmetric positive definite matrices; the
  estimate is max(D)/min(D) (negative or infinite when A is not positive definite).
- ``small_inverse``: adjugate inverse of 1x1, 2x2 or 3x3 matrices; the estimate is
  ||A||_F ||A^-1||_F, an upper bound of the 2-norm condition number.
- ``qr_solve``: Householder QR for general square matrices (stable without pivoting); the
  estimate is max|R_ii| / min|R_ii|, a lower bound of the condition number.
- ``block_inverse_solve``: splits a matrix into independent square blocks from its
  sparsity; each block goes to ``small_inverse`` (up to 3x3) or ``qr_solve``.
"""

from __future__ import annotations

import casadi as ca


def _recip(x: ca.SX) -> ca.SX:
    """-1/x as one division; multiplying by it keeps CasADi from turning a*(1/x) into a/x."""
    return -1.0 / x


def ldl_solve(A: ca.SX, B: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Solve A X = B for symmetric positive definite A (lower triangle read)."""
    n = A.shape[0]
    L = [[ca.SX(0)] * n for _ in range(n)]
    D: list[ca.SX] = []
    nrec: list[ca.SX] = []
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d = d - L[j][k] * L[j][k] * D[k]
        D.append(d)
        nrec.append(_recip(d))
        for i in range(j + 1, n):
            s = -A[i, j]
            for k in range(j):
                s = s + L[i][k] * L[j][k] * D[k]
            L[i][j] = s * nrec[j]
    X = ca.SX(B)
    cols = B.shape[1]
    for c in range(cols):
        y = [X[i, c] for i in range(n)]
        for i in range(n):
            for k in range(i):
                y[i] = y[i] - L[i][k] * y[k]
        z = [-(y[i] * nrec[i]) for i in range(n)]
        for i in reversed(range(n)):
            for k in range(i + 1, n):
                z[i] = z[i] - L[k][i] * z[k]
        for i in range(n):
            X[i, c] = z[i]
    # max(D) * max(1/D) = max(D)/min(D) without another division; its sign is that of min(D),
    # so it is negative (or infinite, or NaN) exactly when A is not positive definite.
    dmax, dmin, imax = D[0], D[0], -nrec[0]
    for d, r in zip(D[1:], nrec[1:], strict=True):
        dmax, dmin, imax = ca.fmax(dmax, d), ca.fmin(dmin, d), ca.fmax(imax, -r)
    return X, ca.copysign(ca.fabs(dmax) * ca.fabs(imax), dmin)


def small_inverse(A: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Inverse of a 1x1, 2x2 or 3x3 matrix by its adjugate, with a condition estimate."""
    n = A.shape[0]
    if n == 1:
        inv = 1.0 / A[0, 0]
        return ca.SX(inv), ca.fabs(A[0, 0]) * ca.fabs(inv)
    if n == 2:
        det = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
        nadj = ca.vertcat(ca.horzcat(-A[1, 1], A[0, 1]), ca.horzcat(A[1, 0], -A[0, 0]))
    elif n == 3:
        nadj = ca.SX.zeros(3, 3)  # minus the adjugate
        for i in range(3):
            for j in range(3):
                r = [k for k in range(3) if k != j]
                c = [k for k in range(3) if k != i]
                minor = A[r[0], c[0]] * A[r[1], c[1]] - A[r[0], c[1]] * A[r[1], c[0]]
                nadj[i, j] = -minor if (i + j) % 2 == 0 else minor
        det = -(A[0, 0] * nadj[0, 0] + A[0, 1] * nadj[1, 0] + A[0, 2] * nadj[2, 0])
    else:
        raise ValueError(f"small_inverse takes matrices up to 3x3, got {n}x{n}")
    nr = _recip(det)
    inv = nadj * nr  # (-adj) * (-1/det): one division, then multiplications
    # ||A^-1||_F = ||adj||_F / |det|, and ||adj||_F^2 is computed from the same entries.
    cond = ca.sqrt(ca.sumsqr(A) * ca.sumsqr(nadj)) * ca.fabs(nr)
    return inv, cond


def blocks(A: ca.SX) -> list[tuple[list[int], list[int]]]:
    """Split a square matrix into independent (rows, cols) blocks by its sparsity."""
    n = A.shape[0]
    sp = A.sparsity()
    parent = list(range(2 * n))

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for r, c in zip(*sp.get_triplet(), strict=True):
        if not A[r, c].is_zero():  # explicit constant zeros do not couple
            parent[find(r)] = find(n + c)
    groups: dict[int, tuple[list[int], list[int]]] = {}
    for x in range(2 * n):
        rows, cols = groups.setdefault(find(x), ([], []))
        (rows if x < n else cols).append(x % n)
    out = [g for g in groups.values() if g[0] or g[1]]
    for rows, cols in out:
        if len(rows) != len(cols):
            raise ValueError("matrix is structurally singular: a block is not square")
    return sorted(out, key=lambda g: min(g[1]))


def block_inverse_solve(A: ca.SX, B: ca.SX) -> tuple[ca.SX, list[ca.SX]]:
    """Solve A X = B blockwise; returns X and one condition estimate per block."""
    X = ca.SX.zeros(A.shape[1], B.shape[1])
    conds = []
    for rows, cols in blocks(A):
        if len(rows) <= 3:
            inv, cond = small_inverse(A[rows, cols])
            X[cols, :] = ca.mtimes(inv, B[rows, :])
        else:
            X[cols, :], cond = qr_solve(A[rows, cols], B[rows, :])
        conds.append(cond)
    return X, conds


def qr_solve(A: ca.SX, B: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Solve A X = B by Householder QR; returns X and max|R_ii| / min|R_ii|."""
    n = A.shape[0]
    R = [[A[i, j] for j in range(n)] for i in range(n)]
    Y = [[B[i, c] for c in range(B.shape[1])] for i in range(n)]
    for k in range(n - 1):
        col = [R[i][k] for i in range(k, n)]
        norm = ca.sqrt(sum(x * x for x in col[1:]) + col[0] * col[0])
        alpha = -ca.copysign(norm, col[0])  # reflect x onto alpha e1, away from x (no cancellation)
        v = [col[0] - alpha] + col[1:]
        vv = sum(x * x for x in v)
        nbeta = -2.0 / vv
        for rows in (R, Y):
            for j in range(len(rows[0])):
                if rows is R and j < k:
                    continue
                dot = sum(v[i - k] * rows[i][j] for i in range(k, n))
                f = dot * nbeta
                for i in range(k, n):
                    rows[i][j] = rows[i][j] + f * v[i - k]
    X = ca.SX.zeros(n, B.shape[1])
    nrec = [_recip(R[i][i]) for i in range(n)]
    for c in range(B.shape[1]):
        x = [ca.SX(0)] * n
        for i in reversed(range(n)):
            s = Y[i][c]
            for j in range(i + 1, n):
                s = s - R[i][j] * x[j]
            x[i] = -(s * nrec[i])
        for i in range(n):
            X[i, c] = x[i]
    dmax = ca.fabs(R[0][0])
    imax = ca.fabs(nrec[0])
    for i in range(1, n):
        dmax, imax = ca.fmax(dmax, ca.fabs(R[i][i])), ca.fmax(imax, ca.fabs(nrec[i]))
    return X, dmax * imax


def sym_product(W: ca.SX, M: ca.SX) -> ca.SX:
    """W' M W, each entry of the symmetric result computed once."""
    MW = ca.mtimes(M, W)
    n = W.shape[1]
    out = ca.SX.zeros(n, n)
    for i in range(n):
        for j in range(i + 1):
            e = ca.dot(W[:, i], MW[:, j])
            out[i, j] = e
            out[j, i] = e
    return out


def sym_jmj(J: ca.SX, MiJt: ca.SX) -> ca.SX:
    """J (M^-1 J') for a given M^-1 J', the symmetric result's entries computed once (row i of J dotted with
    column j of MiJt, j <= i): a chain's J M^-1 J' in scdd, the Delassus matrix C M^-1 C' in kkt."""
    n = int(J.shape[0])
    A = ca.SX.zeros(n, n)
    for i in range(n):
        for j in range(i + 1):
            e = ca.dot(J[i, :].T, MiJt[:, j])
            A[i, j] = e
            A[j, i] = e
    return A
