"""The HEXA (6-RUS, after Pierrot): six rotary drives in three pairs on the base, each with an
upper arm pointing inwards, a rod from the arm's end to a 6-DOF platform hanging below the base
(X = x, y, z, rx, ry, rz), gravity along -z; optionally a lateral elastic deflection of each
upper arm's end.

Layout. The base lies in the plane z = 0. Pair k (k = 0, 1, 2) is centred at Rb * e_r(t_k),
t_k = 90 + 120 k degrees; its two drives sit at +-sb along the tangent e_t(t_k), both axes
horizontal. Chain i = 2 k + 1 is the drive on the clockwise side (s = -1), chain i = 2 k + 2
the one on the counter-clockwise side (s = +1). At qa = 0 the upper arm is horizontal and
points inwards, along -e_r(t_k) turned by s * psi about +z (psi < 0 splays the two arms of a
pair apart, each towards its own platform pair). The platform's attachments come in three
pairs too, centred at the azimuths t_k +- 60 degrees (between the base pairs), at radius Rp in
platform axes, the two points of a pair 2 sp apart; chain (k, s) reaches the platform pair at
t_k + s * 60 degrees, at its point nearer to base pair k. So the two arms of a base pair reach
towards different platform pairs, and each platform pair is held by arms of two base pairs.

Chain i: ``qa_i`` turns the arm about its drive axis; in the drive's frame x is the arm,
y = -z (world) at qa = 0 and z = x * y the drive axis, so qa > 0 lowers the arm. ``qe_i``
(elastic variant) is the deflection of the arm's end along the arm's y, i.e. in the arm's swing
plane, perpendicular to the arm; the elbow mass rides on it. At the elbow a universal joint:
``qp_i_1`` about an axis parallel to the drive axis, then ``qp_i_2`` about the arm's direction
turned by qp_i_1 (orthogonal to the first); at qp = 0 the rod points along the arm's y (straight
down when the arm is horizontal). The rod's end is held to the platform point by a spherical
joint, which is the cut and is not modelled.

Independent coordinates: x, y, z, rx, ry, rz and the elastic ones. Home: platform centred on
the axis with zero angles, at the height where every arm is horizontal (qa = 0).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from . import elastic as el
from . import symmath as sm
from .params import ParamSpec
from .parts import Body, Chain, Joint, Mat3, MechanismDef, Platform, Vec3, rotor

RIGID_PARAMS = (
    ParamSpec("Rb", "m", "positive", "radius of the circle through the centres of the three drive pairs"),
    ParamSpec("sb", "m", "positive", "half distance between the two drives of a pair (along the tangent)"),
    ParamSpec("psi", "rad", "any", "splay of each arm from the radial direction (< 0: a pair's arms diverge)"),
    ParamSpec("Rp", "m", "positive", "radius of the platform attachment points (platform axes)"),
    ParamSpec("sp", "m", "positive", "half distance between the two attachment points of a platform pair"),
    ParamSpec("l1", "m", "positive", "upper arm length (drive axis to elbow)"),
    ParamSpec("l2", "m", "positive", "rod length (elbow to platform point)"),
    ParamSpec("m1", "kg", "nonnegative", "upper arm mass (slender rod)"),
    ParamSpec("m2", "kg", "nonnegative", "rod mass (slender, no inertia about its own axis)"),
    ParamSpec("mp", "kg", "positive", "platform mass"),
    ParamSpec("Rdisc", "m", "positive", "radius of the disc the platform's inertia is modelled as"),
    ParamSpec("Jm", "kg m^2", "nonnegative", "rotor inertia on each drive, about its axis"),
    ParamSpec("mj", "kg", "nonnegative", "elbow point mass (at the upper arm's end)"),
    ParamSpec("g", "m/s^2", "nonnegative", "gravity, along -z"),
)
ELASTIC_PARAMS = RIGID_PARAMS + (
    ParamSpec("c", "N/m", "positive", "stiffness of each upper arm's end in its swing plane"),
    ParamSpec("d", "N s/m", "nonnegative", "damping of each upper arm's end in its swing plane"),
    el.N_EK,
)
PAIRS = (math.pi / 2, math.pi / 2 + 2 * math.pi / 3, math.pi / 2 + 4 * math.pi / 3)
SIDES = (-1.0, 1.0)
STAGGER = math.pi / 3  # azimuth of a platform pair from the base pairs it lies between
_DEG10 = math.radians(10.0)
# The box around home the assembly is checked over: +-50 mm in x, y, z, +-10 degrees in rx, ry, rz.
BOX = ((-0.05, 0.05),) * 3 + ((-_DEG10, _DEG10),) * 3


def parameters(elastic: bool) -> tuple[ParamSpec, ...]:
    """The parameters a HEXA recipe must give."""
    return ELASTIC_PARAMS if elastic else RIGID_PARAMS


def _unit(t: float) -> Vec3:
    return (math.cos(t), math.sin(t), 0.0)


def _drive(t: float, s: float, p: Mapping[str, Any]) -> tuple[Vec3, Mat3]:
    """Drive position (world) and frame (columns: arm, swing normal, drive axis) of chain (t, s)."""
    er, et = _unit(t), _unit(t + math.pi / 2)
    base = (p["Rb"] * er[0] + s * p["sb"] * et[0], p["Rb"] * er[1] + s * p["sb"] * et[1], 0.0)
    a = t + math.pi + s * p["psi"]
    x, y = (sm.cos(a), sm.sin(a), 0.0), (0.0, 0.0, -1.0)
    z = (x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0])
    return base, ((x[0], y[0], z[0]), (x[1], y[1], z[1]), (x[2], y[2], z[2]))


def _attachment(t: float, s: float, p: Mapping[str, Any]) -> Vec3:
    """Platform point (platform axes) of chain (t, s): pair at t + s*60 deg, side nearer to t."""
    ph = t + s * STAGGER
    pr, pt = _unit(ph), _unit(ph + math.pi / 2)
    centre = sm.sqrt(p["Rp"] ** 2 - p["sp"] ** 2)
    return (centre * pr[0] - s * p["sp"] * pt[0], centre * pr[1] - s * p["sp"] * pt[1], 0.0)


def _slender(name: str, mass: Any, length: Any, axis: int) -> Body:
    """A slender rod from the joint along local axis ``axis``: m L^2/12 across, none along."""
    i_t = mass * length**2 / 12.0
    com = [0.0, 0.0, 0.0]
    com[axis] = length / 2.0
    inertia = [i_t, i_t, i_t]
    inertia[axis] = 0.0
    return Body(name, mass, (com[0], com[1], com[2]),
                ((inertia[0], 0.0, 0.0), (0.0, inertia[1], 0.0), (0.0, 0.0, inertia[2])))


def _chain(i: int, t: float, s: float, p: Mapping[str, Any], elastic: bool) -> Chain:
    base, frame = _drive(t, s, p)
    arm = (rotor(f"rotor_{i}", p["Jm"]), _slender(f"upper_{i}", p["m1"], p["l1"], 0))
    rod = (_slender(f"rod_{i}", p["m2"], p["l2"], 1),)
    if not elastic:  # the elbow mass sits at the arm's end
        elbow = Body(f"elbow_{i}", p["mj"], (p["l1"], 0.0, 0.0))
        joints = [Joint(f"qa_{i}", "revolute", "actuated", origin=base, rotation=frame, bodies=arm + (elbow,)),
                  Joint(f"qp_{i}_1", "revolute", "passive", axis=(0.0, 0.0, 1.0), origin=(p["l1"], 0.0, 0.0)),
                  Joint(f"qp_{i}_2", "revolute", "passive", axis=(1.0, 0.0, 0.0), bodies=rod)]
        return Chain(f"chain_{i}", tuple(joints), tip=(0.0, p["l2"], 0.0))
    n = int(p["n_ek"])  # the arm as a cantilever; the elbow (last point) carries the rod
    joints = [Joint(f"qa_{i}", "revolute", "actuated", origin=base, rotation=frame, bodies=arm)]
    joints += el.deflection_joints(i, p["l1"], p["mj"], n)
    joints.append(Joint(f"qp_{i}_1", "revolute", "passive", axis=(0.0, 0.0, 1.0), parent=el.after_deflection(n)))
    joints.append(Joint(f"qp_{i}_2", "revolute", "passive", axis=(1.0, 0.0, 0.0), bodies=rod))
    k, d = el.stiffness(p["l1"], p["c"], p["d"], n)
    return Chain(f"chain_{i}", tuple(joints), tip=(0.0, p["l2"], 0.0), stiffness=k, damping=d)


def _home(p: Mapping[str, Any]) -> tuple[float, list[tuple[float, float]]]:
    """Platform height with every arm horizontal, and each chain's (qp_1, qp_2) there."""
    drops, ujs = [], []
    for t in PAIRS:
        for s in SIDES:
            base, frame = _drive(t, s, p)
            elbow = [base[r] + p["l1"] * frame[r][0] for r in range(3)]
            a = _attachment(t, s, p)
            h2 = (a[0] - elbow[0]) ** 2 + (a[1] - elbow[1]) ** 2
            if sm.numeric(h2, p["l2"]) and not h2 < p["l2"] ** 2:
                raise ValueError(f"hexa: the rods (l2 = {p['l2']}) cannot reach the platform with horizontal arms")
            drop = sm.sqrt(p["l2"] ** 2 - h2)
            rod = [a[0] - elbow[0], a[1] - elbow[1], -drop]
            loc = [sum(frame[r][c] * rod[r] for r in range(3)) / p["l2"] for c in range(3)]  # arm axes
            ujs.append((sm.atan2(-loc[0], loc[1]), sm.asin(sm.clamp(loc[2], -1.0, 1.0))))
            drops.append(drop)
    return -drops[0], ujs


