"""The chapter's SCDD, steps 1-5 (docs/method.md section 3), as a function of lagged independent
accelerations ``ddq_lagged``; fed the exact ones it returns them unchanged.

2. Tree accelerations from the lagged independent ones through the closure: ddq_L = W ddq_c + w0.
5a. What the chains together must exert on the platform, F_X = M_X X''_L + h_X - E_X' f_ext,
    split among the chains along their force directions s_i (the null space of the passive
    columns of J_i', e.g. a rod's axis): F_X = S f_B with S = [G_1' s_1 ... G_n' s_n], share_i = s_i f_B,i.
3. Virtual passive torques from each chain's passive rows with the lagged accelerations,
    tau_p = (M ddq_L + h + K q + D dq)_p + J_p' share, and the drive-torque difference
    d_tau_a = (dq_p/dq_a)' tau_p [38] (elastic coordinates held).
4. f_hat_i = J_ap^-T [d_tau_a,i; -tau_p,i] [39].
5. f_i = f_hat_i + share_i [40, 41].
1. Each chain on its own with the drive torques and f_i: q''_i = M_i^-1 (tau_i - h_i - K q - D dq - J_i' f_i);
   the platform from its own equation, M_X X'' = E_X' f_ext - h_X + sum G_i' f_i.
"""

from __future__ import annotations

import casadi as ca

from ..symbolic import linalg
from ..symbolic.closure import Tree


def force_direction(J_p: ca.SX, m: int) -> ca.SX:
    """A vector s with J_p' s = 0 (J_p: m x (m-1)); unnormalised, its scale cancels."""
    if m == 2:
        return ca.vertcat(-J_p[1, 0], J_p[0, 0])
    if m == 3:
        return ca.cross(J_p[:, 0], J_p[:, 1])
    raise ValueError(f"force direction for dim {m}")


def forward(tree: Tree) -> dict[str, object]:
    """Tree accelerations, cut forces and condition estimates from lagged accelerations."""
    mech = tree.mech
    m = mech.dim
    nc = len(tree.ind)
    ddq_c = ca.SX.sym("ddq_lagged", nc)
    W, w0, conds = tree.projection()
    ddq_L = ca.mtimes(W, ddq_c) + w0  # step 2
    X_acc = ca.mtimes(tree.P, ddq_L) + tree.Pdot_dq
    F_X = ca.mtimes(tree.M_X, X_acc) + tree.h_X - ca.mtimes(tree.E_X.T, tree.f_ext)
    s_dirs = []
    for cm in tree.chains:
        rows = cm.chain.indices("passive")
        s_dirs.append(force_direction(cm.J[:, rows], m))
    S = ca.horzcat(*[ca.mtimes(G.T, s) for G, s in zip(tree.G, s_dirs, strict=True)])
    f_B, c_s = linalg.block_inverse_solve(S, F_X)  # step 5a
    conds += c_s
    # dq_p/dq_a with the elastic coordinates held: W's columns of the kinematic independent ones.
    kin = [k for k, i in enumerate(tree.ind) if i not in tree.elastic]
    D = W[tree.actuated, kin]
    passive = [k for k, c in enumerate(mech.coordinates) if k in _passive(tree)]
    dqp_dqa_T, c_d = linalg.block_inverse_solve(D.T, W[passive, kin].T)  # (dq_p/dq_a)' = D^-T Wp'
    conds += c_d
    tau_p_all = []
    parts = []
    for i, (cm, sl) in enumerate(zip(tree.chains, tree.slices, strict=True)):
        share = s_dirs[i] * f_B[i]
        p_rows = cm.chain.indices("passive")
        resid = ca.mtimes(cm.M, ddq_L[sl]) + cm.h + cm.spring
        tau_p = resid[p_rows] + ca.mtimes(cm.J[:, p_rows].T, share)  # step 3
        tau_p_all.append(tau_p)
        parts.append((cm, sl, share, p_rows, tau_p))
    d_tau_a = ca.mtimes(dqp_dqa_T, ca.vertcat(*tau_p_all))
    ddq = ca.SX.zeros(tree.nq, 1)
    forces = []
    platform_rhs = ca.mtimes(tree.E_X.T, tree.f_ext) - tree.h_X
    for i, (cm, sl, share, p_rows, tau_p) in enumerate(parts):
        a_rows = cm.chain.indices("actuated")
        rows = a_rows + p_rows
        inv, c_j = linalg.small_inverse(cm.J[:, rows].T)  # step 4
        conds.append(c_j)
        f_i = ca.mtimes(inv, ca.vertcat(d_tau_a[i], -tau_p)) + share  # step 5
        tau_i = ca.SX.zeros(cm.chain.n, 1)
        tau_i[a_rows[0]] = tree.tau[i]
        sol, c_m = linalg.ldl_solve(cm.M, tau_i - cm.h - cm.spring - ca.mtimes(cm.J.T, f_i))  # step 1
        conds.append(c_m)
        ddq[sl] = sol
        forces.append(f_i)
        platform_rhs = platform_rhs + ca.mtimes(tree.G[i].T, f_i)
    if tree.x_slice:
        ddX, c_x = linalg.ldl_solve(tree.M_X, platform_rhs)
        ddq[tree.x_slice] = ddX
        conds.append(c_x)
    return {"ddq": ddq, "f_cut": ca.vertcat(*forces), "cond": ca.vertcat(*conds),
            "extra_inputs": [("ddq_lagged", ddq_c, "lagged independent accelerations (the loop's input)")]}


def _passive(tree: Tree) -> list[int]:
    roles = [j.role for c in tree.mech.chains for j in c.joints]
    return [k for k, r in enumerate(roles) if r == "passive"]
