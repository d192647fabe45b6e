"""The TRIGLIDE (a linear delta): three vertical linear drives at 120 degrees around a
translational platform (X = x, y, z), gravity along -z; optionally a compliant drive.

Chain i (i = 1, 2, 3) runs on a vertical rail at radius Rb, azimuth t_i = 90 + 120 (i - 1)
degrees. ``qa_i`` is the height of the drive's motor side (which carries the drive's reflected
inertia as the mass ``m_drive``); in the elastic variant ``qe_i`` is the compliance of the
drive along its axis, between the motor side and the carriage (mass ``m_carriage``); in the
rigid variant the carriage moves with qa_i. At the carriage a universal joint holds the rod
(the parallelogram pair as one equivalent rod of length L and mass m_rod): ``qp_i_1`` tilts the
rod about the rail's tangential axis (0 = horizontal, pointing at the centre; positive =
downwards), ``qp_i_2`` swings it about the axis normal to the rod in the vertical plane. The
rod's end is held to the platform point at radius Rp, azimuth t_i. Independent coordinates:
x, y, z and the elastic ones. Home: platform centred on the axis, carriages at qa = 0.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from . import symmath as sm
from .params import ParamSpec
from .parts import Body, Chain, Joint, MechanismDef, Platform

RIGID_PARAMS = (
    ParamSpec("Rb", "m", "positive", "radius of the rails (carriage joints)"),
    ParamSpec("Rp", "m", "positive", "radius of the platform joints"),
    ParamSpec("L", "m", "positive", "rod length (parallelogram pair as one rod)"),
    ParamSpec("m_drive", "kg", "nonnegative", "drive's reflected inertia, on the motor side (qa)"),
    ParamSpec("m_carriage", "kg", "nonnegative", "carriage mass"),
    ParamSpec("m_rod", "kg", "nonnegative", "rod mass (the pair, slender)"),
    ParamSpec("mp", "kg", "positive", "platform mass"),
    ParamSpec("Rdisc", "m", "positive", "radius of the disc the platform's inertia is modelled as"),
    ParamSpec("g", "m/s^2", "nonnegative", "gravity, along -z"),
)
ELASTIC_PARAMS = RIGID_PARAMS + (
    ParamSpec("c", "N/m", "positive", "stiffness of each drive along its axis"),
    ParamSpec("d", "N s/m", "nonnegative", "damping of each drive along its axis"),
)
ANGLES = (math.pi / 2, math.pi / 2 + 2 * math.pi / 3, math.pi / 2 + 4 * math.pi / 3)


def parameters(elastic: bool) -> tuple[ParamSpec, ...]:
    """The parameters a TRIGLIDE recipe must give."""
    return ELASTIC_PARAMS if elastic else RIGID_PARAMS


def _rail_frame(t: float) -> tuple[tuple[float, float, float], ...]:
    """Rotation whose x axis points from the rail at azimuth t to the centre, z up."""
    cx, cy = -math.cos(t), -math.sin(t)
    return ((cx, -cy, 0.0), (cy, cx, 0.0), (0.0, 0.0, 1.0))


def _chain(i: int, t: float, p: Mapping[str, Any], elastic: bool) -> Chain:
    up = (0.0, 0.0, 1.0)
    drive = Body(f"drive_{i}", p["m_drive"])
    carriage = Body(f"carriage_{i}", p["m_carriage"])
    i_t = p["m_rod"] * p["L"] ** 2 / 12.0
    rod = Body(f"rod_{i}", p["m_rod"], (p["L"] / 2, 0.0, 0.0), ((0.0, 0.0, 0.0), (0.0, i_t, 0.0), (0.0, 0.0, i_t)))
    base = (p["Rb"] * math.cos(t), p["Rb"] * math.sin(t), 0.0)
    joints = [Joint(f"qa_{i}", "prismatic", "actuated", axis=up, origin=base,
                    bodies=(drive,) if elastic else (drive, carriage))]
    if elastic:
        joints.append(Joint(f"qe_{i}", "prismatic", "elastic", axis=up, bodies=(carriage,)))
    joints.append(Joint(f"qp_{i}_1", "revolute", "passive", axis=(0.0, 1.0, 0.0), rotation=_rail_frame(t)))
    joints.append(Joint(f"qp_{i}_2", "revolute", "passive", axis=(0.0, 0.0, 1.0), bodies=(rod,)))
    k = ((p["c"],),) if elastic else ()
    d = ((p["d"],),) if elastic else ()
    return Chain(f"chain_{i}", tuple(joints), tip=(p["L"], 0.0, 0.0), stiffness=k, damping=d)


def build(p: Mapping[str, Any], elastic: bool, name: str = "triglide") -> MechanismDef:
    """The TRIGLIDE's parts from its parameters (floats)."""
    chains = tuple(_chain(i + 1, t, p, elastic) for i, t in enumerate(ANGLES))
    att = tuple((p["Rp"] * math.cos(t), p["Rp"] * math.sin(t), 0.0) for t in ANGLES)
    i_d = p["mp"] * p["Rdisc"] ** 2
    disc = ((i_d / 4, 0.0, 0.0), (0.0, i_d / 4, 0.0), (0.0, 0.0, i_d / 2))
    platform = Platform("translational", p["mp"], inertia=disc, attachments=att)
    reach = p["Rb"] - p["Rp"]
    if sm.numeric(reach, p["L"]) and not reach < p["L"]:
        raise ValueError(f"{name}: the rods (L = {p['L']}) cannot reach the platform (Rb - Rp = {reach})")
    drop = sm.sqrt(p["L"] ** 2 - reach**2)
    tilt = sm.atan2(drop, reach)
    guess: list[float] = []
    for _ in ANGLES:
        guess += [0.0, 0.0, tilt, 0.0] if elastic else [0.0, tilt, 0.0]
    guess += [0.0, 0.0, -drop]
    independent = ("x", "y", "z") + (("qe_1", "qe_2", "qe_3") if elastic else ())
    home = (0.0, 0.0, -drop) + ((0.0, 0.0, 0.0) if elastic else ())
    return MechanismDef(name=name, dim=3, chains=chains, platform=platform, gravity=(0.0, 0.0, -p["g"]),
                     independent=independent, home=home, home_guess=tuple(guess),
                     workspace=((-0.05, 0.05), (-0.05, 0.05), (-drop - 0.05, -drop + 0.05))
                     + ((-5e-5, 5e-5),) * (3 if elastic else 0),
                     notes={"X": "platform position x, y, z (m) of its centre; it does not rotate",
                            "assembly": "rods pointing down and inwards (qp_i_1 > 0), found by Newton's "
                                        "method from home"})
