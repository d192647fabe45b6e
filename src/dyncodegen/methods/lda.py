"""Lagrange-D'Alembert direct dynamics (docs/method.md section 2).

M_c = W' M_t W, b_c = W' (h_t + M_t w0), q''_c = M_c^-1 (W' Q - b_c), q'' = W q''_c + w0.
"""

from __future__ import annotations

import casadi as ca

from ..symbolic import linalg
from ..symbolic.closure import Tree
from .common import cut_forces_from_chains


def mass_matrix(tree: Tree) -> ca.SX:
    """The projected mass matrix M_c = W' M_t W on the independent coordinates."""
    W, _, _ = tree.projection()
    Mt, _ = tree.tree_mass_bias()
    return linalg.sym_product(W, Mt)


def forward(tree: Tree) -> dict[str, object]:
    """Tree accelerations, cut forces and condition estimates by L-D'A."""
    W, w0, conds = tree.projection()
    Mt, ht = tree.tree_mass_bias()
    Mc = linalg.sym_product(W, Mt)
    rhs = ca.mtimes(W.T, tree.applied() - ht - ca.mtimes(Mt, w0))
    ddqc, cond_m = linalg.ldl_solve(Mc, rhs)
    ddq = ca.mtimes(W, ddqc) + w0
    f_cut, cond_f = cut_forces_from_chains(tree, ddq)
    return {"ddq": ddq, "f_cut": f_cut, "cond": ca.vertcat(*conds, cond_m, *cond_f)}
