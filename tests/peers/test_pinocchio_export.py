"""The Pinocchio exporter (``dyncodegen.runtime.export``) against things it did not produce.

1. The five-bar recipes: the exported model's forward dynamics equal the hand-built peer
   ``PinFivebar`` at random assembled states, with torques and external forces.
2. Synthetic mechanisms built from parts here, one per platform kind (translational, planar,
   spatial), with unaligned joint axes and rotated placements (so RevoluteUnaligned /
   PrismaticUnaligned and the placement convention are exercised), elastic joints (one chain
   with a coupled 2x2 stiffness) and full inertia tensors. Checked against a plain numpy
   evaluation of what the parts mean (translate by ``origin``, rotate by ``rotation``, then move
   about/along ``axis``; platform pose from the ``Platform`` docstring), closure to second order
   along the computed accelerations, and energy conservation / work balance under RK4.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import root

from dyncodegen.mechanism import BUILDERS
from dyncodegen.mechanism.parts import Body, Chain, Joint, MechanismDef, Platform
from dyncodegen.peers.pinocchio_fivebar import PinFivebar, random_states
from dyncodegen.recipe import load_recipe
from dyncodegen.runtime.export import PinocchioExport, export

pytestmark = [pytest.mark.pin]

EZ = np.array([0.0, 0.0, 1.0])


def rel_err(a: np.ndarray, b: np.ndarray) -> float:
    """max|a - b| / max(1, max|b|)."""
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / max(1.0, float(np.max(np.abs(b)))))


# ---------------------------------------------------------------------------------------------
# 1. five-bar recipes against the independent peer
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["fivebar", "fivebar_elastic"])
def test_fivebar_matches_peer(name: str) -> None:
    recipe = load_recipe(name)
    params, elastic = recipe.parameters, recipe.elastic
    ex = export(recipe.mechanism_parts())
    peer = PinFivebar(params, elastic)
    assert ex.coordinates == peer.names
    assert ex.mech.loads == ("fx", "fy")
    Q, DQ, TAU, F = random_states(50, np.random.default_rng(11), elastic, params)
    worst, worst_tip = 0.0, 0.0
    ie = [ex.coordinates.index(n) for n in ex.mech.elastic]
    for q, dq, tau, f in zip(Q, DQ, TAU, F, strict=True):
        worst = max(worst, rel_err(ex.forward(q, dq, tau, f), peer.forward(q, dq, tau, f)))
        assert ex.closure_error(q) < 1e-12
        worst_tip = max(worst_tip, rel_err(ex.tips(q)[:, :2], np.array(peer.tips(q))))
        passive = ex.passive_forces(q, dq)
        expect = np.zeros(len(q))
        if elastic:
            expect[ie] = -params["c"] * q[ie] - params["d"] * dq[ie]
        np.testing.assert_allclose(ex.from_pin_v(passive), expect, rtol=1e-14, atol=0.0)
        assert np.all(passive[np.setdiff1d(np.arange(len(q)), ex.v_index[ie])] == 0.0)
    assert worst < 1e-9, worst
    assert worst_tip < 1e-14, worst_tip


# ---------------------------------------------------------------------------------------------
# numpy meaning of the parts (complex-capable, for complex-step derivatives)
# ---------------------------------------------------------------------------------------------
def skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def rodrigues(axis: np.ndarray, t: complex | float) -> np.ndarray:
    K = skew(np.asarray(axis, dtype=float))
    return np.eye(3) + np.sin(t) * K + (1.0 - np.cos(t)) * (K @ K)


def walk(chain: Chain, q: np.ndarray) -> tuple[list[tuple[np.ndarray, np.ndarray]], np.ndarray]:
    """World (R, p) of the frame after each joint and the world cut point: for each joint the
    origin (previous frame) is added, then the rotation, then the motion about/along the axis."""
    R, p = np.eye(3), np.zeros(3)
    frames = []
    for joint, qk in zip(chain.joints, q, strict=True):
        p = p + R @ np.array(joint.origin, dtype=float)
        R = R @ np.array(joint.rotation, dtype=float)
        ax = np.array(joint.axis, dtype=float)
        if joint.kind == "prismatic":
            p = p + (R @ ax) * qk
        else:
            R = R @ rodrigues(ax, qk)
        frames.append((R, p))
    return frames, p + R @ np.array(chain.tip, dtype=float)


def platform_pose(kind: str, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The platform pose as the Platform docstring defines it (R = Rx Ry Rz for spatial)."""
    ex_, ey, ez = np.eye(3)
    if kind == "translational":
        return np.eye(3) + 0.0 * x[0], np.array([x[0], x[1], x[2]])
    if kind == "planar":
        return rodrigues(ez, x[2]), np.array([x[0], x[1], 0.0 * x[0]])
    return rodrigues(ex_, x[3]) @ rodrigues(ey, x[4]) @ rodrigues(ez, x[5]), np.array([x[0], x[1], x[2]])


