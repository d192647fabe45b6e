"""The planar FIVE-BAR: two RR chains from base joints at (-a, 0) and (a, 0) meeting at a
point end effector; optionally a lateral elastic deflection at each elbow.

Conventions (see docs/conventions.md): vertical xy-plane, gravity along -y; ``qa_i`` is the
absolute angle of upper arm i from +x; ``qe_i`` the elbow's deflection along the arm's left
normal; ``qp_i`` the lower arm's angle relative to the undeflected upper arm.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import casadi as ca

from . import elastic as el
from .params import ParamSpec
from .parts import Body, Chain, Joint, MechanismDef, Platform, rotor, slender_rod

RIGID_PARAMS = (
    ParamSpec("a", "m", "positive", "half distance between the base joints"),
    ParamSpec("l1", "m", "positive", "upper arm length"),
    ParamSpec("l2", "m", "positive", "lower arm length"),
    ParamSpec("m1", "kg", "nonnegative", "upper arm mass"),
    ParamSpec("m2", "kg", "nonnegative", "lower arm mass"),
    ParamSpec("me", "kg", "positive", "end-effector point mass"),
    ParamSpec("Jm", "kg m^2", "nonnegative", "rotor inertia on each drive"),
    ParamSpec("mj", "kg", "nonnegative", "elbow point mass"),
    ParamSpec("g", "m/s^2", "nonnegative", "gravity, along -y"),
)
ELASTIC_PARAMS = RIGID_PARAMS + el.LATERAL_AT_ELBOW + (el.N_EK,)


def parameters(elastic: bool) -> tuple[ParamSpec, ...]:
    """The parameters a five-bar recipe must give, all of them."""
    return ELASTIC_PARAMS if elastic else RIGID_PARAMS


def _chain(i: int, side: float, p: Mapping[str, Any], elastic: bool) -> Chain:
    drive = rotor(f"rotor_{i}", p["Jm"])
    upper = slender_rod(f"upper_{i}", p["m1"], p["l1"])
    if not elastic:  # the elbow mass sits at the upper arm's end
        elbow = Body(f"elbow_{i}", p["mj"], (p["l1"], 0.0, 0.0))
        joints = [Joint(f"qa_{i}", "revolute", "actuated", origin=(side * p["a"], 0.0, 0.0),
                        bodies=(drive, upper, elbow)),
                  Joint(f"qp_{i}", "revolute", "passive", origin=(p["l1"], 0.0, 0.0),
                        bodies=(slender_rod(f"lower_{i}", p["m2"], p["l2"]),))]
        return Chain(f"chain_{i}", tuple(joints), tip=(p["l2"], 0.0, 0.0))
    n = int(p["n_ek"])
    joints = [Joint(f"qa_{i}", "revolute", "actuated", origin=(side * p["a"], 0.0, 0.0), bodies=(drive, upper))]
    joints += el.deflection_joints(i, p["l1"], p["mj"], n)
    joints.append(Joint(f"qp_{i}", "revolute", "passive", bodies=(slender_rod(f"lower_{i}", p["m2"], p["l2"]),),
                        parent=el.after_deflection(n)))
    k, d = el.stiffness(p["l1"], p["c"], p["d"], n)
    return Chain(f"chain_{i}", tuple(joints), tip=(p["l2"], 0.0, 0.0), stiffness=k, damping=d)


def build(p: Mapping[str, Any], elastic: bool, name: str = "fivebar") -> MechanismDef:
    """The five-bar's parts from its parameters (floats or CasADi symbols)."""
    chains = (_chain(1, -1.0, p, elastic), _chain(2, 1.0, p, elastic))
    n = int(p["n_ek"]) if elastic else 0
    e1, e2 = (el.deflection_names(1, n), el.deflection_names(2, n)) if elastic else ([], [])
    independent = tuple(["qa_1", *e1, "qa_2", *e2])
    home = tuple([2.1] + [0.0] * n + [1.0] + [0.0] * n)
    box = ((1.8, 2.4),) + ((-5e-5, 5e-5),) * n + ((0.7, 1.3),) + ((-5e-5, 5e-5),) * n

    def closed_form(qi: Sequence[Any]) -> tuple[list[Any], list[Any]]:
        return _assemble(p, elastic, qi)

    return MechanismDef(
        name=name, dim=2, chains=chains, platform=Platform("point", p["me"]),
        gravity=(0.0, -p["g"], 0.0), independent=independent, home=home,
        workspace=box,
        assemble_closed_form=closed_form,
        notes={"X": "the end effector point X is the tip of chain 1",
               "assembly": "elbows outwards: the end effector lies to the left of the line "
                           "from elbow 1 to elbow 2 (above it in the usual workspace)"},
    )


def _assemble(p: Mapping[str, Any], elastic: bool, qi: Sequence[Any]) -> tuple[list[Any], list[Any]]:
    """Tree coordinates from the independent ones by circle intersection (elbows out).

    Returns the tree coordinates and one margin, ``l2^2 - (d/2)^2`` scaled by ``1/l2^2``
    (d: elbow distance), which is > 0 exactly when the two lower arms can meet.
    """
    n = int(p["n_ek"]) if elastic else 0
    qa1, qa2 = qi[0], qi[1 + n]
    defl1, defl2 = list(qi[1:1 + n]), list(qi[2 + n:2 + 2 * n])
    qe1, qe2 = (defl1[-1], defl2[-1]) if elastic else (0.0, 0.0)  # the lower arm hangs at the last point
    u1 = ca.vertcat(ca.cos(qa1), ca.sin(qa1))
    u2 = ca.vertcat(ca.cos(qa2), ca.sin(qa2))
    n1 = ca.vertcat(-u1[1], u1[0])
    n2 = ca.vertcat(-u2[1], u2[0])
    e1 = ca.vertcat(-p["a"], 0.0) + p["l1"] * u1 + qe1 * n1
    e2 = ca.vertcat(p["a"], 0.0) + p["l1"] * u2 + qe2 * n2
    dv = e2 - e1
    d2 = ca.dot(dv, dv)
    h2 = p["l2"] ** 2 - d2 / 4.0
    h = ca.sqrt(ca.fmax(h2, 0.0) / d2)
    x = (e1 + e2) / 2.0 + h * ca.vertcat(-dv[1], dv[0])
    v1, v2 = x - e1, x - e2
    qp1 = ca.atan2(u1[0] * v1[1] - u1[1] * v1[0], ca.dot(u1, v1))
    qp2 = ca.atan2(u2[0] * v2[1] - u2[1] * v2[0], ca.dot(u2, v2))
    q = [qa1, *defl1, qp1, qa2, *defl2, qp2]
    return q, [h2 / p["l2"] ** 2]
