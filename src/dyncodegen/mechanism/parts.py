"""The mechanism description: joints, bodies, chains and a platform, as plain data.

No dynamics lives here. A robot builder (e.g. ``mechanism/fivebar.py``) turns recipe
parameters into these parts; ``chain.py`` and ``closure.py`` derive everything else.
Numbers may be floats or CasADi SX symbols (parameters stay first-class).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

Vec3 = tuple[Any, Any, Any]
Mat3 = tuple[Vec3, Vec3, Vec3]
IDENTITY: Mat3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
ZERO3: Vec3 = (0.0, 0.0, 0.0)

Role = Literal["actuated", "elastic", "passive", "platform"]
# Coulomb friction fc sign(dq) is smoothed as fc tanh(dq / FRICTION_EPS): within 1 % of fc beyond
# |dq| = 2.65 FRICTION_EPS, and a slope fc / FRICTION_EPS through zero (no stiction model).
FRICTION_EPS = 1e-3
JointKind = Literal["revolute", "prismatic"]


@dataclass(frozen=True)
class Body:
    """A rigid body fixed in the frame of the joint before it.

    ``com`` is the centre of mass in that frame; ``inertia`` is the 3x3 inertia tensor
    about the centre of mass, in that frame's axes.
    """

    name: str
    mass: Any
    com: Vec3 = ZERO3
    inertia: Mat3 = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    armature: bool = False  # a drive's rotor: inertia about the joint axis only (see ``rotor``)
    gear: Any = 1.0  # a rotor's turns per unit of the joint's coordinate, relative to the frame before it


def rotor(name: str, inertia: Any, gear: Any = 1.0) -> Body:
    """A drive's rotor on a joint turning about its frame's z axis (the default ``Joint.axis``): the
    armature inertia about that axis, no mass. Its standard parameter is the joint's ``Ia``, kept out
    of the frame's inertia tensor (a rotor's inertia about the axis alone is not a rigid body's).

    ``gear`` is the reduction k_r: the rotor sits on the link before the joint (its stator there) and
    turns at k_r dq about the joint's axis relative to that link, so its angular velocity is
    w_before + k_r dq z (a prismatic joint's screw: k_r in rad/m). With k_r = 1 on a revolute joint it
    turns with the joint's own frame. Its kinetic energy I_m (w_before . z + k_r dq)^2 / 2 gives
    k_r^2 I_m on the joint's diagonal and the coupling k_r I_m with the joints before (Sciavicco and
    Siciliano's geared drives, the second seed's eq. 17). The rotor's mass is a ``Body`` on the joint
    before, at this joint's origin."""
    return Body(name, 0.0, ZERO3, ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, inertia)), armature=True,
                gear=gear)


def geared(body: Body) -> bool:
    """Whether a rotor turns otherwise than with its joint's frame: a gear other than the number 1."""
    return body.armature and not (isinstance(body.gear, (int, float)) and body.gear == 1)


@dataclass(frozen=True)
class Inertial:
    """A frame's standard inertial parameters, in which the dynamics is linear: the mass, the first
    moment ``m c`` (frame axes) and the inertia tensor about the frame's origin (frame axes).

    A joint may carry these instead of, or besides, ``Body`` parts; ``mechanism.standard`` lumps a
    frame's bodies into one and builds the mechanism whose frames carry symbols."""

    name: str
    mass: Any
    first_moment: Vec3 = ZERO3
    inertia: Mat3 = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def slender_rod(name: str, mass: Any, length: Any) -> Body:
    """A slender rod along local +x from the joint: centre of mass at half length, m l^2 / 12
    about the transverse axes, none about its own axis."""
    i_t = mass * length**2 / 12.0
    return Body(name, mass, (length / 2.0, 0.0, 0.0), ((0.0, 0.0, 0.0), (0.0, i_t, 0.0), (0.0, 0.0, i_t)))


@dataclass(frozen=True)
class Joint:
    """One degree of freedom: a fixed placement from the previous frame, then a motion.

    The placement (``origin`` translation, then ``rotation``) is applied first; the joint
    then rotates about, or translates along, ``axis`` (unit vector in the placed frame).
    Bodies listed here move with the frame after the joint. ``friction`` = (fv, fc) adds
    fv dq + fc tanh(dq / FRICTION_EPS) to the force the joint needs (zero: none). ``parent`` is the index (within
    the chain) of the joint whose frame the placement starts from: None for the previous joint,
    -1 for the chain's base; it lets side branches (e.g. several deflection points along one
    arm) hang from a joint while the chain goes on from another.
    """

    name: str
    kind: JointKind
    role: Role
    axis: Vec3 = (0.0, 0.0, 1.0)
    origin: Vec3 = ZERO3
    rotation: Mat3 = IDENTITY
    bodies: tuple[Body | Inertial, ...] = ()
    parent: int | None = None
    friction: tuple[Any, Any] = (0.0, 0.0)  # (viscous, Coulomb) on the joint's coordinate, see FRICTION_EPS


