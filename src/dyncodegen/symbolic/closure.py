"""The tree (all chains, cut at the platform) and its closure constraints.

``build_tree`` gathers the chain models, the platform's coordinates X(q) and dynamics, the
closure constraints c(q) = r_i(q_i) - a_i(X) = 0 with their Jacobian and velocity-product
term (from the chains' own, never by differentiation), and the L-D'A projection
dq = W dq_c, ddq = W ddq_c + w0 onto the independent coordinates.

Platforms: a ``point`` has no coordinates (X is chain 1's cut point, every other chain's cut
point is held to it); other kinds are a body with coordinates of their own at the end of the
tree, modelled by ``chain.py`` as a chain of prismatic and revolute joints.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca

from ..mechanism.parts import Loop, MechanismDef, validate
from . import linalg
from .chain import ChainModel, chain_model

# Rows of the platform origin's 6-row twist Jacobian (linear, then angular) that f_ext acts on.
_LOAD_ROWS = {"fx": 0, "fy": 1, "fz": 2, "mx": 3, "my": 4, "mz": 5}


@dataclass
class Tree:
    """Symbolic tree quantities shared by every method (all SX).

    X (nX) are the platform coordinates, P = dX/dq (nX x nq), Pdot_dq = P' dq; M_X, h_X the
    platform's mass matrix and bias (gravity included) in X; E_X (nf x nX) maps f_ext to
    generalized forces E_X' f_ext on X. Per chain i: a_i(X) the point its cut point is held
    to, G_i = da_i/dX and g_i = G_i' dX.
    """

    mech: MechanismDef
    q: ca.SX
    dq: ca.SX
    tau: ca.SX
    f_ext: ca.SX
    chains: list[ChainModel]
    slices: list[list[int]]
    x_slice: list[int]
    X: ca.SX
    P: ca.SX
    Pdot_dq: ca.SX
    M_X: ca.SX
    h_X: ca.SX
    E_X: ca.SX
    a: list[ca.SX]
    G: list[ca.SX]
    g_vp: list[ca.SX]
    potential_X: ca.SX
    actuated: list[int]
    elastic: list[int]
    ind: list[int]
    dep: list[int]
    constrained: list[int] = field(default_factory=list)
    groups: list[int] = field(default_factory=list)  # rows of c per closure: each held chain, then each loop
    c: ca.SX = field(default=None)  # type: ignore[assignment]
    C: ca.SX = field(default=None)  # type: ignore[assignment]
    Cdot_dq: ca.SX = field(default=None)  # type: ignore[assignment]

    @property
    def nq(self) -> int:
        """Number of tree coordinates."""
        return int(self.q.numel())

    @property
    def E(self) -> ca.SX:
        """f_ext's map to generalized forces on the tree: Q = E' f_ext."""
        return ca.mtimes(self.E_X, self.P)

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
        """Generalized applied forces on the tree: drive torques and the external load."""
        Q = ca.SX.zeros(self.nq, 1)
        Q[self.actuated] = self.tau
        return Q + ca.mtimes(self.E.T, self.f_ext)

    def projection(self) -> tuple[ca.SX, ca.SX, list[ca.SX]]:
        """W (nq x nc), w0 (the ddq offset from velocity products) and the conditions (none for a serial
        mechanism, where W = 1 and w0 = 0)."""
        if not self.dep:
            return ca.SX.eye(self.nq), ca.SX.zeros(self.nq, 1), []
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


def build_tree(mech: MechanismDef) -> Tree:
    """Symbols and chain models for a mechanism, with its closure constraints."""
    validate(mech)
    n_chain = sum(c.n for c in mech.chains)
    nx = len(mech.platform.coordinates)
    nq = n_chain + nx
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
    roles = [j.role for c in mech.chains for j in c.joints] + ["platform"] * nx
    missing = [n for n in mech.independent if n not in names]
    if missing:
        raise ValueError(f"{mech.name}: independent coordinates {missing} are not tree coordinates")
    ind = [names.index(n) for n in mech.independent]
    dep = [k for k in range(nq) if k not in ind]
    x_slice = list(range(n_chain, nq))
    pf = _platform(mech, chains, slices, x_slice, q, dq)
    tree = Tree(mech, q, dq, tau, f_ext, chains, slices, x_slice, *pf,
                actuated=[k for k, r in enumerate(roles) if r == "actuated"],
                elastic=[k for k, r in enumerate(roles) if r == "elastic"], ind=ind, dep=dep)
    _constraints(tree)
    return tree


def _embed(t_cols: list[int], nq: int, J: ca.SX) -> ca.SX:
    """A Jacobian over some tree coordinates placed in the tree's columns."""
    out = ca.SX(J.shape[0], nq)
    out[:, t_cols] = J
    return out


