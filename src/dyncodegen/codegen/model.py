"""A recipe's symbolic model: every CasADi function that will be emitted, with its docs.

This is the one place that decides which functions exist and what they check, so the
code generator, the op counter and the Python runtime read the same description.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import partial
from typing import Any

import casadi as ca

from ..mechanism.binding import Binding
from ..mechanism.parts import MechanismDef
from ..methods import DOCS, METHODS, STABILISED, refusal
from ..methods.kkt import delassus_condition
from ..methods.lda import mass_matrix
from ..methods.scdd import chain_conditions as scdd_chain_conditions
from ..recipe import Recipe
from ..symbolic import linalg
from ..symbolic.closure import Tree, build_tree
from ..symbolic.regressor import standard_tree, tree_regressor


@dataclass(frozen=True)
class Port:
    """One input or output of a function: its name, length and meaning."""

    name: str
    size: int
    doc: str


@dataclass
class FunctionSpec:
    """A CasADi function to emit plus what the C wrapper checks on its outputs.

    ``check`` maps an output name to a kind: ``cond`` (each entry must lie in
    [0, COND_MAX]), ``rank`` (in [0, RANK_MAX]), ``margin`` (each entry must be > 0), ``closure``
    (entry 0 must be <= CLOSURE_TOL * entry 1).

    What the emitter makes of a function follows from its flags, never from its name: ``role``
    (one of ROLES), ``method`` (the method a forward function computes), ``direct`` (it computes
    the accelerations from the state, torques and load alone; the lagged SCDD also takes its loop's
    input), ``pair`` (its batch gets a kernel that takes two states at once, interleaved), ``trig``
    (it gets a kernel that reads sin and cos of q, which the tree-state simulator supplies).
    """

    name: str
    function: ca.Function
    inputs: list[Port]
    outputs: list[Port]
    doc: str
    check: dict[str, str] = field(default_factory=dict)
    lean: ca.Function | None = None
    role: str = "other"
    method: str | None = None
    direct: bool = False
    pair: bool = False
    trig: bool = False

    def __post_init__(self) -> None:
        if self.role not in ROLES:
            raise ValueError(f"{self.name}: role {self.role!r} is not one of {', '.join(ROLES)}")


# What a generated function is for: a direct method's forward dynamics, the Baumgarte-stabilised
# forward function of the tree-state simulator, or one of the other functions of every model.
ROLES = ("forward", "stabilised", "inverse", "regressor", "assemble", "closure_error", "mass_matrix",
         "spring_matrices", "energy", "conditioning", "other")


@dataclass
class SymbolicModel:
    """Everything generated for one recipe."""

    mech: MechanismDef
    tree: Tree
    functions: dict[str, FunctionSpec]
    methods: list[str]
    binding: Binding | None = None  # the runtime parameters every function takes last, or None


def _function(name: str, inputs: list[tuple[Port, ca.SX]], outputs: list[tuple[Port, ca.SX]],
              doc: str, check: dict[str, str] | None = None, optional: tuple[str, ...] = (),
              tail: Sequence[tuple[Port, ca.SX]] = (), **flags: Any) -> FunctionSpec:
    """A CasADi function over dense outputs after common-subexpression elimination.

    ``tail``: inputs every function of the model takes last (the runtime parameters p).

    Outputs named in ``optional`` may be left out by the caller; when dropping them saves at
    least 5 % of the operations, a ``lean`` variant that writes zeros there is made too.
    ``flags``: role, method, direct, pair, trig (FunctionSpec); the role defaults to the name when that
    is one of ROLES, else "other".
    """
    inputs = [*inputs, *tail]

    def make(fname: str, exprs: list[ca.SX]) -> ca.Function:
        return ca.Function(fname, [e for _, e in inputs], ca.cse([ca.densify(e) for e in exprs]),
                           [p.name for p, _ in inputs], [p.name for p, _ in outputs])

    fn = make(name, [e for _, e in outputs])
    lean = None
    if optional:
        lean = make(name + "_lean", [ca.SX.zeros(e.shape) if p.name in optional else e for p, e in outputs])
        if lean.n_instructions() > 0.95 * fn.n_instructions():
            lean = None
    flags.setdefault("role", name if name in ROLES else "other")
    return FunctionSpec(name, fn, [p for p, _ in inputs], [p for p, _ in outputs], doc, check or {}, lean, **flags)


def build_model(mech: MechanismDef, methods: list[str], bound: tuple[ca.SX, Binding] | None = None) -> SymbolicModel:
    """All functions of a mechanism: forward per method, inverse, assemble, closure, ...

    ``bound``: the runtime parameters (the symbols p the parts hold, and their binding); every function
    then takes p as its last input."""
    t = build_tree(mech)
    tail = [] if bound is None else [(Port("p", bound[1].size, "runtime parameters, in the order of the "
                                                             "header's list"), bound[0])]
    fn = partial(_function, tail=tail)
    nq, nu, nf, nc = t.nq, len(mech.actuated), mech.n_ext, len(mech.independent)
    n_cut = len(mech.chains) * mech.dim
    p_q = Port("q", nq, "tree coordinates")
    p_dq = Port("dq", nq, "tree coordinate rates")
    p_tau = Port("tau", nu, "drive torques/forces on the actuated coordinates")
    p_f = Port("f_ext", nf, "external force on the end effector/platform")
    fns: dict[str, FunctionSpec] = {}
    for meth in methods:
        out = METHODS[meth](t)
        cond = out["cond"]
        extra = [(Port(n, int(sym.numel()), doc), sym) for n, sym, doc in out.get("extra_inputs", [])]
        fns[f"forward_{meth}"] = fn(
            f"forward_{meth}", [(p_q, t.q), (p_dq, t.dq), (p_tau, t.tau), (p_f, t.f_ext)] + extra,
            [(Port("ddq", nq, "tree accelerations"), out["ddq"]),
             (Port("f_cut", n_cut, "force each chain exerts on the end effector, stacked"), out["f_cut"]),
             (Port("cond", int(cond.numel()), "condition estimates of the inverted matrices"), cond)],
            DOCS[meth], {"cond": "cond"}, optional=("f_cut",), role="forward", method=meth, direct=not extra,
            pair=True, trig=True)
    # the tree-state simulation's stabilised variants (a serial arm has no closure to stabilise)
    for meth in [m for m in methods if m in STABILISED and t.C.shape[0]]:
        bg = ca.SX.sym("baumgarte", 2)
        out = STABILISED[meth](t, bg)
        cond, checks = out["cond"], {"cond": "cond"}
        outs = [(Port("ddq", nq, "tree accelerations"), out["ddq"]),
                (Port("f_cut", n_cut, "force each chain exerts on the end effector, stacked"), out["f_cut"])]
        if "rank" in out:  # a method's estimate held to RANK_MAX (kkt's C M^-1 C'), not only to COND_MAX
            outs.append((Port("rank", 1, "estimate of C M^-1 C' (<= RANK_MAX: away from a rank loss of C)"),
                         out["rank"]))
            checks["rank"] = "rank"
        outs.append((Port("cond", int(cond.numel()), "condition estimates"), cond))
        fns[f"forward_{meth}_stab"] = fn(
            f"forward_{meth}_stab", [(p_q, t.q), (p_dq, t.dq), (p_tau, t.tau), (p_f, t.f_ext),
                                     (Port("baumgarte", 2, "Baumgarte gains [alpha, beta] in 1/s"), bg)],
            outs,
            f"{DOCS[meth].split(':')[0]} with Baumgarte stabilisation c'' + 2 alpha c' + beta^2 c = 0 of the closure"
            + ("; refuses (ERR_SINGULAR) where its estimate of C M^-1 C' passes RANK_MAX" if "rank" in out else ""),
            checks, optional=("f_cut",), role="stabilised", method=meth, trig=True)
    fns["inverse"] = _inverse(t, p_q, p_dq, p_f, tail)
    fns["regressor"] = _regressor(mech, tail)
    fns["assemble"] = _assemble(t, nc, tail, bound)
    fns["closure_error"] = fn(
        "closure_error", [(p_q, t.q)],
        [(Port("err", 1, "largest distance between a chain's cut point and its platform point"),
          _closure_distance(t))], "closure error")
    W, _, conds = t.projection()
    fns["mass_matrix"] = fn(
        "mass_matrix", [(p_q, t.q)],
        [(Port("Mc", nc * nc, "projected mass matrix W' M W on the independent coordinates, "
                              "column-major"), ca.vec(mass_matrix(t))),
         (Port("cond", len(conds), "condition estimates"), ca.vertcat(*conds))],
        "L-D'A mass matrix", {"cond": "cond"})
    cond_fn = _conditioning(t, p_q, tail)
    if cond_fn is not None:  # a serial arm inverts nothing that a pose can make singular
        fns["conditioning"] = cond_fn
    Kc, Dc = _independent_spring(t)
    fns["spring_matrices"] = fn(
        "spring_matrices", [(p_q, t.q)],
        [(Port("K", nc * nc, "stiffness on the independent coordinates, column-major"), ca.vec(Kc)),
         (Port("D", nc * nc, "damping on the independent coordinates, column-major"), ca.vec(Dc))],
        "stiffness and damping on the independent coordinates (the IMEX integrator's implicit part)")
    dX = ca.mtimes(t.P, t.dq)
    kin = sum(c.kinetic for c in t.chains) + 0.5 * ca.dot(dX, ca.mtimes(t.M_X, dX))
    pot = sum(c.potential for c in t.chains) + t.potential_X
    fns["energy"] = fn(
        "energy", [(p_q, t.q), (p_dq, t.dq)],
        [(Port("energy", 2, "kinetic, potential (gravity and springs) energy"), ca.vertcat(kin, pot))],
        "energy")
    return SymbolicModel(mech, t, fns, list(methods), bound[1] if bound else None)


def recipe_model(recipe: Recipe, methods: list[str] | None = None) -> SymbolicModel:
    """The symbolic model of a recipe: its parts built with symbols for the runtime parameters, if it has
    any (``Recipe.bound_parts``)."""
    bound = recipe.bound_parts()
    methods = recipe.methods if methods is None else methods
    if bound is None:
        return build_model(recipe.mechanism_parts(), methods)
    mech, p, binding = bound
    return build_model(mech, methods, (p, binding))


def _independent_spring(t: Tree) -> tuple[ca.SX, ca.SX]:
    """K and D with the spring forces -K q - D dq acting on the independent coordinates.

    The elastic coordinates are independent ones, so W' (K q + D dq) on the tree is the
    independent block of K and D; refused if a spring touches a dependent coordinate.
    """
    spring = ca.vertcat(*[cm.spring for cm in t.chains], ca.SX.zeros(len(t.x_slice), 1))
    Kt, Dt = ca.jacobian(spring, t.q), ca.jacobian(spring, t.dq)
    for name, M in (("stiffness", Kt), ("damping", Dt)):
        for k in t.dep:
            if M[k, :].nnz() or M[:, k].nnz():
                raise ValueError(f"{t.mech.name}: {name} acts on the dependent coordinate "
                                 f"{t.mech.coordinates[k]}; springs must sit on independent coordinates")
    return Kt[t.ind, t.ind], Dt[t.ind, t.ind]


COND_UNBOUNDED = 1e300  # what ``conditioning`` reports at or past a rank loss (an infinite, NaN or negative estimate)


def _conditioning(t: Tree, p_q: Port, tail: Sequence[tuple[Port, ca.SX]]) -> FunctionSpec | None:
    """The condition estimates each method compares with COND_MAX, at a pose, whichever method runs: lda's of
    its dependent block of C (per independent block), scdd's of each chain's J M^-1 J', kkt's of C M^-1 C'.
    A method that inverts nothing here (lda and kkt on a serial arm) or does not apply (scdd where
    ``methods.refusal`` says so) has no output. Unlike the forward functions, it reports a large estimate
    instead of refusing; an estimate that is infinite, NaN or negative (a factorisation that found the
    matrix singular) reads COND_UNBOUNDED. None when no method inverts anything (a serial arm)."""
    groups = {"lda": t.projection()[2],
              "scdd": [] if refusal("scdd", t.mech) else scdd_chain_conditions(t),
              "kkt": [c for c in [delassus_condition(t)] if c is not None]}
    docs = {"lda": "lda: its dependent block of the closure Jacobian C, per independent block",
            "scdd": "scdd: each chain's J_i M_i^-1 J_i', chain by chain",
            "kkt": "kkt: the Delassus matrix C M^-1 C'"}
    outs = []
    for name, conds in groups.items():
        if conds:
            v = ca.vertcat(*conds)
            clean = ca.if_else(v >= 0, ca.fmin(v, COND_UNBOUNDED), COND_UNBOUNDED)
            outs.append((Port(name, len(conds), docs[name]), clean))
    if not outs:
        return None
    return _function("conditioning", [(p_q, t.q)], outs, "condition estimates of every method's inverted matrices, "
                     "reported (not refused) up to 1e300", tail=tail)


def _closure_distance(t: Tree) -> ca.SX:
    starts = [sum(t.groups[:k]) for k in range(len(t.groups))]
    d = [ca.norm_2(t.c[a:a + n]) for a, n in zip(starts, t.groups, strict=True)]
    if not d:  # a serial mechanism: nothing to close
        return ca.SX(0.0)
    out = d[0]
    for e in d[1:]:
        out = ca.fmax(out, e)
    return out


def _drive_solve(t: Tree, tree_forces: Any) -> tuple[ca.SX, list[ca.SX]]:
    """The drive torques and elastic rows [tau; r_e] that balance generalized tree forces
    (columns of ``tree_forces``): solves W' [S_a S_e] [tau; r_e] = W' tree_forces, S_a and S_e
    selecting the actuated and elastic coordinates; with the conditions of W's solve and this one."""
    W, _, w_conds = t.projection()
    sel = t.actuated + t.elastic
    S = ca.SX.zeros(t.nq, len(sel))
    for k, i in enumerate(sel):
        S[i, k] = 1.0
    E = ca.mtimes(W.T, S)
    sol, conds = linalg.block_inverse_solve(E, tree_forces(W))
    return sol, w_conds + conds  # W itself comes from a solve that degenerates at singular poses


