"""Export any mechanism description (``mechanism.parts``) to a Pinocchio model with loop closures.

The tree follows ``chain.py`` exactly: every chain starts at the world origin with identity
orientation; each joint is placed in the previous joint's frame by ``SE3(rotation, origin)``
(translate by ``origin``, then rotate), then moves about / along ``axis`` (placed frame);
bodies ride in the frame after the joint; a chain's cut point ``tip`` is in its last joint's
frame. A ``point`` platform is a point mass at chain 1's tip, and chain i >= 2's tip is held
to chain 1's tip; any other platform is ``Platform.as_chain()`` from the world origin, and
chain i's tip is held to ``attachments[i]`` in the platform frame (the last platform joint's).
Every hold is a ``CONTACT_3D`` constraint in the LOCAL frame with zero Baumgarte gains, even for
planar mechanisms (the z row is then redundant; the proximal solver copes).

Coordinates: ours are ``mech.coordinates`` (chains' joints, then the platform's); each is one
1-dof Pinocchio joint, so ``q_index[k]`` / ``v_index[k]`` give its Pinocchio q / v index.
Only numeric parts can be exported (no CasADi symbols). Singular inertias (rods, point
masses, massless rotors) are passed to Pinocchio unchanged: it accepts them.

A geared rotor (``parts.rotor`` with a gear other than 1, on a revolute joint) becomes a joint of its
own on the link before, placed as its drive joint, turned into a Pinocchio mimic joint of the drive with
the gear as scaling: so the coupling k_r I_m with the joints before is there, which ``model.armature``
(k_r^2 I_m on the diagonal alone) would miss. Pinocchio 4.1 supports mimic joints in ``crba`` and
``rnea`` but not in ``aba`` or ``constraintDynamics``: ``forward`` then solves M ddq = tau - h itself,
and a closed mechanism with geared rotors is refused.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin

from ..mechanism.parts import Body, Chain, Inertial, Joint, MechanismDef, geared

__all__ = ["LOAD_ROWS", "PinocchioExport", "export"]

#: Row of the LOCAL_WORLD_ALIGNED 6-row frame Jacobian each load name acts on.
LOAD_ROWS: dict[str, int] = {"fx": 0, "fy": 1, "fz": 2, "mx": 3, "my": 4, "mz": 5}
_TOL = 1e-9
_FRAME_AXES = {
    "revolute": (pin.JointModelRX, pin.JointModelRY, pin.JointModelRZ),
    "prismatic": (pin.JointModelPX, pin.JointModelPY, pin.JointModelPZ),
}


def _num(x: Any, what: str) -> float:
    """A part's number as a finite float (refuses CasADi symbols, which ``float`` turns into nan)."""
    try:
        v = float(x)
    except (TypeError, ValueError, RuntimeError, NotImplementedError) as exc:
        raise TypeError(f"{what}: {x!r} is not numeric; only numeric parts can be exported") from exc
    if not math.isfinite(v):
        raise TypeError(f"{what}: {x!r} is not a finite number; only numeric parts can be exported")
    return v


def _vec(v: Any, what: str) -> np.ndarray:
    if len(v) != 3:
        raise ValueError(f"{what}: expected 3 components, got {len(v)}")
    return np.array([_num(x, what) for x in v])


def _mat(m: Any, what: str) -> np.ndarray:
    if len(m) != 3 or any(len(row) != 3 for row in m):
        raise ValueError(f"{what}: expected a 3x3 matrix")
    return np.array([[_num(x, what) for x in row] for row in m])


def _square(m: Any, n: int, what: str) -> np.ndarray:
    if len(m) != n or any(len(row) != n for row in m):
        raise ValueError(f"{what}: expected a {n}x{n} matrix over the chain's elastic coordinates")
    return np.array([[_num(x, what) for x in row] for row in m], dtype=float).reshape(n, n)


def _joint_model(joint: Joint) -> Any:
    """RX/RY/RZ, PX/PY/PZ for a unit frame axis (exactly, as ``chain.py`` tests it), else unaligned."""
    if joint.kind not in _FRAME_AXES:
        raise ValueError(f"joint {joint.name}: unknown kind {joint.kind!r}")
    a = _vec(joint.axis, f"joint {joint.name} axis")
    norm = float(np.linalg.norm(a))
    if abs(norm - 1.0) > _TOL:
        raise ValueError(f"joint {joint.name}: axis {tuple(a)} is not a unit vector (norm {norm})")
    for i in range(3):
        if a[i] == 1.0 and a[(i + 1) % 3] == 0.0 and a[(i + 2) % 3] == 0.0:
            return _FRAME_AXES[joint.kind][i]()
    a = a / norm
    if joint.kind == "revolute":
        return pin.JointModelRevoluteUnaligned(a)
    return pin.JointModelPrismaticUnaligned(a)