@dataclass(frozen=True)
class Chain:
    """A serial chain from the base to its cut point on the end effector/platform.

    ``tip`` is the cut point in the frame of joint ``tip_joint`` (None: the last joint); a branched
    chain may carry it on any link, e.g. a pantograph's foot on its lower bar. ``stiffness`` and
    ``damping`` are square matrices over the chain's elastic coordinates, in the order
    the elastic joints appear (generalized force ``-K q_e - D dq_e``).
    """

    name: str
    joints: tuple[Joint, ...]
    tip: Vec3 = ZERO3
    stiffness: tuple[tuple[Any, ...], ...] = ()
    damping: tuple[tuple[Any, ...], ...] = ()
    tip_joint: int | None = None

    @property
    def tip_frame(self) -> int:
        """Index of the joint whose frame carries the tip."""
        return self.n - 1 if self.tip_joint is None else self.tip_joint

    @property
    def n(self) -> int:
        """Number of coordinates of the chain."""
        return len(self.joints)

    def parent(self, k: int) -> int:
        """Index of joint k's parent joint (-1: the chain's base)."""
        p = self.joints[k].parent
        return k - 1 if p is None else p

    def ancestors(self, k: int) -> list[int]:
        """Joints from the base to joint k (k included), in increasing order."""
        out = []
        while k >= 0:
            out.append(k)
            k = self.parent(k)
        return out[::-1]

    def indices(self, role: Role) -> list[int]:
        """Positions (within the chain) of the coordinates with the given role."""
        return [k for k, j in enumerate(self.joints) if j.role == role]


@dataclass(frozen=True)
class Loop:
    """A loop closed inside a chain: the point ``point_a`` fixed in joint ``joint_a``'s frame is held at
    the point ``point_b`` of joint ``joint_b``'s frame (-1: the chain's base), for instance the end of a
    bar pinned to an intermediate point of another bar of the same chain. Chains branch with
    ``Joint.parent``, so a joint before a branch (a hip) is shared by everything after it.

    The constraint is written in the axes of joint ``frame``'s frame (-1: world) and keeps the rows
    ``axes`` of it: a planar loop in a moving plane keeps its two in-plane rows, since the third is zero
    whatever the coordinates and would make the closure Jacobian singular.
    """

    name: str
    chain: int
    joint_a: int
    point_a: Vec3
    joint_b: int
    point_b: Vec3
    frame: int = -1
    axes: tuple[int, ...] = (0, 1, 2)


PlatformKind = Literal["point", "translational", "planar", "spatial"]
# Platform coordinates by kind, in tree order (after the chains' coordinates).
PLATFORM_COORDINATES: dict[str, tuple[str, ...]] = {
    "point": (), "translational": ("x", "y", "z"), "planar": ("x", "y", "phi"),
    "spatial": ("x", "y", "z", "rx", "ry", "rz"),
}
# What f_ext holds, by kind (world frame; moments about the platform frame's origin).
PLATFORM_LOADS: dict[str, tuple[str, ...]] = {
    "point": ("fx", "fy"), "translational": ("fx", "fy", "fz"), "planar": ("fx", "fy", "mz"),
    "spatial": ("fx", "fy", "fz", "mx", "my", "mz"),
}


@dataclass(frozen=True)
class Platform:
    """The end effector where the chains meet.

    ``point``: a point mass with no coordinates of its own; its position X is the tip of the
    first chain, and every other chain's tip is constrained to it (planar or spatial).
    ``translational`` (x, y, z), ``planar`` (x, y, phi about +z) and ``spatial``
    (x, y, z, then Cardan angles rx, ry, rz: R = Rx(rx) Ry(ry) Rz(rz), singular only at
    ry = +-90 deg): a rigid body with its own coordinates, modelled as a chain of prismatic and
    revolute joints from the world origin. ``attachments`` are the points (platform frame)
    where chain i's cut point is held; ``com`` and ``inertia`` (about the com, platform axes)
    describe the body; ``standard``, when given, replaces all three by the body's standard
    parameters about the platform frame's origin (``mechanism.standard``).
    """

    kind: PlatformKind
    mass: Any
    name: str = "platform"
    com: Vec3 = ZERO3
    inertia: Mat3 = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    attachments: tuple[Vec3, ...] = ()
    standard: Inertial | None = None

    @property
    def coordinates(self) -> tuple[str, ...]:
        """Names of the platform's own coordinates (none for a point)."""
        return PLATFORM_COORDINATES[self.kind]

    def as_chain(self) -> Chain:
        """The platform's coordinates as a serial chain from the world origin; the body
        rides on the last joint."""
        axes = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}
        names = self.coordinates
        joints = []
        for k, n in enumerate(names):
            last = k == len(names) - 1
            part = self.standard if self.standard is not None else Body(self.name, self.mass, self.com, self.inertia)
            body = (part,) if last else ()
            if n in axes:
                joints.append(Joint(n, "prismatic", "platform", axis=axes[n], bodies=body))
            else:
                axis = axes[{"phi": "z", "rx": "x", "ry": "y", "rz": "z"}[n]]
                joints.append(Joint(n, "revolute", "platform", axis=axis, bodies=body))
        return Chain(self.name, tuple(joints))