def _closure_rows(t: Tree, ddq: ca.SX) -> ca.SX:
    """The acceleration-level closure residual |C ddq + C' dq|_inf and its scale."""
    acc = ca.mtimes(t.C, ddq) + t.Cdot_dq
    scale = 1.0 + ca.norm_inf(ca.fabs(t.C) @ ca.fabs(ddq)) + ca.norm_inf(t.Cdot_dq)
    return ca.vertcat(ca.norm_inf(acc), scale)


def _inverse(t: Tree, p_q: Port, p_dq: Port, p_f: Port, tail: Sequence[tuple[Port, ca.SX]]) -> FunctionSpec:
    """Drive torques (and the elastic rows' residual) that produce given accelerations.

    Solves W' [S_a S_e] [tau; r_e] = W' (M_t ddq + h_t - P' f_ext); r_e is the generalized
    force the elastic coordinates would need (zero when ddq came from ``forward``).
    """
    ddq = ca.SX.sym("ddq", t.nq)
    Mt, ht = t.tree_mass_bias()
    sol, conds = _drive_solve(t, lambda W: ca.mtimes(W.T, ca.mtimes(Mt, ddq) + ht - ca.mtimes(t.E.T, t.f_ext)))
    nu, ne = len(t.actuated), len(t.elastic)
    return _function(
        "inverse", [(p_q, t.q), (p_dq, t.dq), (Port("ddq", t.nq, "tree accelerations"), ddq), (p_f, t.f_ext)],
        [(Port("tau", nu, "drive torques/forces"), sol[:nu]),
         (Port("residual", ne, "generalized force the elastic rows would need"), sol[nu:]),
         (Port("closure", 2, "acceleration-level closure residual and its scale"), _closure_rows(t, ddq)),
         (Port("cond", len(conds), "condition estimates"), ca.vertcat(*conds))],
        "inverse dynamics of the closed mechanism", {"closure": "closure", "cond": "cond"}, tail=tail)