def _placement(joint: Joint) -> pin.SE3:
    """The joint's fixed placement in the previous joint's frame: translate, then rotate."""
    R = _mat(joint.rotation, f"joint {joint.name} rotation")
    if np.max(np.abs(R.T @ R - np.eye(3))) > _TOL or np.linalg.det(R) < 0.0:
        raise ValueError(f"joint {joint.name}: rotation is not a proper rotation matrix")
    return pin.SE3(R, _vec(joint.origin, f"joint {joint.name} origin"))


def _inertia(name: str, mass: Any, com: Any, inertia: Any) -> pin.Inertia:
    """Spatial inertia from mass, centre of mass and the 3x3 tensor about it (joint frame)."""
    m = _num(mass, f"body {name} mass")
    I_c = _mat(inertia, f"body {name} inertia")
    if m < 0.0:
        raise ValueError(f"body {name}: negative mass {m}")
    if np.max(np.abs(I_c - I_c.T)) > _TOL * max(1.0, float(np.max(np.abs(I_c)))):
        raise ValueError(f"body {name}: inertia tensor is not symmetric")
    return pin.Inertia(m, _vec(com, f"body {name} com"), I_c)


def _part_inertia(part: Body | Inertial) -> pin.Inertia:
    """A body's spatial inertia, or a frame's standard parameters' (mass, first moment, inertia about the
    frame's origin), which Pinocchio takes as its ten dynamic parameters."""
    if isinstance(part, Body):
        return _inertia(part.name, part.mass, part.com, part.inertia)
    h = _vec(part.first_moment, f"frame {part.name} first moment")
    i_o = _mat(part.inertia, f"frame {part.name} inertia")
    m = _num(part.mass, f"frame {part.name} mass")
    if m == 0.0:  # no centre of mass to divide by: a massless frame holds only rotational inertia
        if np.any(h != 0.0):
            raise ValueError(f"frame {part.name}: a first moment {tuple(h)} without mass")
        return pin.Inertia(0.0, np.zeros(3), i_o)
    return pin.Inertia.FromDynamicParameters(np.array([m, *h, i_o[0, 0], i_o[0, 1], i_o[1, 1], i_o[0, 2],
                                                        i_o[1, 2], i_o[2, 2]]))


def _closures(model: pin.Model, holds: list[tuple[int, np.ndarray, int, np.ndarray]]
              ) -> pin.StdVec_RigidConstraintModel:
    """One CONTACT_3D constraint per held pair of points, without Baumgarte terms."""
    out = pin.StdVec_RigidConstraintModel()
    for k, (j1, p1, j2, p2) in enumerate(holds):
        cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, j1, pin.SE3(np.eye(3), p1),
                                      j2, pin.SE3(np.eye(3), p2), pin.ReferenceFrame.LOCAL)
        cm.name = f"closure_{k + 1}"
        bg = cm.m_baumgarte_parameters
        if np.any(np.asarray(bg.Kp) != 0.0) or np.any(np.asarray(bg.Kd) != 0.0):
            raise RuntimeError("unexpected non-zero Baumgarte gains on a loop constraint")
        out.append(cm)
    return out