@dataclass
class MechanismDef:
    """A parallel mechanism: chains from a base, meeting at a platform.

    ``dim`` is the task-space dimension m (2 planar, 3 spatial): the closure acts on the
    first ``dim`` components of the cut points. ``home_guess`` (tree coordinates near the
    home pose) seeds the Newton assembly where there is no closed form. ``workspace`` gives
    a (low, high) range per independent coordinate: the box tests and benchmarks sample. ``independent`` names the tree
    coordinates used as L-D'A coordinates and as input of ``assemble``.
    ``assemble_closed_form`` optionally maps (symbolic) independent coordinates to
    (tree coordinates, feasibility margins that must stay > 0).
    """

    name: str
    dim: int
    chains: tuple[Chain, ...]
    platform: Platform
    gravity: Vec3
    independent: tuple[str, ...]
    home: tuple[float, ...]
    assemble_closed_form: Callable[[Sequence[Any]], tuple[list[Any], list[Any]]] | None = None
    home_guess: tuple[float, ...] = ()
    workspace: tuple[tuple[float, float], ...] = ()
    notes: dict[str, str] = field(default_factory=dict)
    loops: tuple[Loop, ...] = ()

    @property
    def serial(self) -> bool:
        """Whether it is a serial mechanism: one chain whose tip is a point, and no loops: no closure at all."""
        return self.single_chain and not self.loops

    @property
    def single_chain(self) -> bool:
        """One chain whose tip is a point: nothing closes at the platform (loops inside the chain may)."""
        return len(self.chains) == 1 and self.platform.kind == "point"

    @property
    def coordinates(self) -> list[str]:
        """Names of all tree coordinates: chain by chain, then the platform's own."""
        return [j.name for c in self.chains for j in c.joints] + list(self.platform.coordinates)

    @property
    def angles(self) -> list[str]:
        """Names of the kinematic (not elastic) revolute coordinates: those periodic in 2 pi."""
        joints = [j for c in (*self.chains, self.platform.as_chain()) for j in c.joints]
        return [j.name for j in joints if j.kind == "revolute" and j.role != "elastic"]

    @property
    def actuated(self) -> list[str]:
        """Names of the actuated coordinates, in input order of ``tau``."""
        return [j.name for c in self.chains for j in c.joints if j.role == "actuated"]

    @property
    def elastic(self) -> list[str]:
        """Names of the elastic coordinates."""
        return [j.name for c in self.chains for j in c.joints if j.role == "elastic"]

    @property
    def loads(self) -> tuple[str, ...]:
        """Names of the entries of f_ext."""
        if self.platform.kind == "point":
            return PLATFORM_LOADS["point"] + (("fz",) if self.dim == 3 else ())
        return PLATFORM_LOADS[self.platform.kind]

    @property
    def n_ext(self) -> int:
        """Length of the external force vector on the platform."""
        return len(self.loads)


def frictionless(friction: tuple[Any, Any]) -> bool:
    """Whether (viscous, Coulomb) is the number zero twice: no friction terms at all (a symbol is friction)."""
    return all(isinstance(c, (int, float)) and c == 0 for c in friction)


def with_friction(mech: MechanismDef, viscous: Any, coulomb: Any) -> MechanismDef:
    """The mechanism with friction (viscous, Coulomb) on every actuated joint; unchanged when both are the
    number 0 (so a recipe without friction builds exactly as before)."""
    from dataclasses import replace

    if frictionless((viscous, coulomb)):
        return mech
    chains = tuple(replace(ch, joints=tuple(replace(j, friction=(viscous, coulomb)) if j.role == "actuated" else j
                                            for j in ch.joints)) for ch in mech.chains)
    return replace(mech, chains=chains)


