"""Symbolic serial-chain dynamics (CasADi SX), the only place kinematics is derived.

For one chain with coordinates q and rates dq this gives the mass matrix M, the bias
h (Coriolis, centrifugal, gravity), the spring/damper force K q_e + D dq_e mapped to the
chain's coordinates, the cut point r, its Jacobian J and the velocity-product term
J' dq. Robot-agnostic: it reads only the parts of ``mechanism.parts``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import casadi as ca

from ..mechanism.parts import FRICTION_EPS, Body, Chain, frictionless, geared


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
    frames: list = field(default_factory=list, repr=False)
    rotations: list = field(default_factory=list, repr=False)  # per joint, its frame's rotation (world)

    @property
    def R_last(self) -> ca.SX:
        return self.rotations[-1]

    def point(self, local: tuple, dim: int = 3) -> tuple[ca.SX, ca.SX, ca.SX]:
        """Position, Jacobian and velocity-product acceleration of a point fixed in the last
        joint's frame (given in that frame)."""
        return self.point_on(self.chain.n - 1, local, dim)

    def point_on(self, k: int, local: tuple, dim: int = 3) -> tuple[ca.SX, ca.SX, ca.SX]:
        """The same for a point fixed in joint k's frame (k = -1: the chain's base, which does not move)."""
        if k < 0:
            return ca.vertcat(*local)[:dim], ca.SX.zeros(dim, self.chain.n), ca.SX.zeros(dim, 1)
        rr = ca.mtimes(self.rotations[k], ca.vertcat(*local))
        p, _z, w, al, a, _b = self.frames[k]
        x = p + rr
        J = ca.SX.zeros(3, self.chain.n)
        for j in self.chain.ancestors(k):
            J[:, j] = _column(self.chain, self.frames, j, x)[0]
        acc = a + ca.cross(al, rr) + ca.cross(w, ca.cross(w, rr))
        return x[:dim], J[:dim, :], acc[:dim]

    def angular_jacobian(self, k: int) -> ca.SX:
        """3 x n: joint k's frame's angular velocity per unit rate of each joint (zero for k = -1)."""
        out = ca.SX.zeros(3, self.chain.n)
        if k >= 0:
            for j in self.chain.ancestors(k):
                if self.chain.joints[j].kind == "revolute":
                    out[:, j] = self.frames[j][1]
        return out

    def twist_jacobian(self) -> ca.SX:
        """6 x n: linear velocity of the last frame's origin, then its angular velocity."""
        p = self.frames[-1][0]
        out = ca.SX.zeros(6, self.chain.n)
        for j in self.chain.ancestors(self.chain.n - 1):
            lin, ang = _column(self.chain, self.frames, j, p)
            out[:3, j] = lin
            out[3:, j] = ang
        return out


class _Lumped(NamedTuple):
    """A frame's standard parameters in world axes: mass, first moment R (m c), inertia about the
    frame's origin R I R'. The dynamics written in these is linear in them (``parts.Inertial``)."""

    m: ca.SX
    h: ca.SX
    I: ca.SX


class _Geared(NamedTuple):
    """A geared rotor on a joint (``parts.rotor``): its inertia (world axes), gear ratio, and the angular
    velocity and velocity-product angular acceleration of the frame before the joint, which carries it.
    It turns at w_b + gear dq z."""

    I: ca.SX
    gear: object
    w_b: ca.SX
    al_b: ca.SX


def _mat3(m: object) -> ca.SX:
    return ca.SX(ca.vertcat(*[ca.horzcat(*row) for row in m]))  # type: ignore[attr-defined]


def _rotation(kind: str, axis: ca.SX, q: ca.SX) -> ca.SX:
    """Rotation of a revolute joint about a constant unit axis (Rodrigues)."""
    if kind != "revolute":
        return ca.SX.eye(3)
    c, s = ca.cos(q), ca.sin(q)
    for i in range(3):  # an axis along a frame axis: the plain rotation, no 1 - (1 - c) terms
        if all(axis[j].is_constant() and float(axis[j]) == (1.0 if j == i else 0.0) for j in range(3)):
            a, b = (i + 1) % 3, (i + 2) % 3
            R = ca.SX.eye(3)
            R[a, a], R[a, b], R[b, a], R[b, b] = c, -s, s, c
            return R
    k = ca.skew(axis)
    return ca.SX.eye(3) + s * k + (1 - c) * ca.mtimes(k, k)