def _platform(mech: MechanismDef, chains: list[ChainModel], slices: list[list[int]], x_slice: list[int],
              q: ca.SX, dq: ca.SX) -> tuple:
    """X, P, P' dq, M_X, h_X, E_X, then per chain a_i, G_i, g_i, and the platform's potential."""
    pf = mech.platform
    m = mech.dim
    nq = int(q.numel())
    grav = ca.vertcat(*mech.gravity)
    if pf.kind == "point":
        X = chains[0].r
        P = _embed(slices[0], nq, chains[0].J)
        M_X = pf.mass * ca.SX.eye(m)
        h_X = -pf.mass * grav[:m]
        n = len(chains)
        return (X, P, chains[0].Jdot_dq, M_X, h_X, ca.SX.eye(m), [X] * n, [ca.SX.eye(m)] * n,
                [ca.SX.zeros(m, 1)] * n, -pf.mass * ca.dot(grav[:m], X))
    if len(pf.attachments) != len(chains):
        raise ValueError(f"{mech.name}: the platform has {len(pf.attachments)} attachment points "
                         f"for {len(chains)} chains")
    body = chain_model(pf.as_chain(), mech.gravity, q[x_slice], dq[x_slice], 3)
    P = _embed(x_slice, nq, ca.SX.eye(len(x_slice)))
    twist = body.twist_jacobian()
    E_X = ca.vertcat(*[twist[_LOAD_ROWS[name], :] for name in mech.loads])
    a, G, g = [], [], []
    for att in pf.attachments:
        r, J, acc = body.point(att, m)
        a.append(r)
        G.append(J)
        g.append(acc)
    return (q[x_slice], P, ca.SX.zeros(len(x_slice), 1), body.M, body.h, E_X, a, G, g, body.potential)


def _constraints(tree: Tree) -> None:
    """c_i = r_i - a_i(X), C_i = J_i - G_i P, C_i' dq = J_i' dq_i - (G_i P' dq + g_i), for every
    chain whose cut point is not X itself (a point platform skips chain 1)."""
    nq = tree.nq
    skip_first = tree.mech.platform.kind == "point"
    parts, jac, vp = [], [], []
    for i, (cm, sl) in enumerate(zip(tree.chains, tree.slices, strict=True)):
        if skip_first and i == 0:
            continue
        tree.constrained.append(i)
        parts.append(cm.r - tree.a[i])
        jac.append(_embed(sl, nq, cm.J) - ca.mtimes(tree.G[i], tree.P))
        vp.append(cm.Jdot_dq - ca.mtimes(tree.G[i], tree.Pdot_dq) - tree.g_vp[i])
        tree.groups.append(int(parts[-1].numel()))
    for lp in tree.mech.loops:
        c, C, vp_ = _loop(tree.chains[lp.chain], lp)
        parts.append(c)
        jac.append(_embed(tree.slices[lp.chain], nq, C))
        vp.append(vp_)
        tree.groups.append(len(lp.axes))
    if not parts:  # a serial mechanism (one chain, a point at its tip): no closure
        tree.c, tree.C, tree.Cdot_dq = ca.SX(0, 1), ca.SX(0, nq), ca.SX(0, 1)
        return
    tree.c, tree.C, tree.Cdot_dq = _drop_redundant(tree, ca.vertcat(*parts), ca.vertcat(*jac), ca.vertcat(*vp))


def _closure_name(tree: Tree, g: int) -> str:
    """The g-th closure of tree.groups in words: a held chain, then the loops."""
    if g < len(tree.constrained):
        return f"chain {tree.constrained[g] + 1}'s hold on the platform"
    return f"loop {tree.mech.loops[g - len(tree.constrained)].name}"


def _drop_redundant(tree: Tree, c: ca.SX, C: ca.SX, vp: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """The closure without its rows that are redundant by construction: a row that no coordinate moves and
    that holds identically (a planar closure written with three rows has one), so that no method has to
    regularise it at run time; ``tree.groups`` follows. A row that no coordinate moves but that does not
    hold cannot be closed: refused."""
    keep, groups, start = [], [], 0
    for g, n in enumerate(tree.groups):
        kept = 0
        for r in range(start, start + n):
            moved = any(not C[r, k].is_zero() for k in range(C.shape[1]))
            if moved:
                keep.append(r)
                kept += 1
            elif not c[r].is_zero():
                raise ValueError(f"{tree.mech.name}: row {r - start} of {_closure_name(tree, g)} does not depend on "
                                 f"any coordinate and does not hold ({c[r]} = 0): the mechanism cannot close")
        groups.append(kept)  # kept even when empty: the groups stay one per closure, in order
        start += n
    tree.groups = groups
    return c[keep], C[keep, :], vp[keep]


def _loop(cm: ChainModel, lp: Loop) -> tuple[ca.SX, ca.SX, ca.SX]:
    """A loop's c, C (over the chain's coordinates) and C' dq, in the axes of its frame f.

    With d = x_a - x_b (world) and R, w, al the frame's rotation, angular velocity and velocity-product
    angular acceleration: c = R' d, c' = R' (d' + d x w), and the velocity-product part of c'' is
    R' (d''_vp - al x d - 2 w x d' + w x (w x d)); the rows ``axes`` are kept. d x w adds d's
    cross-product matrix times the frame's angular Jacobian to C, so C is c's exact Jacobian also off
    the closed pose (where Newton's assembly works)."""
    xa, Ja, aa = cm.point_on(lp.joint_a, lp.point_a)
    xb, Jb, ab = cm.point_on(lp.joint_b, lp.point_b)
    d, Jd = xa - xb, Ja - Jb
    rows = list(lp.axes)
    if lp.frame < 0:
        return d[rows], Jd[rows, :], (aa - ab)[rows]
    R, (_p, _z, w, al, _a, _b) = cm.rotations[lp.frame], cm.frames[lp.frame]
    Rt = R.T
    C = ca.mtimes(Rt, Jd + ca.mtimes(ca.skew(d), cm.angular_jacobian(lp.frame)))
    dd = ca.mtimes(Jd, cm.dq)
    vp = ca.mtimes(Rt, aa - ab - ca.cross(al, d) - 2.0 * ca.cross(w, dd) + ca.cross(w, ca.cross(w, d)))
    return ca.mtimes(Rt, d)[rows], C[rows, :], vp[rows]
