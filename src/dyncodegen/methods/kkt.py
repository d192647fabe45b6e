"""Constraint-space direct dynamics, ``kkt`` (docs/method.md section 5, docs/singularities.md).

The tree's equations with the closure forces lambda as unknowns, M ddq = Q - h + C^T lambda and
C ddq + Cdot dq = 0 (Cdot dq: ``tree.Cdot_dq``), solved in constraint space:

- per block of the tree's mass matrix (each chain, and the platform body), an LDL^T factorisation
  that gives a0 = M^-1 (Q - h) and M^-1 C^T (the chapter's subsystems: no chain Jacobian is inverted);
- the Delassus matrix A = C M^-1 C^T (n_c x n_c, symmetric), and A lambda = -(C a0 + Cdot dq);
- ddq = a0 + M^-1 C^T lambda.

A is regular wherever C has full row rank, which holds where a chain folds or stretches (a serial
singularity, where scdd's J_i and the HEXA's lda fail) and at a parallel singularity (where the
five-bar's lda fails). Its condition estimate is LDL's max(D)/min(D), a lower bound of its 2-norm
condition number that goes to infinity at a rank loss of C. The mass-matrix blocks must be positive
definite: they are at every pose when every moving joint carries inertia (all shipped recipes), but a
massless link, which consistent standard parameters allow, makes its chain's block singular, and kkt then
refuses (ERR_SINGULAR) where lda, which inverts only the projected mass matrix, may not. Their estimates are
reported after A's.
"""

from __future__ import annotations

import casadi as ca

from ..symbolic import linalg
from ..symbolic.closure import Tree
from .common import cut_forces_from_chains


def mass_blocks(tree: Tree) -> list[list[int]]:
    """The diagonal blocks of the tree's mass matrix: each chain's coordinates, then the platform's
    (a point platform's mass sits in chain 1's block, since X is chain 1's cut point)."""
    return [sl for sl in tree.slices if sl] + ([tree.x_slice] if tree.x_slice else [])


def forward(tree: Tree, baumgarte: ca.SX | None = None) -> dict[str, object]:
    """Tree accelerations, cut forces and condition estimates in constraint space.

    ``baumgarte`` = [alpha, beta] replaces C ddq + Cdot dq = 0 by c'' + 2 alpha c' + beta^2 c = 0 on every
    closure row (the held chains and the loops), for a tree integrated as its own state.
    """
    Mt, ht = tree.tree_mass_bias()
    a0, MiCt, conds = _block_solves(tree, Mt, tree.applied() - ht)
    C = tree.C
    nr = int(C.shape[0])
    ddq = a0
    lam = ca.SX.zeros(nr, 1)
    if nr:
        A = linalg.sym_jmj(C, MiCt)
        b = ca.mtimes(C, a0) + tree.Cdot_dq
        if baumgarte is not None:
            b = b + 2.0 * baumgarte[0] * ca.mtimes(C, tree.dq) + baumgarte[1] * baumgarte[1] * tree.c
        lam, cond_a = linalg.ldl_solve(A, -b)
        ddq = a0 + ca.mtimes(MiCt, lam)
        conds.insert(0, cond_a)
    out = {"ddq": ddq, "f_cut": _cut_forces(tree, ddq, lam), "cond": ca.vertcat(*conds)}
    if nr:  # C M^-1 C^T's estimate again, for the stabilised variant's rank-loss check (codegen.simulator.RANK_MAX)
        out["rank"] = conds[0]
    return out


def delassus_condition(tree: Tree) -> ca.SX | None:
    """The condition estimate ``forward`` compares with COND_MAX for C M^-1 C' (None without a closure)."""
    if not tree.C.shape[0]:
        return None
    Mt, _ = tree.tree_mass_bias()
    _, MiCt, _ = _block_solves(tree, Mt, ca.SX.zeros(tree.nq, 1))
    return linalg.ldl_solve(linalg.sym_jmj(tree.C, MiCt), ca.SX.zeros(tree.C.shape[0], 1))[1]


def _block_solves(tree: Tree, Mt: ca.SX, rhs: ca.SX) -> tuple[ca.SX, ca.SX, list[ca.SX]]:
    """M_t^-1 rhs and M_t^-1 C' block by block, with each block's condition estimate."""
    nr = int(tree.C.shape[0])
    a0 = ca.SX.zeros(tree.nq, 1)
    MiCt = ca.SX.zeros(tree.nq, nr)
    conds: list[ca.SX] = []
    blocks = mass_blocks(tree)
    _check_block_diagonal(Mt, blocks)
    for sl in blocks:
        sol, cond = linalg.ldl_solve(Mt[sl, sl], ca.horzcat(rhs[sl], tree.C[:, sl].T))
        a0[sl] = sol[:, 0]
        MiCt[sl, :] = sol[:, 1:]
        conds.append(cond)
    return a0, MiCt, conds


def _check_block_diagonal(Mt: ca.SX, blocks: list[list[int]]) -> None:
    """The tree's mass matrix couples no two blocks (chains meet only through the closure)."""
    owner = {k: b for b, sl in enumerate(blocks) for k in sl}
    for r, c in zip(*Mt.sparsity().get_triplet(), strict=True):
        if owner[r] != owner[c] and not Mt[r, c].is_zero():
            raise ValueError(f"kkt: the tree's mass matrix couples tree coordinates {r} and {c}, which belong to "
                             "different chains (or a chain and the platform)")


def _cut_forces(tree: Tree, ddq: ca.SX, lam: ca.SX) -> ca.SX:
    """The force each chain exerts on the platform: -lambda_i on a held chain (C_i = J_i - G_i P, so
    lambda_i acts on chain i's end through J_i'); on a point platform, chain 1 holds the point and its
    force is what the point's equation leaves, M_X X'' + h_X - f_ext - sum_i f_i. A single chain's is
    its tip point's equation (``cut_forces_from_chains``), with no solve."""
    if tree.mech.single_chain:
        return cut_forces_from_chains(tree, ddq)[0]
    m = tree.mech.dim
    forces: dict[int, ca.SX] = {}
    start = 0
    for i, n in zip(tree.constrained, tree.groups[:len(tree.constrained)], strict=True):  # held chains first
        if n != m:
            raise ValueError(f"kkt: chain {i + 1} of {tree.mech.name} is held to the platform by {n} closure rows, "
                             f"not {m}: its cut force would have no value along the dropped ones")
        forces[i] = -lam[start:start + m]
        start += m
    if 0 not in forces:  # a point platform: X is chain 1's cut point
        ddX = ca.mtimes(tree.P, ddq) + tree.Pdot_dq
        f0 = ca.mtimes(tree.M_X, ddX) + tree.h_X - ca.mtimes(tree.E_X.T, tree.f_ext)
        for f in forces.values():
            f0 = f0 - f
        forces[0] = f0
    return ca.vertcat(*[forces[i] for i in range(len(tree.chains))])