def _regressor(mech: MechanismDef, tail: Sequence[tuple[Port, ca.SX]]) -> FunctionSpec:
    """The closed mechanism's inverse dynamics as linear in the standard parameters pi
    (``mechanism.standard``): [tau; r_e] = Y pi + y0, with y0 the external load's share.

    The tree's M_t ddq + h_t is built with a symbol per standard parameter, so it is linear in pi and
    its Jacobian Y_t is free of pi; then [Y, y0] = Z [Y_t, -P' f_ext] with Z = E^-1 W', E = W' [S_a S_e],
    the solve of ``inverse`` (method.md section 9), made once for the nq columns of W' and not per
    parameter. Y is written row-major."""
    t, pi, _specs = standard_tree(mech)
    ddq = ca.SX.sym("ddq", t.nq)
    Yt = tree_regressor(t, pi, ddq)
    n_pi = int(pi.numel())
    Z, conds = _drive_solve(t, lambda W: W.T)  # E^-1 W', nq columns: cheaper than one solve per parameter
    sol = ca.horzcat(ca.mtimes(Z, Yt), -ca.mtimes(Z, ca.mtimes(t.E.T, t.f_ext)))
    nr = len(t.actuated) + len(t.elastic)
    return _function(
        "regressor", [(Port("q", t.nq, "tree coordinates"), t.q), (Port("dq", t.nq, "tree coordinate rates"), t.dq),
                      (Port("ddq", t.nq, "tree accelerations"), ddq),
                      (Port("f_ext", mech.n_ext, "external force on the end effector/platform"), t.f_ext)],
        [(Port("Y", nr * n_pi, "regressor: the drive torques, then the elastic rows, per standard parameter; "
                               "row-major"), ca.vec(sol[:, :n_pi].T)),
         (Port("y0", nr, "the external load's share of the drive torques and elastic rows"), sol[:, n_pi]),
         (Port("closure", 2, "acceleration-level closure residual and its scale"), _closure_rows(t, ddq)),
         (Port("cond", len(conds), "condition estimates"), ca.vertcat(*conds))],
        "the closed mechanism's inverse dynamics, linear in the standard parameters",
        {"closure": "closure", "cond": "cond"}, tail=tail)


