"""The planar 3-RRR: three RR chains from a triangular base to a rotating triangular platform
(X = x, y, phi), in the vertical xy-plane with gravity along -y; optionally a lateral
elastic deflection at each elbow, as in the five-bar.

Chain i (i = 1, 2, 3) starts at the base point Rb * (cos t_i, sin t_i), t_i = 90 + 120 (i - 1)
degrees; ``qa_i`` is the absolute angle of its upper arm from +x, ``qe_i`` the elbow's
deflection along the arm's left normal, ``qp_i`` the lower arm's angle relative to the upper
arm. The lower arm's end is held (a revolute joint) to the platform point
Rp * (cos t_i, sin t_i) in platform axes. Independent coordinates: x, y, phi and the elastic
ones. Home: platform centred at the origin, phi = 0, elbows turned counter-clockwise.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from . import elastic as el
from . import symmath as sm
from .params import ParamSpec
from .parts import Body, Chain, Joint, MechanismDef, Platform, rotor, slender_rod

RIGID_PARAMS = (
    ParamSpec("Rb", "m", "positive", "radius of the base joints' circle"),
    ParamSpec("Rp", "m", "positive", "radius of the platform joints' circle"),
    ParamSpec("l1", "m", "positive", "upper arm length"),
    ParamSpec("l2", "m", "positive", "lower arm length"),
    ParamSpec("m1", "kg", "nonnegative", "upper arm mass (slender rod)"),
    ParamSpec("m2", "kg", "nonnegative", "lower arm mass (slender rod)"),
    ParamSpec("mp", "kg", "positive", "platform mass"),
    ParamSpec("Ip", "kg m^2", "positive", "platform inertia about its centre (about z)"),
    ParamSpec("Jm", "kg m^2", "nonnegative", "rotor inertia on each drive"),
    ParamSpec("mj", "kg", "nonnegative", "elbow point mass"),
    ParamSpec("g", "m/s^2", "nonnegative", "gravity, along -y"),
)
ELASTIC_PARAMS = RIGID_PARAMS + el.LATERAL_AT_ELBOW
ANGLES = (math.pi / 2, math.pi / 2 + 2 * math.pi / 3, math.pi / 2 + 4 * math.pi / 3)


def parameters(elastic: bool) -> tuple[ParamSpec, ...]:
    """The parameters a 3-RRR recipe must give."""
    return ELASTIC_PARAMS if elastic else RIGID_PARAMS


def _chain(i: int, t: float, p: Mapping[str, Any], elastic: bool) -> Chain:
    drive = rotor(f"rotor_{i}", p["Jm"])
    base = (p["Rb"] * math.cos(t), p["Rb"] * math.sin(t), 0.0)
    upper = slender_rod(f"upper_{i}", p["m1"], p["l1"])
    lower = (slender_rod(f"lower_{i}", p["m2"], p["l2"]),)
    if not elastic:  # the elbow mass sits at the upper arm's end
        elbow = Body(f"elbow_{i}", p["mj"], (p["l1"], 0.0, 0.0))
        joints = (Joint(f"qa_{i}", "revolute", "actuated", origin=base, bodies=(drive, upper, elbow)),
                  Joint(f"qp_{i}", "revolute", "passive", origin=(p["l1"], 0.0, 0.0), bodies=lower))
        return Chain(f"chain_{i}", joints, tip=(p["l2"], 0.0, 0.0))
    joints = [Joint(f"qa_{i}", "revolute", "actuated", origin=base, bodies=(drive, upper)),
              *el.deflection_joints(i, p["l1"], p["mj"], 1),
              Joint(f"qp_{i}", "revolute", "passive", bodies=lower)]
    k, d = el.stiffness(p["l1"], p["c"], p["d"], 1)
    return Chain(f"chain_{i}", tuple(joints), tip=(p["l2"], 0.0, 0.0), stiffness=k, damping=d)


def _home_chain(t: float, p: Mapping[str, Any]) -> tuple[float, float]:
    """(qa, qp) reaching the platform point at home, elbow counter-clockwise of the line."""
    bx, by = p["Rb"] * math.cos(t), p["Rb"] * math.sin(t)
    ax, ay = p["Rp"] * math.cos(t), p["Rp"] * math.sin(t)
    dx, dy = ax - bx, ay - by
    r = sm.hypot(dx, dy)
    cq = (r * r - p["l1"] ** 2 - p["l2"] ** 2) / (2 * p["l1"] * p["l2"])
    qp = -sm.acos(sm.clamp(cq, -1.0, 1.0))
    qa = sm.atan2(dy, dx) - sm.atan2(p["l2"] * sm.sin(qp), p["l1"] + p["l2"] * sm.cos(qp))
    return qa, qp


def build(p: Mapping[str, Any], elastic: bool, name: str = "rrr3") -> MechanismDef:
    """The 3-RRR's parts from its parameters (floats)."""
    chains = tuple(_chain(i + 1, t, p, elastic) for i, t in enumerate(ANGLES))
    att = tuple((p["Rp"] * math.cos(t), p["Rp"] * math.sin(t), 0.0) for t in ANGLES)
    ip = p["Ip"]
    platform = Platform("planar", p["mp"], inertia=((ip / 2, 0.0, 0.0), (0.0, ip / 2, 0.0), (0.0, 0.0, ip)),
                        attachments=att)
    guess: list[float] = []
    for t in ANGLES:
        qa, qp = _home_chain(t, p)
        guess += [qa, 0.0, qp] if elastic else [qa, qp]
    guess += [0.0, 0.0, 0.0]
    independent = ("x", "y", "phi") + (("qe_1", "qe_2", "qe_3") if elastic else ())
    home = (0.0, 0.0, 0.0) + ((0.0, 0.0, 0.0) if elastic else ())
    return MechanismDef(name=name, dim=2, chains=chains, platform=platform, gravity=(0.0, -p["g"], 0.0),
                     independent=independent, home=home, home_guess=tuple(guess),
                     workspace=((-0.03, 0.03), (-0.03, 0.03), (-0.2, 0.2)) + ((-5e-5, 5e-5),) * (3 if elastic else 0),
                     notes={"X": "platform pose x, y (m) and phi (rad, about +z) of its centre",
                            "assembly": "elbows as at home (each lower arm turned clockwise from its "
                                        "upper arm, qp_i < 0), found by Newton's method from home"})