def validate(mech: MechanismDef) -> None:
    """Refuse descriptions the kinematics would silently misread (numbers must be floats here).

    Axes must be unit vectors, placements rotations, inertia tensors symmetric; a chain with
    elastic joints needs square stiffness and damping matrices over them; the platform kind
    must fit the task dimension.
    """
    import numpy as np

    def fail(where: str, why: str) -> None:
        raise ValueError(f"{mech.name}: {where}: {why}")

    need = {"translational": 3, "spatial": 3, "planar": 2}.get(mech.platform.kind)
    if need is not None and mech.dim != need:
        fail("platform", f"a {mech.platform.kind} platform needs dim = {need}, got {mech.dim}")
    pf = mech.platform
    bodies: list[tuple[str, Body | Inertial]] = [
        (pf.name, pf.standard if pf.standard is not None else Body(pf.name, pf.mass, pf.com, pf.inertia))]
    for ch in mech.chains:
        for k, j in enumerate(ch.joints):
            where = f"{ch.name}.{j.name}"
            if not -1 <= ch.parent(k) < k:
                fail(where, f"parent {j.parent} must be -1 or an earlier joint of the chain")
            if abs(float(np.linalg.norm(np.array(j.axis, dtype=float))) - 1.0) > 1e-9:
                fail(where, f"axis {j.axis} is not a unit vector")
            R = np.array(j.rotation, dtype=float)
            if np.abs(R.T @ R - np.eye(3)).max() > 1e-9 or np.linalg.det(R) < 0:
                fail(where, "rotation is not a proper rotation matrix")
            bodies += [(f"{where}.{b.name}", b) for b in j.bodies]
            _check_rotors(where, j, fail)
        if not 0 <= ch.tip_frame < ch.n:
            fail(f"{ch.name}.tip_joint", f"{ch.tip_joint} is not a joint of the chain (0..{ch.n - 1})")
        n_e = len(ch.indices("elastic"))
        for label, mat in (("stiffness", ch.stiffness), ("damping", ch.damping)):
            if n_e and (len(mat) != n_e or any(len(row) != n_e for row in mat)):
                fail(ch.name, f"{label} must be {n_e}x{n_e} over its elastic coordinates")
    _check_loops(mech, fail)
    for where, b in bodies:
        if not all(isinstance(v, (int, float)) for row in b.inertia for v in row):
            continue  # symbols (runtime parameters): symmetric by construction
        inertia = np.array(b.inertia, dtype=float)
        if np.abs(inertia - inertia.T).max() > 1e-12 * max(1.0, np.abs(inertia).max()):
            fail(where, "inertia tensor is not symmetric")


def _check_rotors(where: str, joint: Joint, fail: Callable[[str, str], None]) -> None:
    """A joint's rotors: massless (a rotor's mass is a body on the link before), one gear ratio, and a
    geared one axisymmetric about the joint's axis (it turns against its stator's axes)."""
    import numpy as np

    rotors = [b for b in joint.bodies if isinstance(b, Body) and b.armature]
    numeric = [b for b in rotors if all(isinstance(v, (int, float)) for v in (b.gear, b.mass))]
    if len({b.gear for b in numeric}) > 1:
        fail(where, "its rotors have different gear ratios; give one rotor per gear")
    for b in numeric:
        if b.mass != 0:
            fail(f"{where}.{b.name}", "a rotor has no mass of its own: put its mass in a Body on the link before")
        inertia = b.inertia
        if geared(b) and all(isinstance(v, (int, float)) for row in inertia for v in row):
            a = np.array(joint.axis, dtype=float)
            tensor = np.array(inertia, dtype=float)
            if np.abs(tensor - (a @ tensor @ a) * np.outer(a, a)).max() > 1e-12 * max(1.0, np.abs(tensor).max()):
                fail(f"{where}.{b.name}", "a geared rotor's inertia must be about the joint's axis only")


def _check_loops(mech: MechanismDef, fail: Callable[[str, str], None]) -> None:
    """Each loop names a chain, two of its joints (or its base) and a frame, and rows 0..2 once each."""
    for lp in mech.loops:
        where = f"loop {lp.name}"
        if not 0 <= lp.chain < len(mech.chains):
            fail(where, f"chain {lp.chain} is not one of the {len(mech.chains)} chains")
        n = mech.chains[lp.chain].n
        for key, k, low in (("joint_a", lp.joint_a, 0), ("joint_b", lp.joint_b, -1), ("frame", lp.frame, -1)):
            if not low <= k < n:
                fail(f"{where}.{key}", f"{k} is not a joint of chain {mech.chains[lp.chain].name} ({low}..{n - 1})")
        if lp.joint_a == lp.joint_b:
            fail(where, "both points are on the same link: nothing closes")
        if not lp.axes or len(set(lp.axes)) != len(lp.axes) or not set(lp.axes) <= {0, 1, 2}:
            fail(f"{where}.axes", f"expected distinct rows among 0, 1, 2, got {lp.axes}")