class PinocchioExport:
    """A mechanism as a Pinocchio tree plus CONTACT_3D loop closures; numpy in, numpy out.

    ``q``/``dq``/``ddq`` arguments and results are in OUR coordinate order
    (``coordinates`` = ``mech.coordinates``); ``*_pin`` vectors and v-space forces are in
    Pinocchio's order, related by ``q_pin[q_index] = q`` and ``v_pin[v_index] = dq``.
    """

    def __init__(self, mech: MechanismDef) -> None:
        """Build the model, its frames and constraints (use :func:`export`)."""
        self.mech = mech
        self.coordinates: list[str] = list(mech.coordinates)
        if len(set(self.coordinates)) != len(self.coordinates):
            raise ValueError(f"{mech.name}: coordinate names are not unique: {self.coordinates}")
        if mech.dim not in (2, 3):
            raise ValueError(f"{mech.name}: dim must be 2 or 3, got {mech.dim}")
        if not mech.chains:
            raise ValueError(f"{mech.name}: no chains")
        model = pin.Model()
        model.name = mech.name
        model.gravity = pin.Motion(_vec(mech.gravity, "gravity"), np.zeros(3))
        self.tip_frames: list[int] = []
        tip_joints: list[int] = []
        tip_points: list[np.ndarray] = []
        mimics: list[tuple[int, int, float]] = []
        joint_ids: list[list[int]] = []
        for chain in mech.chains:
            ids = self._add_chain(model, chain, mimics)
            joint_ids.append(ids)
            jid = ids[chain.tip_frame] if ids else 0
            tip = _vec(chain.tip, f"chain {chain.name} tip")
            tip_joints.append(jid)
            tip_points.append(tip)
            self.tip_frames.append(model.addFrame(
                pin.Frame(f"{chain.name}.tip", jid, pin.SE3(np.eye(3), tip), pin.FrameType.OP_FRAME)))
        holds = self._add_platform(model, tip_joints, tip_points)
        for lp in mech.loops:  # the loops inside a chain: each holds its two points (planar: one row redundant)
            ids = joint_ids[lp.chain]
            holds.append((ids[lp.joint_a], _vec(lp.point_a, f"loop {lp.name} point_a"),
                          ids[lp.joint_b] if lp.joint_b >= 0 else 0, _vec(lp.point_b, f"loop {lp.name} point_b")))
        if mimics and holds:
            raise ValueError(f"{mech.name}: geared rotors on a closed mechanism cannot be exported: Pinocchio "
                             f"{pin.__version__} has no constrained dynamics with mimic joints")
        for primary, rotor_joint, ratio in mimics:
            model = pin.transformJointIntoMimic(model, primary, rotor_joint, ratio, 0.0)
        self.mimic = bool(mimics)
        self.constraint_models = _closures(model, holds)
        self.model = model
        self.data = model.createData()
        self.constraint_datas = pin.StdVec_RigidConstraintData()
        for cm in self.constraint_models:
            self.constraint_datas.append(cm.createData())
        if not self.mimic:
            pin.initConstraintDynamics(model, self.data, self.constraint_models, self.constraint_datas)
        self.prox = pin.ProximalSettings(1e-12, 1e-10, 20)
        self._index_maps()
        self._passive_terms()
        try:
            self._load_rows = [LOAD_ROWS[n] for n in mech.loads]
        except KeyError as exc:
            raise ValueError(f"{mech.name}: unknown load name {exc.args[0]!r}") from None
        self._actuated_v = self.v_index[[self.coordinates.index(n) for n in mech.actuated]]

    # ------------------------------------------------------------------ building
    def _add_platform(self, model: pin.Model, tip_joints: list[int], tip_points: list[np.ndarray]
                      ) -> list[tuple[int, np.ndarray, int, np.ndarray]]:
        """The end effector: a point mass on chain 1's tip, or a platform body of its own; sets the
        target, load and platform frames and returns the points each closure holds together, as
        (joint 1, point 1, joint 2, point 2)."""
        mech, pf = self.mech, self.mech.platform
        if pf.kind == "point":
            model.appendBodyToJoint(tip_joints[0], _inertia(pf.name, pf.mass, tip_points[0], np.zeros((3, 3))),
                                    pin.SE3.Identity())
            self.target_frames = [self.tip_frames[0]] * len(mech.chains)
            self.load_frame = self.tip_frames[0]
            self.platform_frame: int | None = None
            return [(tip_joints[i], tip_points[i], tip_joints[0], tip_points[0]) for i in range(1, len(mech.chains))]
        if len(pf.attachments) != len(mech.chains):
            raise ValueError(f"{mech.name}: {len(pf.attachments)} platform attachments for "
                             f"{len(mech.chains)} chains")
        pj = self._add_chain(model, pf.as_chain())[-1]
        self.platform_frame = model.addFrame(pin.Frame(pf.name, pj, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
        self.load_frame = self.platform_frame
        self.target_frames = []
        holds = []
        for i, att in enumerate(pf.attachments):
            a = _vec(att, f"platform attachment {i + 1}")
            self.target_frames.append(model.addFrame(pin.Frame(
                f"{pf.name}.attachment_{i + 1}", pj, pin.SE3(np.eye(3), a), pin.FrameType.OP_FRAME)))
            holds.append((tip_joints[i], tip_points[i], pj, a))
        return holds

    @staticmethod
    def _add_chain(model: pin.Model, chain: Chain, mimics: list[tuple[int, int, float]] | None = None) -> list[int]:
        """Add a chain's joints from the universe; their ids, in the chain's order. Geared rotors
        become joints on the link before, added after the chain's (a mimic joint must come after the
        joint it mimics), and (drive, rotor joint, gear) goes to ``mimics``."""
        ids: list[int] = []
        rotors: list[tuple[int, Joint, Body]] = []
        for k, joint in enumerate(chain.joints):
            parent = 0 if chain.parent(k) < 0 else ids[chain.parent(k)]
            jid = model.addJoint(parent, _joint_model(joint), _placement(joint), joint.name)
            ids.append(jid)
            for body in joint.bodies:
                if isinstance(body, Body) and geared(body):
                    rotors.append((k, joint, body))
                    continue
                model.appendBodyToJoint(jid, _part_inertia(body), pin.SE3.Identity())
        for k, joint, body in rotors:
            if joint.kind != "revolute" or mimics is None:
                raise ValueError(f"joint {joint.name}: a geared rotor on a {joint.kind} joint cannot be exported")
            parent = 0 if chain.parent(k) < 0 else ids[chain.parent(k)]
            rid = model.addJoint(parent, _joint_model(joint), _placement(joint), f"{joint.name}.{body.name}")
            model.appendBodyToJoint(rid, _part_inertia(body), pin.SE3.Identity())
            mimics.append((ids[k], rid, _num(body.gear, f"rotor {body.name} gear")))
        return ids

    def _index_maps(self) -> None:
        model = self.model
        if model.nq != len(self.coordinates) or model.nv != len(self.coordinates):
            raise AssertionError(f"nq={model.nq}, nv={model.nv} for {len(self.coordinates)} coordinates")
        qi, vi = [], []
        for name in self.coordinates:
            jm = model.joints[model.getJointId(name)]
            if jm.nq != 1 or jm.nv != 1:
                raise AssertionError(f"joint {name}: nq={jm.nq}, nv={jm.nv}, expected 1, 1")
            qi.append(jm.idx_q)
            vi.append(jm.idx_v)
        self.q_index = np.array(qi, dtype=int)
        self.v_index = np.array(vi, dtype=int)
        if sorted(qi) != list(range(model.nq)) or sorted(vi) != list(range(model.nv)):
            raise AssertionError("index maps are not permutations")

    def _passive_terms(self) -> None:
        """Per chain with elastic coordinates: their q and v indices, K and D."""
        self._springs: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        for chain in self.mech.chains:
            idx = chain.indices("elastic")
            if not idx:
                continue
            names = [chain.joints[k].name for k in idx]
            ours = [self.coordinates.index(n) for n in names]
            K = _square(chain.stiffness, len(idx), f"chain {chain.name} stiffness")
            D = _square(chain.damping, len(idx), f"chain {chain.name} damping")
            self._springs.append((self.q_index[ours], self.v_index[ours], K, D))

    # ------------------------------------------------------------------ maps
    def to_pin(self, q: Any, dq: Any = None) -> tuple[np.ndarray, np.ndarray]:
        """Our (q, dq) as Pinocchio (q_pin, v_pin); dq = None gives v_pin = 0."""
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.size != len(self.coordinates):
            raise ValueError(f"q has {q.size} entries, expected {len(self.coordinates)}")
        q_pin = np.zeros(self.model.nq)
        v_pin = np.zeros(self.model.nv)
        q_pin[self.q_index] = q
        if dq is not None:
            dq = np.asarray(dq, dtype=float).reshape(-1)
            if dq.size != len(self.coordinates):
                raise ValueError(f"dq has {dq.size} entries, expected {len(self.coordinates)}")
            v_pin[self.v_index] = dq
        return q_pin, v_pin

    def from_pin_v(self, v_pin: Any) -> np.ndarray:
        """A Pinocchio v-space vector in our coordinate order."""
        return np.asarray(v_pin, dtype=float)[self.v_index]

    # ------------------------------------------------------------------ forces
    def passive_forces(self, q: Any, dq: Any) -> np.ndarray:
        """Spring and damper generalized forces -K q_e - D dq_e (Pinocchio v-space)."""
        q_pin, v_pin = self.to_pin(q, dq)
        return self._passive(q_pin, v_pin)

    def _passive(self, q_pin: np.ndarray, v_pin: np.ndarray) -> np.ndarray:
        out = np.zeros(self.model.nv)
        for iq, iv, K, D in self._springs:
            out[iv] -= K @ q_pin[iq] + D @ v_pin[iv]
        return out

    def spring_energy(self, q: Any) -> float:
        """Elastic energy 0.5 q_e^T K q_e summed over the chains."""
        q_pin, _ = self.to_pin(q)
        return float(sum(0.5 * q_pin[iq] @ K @ q_pin[iq] for iq, _iv, K, _D in self._springs))

    def external_forces(self, q: Any, f_ext: Any) -> np.ndarray:
        """v-space generalized forces J^T w of f_ext (entries named by ``mech.loads``, world axes),
        acting at chain 1's tip (point platform) or the platform frame's origin."""
        q_pin, _ = self.to_pin(q)
        return self._external(q_pin, f_ext)

    def _external(self, q_pin: np.ndarray, f_ext: Any) -> np.ndarray:
        f = np.asarray(f_ext, dtype=float).reshape(-1)
        if f.size != len(self._load_rows):
            raise ValueError(f"f_ext has {f.size} entries, expected {len(self._load_rows)} {self.mech.loads}")
        J = pin.computeFrameJacobian(self.model, self.data, q_pin, self.load_frame, pin.LOCAL_WORLD_ALIGNED)
        return J[self._load_rows].T @ f

    # ------------------------------------------------------------------ dynamics
    def forward(self, q: Any, dq: Any, tau: Any, f_ext: Any = None) -> np.ndarray:
        """Constrained forward dynamics: ddq in our order (state must be assembled)."""
        q_pin, v_pin = self.to_pin(q, dq)
        tau = np.asarray(tau, dtype=float).reshape(-1)
        if tau.size != self._actuated_v.size:
            raise ValueError(f"tau has {tau.size} entries, expected {self._actuated_v.size} {self.mech.actuated}")
        tau_pin = self._passive(q_pin, v_pin)
        tau_pin[self._actuated_v] += tau
        if f_ext is not None:
            tau_pin += self._external(q_pin, f_ext)
        if self.mimic:  # no aba with mimic joints: M ddq = tau - h, both from the algorithms that have them
            M = pin.crba(self.model, self.data, q_pin)
            M = np.triu(M) + np.triu(M, 1).T
            h = pin.rnea(self.model, self.data, q_pin, v_pin, np.zeros(self.model.nv))
            a = np.linalg.solve(M, tau_pin - h)
        elif len(self.constraint_models):
            a = pin.constraintDynamics(self.model, self.data, q_pin, v_pin, tau_pin, self.constraint_models,
                                       self.constraint_datas, self.prox)
        else:
            a = pin.aba(self.model, self.data, q_pin, v_pin, tau_pin)
        return np.array(a)[self.v_index]

    # ------------------------------------------------------------------ kinematics
    def _frames(self, q: Any) -> None:
        q_pin, _ = self.to_pin(q)
        pin.framesForwardKinematics(self.model, self.data, q_pin)

    def tips(self, q: Any) -> np.ndarray:
        """World position of every chain's cut point, (n_chains, 3)."""
        self._frames(q)
        return np.array([self.data.oMf[f].translation for f in self.tip_frames])

    def targets(self, q: Any) -> np.ndarray:
        """World position where every chain's cut point must be (chain 1's tip for a point
        platform, the platform attachment otherwise), (n_chains, 3)."""
        self._frames(q)
        return np.array([self.data.oMf[f].translation for f in self.target_frames])

    def closure_error(self, q: Any) -> float:
        """Largest distance, over the first ``dim`` components, between a cut point and its target."""
        d = (self.tips(q) - self.targets(q))[:, : self.mech.dim]
        return float(np.max(np.linalg.norm(d, axis=1)))

    def platform_pose(self, q: Any) -> tuple[np.ndarray, np.ndarray]:
        """World rotation and origin of the platform frame (point platform: identity at chain 1's tip)."""
        self._frames(q)
        if self.platform_frame is None:
            return np.eye(3), self.data.oMf[self.tip_frames[0]].translation.copy()
        M = self.data.oMf[self.platform_frame]
        return M.rotation.copy(), M.translation.copy()


def export(mech: MechanismDef) -> PinocchioExport:
    """A Pinocchio model, data and loop constraints for a numeric mechanism description."""
    return PinocchioExport(mech)