def build(p: Mapping[str, Any], elastic: bool, name: str = "hexa") -> MechanismDef:
    """The HEXA's parts from its parameters (floats)."""
    if sm.numeric(p["sp"], p["Rp"]) and not p["sp"] < p["Rp"]:
        raise ValueError(f"{name}: the platform pairs (sp = {p['sp']}) do not fit in the radius Rp = {p['Rp']}")
    sides = [(t, s) for t in PAIRS for s in SIDES]
    chains = tuple(_chain(i + 1, t, s, p, elastic) for i, (t, s) in enumerate(sides))
    i_d = p["mp"] * p["Rdisc"] ** 2
    platform = Platform("spatial", p["mp"],
                        inertia=((i_d / 4, 0.0, 0.0), (0.0, i_d / 4, 0.0), (0.0, 0.0, i_d / 2)),
                        attachments=tuple(_attachment(t, s, p) for t, s in sides))
    z0, ujs = _home(p)
    n = int(p["n_ek"]) if elastic else 0
    guess: list[float] = []
    for qp1, qp2 in ujs:
        guess += [0.0] + [0.0] * n + [qp1, qp2]
    guess += [0.0, 0.0, z0, 0.0, 0.0, 0.0]
    qe = tuple(name for i in range(6) for name in el.deflection_names(i + 1, n)) if elastic else ()
    box = tuple((lo + c, hi + c) for (lo, hi), c in zip(BOX, (0.0, 0.0, z0, 0.0, 0.0, 0.0), strict=True))
    return MechanismDef(name=name, dim=3, chains=chains, platform=platform, gravity=(0.0, 0.0, -p["g"]),
                     independent=("x", "y", "z", "rx", "ry", "rz") + qe,
                     home=(0.0, 0.0, z0, 0.0, 0.0, 0.0) + (0.0,) * len(qe), home_guess=tuple(guess),
                     workspace=box + ((-5e-5, 5e-5),) * len(qe),
                     notes={"X": "platform pose: position x, y, z (m) of its centre and Cardan angles rx, ry, "
                                 "rz (rad), R = Rx(rx) Ry(ry) Rz(rz)",
                            "assembly": "each elbow above the line from its drive axis to its platform point "
                                        "(seen along the drive axis), universal joints as at home; found by "
                                        "Newton's method from home, where every arm is horizontal"})
