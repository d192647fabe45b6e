"""Lumped elasticity of an arm as a cantilever, shared by the builders.

An arm of length l (along its frame's x axis, carried by joint 0 of its chain) deflects
laterally (along its y axis) at n_ek equally spaced points x_k = k l / n_ek. Their absolute
deflections are the elastic coordinates; each point carries mj / n_ek. The stiffness matrix is
the inverse of the cantilever's flexibility matrix f_jk = x_j^2 (3 x_k - x_j) / (6 EI) for
x_j <= x_k (symmetric), with EI chosen so that the tip stiffness 1/f_nn is c; damping is
proportional, D = (d / c) K. For n_ek = 1 this is one deflection of stiffness c and damping d
at the arm's end. The rest of the chain attaches at the last point.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from .params import ParamSpec
from .parts import Body, Joint
from .symmath import numeric

N_EK = ParamSpec("n_ek", "-", "count", "number of elastic coordinates per arm (cantilever points)")
# The lateral elasticity of planar upper arms at the elbow (five-bar, 3-RRR).
LATERAL_AT_ELBOW = (
    ParamSpec("c", "N/m", "positive", "lateral stiffness of each upper arm at the elbow"),
    ParamSpec("d", "N s/m", "nonnegative", "lateral damping of each upper arm at the elbow"),
)


def deflection_names(i: int, n_ek: int) -> list[str]:
    """qe_<i> for one point, qe_<i>_<k> for several."""
    return [f"qe_{i}"] if n_ek == 1 else [f"qe_{i}_{k + 1}" for k in range(n_ek)]


def stiffness(l: float, c: float, d: float, n_ek: int) -> tuple[tuple[tuple[float, ...], ...], ...]:
    """(K, D) over the n_ek deflections; exactly ((c,),) and ((d,),) for one point."""
    if n_ek == 1:
        return ((c,),), ((d,),)
    if not numeric(l, c, d):  # runtime parameters: the same compliance, inverted symbolically
        x = [(k + 1) * l / n_ek for k in range(n_ek)]
        ei = c * l**3 / 3.0
        F = ca.SX(n_ek, n_ek)
        for a in range(n_ek):
            for b in range(n_ek):
                lo, hi = (x[a], x[b]) if a <= b else (x[b], x[a])
                F[a, b] = lo**2 * (3 * hi - lo) / (6 * ei)
        Ks = ca.inv(F)
        Ks = (Ks + Ks.T) / 2
        return (tuple(tuple(Ks[a, b] for b in range(n_ek)) for a in range(n_ek)),
                tuple(tuple((d / c) * Ks[a, b] for b in range(n_ek)) for a in range(n_ek)))
    x = np.arange(1, n_ek + 1) * l / n_ek
    ei = c * l**3 / 3.0
    lo, hi = np.minimum.outer(x, x), np.maximum.outer(x, x)
    F = lo**2 * (3 * hi - lo) / (6 * ei)
    K = np.linalg.inv(F)
    K = (K + K.T) / 2
    D = (d / c) * K
    return tuple(tuple(float(v) for v in row) for row in K), tuple(tuple(float(v) for v in row) for row in D)


def deflection_joints(i: int, l: Any, mj: Any, n_ek: int) -> list[Joint]:
    """The deflection joints, hanging from the arm's joint (index 0 of the chain)."""
    names = deflection_names(i, n_ek)
    joints = []
    for k, name in enumerate(names):
        mass = Body(f"elbow_{i}" if n_ek == 1 else f"point_{i}_{k + 1}", mj / n_ek if n_ek > 1 else mj)
        joints.append(Joint(name, "prismatic", "elastic", axis=(0.0, 1.0, 0.0),
                            origin=(l * (k + 1) / n_ek, 0.0, 0.0), bodies=(mass,), parent=None if k == 0 else 0))
    return joints


def after_deflection(n_ek: int) -> int | None:
    """The parent of the joint that follows the deflections: the last one (None when it is
    the previous joint anyway)."""
    return None if n_ek == 1 else n_ek