def chain_model(chain: Chain, gravity: tuple, q: ca.SX, dq: ca.SX, dim: int) -> ChainModel:
    """The chain's dynamics by a recursive Newton-Euler pass, never by differentiation.

    Forward pass (world frame): each joint's origin p, axis z, angular velocity w and the
    velocity-product accelerations (those at ddq = 0) of the origin and of the bodies.
    Backward pass: the wrenches these accelerations and gravity need, projected on the axes,
    give h. M comes from the geometric Jacobian columns, J and J' dq from the cut point's
    velocity and velocity-product acceleration.
    """
    g = ca.vertcat(*gravity)
    frames, rotations = _forward_pass(chain, q, dq)
    M, potential = _mass_matrix(chain, frames, g)
    h = _backward_pass(chain, frames, g, dq) + _friction(chain, dq)
    kinetic = 0.5 * ca.dot(dq, ca.mtimes(M, dq))
    spring, elastic_energy = _spring(chain, q, dq)
    model = ChainModel(chain, q, dq, M, h, spring, None, None, None, kinetic, potential + elastic_energy,
                       frames, rotations)
    # the cut point (on the tip's link): position, Jacobian and velocity-product acceleration
    model.r, model.J, model.Jdot_dq = model.point_on(chain.tip_frame, chain.tip, dim)
    return model


def _forward_pass(chain: Chain, q: ca.SX, dq: ca.SX) -> tuple[list, list]:
    """Per joint (world frame): origin, axis, angular velocity and acceleration, the origin's
    velocity-product acceleration, and its bodies as (m, r from origin, I world); and per joint
    its frame's rotation."""
    zero = ca.SX.zeros(3, 1)
    base = (ca.SX.eye(3), zero, zero, zero, zero)  # R, origin, w, alpha, a of the chain's base
    states = []  # per joint, the frame after it: R, p, w, alpha, a
    frames = []  # per joint: origin, axis, w, alpha, a, bodies as (m, r from origin, I world)
    for k, joint in enumerate(chain.joints):
        R, p, w, al, a = states[chain.parent(k)] if chain.parent(k) >= 0 else base
        d = ca.mtimes(R, ca.vertcat(*joint.origin))
        R = ca.mtimes(R, _mat3(joint.rotation))
        z = ca.mtimes(R, ca.vertcat(*joint.axis))
        a = a + ca.cross(al, d) + ca.cross(w, ca.cross(w, d))
        p = p + d
        w_b, al_b, R_b = w, al, R
        if joint.kind == "prismatic":
            # the slide moves the origin to p + z q, with z turning at w
            zq = z * q[k]
            a = a + ca.cross(al, zq) + ca.cross(w, ca.cross(w, zq)) + 2.0 * ca.cross(w, z) * dq[k]
            p = p + zq
        else:
            al = al + ca.cross(w, z) * dq[k]
            w = w + z * dq[k]
        R = ca.mtimes(R, _rotation(joint.kind, ca.vertcat(*joint.axis), q[k]))
        bodies: list = []
        for body in joint.bodies:
            if isinstance(body, Body) and geared(body):  # axisymmetric: its stator's axes will do
                Iw = ca.mtimes(ca.mtimes(R_b, _mat3(body.inertia)), R_b.T)
                bodies.append(_Geared(Iw, body.gear, w_b, al_b))
                continue
            Iw = ca.mtimes(ca.mtimes(R, _mat3(body.inertia)), R.T)
            if isinstance(body, Body):
                bodies.append((body.mass, ca.mtimes(R, ca.vertcat(*body.com)), Iw))
            else:  # parts.Inertial
                bodies.append(_Lumped(body.mass, ca.mtimes(R, ca.vertcat(*body.first_moment)), Iw))
        states.append((R, p, w, al, a))
        frames.append((p, z, w, al, a, bodies))
    return frames, [st[0] for st in states]


def _mass_matrix(chain: Chain, frames: list, g: ca.SX) -> tuple[ca.SX, ca.SX]:
    """M from the geometric Jacobians of every body (columns of its ancestors only), and the
    bodies' gravity potential."""
    n = chain.n
    M = ca.SX.zeros(n, n)
    potential = ca.SX(0)
    for k, (pk, _z, _w, _al, _a, bodies) in enumerate(frames):
        anc = chain.ancestors(k)
        for body in bodies:
            if isinstance(body, _Lumped):
                M += _lumped_mass(chain, frames, k, body)
                potential -= ca.dot(g, body.m * pk + body.h)
                continue
            if isinstance(body, _Geared):
                M += _geared_mass(chain, frames, k, body)
                continue
            m, r, Iw = body
            c = pk + r
            cols = [_column(chain, frames, j, c) for j in anc]
            for ii, i in enumerate(anc):
                for jj, j in enumerate(anc[: ii + 1]):
                    e = m * ca.dot(cols[ii][0], cols[jj][0]) + ca.dot(cols[ii][1], ca.mtimes(Iw, cols[jj][1]))
                    M[i, j] += e
                    if i != j:
                        M[j, i] += e
            potential -= m * ca.dot(g, c)
    return M, potential