NEWTON_ITERATIONS = 8  # from the home pose; quadratic convergence reaches rounding well before
NEWTON_TOL = 1e-10  # largest closure residual (m) an assembled state may keep


def _assemble(t: Tree, nc: int, tail: Sequence[tuple[Port, ca.SX]],
              bound: tuple[ca.SX, Binding] | None) -> FunctionSpec:
    """Tree coordinates and rates from the independent ones, then dq = W dq_ind.

    Position: the builder's closed form where it has one; otherwise Newton's method on the
    dependent coordinates, unrolled for a fixed number of steps from the home pose, with the
    final residual checked (margin = 1 - |c| / NEWTON_TOL must stay > 0).
    """
    mech = t.mech
    qi = ca.SX.sym("q_ind", nc)
    dqi = ca.SX.sym("dq_ind", nc)
    if mech.assemble_closed_form is not None:
        q_list, margins = mech.assemble_closed_form([qi[k] for k in range(nc)])
        q = ca.vertcat(*q_list)
        margin = ca.vertcat(*margins)
    else:
        q, margin = _newton(t, qi, bound)
    W, _, conds = t.projection()
    extra = [bound[0]] if bound else []  # the geometry may be a runtime parameter too
    Wf = ca.Function("W", [t.q, *extra], [W, ca.vertcat(*conds)])
    Wq, cq = Wf(q, *extra)
    return _function(
        "assemble", [(Port("q_ind", nc, "independent coordinates"), qi),
                     (Port("dq_ind", nc, "independent coordinate rates"), dqi)],
        [(Port("q", t.nq, "tree coordinates"), q), (Port("dq", t.nq, "tree coordinate rates"), ca.mtimes(Wq, dqi)),
         (Port("margin", int(margin.numel()), "assembly margins, > 0 where the closure has a solution"), margin),
         (Port("cond", int(cq.numel()), "condition estimates"), cq)],
        "position and velocity closure", {"margin": "margin", "cond": "cond"}, tail=tail)


