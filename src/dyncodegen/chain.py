"""Symbolic serial-chain dynamics (CasADi SX), the only place kinematics is derived.

For one chain with coordinates q and rates dq this gives the mass matrix M, the bias
h (Coriolis, centrifugal, gravity), the spring/damper force K q_e + D dq_e mapped to the
chain's coordinates, the cut point r, its Jacobian J and the velocity-product term
J' dq. Robot-agnostic: it reads only the parts of ``mechanism.parts``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .mechanism.parts import Chain


@dataclass
class ChainModel:
    """The symbolic quantities of one chain (all SX, column vectors)."""

    chain: Chain
    q: ca.SX
    dq: ca.SX
    M: ca.SX
    h: ca.SX
    spring: ca.SX
    r: ca.SX
    J: ca.SX
    Jdot_dq: ca.SX
    kinetic: ca.SX
    potential: ca.SX


def _mat3(m: object) -> ca.SX:
    return ca.SX(ca.vertcat(*[ca.horzcat(*row) for row in m]))  # type: ignore[attr-defined]


def _rotation(kind: str, axis: ca.SX, q: ca.SX) -> ca.SX:
    """Rotation of a revolute joint about a constant unit axis (Rodrigues)."""
    if kind != "revolute":
        return ca.SX.eye(3)
    c, s = ca.cos(q), ca.sin(q)
    k = ca.skew(axis)
    return ca.SX.eye(3) + s * k + (1 - c) * ca.mtimes(k, k)


def chain_model(chain: Chain, gravity: tuple, q: ca.SX, dq: ca.SX, dim: int) -> ChainModel:
    """Build the chain's dynamics by projecting each body's Newton-Euler terms.

    Per body with centre-of-mass Jacobian Jv and angular Jacobian Jw (world frame):
    M += m Jv' Jv + Jw' I Jw, h += m Jv' (Jv' dq)_dot + Jw' (I (Jw' dq)_dot + w x I w)
    - m Jv' g.
    """
    n = chain.n
    R = ca.SX.eye(3)
    p = ca.SX.zeros(3, 1)
    g = ca.vertcat(*gravity)
    M = ca.SX.zeros(n, n)
    h = ca.SX.zeros(n, 1)
    kinetic = ca.SX(0)
    potential = ca.SX(0)
    for k, joint in enumerate(chain.joints):
        p = p + ca.mtimes(R, ca.vertcat(*joint.origin))
        R = ca.mtimes(R, _mat3(joint.rotation))
        axis = ca.vertcat(*joint.axis)
        if joint.kind == "prismatic":
            p = p + ca.mtimes(R, axis) * q[k]
        R = ca.mtimes(R, _rotation(joint.kind, axis, q[k]))
        for body in joint.bodies:
            pc = p + ca.mtimes(R, ca.vertcat(*body.com))
            Jv = ca.jacobian(pc, q)
            v = ca.mtimes(Jv, dq)
            av = ca.jtimes(v, q, dq)
            w, Jw = _angular(chain, R, k, q, dq)
            Iw = ca.mtimes(ca.mtimes(R, _mat3(body.inertia)), R.T)
            aw = ca.jtimes(w, q, dq)
            M += body.mass * ca.mtimes(Jv.T, Jv) + ca.mtimes(ca.mtimes(Jw.T, Iw), Jw)
            h += ca.mtimes(Jv.T, body.mass * (av - g)) + ca.mtimes(
                Jw.T, ca.mtimes(Iw, aw) + ca.cross(w, ca.mtimes(Iw, w)))
            kinetic += 0.5 * (body.mass * ca.dot(v, v) + ca.dot(w, ca.mtimes(Iw, w)))
            potential -= body.mass * ca.dot(g, pc)
    r = (p + ca.mtimes(R, ca.vertcat(*chain.tip)))[:dim]
    J = ca.jacobian(r, q)
    Jdot_dq = ca.jtimes(ca.mtimes(J, dq), q, dq)
    spring, elastic_energy = _spring(chain, q, dq)
    return ChainModel(chain, q, dq, M, h, spring, r, J, Jdot_dq, kinetic, potential + elastic_energy)


def _angular(chain: Chain, R_k: ca.SX, k: int, q: ca.SX, dq: ca.SX) -> tuple[ca.SX, ca.SX]:
    """World angular velocity of frame k and its Jacobian, from the revolute axes."""
    n = chain.n
    Jw = ca.SX.zeros(3, n)
    R = ca.SX.eye(3)
    for j, joint in enumerate(chain.joints[: k + 1]):
        R = ca.mtimes(R, _mat3(joint.rotation))
        axis = ca.vertcat(*joint.axis)
        if joint.kind == "revolute":
            Jw[:, j] = ca.mtimes(R, axis)
        R = ca.mtimes(R, _rotation(joint.kind, axis, q[j]))
    return ca.mtimes(Jw, dq), Jw


def _spring(chain: Chain, q: ca.SX, dq: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Spring and damper force on the chain's coordinates, and the spring energy."""
    f = ca.SX.zeros(chain.n, 1)
    e = ca.SX(0)
    idx = chain.indices("elastic")
    if not idx:
        return f, e
    K = _square(chain.stiffness, len(idx))
    D = _square(chain.damping, len(idx))
    qe, dqe = q[idx], dq[idx]
    f[idx] = ca.mtimes(K, qe) + ca.mtimes(D, dqe)
    return f, 0.5 * ca.dot(qe, ca.mtimes(K, qe))


def _square(m: tuple, n: int) -> ca.SX:
    out = ca.SX.zeros(n, n)
    for i in range(n):
        for j in range(n):
            out[i, j] = m[i][j]
    return out
