"""Mechanism descriptions and the registry of robot builders."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from . import arm2, fivebar, hexa, pantograph, rrr3, triglide
from .params import ParamSpec
from .parts import Body, Chain, Joint, MechanismDef, Platform


@dataclass(frozen=True)
class Builder:
    """How to make one kind of robot: its parameters and a function from them to parts."""

    kind: str
    parameters: Callable[[bool], tuple[ParamSpec, ...]]
    build: Callable[[Mapping[str, Any], bool, str], MechanismDef]
    doc: str
    elastic: bool = True  # whether it has an elastic variant


BUILDERS: dict[str, Builder] = {
    "arm2": Builder("arm2", arm2.parameters, arm2.build,
                    "two-link planar arm with geared drives (the second seed's, serial)", elastic=False),
    "pantograph": Builder("pantograph", pantograph.parameters, pantograph.build,
                          "pantograph leg (AMRU5-like): hip yaw and a horizontal slider, two loops in one "
                          "branched chain", elastic=False),
    "fivebar": Builder("fivebar", fivebar.parameters, fivebar.build, "planar five-bar, point end effector"),
    "hexa": Builder("hexa", hexa.parameters, hexa.build, "HEXA: 6-RUS, six rotary drives in pairs, 6-DOF platform"),
    "rrr3": Builder("rrr3", rrr3.parameters, rrr3.build, "planar 3-RRR, rotating triangular platform"),
    "triglide": Builder("triglide", triglide.parameters, triglide.build,
                        "TRIGLIDE: 3 linear drives, translational platform"),
}

__all__ = ["BUILDERS", "Body", "Builder", "Chain", "Joint", "MechanismDef", "ParamSpec", "Platform"]