def home_pose(t: Tree, bound: tuple[ca.SX, Binding] | None = None) -> list[float]:
    """The exact tree coordinates of the home pose, by Newton from the builder's guess (at the runtime
    parameters' defaults, when there are any)."""
    mech = t.mech
    if len(mech.home_guess) != t.nq:
        raise ValueError(f"{mech.name}: home_guess has {len(mech.home_guess)} entries for {t.nq} tree coordinates")
    step = _newton_step_function(t, bound)
    p = [ca.DM(list(bound[1].defaults))] if bound else []
    q = ca.DM(list(mech.home_guess))
    q[t.ind] = ca.DM(list(mech.home))
    for _ in range(50):
        q, err = step(q, *p)
        if float(err) < 1e-14:
            return [float(v) for v in ca.vertsplit(step(q, *p)[0])]
    raise ValueError(f"{mech.name}: the home pose does not assemble from home_guess (residual {float(err):.1e})")


def _newton_step_function(t: Tree, bound: tuple[ca.SX, Binding] | None = None) -> ca.Function:
    """(q[, p]) -> (q after one Newton step on the dependent coordinates, |c(q)|_inf)."""
    sol, _ = linalg.block_inverse_solve(t.C[:, t.dep], t.c)
    q_new = ca.SX(t.q)
    q_new[t.dep] = t.q[t.dep] - sol
    return ca.Function("newton_step", [t.q, *([bound[0]] if bound else [])], [q_new, ca.norm_inf(t.c)])


def _newton(t: Tree, qi: ca.SX, bound: tuple[ca.SX, Binding] | None = None) -> tuple[ca.SX, ca.SX]:
    step = _newton_step_function(t, bound)
    p = [bound[0]] if bound else []
    q = ca.SX(ca.DM(home_pose(t, bound)))
    q[t.ind] = qi
    for _ in range(NEWTON_ITERATIONS):
        q, _err = step(q, *p)
    _, err = step(q, *p)
    return q, 1.0 - err / NEWTON_TOL