def split(mech: MechanismDef, q: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
    out, k = [], 0
    for c in mech.chains:
        out.append(q[k:k + c.n])
        k += c.n
    return out, q[k:]


def np_platform(mech: MechanismDef, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World (R, p) of the platform frame; a point platform is chain 1's tip (R = I)."""
    qs, x = split(mech, q)
    if mech.platform.kind == "point":
        return np.eye(3) + 0.0 * qs[0][0], walk(mech.chains[0], qs[0])[1]
    return platform_pose(mech.platform.kind, x)


def np_tips_targets(mech: MechanismDef, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    qs, _ = split(mech, q)
    tips = np.array([walk(c, qc)[1] for c, qc in zip(mech.chains, qs, strict=True)])
    if mech.platform.kind == "point":
        return tips, np.array([tips[0]] * len(tips))
    R, p = np_platform(mech, q)
    return tips, np.array([p + R @ np.array(a) for a in mech.platform.attachments])


def np_residual(mech: MechanismDef, q: np.ndarray) -> np.ndarray:
    tips, targets = np_tips_targets(mech, q)
    first = 1 if mech.platform.kind == "point" else 0  # chain 1's tip is the point itself
    return (tips - targets)[first:, : mech.dim].reshape(-1)


def cs_jacobian(f, q: np.ndarray) -> np.ndarray:
    """Complex-step Jacobian of f at q (exact to rounding)."""
    h = 1e-30
    cols = []
    for k in range(len(q)):
        e = np.zeros(len(q), dtype=complex)
        e[k] = 1j * h
        cols.append(np.imag(f(q + e)) / h)
    return np.array(cols).T


def cs_rate(f, q: np.ndarray, dq: np.ndarray):
    """Directional derivative d/dt f(q + t dq) at t = 0 by complex step."""
    h = 1e-30
    return np.imag(f(q + 1j * h * dq)) / h


def bodies_world(mech: MechanismDef, q: np.ndarray) -> list[tuple[float, np.ndarray, np.ndarray, np.ndarray]]:
    """(mass, world com, world rotation of the body's frame, inertia about com in that frame)."""
    qs, x = split(mech, q)
    out = []
    for c, qc in zip(mech.chains, qs, strict=True):
        frames, _ = walk(c, qc)
        for joint, (R, p) in zip(c.joints, frames, strict=True):
            for b in joint.bodies:
                out.append((b.mass, p + R @ np.array(b.com), R, np.array(b.inertia)))
    pf = mech.platform
    R, p = np_platform(mech, q)
    out.append((pf.mass, p + R @ np.array(pf.com), R, np.array(pf.inertia)))
    return out


def np_energies(mech: MechanismDef, q: np.ndarray, dq: np.ndarray) -> tuple[float, float]:
    """Kinetic and gravity potential energy from the parts, by complex-step velocities."""
    g = np.array(mech.gravity)
    n = len(bodies_world(mech, q))
    kin, pot = 0.0, 0.0
    for k in range(n):
        m, c, R, I_c = bodies_world(mech, q)[k]
        v = cs_rate(lambda z, k=k: bodies_world(mech, z)[k][1], q, dq)
        Rdot = cs_rate(lambda z, k=k: bodies_world(mech, z)[k][2], q, dq)
        W = Rdot @ R.T
        w = np.array([W[2, 1], W[0, 2], W[1, 0]])
        kin += 0.5 * m * v @ v + 0.5 * w @ (R @ I_c @ R.T) @ w
        pot -= m * g @ c
    return float(kin), float(pot)


def np_load_power(mech: MechanismDef, q: np.ndarray, dq: np.ndarray, f: np.ndarray) -> float:
    """Power of f_ext (world forces at the platform origin, world moments) along dq."""
    v = cs_rate(lambda z: np_platform(mech, z)[1], q, dq)
    R = np_platform(mech, q)[0]
    W = cs_rate(lambda z: np_platform(mech, z)[0], q, dq) @ R.T
    w = np.array([W[2, 1], W[0, 2], W[1, 0]])
    twist = {"fx": v[0], "fy": v[1], "fz": v[2], "mx": w[0], "my": w[1], "mz": w[2]}
    return float(sum(fk * twist[n] for n, fk in zip(mech.loads, f, strict=True)))


def spring_energy(mech: MechanismDef, q: np.ndarray) -> float:
    qs, _ = split(mech, q)
    e = 0.0
    for c, qc in zip(mech.chains, qs, strict=True):
        idx = c.indices("elastic")
        if idx:
            K = np.array(c.stiffness, dtype=float)
            e += 0.5 * qc[idx] @ K @ qc[idx]
    return float(e)


def damper_power(mech: MechanismDef, dq: np.ndarray) -> float:
    dqs, _ = split(mech, dq)
    p = 0.0
    for c, dqc in zip(mech.chains, dqs, strict=True):
        idx = c.indices("elastic")
        if idx:
            p -= dqc[idx] @ np.array(c.damping, dtype=float) @ dqc[idx]
    return float(p)


# ---------------------------------------------------------------------------------------------
# 2. synthetic mechanisms
# ---------------------------------------------------------------------------------------------
def unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def tup3(v) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def mat3(m) -> tuple:
    return tuple(tup3(row) for row in np.asarray(m))


def spd(rng: np.random.Generator, scale: float) -> np.ndarray:
    A = rng.normal(0.0, 1.0, (3, 3))
    return scale * (A @ A.T / 3.0 + 0.3 * np.eye(3))


def body(rng: np.random.Generator, name: str) -> Body:
    return Body(name, float(rng.uniform(0.3, 0.8)), tup3(rng.uniform(-0.1, 0.1, 3)), mat3(spd(rng, 3e-2)))


def rand_rot(rng: np.random.Generator) -> np.ndarray:
    return rodrigues(unit(rng.normal(size=3)), rng.uniform(0.4, 2.5))


# (kind, role) of each joint; chain 1 has a second, revolute, elastic joint (2x2 stiffness)
LAYOUT = [("revolute", "actuated"), ("prismatic", "elastic"), ("revolute", "passive"), ("revolute", "passive")]
LAYOUT_PLANAR = [("revolute", "actuated"), ("prismatic", "elastic"), ("revolute", "passive")]
EXTRA = ("revolute", "elastic")


def spatial_chain(rng: np.random.Generator, i: int, base: np.ndarray, damped: bool, planar: bool) -> Chain:
    """A chain with rotated placements and unaligned axes. Planar: every revolute axis maps to
    world z and every slide/offset into the xy-plane (Q = product of the placement rotations),
    with a z offset per chain (layered chains; the closure only reads x, y)."""
    layout = (LAYOUT_PLANAR if planar else LAYOUT) + ([EXTRA] if i == 1 else [])
    joints, Q = [], np.eye(3)
    for k, (kind, role) in enumerate(layout):
        P = rand_rot(rng)
        if k == 0:
            origin = base
        elif planar:
            origin = Q.T @ np.array([rng.uniform(0.1, 0.3), rng.uniform(-0.05, 0.05), 0.0])
        else:
            origin = rng.uniform(-0.05, 0.05, 3) + np.array([0.25, 0.0, 0.0])
        Q = Q @ P
        if planar:
            axis = Q.T @ (EZ if kind == "revolute" else np.array([np.cos(1.2), np.sin(1.2), 0.0]))
        else:
            axis = unit(rng.normal(size=3))
        joints.append(Joint(f"q{k + 1}_{i}", kind, role, axis=tup3(axis), origin=tup3(origin),
                            rotation=mat3(P), bodies=(body(rng, f"link{k + 1}_{i}"),)))
    tip = Q.T @ np.array([0.25, 0.03, 0.0]) if planar else np.array([0.25, 0.03, -0.02])
    if i == 1:
        K = ((60.0, 1.0), (1.0, 3.0))
        D = ((0.8, 0.1), (-0.05, 0.02)) if damped else ((0.0, 0.0), (0.0, 0.0))
    else:
        K, D = ((50.0 + 10 * i,),), (((0.5 * i,),) if damped else ((0.0,),))
    return Chain(f"chain_{i}", tuple(joints), tip=tup3(tip), stiffness=K, damping=D)


@dataclass
class Case:
    mech: MechanismDef
    ex: PinocchioExport
    q: np.ndarray
    dq: np.ndarray
    ind: list[int]
    dep: list[int]


def build_case(kind: str, damped: bool) -> Case:
    """Three chains holding a platform of the given kind (``point``: a spatial point platform,
    the chains' tips meeting at chain 1's), assembled numerically from a guess."""
    rng = np.random.default_rng({"point": 18, "translational": 3, "planar": 14, "spatial": 19}[kind])
    planar = kind == "planar"
    dim = 2 if planar else 3
    chains = []
    for i in (1, 2, 3):
        ang = 2.0 * np.pi * (i - 1) / 3.0
        base = np.array([0.45 * np.cos(ang), 0.45 * np.sin(ang), 0.02 * i if planar else 0.0])
        chains.append(spatial_chain(rng, i, base, damped, planar))
    x0 = {"point": [], "translational": [0.02, -0.03, 0.3], "planar": [0.03, -0.02, 0.4],
          "spatial": [0.02, -0.03, 0.3, 0.2, -0.3, 0.25]}[kind]
    qc0 = [rng.uniform(-0.6, 0.6, c.n) for c in chains]
    if kind == "point":  # cut points chosen so that the tips meet at q0
        X = walk(chains[0], qc0[0])[1]
        for i in (1, 2):
            R, p = walk(chains[i], qc0[i])[0][-1]
            chains[i] = replace(chains[i], tip=tup3(R.T @ (X - p)))
        pf = Platform("point", 1.2)
    else:
        R0, p0 = platform_pose(kind, np.array(x0))
        # planar: the attachments sit 5 cm apart in z from the tips (the closure reads x, y only)
        att = tuple(tup3(R0.T @ (walk(c, qc)[1] - p0) + (0.0, 0.0, 0.05 * i if planar else 0.0))
                    for i, (c, qc) in enumerate(zip(chains, qc0, strict=True)))
        pf = Platform(kind, 1.2, com=(0.01, -0.02, 0.03), inertia=mat3(spd(rng, 2e-2)), attachments=att)
    gravity = (0.0, -9.81, 0.0) if planar else (0.3, -0.2, -9.81)
    names = [j.name for c in chains for j in c.joints] + list(pf.coordinates)
    roles = [j.role for c in chains for j in c.joints] + ["platform"] * len(pf.coordinates)
    if kind == "point":
        roles[: chains[0].n] = ["platform"] * chains[0].n  # chain 1 places the point: independent
    ind = [k for k, r in enumerate(roles) if r in ("elastic", "platform")]
    dep = [k for k, r in enumerate(roles) if r in ("actuated", "passive")]
    q0 = np.concatenate(qc0 + [np.array(x0)])
    mech = MechanismDef(f"synthetic_{kind}", dim, tuple(chains), pf, gravity,
                     independent=tuple(names[k] for k in ind), home=tuple(q0))
    assert np.max(np.abs(np_residual(mech, q0))) < 1e-14
    # a state away from the construction pose: move the independent coordinates, solve the closure
    q = q0.copy()
    q[ind] += rng.uniform(-0.03, 0.03, len(ind))

    def closure(qd: np.ndarray) -> np.ndarray:
        z = q.astype(np.result_type(q, qd))
        z[dep] = qd
        return np_residual(mech, z)

    sol = root(closure, q0[dep], jac=lambda qd: cs_jacobian(closure, qd), tol=1e-14)
    q[dep] = sol.x
    assert np.max(np.abs(np_residual(mech, q))) < 1e-13, sol.message
    C = cs_jacobian(lambda z: np_residual(mech, z), q)
    assert len(dep) == C.shape[0] and np.linalg.cond(C[:, dep]) < 1e3
    dq = np.zeros(len(q))
    dq[ind] = rng.normal(0.0, 0.5, len(ind))
    dq[dep] = np.linalg.solve(C[:, dep], -C[:, ind] @ dq[ind])
    return Case(mech, export(mech), q, dq, ind, dep)


KINDS = ["translational", "planar", "spatial", "point"]
_CASES: dict[tuple[str, bool], Case] = {}


def case(kind: str, damped: bool = False) -> Case:
    if (kind, damped) not in _CASES:
        _CASES[kind, damped] = build_case(kind, damped)
    return _CASES[kind, damped]


@pytest.mark.parametrize("kind", KINDS)
def test_joint_types_and_maps(kind: str) -> None:
    c = case(kind)
    short = {c.ex.model.names[j]: c.ex.model.joints[j].shortname() for j in range(1, c.ex.model.njoints)}
    for ch in c.mech.chains:
        for j in ch.joints:
            want = "JointModelRevoluteUnaligned" if j.kind == "revolute" else "JointModelPrismaticUnaligned"
            assert short[j.name] == want
    for name in c.mech.platform.coordinates:  # the platform's joints lie on frame axes
        assert "Unaligned" not in short[name]
    assert c.ex.coordinates == c.mech.coordinates
    assert sorted(c.ex.q_index) == list(range(c.ex.model.nq)) and sorted(c.ex.v_index) == list(range(c.ex.model.nv))
    assert len(c.ex.constraint_models) == (2 if kind == "point" else 3)
    qp, vp = c.ex.to_pin(c.q, c.dq)
    np.testing.assert_array_equal(qp[c.ex.q_index], c.q)
    np.testing.assert_array_equal(vp[c.ex.v_index], c.dq)


@pytest.mark.parametrize("kind", KINDS)
def test_kinematics_and_energies_match_parts(kind: str) -> None:
    """(a) closure at the assembled state; (d) tips, targets, platform pose, energies and load
    power from Pinocchio equal the numpy meaning of the parts."""
    c = case(kind)
    mech, ex = c.mech, c.ex
    assert ex.closure_error(c.q) < 1e-12
    rng = np.random.default_rng(1)
    for k in range(6):
        q = c.q if k == 0 else c.q + rng.uniform(-0.5, 0.5, len(c.q))  # also unassembled poses
        tips, targets = np_tips_targets(mech, q)
        np.testing.assert_allclose(ex.tips(q), tips, rtol=0.0, atol=1e-14)
        np.testing.assert_allclose(ex.targets(q), targets, rtol=0.0, atol=1e-14)
        R, p = np_platform(mech, q)
        R_ex, p_ex = ex.platform_pose(q)
        np.testing.assert_allclose(R_ex, R, rtol=0.0, atol=1e-14)
        np.testing.assert_allclose(p_ex, p, rtol=0.0, atol=1e-14)
        dq = c.dq if k == 0 else rng.normal(0.0, 1.0, len(q))
        qp, vp = ex.to_pin(q, dq)
        kin, pot = np_energies(mech, q, dq)
        assert abs(pin.computeKineticEnergy(ex.model, ex.data, qp, vp) - kin) < 1e-13 * max(1.0, kin)
        assert abs(pin.computePotentialEnergy(ex.model, ex.data, qp) - pot) < 1e-13 * max(1.0, abs(pot))
        f = rng.normal(0.0, 3.0, mech.n_ext)
        assert abs(ex.external_forces(q, f) @ vp - np_load_power(mech, q, dq, f)) < 1e-12


@pytest.mark.parametrize("kind", KINDS)
def test_passive_forces(kind: str) -> None:
    c = case(kind, damped=True)
    rng = np.random.default_rng(2)
    q, dq = c.q + rng.normal(0.0, 0.01, len(c.q)), rng.normal(0.0, 1.0, len(c.q))
    expect = np.zeros(len(q))
    start = 0
    for ch in c.mech.chains:
        idx = [start + k for k in ch.indices("elastic")]
        expect[idx] = -np.array(ch.stiffness) @ q[idx] - np.array(ch.damping) @ dq[idx]
        start += ch.n
    out = c.ex.passive_forces(q, dq)
    np.testing.assert_allclose(out[c.ex.v_index], expect, rtol=1e-15, atol=1e-15)
    assert abs(c.ex.spring_energy(q) - spring_energy(c.mech, q)) < 1e-15


@pytest.mark.parametrize("kind", KINDS)
def test_second_order_closure(kind: str) -> None:
    """(b) tips stay on their targets along q + t dq + t^2/2 ddq up to O(t^3)."""
    c = case(kind, damped=True)
    rng = np.random.default_rng(3)
    tau = rng.normal(0.0, 2.0, len(c.mech.actuated))
    f = rng.normal(0.0, 5.0, c.mech.n_ext)
    ddq = c.ex.forward(c.q, c.dq, tau, f)
    assert np.all(np.isfinite(ddq)) and np.max(np.abs(ddq)) > 1e-3

    def gap(t: float, with_ddq: bool = True) -> np.ndarray:
        z = c.q + t * c.dq + (0.5 * t * t * ddq if with_ddq else 0.0)
        return (c.ex.tips(z) - c.ex.targets(z)).reshape(-1)

    h = 5e-4  # truncation O(h^4) and rounding O(eps / h^2) balance here (measured)

    def d2(fn) -> np.ndarray:  # 4th-order central differences
        return (-fn(2 * h) + 16 * fn(h) - 30 * fn(0.0) + 16 * fn(-h) - fn(-2 * h)) / (12 * h * h)

    first = (-gap(2 * h) + 8 * gap(h) - 8 * gap(-h) + gap(-2 * h)) / (12 * h)
    second = d2(gap)
    scale = np.max(np.abs(d2(lambda t: gap(t, with_ddq=False))))  # the velocity-product term ddq cancels
    assert scale > 1e-2
    assert np.max(np.abs(first)) < 1e-9
    assert np.max(np.abs(second)) < 1e-7 * max(1.0, scale), (np.max(np.abs(second)), scale)


def rk4(ex: PinocchioExport, mech: MechanismDef, q: np.ndarray, dq: np.ndarray, tau: np.ndarray,
        f: np.ndarray, dt: float, steps: int) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """RK4 of (q, dq, W), W the work of tau, f_ext and the dampers (numpy power)."""
    act = [mech.coordinates.index(n) for n in mech.actuated]

    def rhs(y: np.ndarray) -> np.ndarray:
        n = len(q)
        qq, vv = y[:n], y[n:2 * n]
        power = tau @ vv[act] + np_load_power(mech, qq, vv, f) + damper_power(mech, vv)
        return np.concatenate([vv, ex.forward(qq, vv, tau, f), [power]])

    y = np.concatenate([q, dq, [0.0]])
    out = [(q, dq, 0.0)]
    for _ in range(steps):
        k1 = rhs(y)
        k2 = rhs(y + 0.5 * dt * k1)
        k3 = rhs(y + 0.5 * dt * k2)
        k4 = rhs(y + dt * k3)
        y = y + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append((y[:len(q)], y[len(q):2 * len(q)], float(y[-1])))
    return out


def pin_energy(ex: PinocchioExport, mech: MechanismDef, q: np.ndarray, dq: np.ndarray) -> tuple[float, float]:
    """Kinetic + gravity potential (Pinocchio's) + spring energy (from the parts), and the kinetic."""
    qp, vp = ex.to_pin(q, dq)
    kin = pin.computeKineticEnergy(ex.model, ex.data, qp, vp)
    return float(kin + pin.computePotentialEnergy(ex.model, ex.data, qp) + spring_energy(mech, q)), float(kin)


@pytest.mark.parametrize("forced", [False, True], ids=["free", "forced"])
@pytest.mark.parametrize("kind", KINDS)
def test_energy(kind: str, forced: bool) -> None:
    """(c) free: tau = 0, f_ext = 0, no damping conserves the energy; forced (torques, loads,
    dampers): the energy change equals the work done."""
    c = case(kind, damped=forced)
    rng = np.random.default_rng(4)
    tau = rng.normal(0.0, 1.0, len(c.mech.actuated)) if forced else np.zeros(len(c.mech.actuated))
    f = rng.normal(0.0, 2.0, c.mech.n_ext) if forced else np.zeros(c.mech.n_ext)
    traj = rk4(c.ex, c.mech, c.q, c.dq, tau, f, 1e-3, 150)
    e0, k0 = pin_energy(c.ex, c.mech, c.q, c.dq)
    drift = max(abs(pin_energy(c.ex, c.mech, q, dq)[0] - e0 - w) for q, dq, w in traj)
    assert k0 > 1e-2
    assert drift < 1e-7 * max(1.0, k0), drift
    assert max(c.ex.closure_error(q) for q, _, _ in traj) < 1e-8


def test_refuses_what_it_cannot_export() -> None:
    """Symbolic parameters (float() of a CasADi symbol is nan), non-unit axes, bad rotations."""
    recipe = load_recipe("fivebar")
    p = dict(recipe.parameters, l1=ca.SX.sym("l1"))
    with pytest.raises(TypeError, match="not a finite number"):
        export(BUILDERS["fivebar"].build(p, False))
    mech = recipe.mechanism_parts()
    ch = mech.chains[0]
    for bad in (replace(ch.joints[0], axis=(0.0, 0.0, 2.0)), replace(ch.joints[0], rotation=((1.0, 0.0, 0.0),) * 3)):
        broken = replace(mech, chains=(replace(ch, joints=(bad,) + ch.joints[1:]),) + mech.chains[1:])
        with pytest.raises(ValueError, match="unit vector|rotation"):
            export(broken)
