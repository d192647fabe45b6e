"""Pieces every method shares."""

from __future__ import annotations

import casadi as ca

from ..symbolic import linalg
from ..symbolic.closure import Tree


def cut_forces_from_chains(tree: Tree, ddq: ca.SX) -> tuple[ca.SX, list[ca.SX]]:
    """f_i from each chain's actuated and passive rows: J_ap^T f_i = (tau - M ddq - h)_ap.

    A serial mechanism's one chain holds the point at its tip alone: its force on it is what the
    point's own equation needs, M_X ddX + h_X - f_ext, with no solve (and none that a stretched arm
    would make singular)."""
    if tree.mech.single_chain:  # serial, or closed by loops inside its one chain
        ddX = ca.mtimes(tree.P, ddq) + tree.Pdot_dq
        return ca.mtimes(tree.M_X, ddX) + tree.h_X - tree.f_ext, []
    forces, conds = [], []
    for cm, sl in zip(tree.chains, tree.slices, strict=True):
        tau_i = ca.SX.zeros(cm.chain.n, 1)
        for k, gk in enumerate(sl):
            if gk in tree.actuated:
                tau_i[k] = tree.tau[tree.actuated.index(gk)]
        resid = tau_i - ca.mtimes(cm.M, ddq[sl]) - cm.h - cm.spring
        rows = cm.chain.indices("actuated") + cm.chain.indices("passive")
        inv, cond = linalg.small_inverse(cm.J[:, rows].T)
        forces.append(ca.mtimes(inv, resid[rows]))
        conds.append(cond)
    return ca.vertcat(*forces), conds
