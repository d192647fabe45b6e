"""The tree (all chains, cut at the platform) and its closure constraints.

``build_tree`` gathers the chain models, the platform's position X(q) and dynamics, the
closure constraints c(q) = r_i(q_i) - a_i(X) = 0, and the L-D'A projection
dq = W dq_c, ddq = W ddq_c + w0 onto the independent coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca

from . import linalg
from .chain import ChainModel, chain_model
from .mechanism.parts import Mechanism


@dataclass
class Tree:
    """Symbolic tree quantities shared by every method (all SX)."""

    mech: Mechanism
    q: ca.SX
    dq: ca.SX
    tau: ca.SX
    f_ext: ca.SX
    chains: list[ChainModel]
    slices: list[list[int]]
    X: ca.SX
    P: ca.SX
    Pdot_dq: ca.SX
    M_X: ca.SX
    h_X: ca.SX
    G: list[ca.SX]
    g_vp: list[ca.SX]
    actuated: list[int]
    elastic: list[int]
    ind: list[int]
    dep: list[int]
    c: ca.SX = field(default=None)  # type: ignore[assignment]
    C: ca.SX = field(default=None)  # type: ignore[assignment]
    Cdot_dq: ca.SX = field(default=None)  # type: ignore[assignment]

    @property
    def nq(self) -> int:
        """Number of tree coordinates."""
        return int(self.q.numel())

    def tree_mass_bias(self) -> tuple[ca.SX, ca.SX]:
        """M_t and h_t of the whole tree, platform included; h_t holds springs too."""
        nq = self.nq
        Mt = ca.SX.zeros(nq, nq)
        ht = ca.SX.zeros(nq, 1)
        for cm, sl in zip(self.chains, self.slices, strict=True):
            Mt[sl, sl] = cm.M
            ht[sl] = cm.h + cm.spring
        Mt += linalg.sym_product(self.P, self.M_X)
        ht += ca.mtimes(self.P.T, ca.mtimes(self.M_X, self.Pdot_dq) + self.h_X)
        return Mt, ht

    def applied(self) -> ca.SX:
        """Generalized applied forces on the tree: drive torques and the external force."""
        Q = ca.SX.zeros(self.nq, 1)
        Q[self.actuated] = self.tau
        return Q + ca.mtimes(self.P.T, self.f_ext)

    def projection(self) -> tuple[ca.SX, ca.SX, list[ca.SX]]:
        """W (nq x nc), w0 (the ddq offset from velocity products) and the conditions."""
        Cd = self.C[:, self.dep]
        Cc = self.C[:, self.ind]
        nc = len(self.ind)
        rhs = ca.horzcat(-Cc, -self.Cdot_dq)
        sol, conds = linalg.block_inverse_solve(Cd, rhs)
        W = ca.SX.zeros(self.nq, nc)
        w0 = ca.SX.zeros(self.nq, 1)
        for k, i in enumerate(self.ind):
            W[i, k] = 1.0
        W[self.dep, :] = sol[:, :nc]
        w0[self.dep] = sol[:, nc]
        return W, w0, conds


def build_tree(mech: Mechanism) -> Tree:
    """Symbols and chain models for a mechanism, with its closure constraints."""
    nq = sum(c.n for c in mech.chains)
    q = ca.SX.sym("q", nq)
    dq = ca.SX.sym("dq", nq)
    tau = ca.SX.sym("tau", len(mech.actuated))
    f_ext = ca.SX.sym("f_ext", mech.n_ext)
    chains, slices, start = [], [], 0
    for ch in mech.chains:
        sl = list(range(start, start + ch.n))
        chains.append(chain_model(ch, mech.gravity, q[sl], dq[sl], mech.dim))
        slices.append(sl)
        start += ch.n
    names = mech.coordinates
    roles = [j.role for c in mech.chains for j in c.joints]
    missing = [n for n in mech.independent if n not in names]
    if missing:
        raise ValueError(f"{mech.name}: independent coordinates {missing} are not tree coordinates")
    ind = [names.index(n) for n in mech.independent]
    dep = [k for k in range(nq) if k not in ind]
    tree = Tree(mech, q, dq, tau, f_ext, chains, slices, *_platform(mech, chains, slices, nq),
                actuated=[k for k, r in enumerate(roles) if r == "actuated"],
                elastic=[k for k, r in enumerate(roles) if r == "elastic"], ind=ind, dep=dep)
    _constraints(tree)
    return tree


def _embed(t_cols: list[int], nq: int, J: ca.SX) -> ca.SX:
    """A chain's Jacobian placed in the tree's columns."""
    out = ca.SX(J.shape[0], nq)
    out[:, t_cols] = J
    return out


def _platform(mech: Mechanism, chains: list[ChainModel], slices: list[list[int]], nq: int) -> tuple:
    """X(q), P = dX/dq, P' dq, M_X, h_X and each chain's G_i, g_i = G_i' dX."""
    pf = mech.platform
    m = mech.dim
    if pf.kind != "point":
        raise NotImplementedError(f"platform kind {pf.kind!r}")
    X = chains[0].r
    P = _embed(slices[0], nq, chains[0].J)
    Pdot_dq = chains[0].Jdot_dq
    M_X = pf.mass * ca.SX.eye(m)
    h_X = -pf.mass * ca.vertcat(*mech.gravity[:m])
    G = [ca.SX.eye(m) for _ in chains]
    g_vp = [ca.SX.zeros(m, 1) for _ in chains]
    return X, P, Pdot_dq, M_X, h_X, G, g_vp


def _constraints(tree: Tree) -> None:
    """c = r_i - a_i(X) for every chain whose cut is not X itself (point platform: i > 1),
    with its Jacobian and velocity-product term from the chains' own (no differentiation)."""
    nq = tree.nq
    parts, jac, vp = [], [], []
    for cm, sl in zip(tree.chains[1:], tree.slices[1:], strict=True):
        parts.append(cm.r - tree.X)
        jac.append(_embed(sl, nq, cm.J) - tree.P)
        vp.append(cm.Jdot_dq - tree.Pdot_dq)
    tree.c = ca.vertcat(*parts)
    tree.C = ca.vertcat(*jac)
    tree.Cdot_dq = ca.vertcat(*vp)
