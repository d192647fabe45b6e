"""Exact SCDD (docs/method.md section 4): the chapter's split into small chain solves, with the
loop closed exactly through the platform instead of lagged.

Per chain: r''_i = b_i - A_i f_i with A_i = J M^-1 J', b_i = J M^-1 (tau - h) + J' dq.
Platform: (M_X + sum G' L G) X'' = w - h_X + sum G' L (b - g), L = A^-1;
then f_i = L_i (b_i - G_i X'' - g_i) and q''_i = M_i^-1 (tau - h - J' f_i).
"""

from __future__ import annotations

import casadi as ca

from ..symbolic import linalg
from ..symbolic.closure import Tree


def forward(tree: Tree, baumgarte: ca.SX | None = None) -> dict[str, object]:
    """Tree accelerations, cut forces and condition estimates by exact SCDD.

    ``baumgarte`` = [alpha, beta] replaces the closure c_i'' = 0 by c_i'' + 2 alpha c_i' + beta^2 c_i = 0
    (c_i = r_i - a_i(X)) for trees integrated with the chains as separate states: each chain's end
    acceleration target moves by -(2 alpha c_i' + beta^2 c_i), i.e. b_i by +(2 alpha c_i' + beta^2 c_i).
    """
    conds: list[ca.SX] = []
    shift = _baumgarte_shifts(tree, baumgarte)
    parts = []
    lhs = tree.M_X
    rhs_x = ca.mtimes(tree.E_X.T, tree.f_ext) - tree.h_X
    for cm, sl, G, g, s in zip(tree.chains, tree.slices, tree.G, tree.g_vp, shift, strict=True):
        tau_i = ca.SX.zeros(cm.chain.n, 1)
        for k, gk in enumerate(sl):
            if gk in tree.actuated:
                tau_i[k] = tree.tau[tree.actuated.index(gk)]
        sol, c_m = linalg.ldl_solve(cm.M, ca.horzcat(tau_i - cm.h - cm.spring, cm.J.T))
        a0, MiJt = sol[:, 0], sol[:, 1:]
        A = linalg.sym_jmj(cm.J, MiJt)
        b = ca.mtimes(cm.J, a0) + cm.Jdot_dq + s
        L, c_a = linalg.small_inverse(A)
        GL = ca.mtimes(G.T, L)
        lhs = lhs + ca.mtimes(GL, G)
        rhs_x = rhs_x + ca.mtimes(GL, b - g)
        parts.append((sl, a0, MiJt, b, L, G, g))
        conds += [c_m, c_a]
    ddX, c_x = linalg.ldl_solve(lhs, rhs_x)
    conds.append(c_x)
    ddq = ca.SX.zeros(tree.nq, 1)
    if tree.x_slice:
        ddq[tree.x_slice] = ddX
    forces = []
    for sl, a0, MiJt, b, L, G, g in parts:
        f = ca.mtimes(L, b - ca.mtimes(G, ddX) - g)
        ddq[sl] = a0 - ca.mtimes(MiJt, f)
        forces.append(f)
    return {"ddq": ddq, "f_cut": ca.vertcat(*forces), "cond": ca.vertcat(*conds)}


def chain_conditions(tree: Tree) -> list[ca.SX]:
    """Per chain, the condition estimate of A_i = J_i M_i^-1 J_i' that ``forward`` inverts (singular where the
    chain's Jacobian is: a chain folded or stretched)."""
    out = []
    for cm in tree.chains:
        MiJt, _ = linalg.ldl_solve(cm.M, cm.J.T)
        out.append(linalg.small_inverse(linalg.sym_jmj(cm.J, MiJt))[1])
    return out


def _baumgarte_shifts(tree: Tree, baumgarte: ca.SX | None) -> list[ca.SX]:
    """Per chain, 2 alpha c_i' + beta^2 c_i (zero for an unconstrained chain or without baumgarte)."""
    m = tree.mech.dim
    out = [ca.SX.zeros(m, 1) for _ in tree.chains]
    if baumgarte is None:
        return out
    alpha, beta = baumgarte[0], baumgarte[1]
    dX = ca.mtimes(tree.P, tree.dq)
    for i in tree.constrained:
        cm, sl = tree.chains[i], tree.slices[i]
        c = cm.r - tree.a[i]
        cdot = ca.mtimes(cm.J, tree.dq[sl]) - ca.mtimes(tree.G[i], dX)
        out[i] = 2.0 * alpha * cdot + beta * beta * c
    return out
