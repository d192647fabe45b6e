"""A pantograph leg like the AMRU5's (the second seed's section 4.2 and eq. 18; the design is ours,
docs/mechanisms.md draws it): a planar pantograph in the leg's vertical plane, the plane turning about
the vertical hip axis.

The leg frame turns with ``theta`` about world z; in it, x points outwards, z up, and the pantograph's
plane is y = e (offset sideways from the hip axis). In that plane, angles are measured downwards from
+x (revolute joints about +y). The pantograph has four bars:

- the upper bar V-N-K (length a) from the hip pivot V, which sits on the vertical slider r3, here
  locked (the seed decouples it), so V is fixed;
- the lower bar K-M-F (length b) from the knee K to the foot F;
- the short bar N-H (length b / k) from N on the upper bar, a / k from V;
- the bar H-M (length a (1 - 1/k)) from H to M on the lower bar, b / k from K.

N-K-M-H is a parallelogram, so V, H and F stay on one line with F - V = k (H - V): the foot moves k
times the point H, which the horizontal slider ``r`` drives along the line z = -d. The drives are
``theta`` and ``r`` (eq. 18's coordinates); the tree is one chain branching at the hip and at the
upper bar, closed by two loops inside it (at H and at M), and the foot is a point on the lower bar.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from . import symmath as sm
from .params import ParamSpec
from .parts import Body, Chain, Joint, Loop, MechanismDef, Platform, slender_rod

PARAMS = (
    ParamSpec("a", "m", "positive", "upper bar V-K, hip pivot to knee"),
    ParamSpec("b", "m", "positive", "lower bar K-F, knee to foot"),
    ParamSpec("k", "1", "positive", "magnification: the foot moves k times the point H (> 1)"),
    ParamSpec("d", "m", "positive", "depth of the horizontal slider's line below the hip pivot"),
    ParamSpec("e", "m", "nonnegative", "sideways offset of the leg's plane from the hip axis"),
    ParamSpec("m1", "kg", "nonnegative", "upper bar mass (uniform rod)"),
    ParamSpec("m2", "kg", "nonnegative", "lower bar mass (uniform rod)"),
    ParamSpec("m3", "kg", "nonnegative", "short bar N-H mass (uniform rod)"),
    ParamSpec("m4", "kg", "nonnegative", "bar H-M mass (uniform rod)"),
    ParamSpec("ms", "kg", "nonnegative", "horizontal slider's carriage mass, at H"),
    ParamSpec("mf", "kg", "nonnegative", "foot point mass, at F"),
    ParamSpec("Jh", "kg m^2", "nonnegative", "hip yoke's inertia about the vertical hip axis"),
    ParamSpec("g", "m/s^2", "nonnegative", "gravity, along -z"),
)
Y = (0.0, 1.0, 0.0)  # the in-plane joints' axis: +y of the leg frame, so angles grow downwards from +x


def parameters(elastic: bool) -> tuple[ParamSpec, ...]:
    """The leg's parameters (it has no elastic variant: ``recipe`` refuses one)."""
    return PARAMS


def build(p: Mapping[str, Any], elastic: bool, name: str = "pantograph") -> MechanismDef:
    """The leg's parts from its parameters (floats or CasADi symbols)."""
    a, b, k, d, e = p["a"], p["b"], p["k"], p["d"], p["e"]
    l3, l4 = b / k, a * (1.0 - 1.0 / k)
    joints = (
        Joint("theta", "revolute", "actuated", axis=(0.0, 0.0, 1.0),
              bodies=(Body("hip", 0.0, inertia=((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, p["Jh"]))),)),
        Joint("r", "prismatic", "actuated", axis=(1.0, 0.0, 0.0), origin=(0.0, e, -d), parent=0,
              bodies=(Body("carriage", p["ms"]),)),
        Joint("q_hm", "revolute", "passive", axis=Y, parent=1, bodies=(slender_rod("bar_hm", p["m4"], l4),)),
        Joint("q_vk", "revolute", "passive", axis=Y, origin=(0.0, e, 0.0), parent=0,
              bodies=(slender_rod("bar_vk", p["m1"], a),)),
        Joint("q_kf", "revolute", "passive", axis=Y, origin=(a, 0.0, 0.0), parent=3,
              bodies=(slender_rod("bar_kf", p["m2"], b),)),
        Joint("q_nh", "revolute", "passive", axis=Y, origin=(a / k, 0.0, 0.0), parent=3,
              bodies=(slender_rod("bar_nh", p["m3"], l3),)),
    )
    loops = (
        Loop("M", 0, joint_a=2, point_a=(l4, 0.0, 0.0), joint_b=4, point_b=(b / k, 0.0, 0.0), frame=0, axes=(0, 2)),
        Loop("H", 0, joint_a=5, point_a=(l3, 0.0, 0.0), joint_b=1, point_b=(0.0, 0.0, 0.0), frame=0, axes=(0, 2)),
    )

    def closed_form(qi: Sequence[Any]) -> tuple[list[Any], list[Any]]:
        """Tree coordinates from (theta, r): the foot at F = k (r, -d) from V, the two bars by the
        triangle V-K-F (knee forward), the parallelogram's bars parallel to them."""
        theta, r = qi
        fx, fz = k * r, -k * d
        c2 = (fx * fx + fz * fz - a * a - b * b) / (2.0 * a * b)
        s2 = sm.sqrt(sm.clamp(1.0 - c2 * c2, 0.0, 1.0))
        q2 = sm.atan2(s2, c2)
        q1 = sm.atan2(-fz, fx) - sm.atan2(b * s2, a + b * c2)
        return [theta, r, q1, q1, q2, q2], [1.0 - c2 * c2]

    return MechanismDef(
        name=name, dim=3, chains=(Chain("leg", joints, tip=(b, 0.0, 0.0), tip_joint=4),),
        platform=Platform("point", p["mf"], name="foot"), gravity=(0.0, 0.0, -p["g"]),
        independent=("theta", "r"), home=(0.0, 0.02),
        workspace=((-0.6, 0.6), (-0.07, 0.07)), assemble_closed_form=closed_form, loops=loops,
        notes={"X": "the foot F on the lower bar, where f_ext acts and the foot mass mf sits",
               "loops": "H (the short bar's end on the carriage) and M (the bar from H on the lower bar), "
                        "in the leg plane's x and z"},
    )
