"""Standard parameters: the numbers the dynamics is linear in, and their map from the recipe's.

Two levels of parameters (docs/parameters.md):

- **recipe parameters**, named in the TOML (``m1``, ``l1``, ``me``, ``c``, ...), from which a builder
  makes the parts: bodies on the joints, a platform, the chains' stiffness and damping;
- **standard parameters** ``pi``, which this module derives from the parts:
  - per moving frame (every joint that carries a body, chain by chain, then the platform body): the
    mass ``m``, the first moment ``m c`` (``mx, my, mz``) and the inertia about the frame's origin
    (``Ixx, Ixy, Ixz, Iyy, Iyz, Izz``), all in the frame after the joint. A frame's bodies (links,
    point masses) are lumped into these ten;
  - after its frame's ten, a drive's rotor inertia about the joint axis (``<joint>.Ia``, from the
    ``Body.armature`` parts): kept apart, since a rotor's inertia about its axis alone is not a rigid
    body's and would make the frame's tensor fail the triangle inequalities. A geared rotor's ``Ia`` is
    its own inertia I_m; the gear ratio is a known coefficient of its column (k_r^2 on the joint,
    k_r in the coupling with the joints before);
  - the mass of a point end effector (it has no frame of its own);
  - per chain with elastic coordinates, every entry of its stiffness and damping matrices, row by row
    (``K[a,b]``: the force on coordinate a per unit of coordinate b; ``D[a,b]`` per unit rate). Both
    triangles, so a damping that is not symmetric is represented too;
  - per drive, its viscous and Coulomb friction (``<joint>.fv``, ``<joint>.fc``), zero unless the recipe
    gives ``fv``, ``fc``: the regressor has their columns dq and tanh(dq / FRICTION_EPS) either way.

The map recipe -> standard is the builder followed by ``lump``; run on CasADi symbols it gives the
map symbolically (a recipe mass feeds several frames, a length the inertias). ``standard_mechanism``
makes the same mechanism with a symbol in place of every standard parameter: its dynamics is then
linear in them by construction (``symbolic.chain`` writes it in these terms), which is what the
regressor is the Jacobian of.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import casadi as ca

from .parts import Body, Chain, Inertial, Joint, MechanismDef

INERTIAL = (("m", "kg", "mass"), ("mx", "kg m", "first moment m c, x"), ("my", "kg m", "first moment m c, y"),
            ("mz", "kg m", "first moment m c, z"), ("Ixx", "kg m^2", "inertia about the origin, xx"),
            ("Ixy", "kg m^2", "inertia about the origin, xy"), ("Ixz", "kg m^2", "inertia about the origin, xz"),
            ("Iyy", "kg m^2", "inertia about the origin, yy"), ("Iyz", "kg m^2", "inertia about the origin, yz"),
            ("Izz", "kg m^2", "inertia about the origin, zz"))
_TENSOR = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))  # Ixx .. Izz in the 3x3 tensor


@dataclass(frozen=True)
class StandardParameter:
    """One entry of pi: its name, unit and meaning."""

    name: str
    unit: str
    doc: str


def lump(bodies: Sequence[Body | Inertial]) -> tuple[Any, list[Any], list[list[Any]]]:
    """The bodies of one frame as (m, m c, inertia about the origin), in the frame's axes (parallel axes
    for each ``Body``: I_c + m (|c|^2 1 - c c')). Works on floats and on CasADi symbols."""
    m: Any = 0.0
    h: list[Any] = [0.0, 0.0, 0.0]
    inertia: list[list[Any]] = [[0.0] * 3 for _ in range(3)]
    for b in bodies:
        if isinstance(b, Body) and b.armature:
            continue  # a rotor: the joint's Ia (``armature``)
        if isinstance(b, Inertial):
            bm, bh, bi = b.mass, list(b.first_moment), [list(r) for r in b.inertia]
        else:
            c = list(b.com)
            cc = c[0] * c[0] + c[1] * c[1] + c[2] * c[2]
            bm, bh = b.mass, [b.mass * x for x in c]
            bi = [[b.inertia[i][j] + b.mass * ((cc if i == j else 0.0) - c[i] * c[j]) for j in range(3)]
                  for i in range(3)]
        m = m + bm
        h = [h[i] + bh[i] for i in range(3)]
        inertia = [[inertia[i][j] + bi[i][j] for j in range(3)] for i in range(3)]
    return m, h, inertia


def armature(joint: Joint) -> Any | None:
    """The rotor inertia about the joint's axis (its rotors' ``Body.armature`` inertias, a' I a), or None
    when the joint drives no rotor."""
    rotors = [b for b in joint.bodies if isinstance(b, Body) and b.armature]
    if not rotors:
        return None
    a = joint.axis
    return sum(sum(a[i] * b.inertia[i][j] * a[j] for i in range(3) for j in range(3) if a[i] != 0 and a[j] != 0)
               for b in rotors)


def gear(joint: Joint) -> Any:
    """The gear ratio of the joint's rotors (``parts.rotor``): one per joint, so that their inertias add
    into one ``Ia`` (``parts.validate`` refuses rotors of different gears on one joint)."""
    gears = [b.gear for b in joint.bodies if isinstance(b, Body) and b.armature]
    return gears[0] if gears else 1.0


def _rotor(joint: Joint, inertia: Any) -> Body:
    """A rotor of armature inertia ``inertia`` about the joint's axis a: inertia a a' in the joint's frame,
    with the joint's gear ratio (the ratio is a coefficient of ``Ia``'s column, not a parameter)."""
    a = joint.axis
    zero = 0.0 if isinstance(inertia, (int, float)) else ca.SX(0)
    tensor = tuple(tuple(inertia * a[i] * a[j] if a[i] != 0 and a[j] != 0 else zero for j in range(3))
                   for i in range(3))
    return Body(f"rotor_{joint.name}", 0.0, (0.0, 0.0, 0.0), tensor, armature=True, gear=gear(joint))


def _frames(mech: MechanismDef) -> list[tuple[str, Sequence[Body | Inertial]]]:
    """(joint name, bodies) of every frame that carries a body: chain by chain, then the platform's."""
    out = [(j.name, j.bodies) for ch in mech.chains for j in ch.joints if j.bodies]
    pf = mech.platform
    if pf.kind != "point":
        out.append((pf.name, (pf.standard if pf.standard is not None else
                              Body(pf.name, pf.mass, pf.com, pf.inertia),)))
    return out


def _spring_unit(a: Joint, b: Joint, damping: bool) -> str:
    kinds = {a.kind, b.kind}
    unit = "N/m" if kinds == {"prismatic"} else "N m/rad" if kinds == {"revolute"} else "N/rad"
    return unit.replace("/", " s/", 1) if damping else unit


def _spring_entries(ch: Chain) -> list[tuple[int, int]]:
    n = len(ch.indices("elastic"))
    return [(i, j) for i in range(n) for j in range(n)]


def standard_parameters(mech: MechanismDef) -> tuple[list[StandardParameter], list[Any]]:
    """The standard parameters of a mechanism, in pi's order, and their values (floats for a numeric
    mechanism, expressions for a symbolic one)."""
    specs: list[StandardParameter] = []
    values: list[Any] = []
    joints = {j.name: j for ch in mech.chains for j in ch.joints}
    for frame, bodies in _frames(mech):
        m, h, inertia = lump(bodies)
        specs += [StandardParameter(f"{frame}.{f}", unit, f"{doc}, frame of {frame}") for f, unit, doc in INERTIAL]
        values += [m, *h] + [inertia[i][j] for i, j in _TENSOR]
        ia = armature(joints[frame]) if frame in joints else None
        if ia is not None:
            specs.append(StandardParameter(f"{frame}.Ia", "kg m^2", f"rotor inertia about the axis of {frame}"))
            values.append(ia)
    pf = mech.platform
    if pf.kind == "point":
        specs.append(StandardParameter(f"{pf.name}.m", "kg", "end-effector point mass"))
        values.append(pf.mass)
    for ch in mech.chains:
        el = [ch.joints[k] for k in ch.indices("elastic")]
        for label, mat, damp in (("K", ch.stiffness, False), ("D", ch.damping, True)):
            for i, j in _spring_entries(ch):
                specs.append(StandardParameter(f"{label}[{el[i].name},{el[j].name}]", _spring_unit(el[i], el[j], damp),
                                               f"{'damping' if damp else 'stiffness'} entry of {ch.name}"))
                values.append(mat[i][j])
    for j in _drives(mech):
        turn = j.kind == "revolute"
        specs += [StandardParameter(f"{j.name}.fv", "N m s/rad" if turn else "N s/m", f"viscous friction of {j.name}"),
                  StandardParameter(f"{j.name}.fc", "N m" if turn else "N", f"Coulomb friction of {j.name}")]
        values += list(j.friction)
    return specs, values


def _drives(mech: MechanismDef) -> list[Joint]:
    return [j for ch in mech.chains for j in ch.joints if j.role == "actuated"]


def standard_mechanism(mech: MechanismDef) -> tuple[MechanismDef, ca.SX, list[StandardParameter]]:
    """The mechanism with a symbol for every standard parameter (the vector ``pi``, in
    ``standard_parameters`` order): each body-carrying frame holds one ``Inertial`` of symbols, a point
    end effector a symbolic mass, each elastic chain stiffness and damping matrices of symbols."""
    specs, _ = standard_parameters(mech)
    pi = ca.SX.sym("pi", len(specs))
    return with_standard(mech, [pi[k] for k in range(len(specs))]), pi, specs


def with_standard(mech: MechanismDef, values: Sequence[Any]) -> MechanismDef:
    """The mechanism with its frames, point mass and springs given by standard parameter values (numbers
    or symbols, in ``standard_parameters`` order) instead of its bodies."""
    specs, _ = standard_parameters(mech)
    if len(values) != len(specs):
        raise ValueError(f"{mech.name}: {len(values)} standard parameters given, {len(specs)} expected")
    it = iter(values)
    zero = 0.0 if all(isinstance(v, (int, float)) for v in values) else ca.SX(0)

    def inertial(name: str) -> Inertial:
        k = [next(it) for _ in INERTIAL]
        tensor = [[zero] * 3 for _ in range(3)]
        for (i, j), v in zip(_TENSOR, k[4:], strict=True):
            tensor[i][j] = tensor[j][i] = v
        return Inertial(name, k[0], (k[1], k[2], k[3]), tuple(tuple(r) for r in tensor))

    def parts(j: Joint) -> tuple[Body | Inertial, ...]:
        frame = inertial(j.name)
        return (frame, _rotor(j, next(it))) if armature(j) is not None else (frame,)

    chains = []
    for ch in mech.chains:
        joints = tuple(replace(j, bodies=parts(j)) if j.bodies else j for j in ch.joints)
        chains.append(replace(ch, joints=joints))
    pf = mech.platform
    pf = replace(pf, standard=inertial(pf.name)) if pf.kind != "point" else replace(pf, mass=next(it))
    for c, ch in enumerate(chains):
        n = len(ch.indices("elastic"))
        if not n:
            continue
        mats = []
        for _ in ("K", "D"):
            mat = [[zero] * n for _ in range(n)]
            for i, j in _spring_entries(ch):
                mat[i][j] = next(it)
            mats.append(tuple(tuple(r) for r in mat))
        chains[c] = replace(ch, stiffness=mats[0], damping=mats[1])
    chains = [replace(ch, joints=tuple(replace(j, friction=(next(it), next(it))) if j.role == "actuated" else j
                                       for j in ch.joints)) for ch in chains]
    return replace(mech, chains=tuple(chains), platform=pf)
