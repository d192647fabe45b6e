"""The second seed's two-link planar arm with geared drives (Sciavicco and Siciliano's example, the
seed's section 4.1 and eq. 17): a serial mechanism, no closure.

Conventions (docs/mechanisms.md): the xy-plane, gravity along -y; ``q1`` is link 1's angle from +x,
``q2`` link 2's angle relative to link 1; the torques are on the joint side, after the gears. Drive i's
rotor turns at k_ri times the joint's rate relative to the link before it: rotor 1 on the base,
rotor 2 on link 1 at joint 2, where motor 2's mass sits too.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from .params import ParamSpec
from .parts import Body, Chain, Joint, MechanismDef, Platform, rotor

PARAMS = (
    ParamSpec("a1", "m", "positive", "link 1 length (joint 1 to joint 2)"),
    ParamSpec("a2", "m", "positive", "link 2 length (joint 2 to the tip)"),
    ParamSpec("l1", "m", "nonnegative", "joint 1 to link 1's centre of mass"),
    ParamSpec("l2", "m", "nonnegative", "joint 2 to link 2's centre of mass"),
    ParamSpec("ml1", "kg", "nonnegative", "link 1 mass"),
    ParamSpec("ml2", "kg", "nonnegative", "link 2 mass"),
    ParamSpec("Il1", "kg m^2", "nonnegative", "link 1 inertia about its centre of mass, normal to the plane"),
    ParamSpec("Il2", "kg m^2", "nonnegative", "link 2 inertia about its centre of mass, normal to the plane"),
    ParamSpec("kr1", "1", "positive", "gear ratio of drive 1 (rotor turns per joint turn)"),
    ParamSpec("kr2", "1", "positive", "gear ratio of drive 2"),
    ParamSpec("mm1", "kg", "nonnegative", "motor 1 mass (on the fixed base: it does not move)"),
    ParamSpec("mm2", "kg", "nonnegative", "motor 2 mass, on link 1 at joint 2"),
    ParamSpec("Im1", "kg m^2", "nonnegative", "rotor 1 inertia about its axis"),
    ParamSpec("Im2", "kg m^2", "nonnegative", "rotor 2 inertia about its axis"),
    ParamSpec("mL", "kg", "nonnegative", "payload point mass at the tip", 0.0),
    ParamSpec("g", "m/s^2", "nonnegative", "gravity, along -y"),
)


def parameters(elastic: bool) -> tuple[ParamSpec, ...]:
    """The arm's parameters (it has no elastic variant: ``recipe`` refuses one)."""
    return PARAMS


def _link(name: str, mass: Any, com: Any, inertia: Any) -> Body:
    """A link along local +x: centre of mass at ``com``; ``inertia`` normal to the plane (z), the same
    about y and none about the link's own axis (a body thin about x: only Izz enters planar motion)."""
    return Body(name, mass, (com, 0.0, 0.0), ((0.0, 0.0, 0.0), (0.0, inertia, 0.0), (0.0, 0.0, inertia)))


def build(p: Mapping[str, Any], elastic: bool, name: str = "arm2") -> MechanismDef:
    """The arm's parts from its parameters (floats or CasADi symbols)."""
    joints = (
        Joint("q1", "revolute", "actuated",
              bodies=(rotor("rotor_1", p["Im1"], p["kr1"]), _link("link_1", p["ml1"], p["l1"], p["Il1"]),
                      Body("motor_2", p["mm2"], (p["a1"], 0.0, 0.0)))),
        Joint("q2", "revolute", "actuated", origin=(p["a1"], 0.0, 0.0),
              bodies=(rotor("rotor_2", p["Im2"], p["kr2"]), _link("link_2", p["ml2"], p["l2"], p["Il2"]))),
    )

    def closed_form(qi: Sequence[Any]) -> tuple[list[Any], list[Any]]:
        return list(qi), []

    return MechanismDef(
        name=name, dim=2, chains=(Chain("arm", joints, tip=(p["a2"], 0.0, 0.0)),),
        platform=Platform("point", p["mL"], name="tip"), gravity=(0.0, -p["g"], 0.0),
        independent=("q1", "q2"), home=(math.pi / 2, math.pi / 2),
        workspace=((0.0, math.pi), (0.0, math.pi)), assemble_closed_form=closed_form,
        notes={"X": "the tip of link 2, where f_ext acts and the payload mL sits",
               "serial": "no closure: the tree coordinates are the independent ones (W = 1)"},
    )