def _lumped_mass(chain: Chain, frames: list, k: int, body: _Lumped) -> ca.SX:
    """The mass matrix of standard parameters on frame k: with v_i, w_i the velocity of the frame's
    origin and its angular velocity per unit rate of joint i, the kinetic energy
    m |v|^2 / 2 + v . (w x h) + w . I w / 2 gives M_ij = m v_i.v_j + v_i.(w_j x h) + v_j.(w_i x h) + w_i.I w_j."""
    n = chain.n
    M = ca.SX.zeros(n, n)
    anc = chain.ancestors(k)
    cols = [_column(chain, frames, j, frames[k][0]) for j in anc]
    for ii, i in enumerate(anc):
        vi, wi = cols[ii]
        for jj, j in enumerate(anc[: ii + 1]):
            vj, wj = cols[jj]
            e = (body.m * ca.dot(vi, vj) + ca.dot(vi, ca.cross(wj, body.h)) + ca.dot(vj, ca.cross(wi, body.h))
                 + ca.dot(wi, ca.mtimes(body.I, wj)))
            M[i, j] += e
            if i != j:
                M[j, i] += e
    return M


def _rotor_columns(chain: Chain, frames: list, k: int, gear: object) -> list[tuple[int, ca.SX]]:
    """A geared rotor's angular velocity per unit rate of each joint it moves with: the revolute
    joints before k by their axes, joint k by gear times its axis."""
    cols = [(j, frames[j][1]) for j in chain.ancestors(k)[:-1] if chain.joints[j].kind == "revolute"]
    return cols + [(k, gear * frames[k][1])]


def _geared_mass(chain: Chain, frames: list, k: int, body: _Geared) -> ca.SX:
    """The rotor's mass matrix w_i' I w_j over the columns of ``_rotor_columns``."""
    M = ca.SX.zeros(chain.n, chain.n)
    cols = _rotor_columns(chain, frames, k, body.gear)
    for ii, (i, wi) in enumerate(cols):
        for j, wj in cols[: ii + 1]:
            e = ca.dot(wi, ca.mtimes(body.I, wj))
            M[i, j] += e
            if i != j:
                M[j, i] += e
    return M


def _geared_moment(frames: list, k: int, body: _Geared, dq: ca.SX) -> ca.SX:
    """The moment a geared rotor needs at ddq = 0: I al + w x I w, with w = w_b + gear dq z and
    al = al_b + gear dq w_b x z (its axis turns with the frame before the joint)."""
    z = frames[k][1]
    w = body.w_b + body.gear * dq[k] * z
    al = body.al_b + body.gear * dq[k] * ca.cross(body.w_b, z)
    return ca.mtimes(body.I, al) + ca.cross(w, ca.mtimes(body.I, w))


def _backward_pass(chain: Chain, frames: list, g: ca.SX, dq: ca.SX) -> ca.SX:
    """h: the wrench (force f, moment nm about the joint's origin) of each subtree, handed to the
    parent with its moment moved to the parent's origin, projected on the joint's axis."""
    n = chain.n
    h = ca.SX.zeros(n, 1)
    f = [ca.SX.zeros(3, 1) for _ in range(n)]
    nm = [ca.SX.zeros(3, 1) for _ in range(n)]
    for k in reversed(range(n)):
        pk, z, wk, alk, ak, bodies = frames[k]
        par = chain.parent(k)
        for body in bodies:
            if isinstance(body, _Geared):  # on the frame before: its moment goes there, gear z . N to q_k
                moment = _geared_moment(frames, k, body, dq)
                h[k] += body.gear * ca.dot(z, moment)
                if par >= 0:
                    nm[par] = nm[par] + moment
                continue
            if isinstance(body, _Lumped):  # about the origin: linear in m, h, I
                ag = ak - g
                f[k] = f[k] + body.m * ag + ca.cross(alk, body.h) + ca.cross(wk, ca.cross(wk, body.h))
                nm[k] = nm[k] + ca.mtimes(body.I, alk) + ca.cross(wk, ca.mtimes(body.I, wk)) + ca.cross(body.h, ag)
                continue
            m, r, Iw = body
            acc = ak + ca.cross(alk, r) + ca.cross(wk, ca.cross(wk, r))
            F = m * (acc - g)
            N = ca.mtimes(Iw, alk) + ca.cross(wk, ca.mtimes(Iw, wk))
            f[k] = f[k] + F
            nm[k] = nm[k] + N + ca.cross(r, F)
        h[k] += ca.dot(z, f[k]) if chain.joints[k].kind == "prismatic" else ca.dot(z, nm[k])
        if par >= 0:
            f[par] = f[par] + f[k]
            nm[par] = nm[par] + nm[k] + ca.cross(pk - frames[par][0], f[k])
    return h


def _column(chain: Chain, frames: list, j: int, x: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Linear and angular velocity of point x, moving with a frame that joint j carries, per unit
    rate of joint j."""
    pj, zj = frames[j][0], frames[j][1]
    if chain.joints[j].kind == "prismatic":
        return zj, ca.SX.zeros(3, 1)
    return ca.cross(zj, x - pj), zj


def _friction(chain: Chain, dq: ca.SX) -> ca.SX:
    """The joints' friction, fv dq + fc tanh(dq / FRICTION_EPS), where a joint has any (zero: none)."""
    f = ca.SX.zeros(chain.n, 1)
    for k, joint in enumerate(chain.joints):
        if not frictionless(joint.friction):
            fv, fc = joint.friction
            f[k] = fv * dq[k] + fc * ca.tanh(dq[k] / FRICTION_EPS)
    return f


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
