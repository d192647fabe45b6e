"""Independent Pinocchio reference model of a planar five-bar (rigid or elastic).

This module deliberately imports nothing from :mod:`dyncodegen`; it is a
hand-built Pinocchio model used by tests and benchmarks to cross-check the
generated dynamics.

Mechanism (vertical xy-plane, gravity ``g`` along -y):

* base revolute joints at ``A1 = (-a, 0)`` and ``A2 = (+a, 0)``; the actuated
  coordinate ``qa_i`` is the absolute angle of upper arm ``i`` from +x and
  carries a rotor inertia ``Jm`` (Pinocchio ``model.armature``);
* upper arm: slender rod (``l1``, ``m1``), centre of mass at ``l1/2``;
* elastic variant only: prismatic coordinate ``qe_i`` along the upper arm's
  local +y axis at the arm end (lateral elbow deflection), spring ``c`` and
  damper ``d`` added to the generalized forces;
* elbow point mass ``mj`` at the (deflected) elbow;
* passive revolute ``qp_i`` at the elbow, relative to the undeflected upper
  arm direction; lower arm rod (``l2``, ``m2``), centre of mass at ``l2/2``;
* end-effector point mass ``me`` fixed at the tip of lower arm 1, where the
  external force ``f_ext`` (world x, y) is applied;
* the loop is closed by a ``CONTACT_3D`` rigid constraint between the two
  lower-arm tips.

Tree coordinate order: rigid ``[qa_1, qp_1, qa_2, qp_2]``, elastic
``[qa_1, qe_1, qp_1, qa_2, qe_2, qp_2]``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

__all__ = ["CANONICAL_PARAMS", "PinFivebar", "random_states"]

#: Canonical parameters. ``mj`` is 0.0 for the rigid and 0.2 for the elastic
#: variant; ``c`` and ``d`` are accepted but ignored by the rigid variant.
CANONICAL_PARAMS: dict[str, float] = {
    "a": 0.1,
    "l1": 0.3,
    "l2": 0.4,
    "m1": 1.5,
    "m2": 1.0,
    "me": 0.5,
    "mj": 0.0,
    "Jm": 0.01,
    "g": 9.81,
    "c": 5.464e6,
    "d": 50.0,
}
_ELASTIC_OVERRIDES: dict[str, float] = {"mj": 0.2}

#: Tiny rotational inertia used along a rod axis / for point masses so that
#: every spatial inertia is strictly valid (irrelevant for planar motion).
_TINY = 1e-12


def _params(params: dict | None, elastic: bool) -> dict[str, float]:
    """Merge user overrides into the canonical parameter set."""
    out = dict(CANONICAL_PARAMS)
    if elastic:
        out.update(_ELASTIC_OVERRIDES)
    if params:
        params = dict(params)
        for k in ("fv", "fc"):  # a recipe's drive friction: this model has none
            if float(params.pop(k, 0.0)) != 0.0:
                raise ValueError(f"{k}: the hand-built five-bar models no drive friction")
        if params.pop("n_ek", 1) != 1:  # this peer models one deflection per arm
            raise ValueError("the hand-built five-bar has one elastic coordinate per arm (n_ek = 1)")
        unknown = sorted(set(params) - set(out))
        if unknown:
            raise ValueError(f"unknown five-bar parameter(s): {unknown}")
        out.update({k: float(v) for k, v in params.items()})
    return out


def _rod_inertia(mass: float, length: float) -> pin.Inertia:
    """Slender rod along local +x starting at the joint origin."""
    i_t = mass * length**2 / 12.0
    i_ax = max(_TINY, _TINY * i_t)
    return pin.Inertia(
        mass, np.array([0.5 * length, 0.0, 0.0]), np.diag([i_ax, i_t, i_t])
    )


def _point_inertia(mass: float, x: float = 0.0) -> pin.Inertia:
    """Point mass at local (x, 0, 0) with a negligible rotational inertia."""
    return pin.Inertia(mass, np.array([x, 0.0, 0.0]), _TINY * np.eye(3))


def _translation(x: float, y: float = 0.0) -> pin.SE3:
    """Pure translation placement in the xy-plane."""
    return pin.SE3(np.eye(3), np.array([x, y, 0.0]))


def _unit(angle: np.ndarray | float) -> np.ndarray:
    """Return the unit vector at ``angle`` from +x (last axis = x, y)."""
    return np.stack([np.cos(angle), np.sin(angle)], axis=-1)


def _normal(angle: np.ndarray | float) -> np.ndarray:
    """Return the left normal (unit vector turned +90 deg) at ``angle``."""
    return np.stack([-np.sin(angle), np.cos(angle)], axis=-1)


class PinFivebar:
    """Pinocchio model of the planar five-bar with a rigid tip-to-tip loop closure.

    Attributes:
        params: the parameter values in use.
        elastic: whether the elastic (lateral elbow deflection) variant is built.
        nq: number of tree coordinates (4 rigid, 6 elastic).
        names: our tree coordinate names, in our order.
        idx: Pinocchio v index of each of our tree coordinates (also the q
            index: all joints are 1-dof RZ / PY, so nq == nv in Pinocchio).
        model, data: the Pinocchio model and data.
        constraint_models, constraint_datas: the loop-closure constraint.

    """

    def __init__(self, params: dict | None = None, elastic: bool = False) -> None:
        """Build the model; ``params`` override canonical values.

        Unknown parameter keys raise ``ValueError``.
        """
        self.elastic = bool(elastic)
        self.params = _params(params, self.elastic)
        p = self.params
        model = pin.Model()
        model.name = "fivebar_elastic" if self.elastic else "fivebar_rigid"
        model.gravity = pin.Motion(np.array([0.0, -p["g"], 0.0]), np.zeros(3))
        joint_ids: dict[str, int] = {}
        tip_joints = [self._add_leg(model, i, ax, joint_ids) for i, ax in ((1, -p["a"]), (2, p["a"]))]
        tip_placement = _translation(p["l2"])
        self.tip_frames = [
            model.addFrame(
                pin.Frame(f"tip_{i + 1}", jid, tip_placement, pin.FrameType.OP_FRAME)
            )
            for i, jid in enumerate(tip_joints)
        ]
        self._index_maps(model, list(joint_ids), joint_ids)
        model.armature[self._ia] = p["Jm"]
        self.model = model
        self.data = model.createData()
        self._closure(tip_joints, tip_placement)
        self.prox = pin.ProximalSettings(1e-12, 1e-10, 20)

    def _add_leg(self, model: pin.Model, i: int, ax: float, joint_ids: dict[str, int]) -> int:
        """Leg i: drive joint at x = ax, elbow (an elastic joint or a point mass), passive joint; returns
        the passive joint, which carries the tip. Joint ids go to ``joint_ids`` in our coordinate order."""
        p = self.params
        # actuated base joint: identity rotation => q is the absolute angle
        ja = model.addJoint(0, pin.JointModelRZ(), _translation(ax), f"qa_{i}")
        model.appendBodyToJoint(ja, _rod_inertia(p["m1"], p["l1"]), pin.SE3.Identity())
        joint_ids[f"qa_{i}"] = ja
        parent, elbow = ja, _translation(p["l1"])
        if self.elastic:
            je = model.addJoint(ja, pin.JointModelPY(), elbow, f"qe_{i}")
            model.appendBodyToJoint(je, _point_inertia(p["mj"]), pin.SE3.Identity())
            joint_ids[f"qe_{i}"] = je
            parent, elbow = je, pin.SE3.Identity()
        elif p["mj"] != 0.0:
            model.appendBodyToJoint(ja, _point_inertia(p["mj"], p["l1"]), pin.SE3.Identity())
        jp = model.addJoint(parent, pin.JointModelRZ(), elbow, f"qp_{i}")
        model.appendBodyToJoint(jp, _rod_inertia(p["m2"], p["l2"]), pin.SE3.Identity())
        if i == 1:
            model.appendBodyToJoint(jp, _point_inertia(p["me"], p["l2"]), pin.SE3.Identity())
        joint_ids[f"qp_{i}"] = jp
        return jp

    def _index_maps(self, model: pin.Model, names: list[str], joint_ids: dict[str, int]) -> None:
        """Our coordinate names and where each sits in Pinocchio's q and v."""
        self.names = names
        self.nq = len(names)
        self.idx = np.array([model.joints[joint_ids[n]].idx_v for n in names], dtype=int)
        self._idx_q = np.array([model.joints[joint_ids[n]].idx_q for n in names], dtype=int)
        self._ia = self.idx[[names.index("qa_1"), names.index("qa_2")]]
        self._ie = (self.idx[[names.index("qe_1"), names.index("qe_2")]] if self.elastic
                    else np.zeros(0, dtype=int))
        self._our_e = np.array([k for k, n in enumerate(names) if n.startswith("qe")], dtype=int)
        self._our_p = np.array([k for k, n in enumerate(names) if n.startswith("qp")], dtype=int)
        self._our_a = np.array([k for k, n in enumerate(names) if n.startswith("qa")], dtype=int)

    def _closure(self, tip_joints: list[int], tip_placement: pin.SE3) -> None:
        """The tip-to-tip loop closure as a rigid 3-D contact without Baumgarte terms."""
        cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, self.model, tip_joints[0], tip_placement,
                                      tip_joints[1], tip_placement, pin.ReferenceFrame.LOCAL)
        bg = cm.m_baumgarte_parameters
        if np.any(np.asarray(bg.Kp) != 0.0) or np.any(np.asarray(bg.Kd) != 0.0):
            raise RuntimeError("unexpected non-zero Baumgarte gains on the loop constraint")
        self.constraint_models = pin.StdVec_RigidConstraintModel()
        self.constraint_models.append(cm)
        self.constraint_datas = pin.StdVec_RigidConstraintData()
        self.constraint_datas.append(cm.createData())
        pin.initConstraintDynamics(self.model, self.data, self.constraint_models, self.constraint_datas)

    # ------------------------------------------------------------------ maps
    def to_pin(
        self, q: np.ndarray, dq: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Map our (q, dq) to Pinocchio (q, v)."""
        qp = np.zeros(self.model.nq)
        vp = np.zeros(self.model.nv)
        qp[self._idx_q] = np.asarray(q, dtype=float)
        if dq is not None:
            vp[self.idx] = np.asarray(dq, dtype=float)
        return qp, vp

    # -------------------------------------------------------------- dynamics
    def generalized_forces(
        self,
        q: np.ndarray,
        dq: np.ndarray,
        tau_a: np.ndarray,
        f_ext: np.ndarray | None = None,
    ) -> np.ndarray:
        """Pinocchio-ordered tau: drive torques, spring/damper, and J_tip1^T f_ext."""
        qp, vp = self.to_pin(q, dq)
        return self._tau(qp, vp, tau_a, f_ext)

    def _tau(
        self,
        qp: np.ndarray,
        vp: np.ndarray,
        tau_a: np.ndarray,
        f_ext: np.ndarray | None,
    ) -> np.ndarray:
        """Generalized forces from Pinocchio-ordered (q, v)."""
        tau = np.zeros(self.model.nv)
        tau[self._ia] = np.asarray(tau_a, dtype=float)
        if self.elastic:
            p = self.params
            tau[self._ie] -= p["c"] * qp[self._ie] + p["d"] * vp[self._ie]
        if f_ext is not None:
            f = np.asarray(f_ext, dtype=float)
            if np.any(f != 0.0):
                jac = pin.computeFrameJacobian(
                    self.model,
                    self.data,
                    qp,
                    self.tip_frames[0],
                    pin.LOCAL_WORLD_ALIGNED,
                )
                tau += jac[:2].T @ f
        return tau

    def forward(
        self,
        q: np.ndarray,
        dq: np.ndarray,
        tau_a: np.ndarray,
        f_ext: np.ndarray | None = None,
    ) -> np.ndarray:
        """Constrained forward dynamics: our tree accelerations, in our order.

        The state must be assembled (position and velocity closure); no
        Baumgarte stabilisation is applied.
        """
        qp, vp = self.to_pin(q, dq)
        tau = self._tau(qp, vp, tau_a, f_ext)
        ddq = pin.constraintDynamics(
            self.model,
            self.data,
            qp,
            vp,
            tau,
            self.constraint_models,
            self.constraint_datas,
            self.prox,
        )
        return np.array(ddq)[self.idx]

    # ------------------------------------------------------------ kinematics
    def tips(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World (x, y) of the two lower-arm tips."""
        qp, _ = self.to_pin(q)
        pin.framesForwardKinematics(self.model, self.data, qp)
        t1, t2 = (self.data.oMf[f].translation[:2].copy() for f in self.tip_frames)
        return t1, t2

    def energy(self, q: np.ndarray, dq: np.ndarray) -> float:
        """Kinetic (incl. rotor) + gravity potential + spring potential 0.5*c*qe^2."""
        qp, vp = self.to_pin(q, dq)
        kin = pin.computeKineticEnergy(self.model, self.data, qp, vp)
        pot = pin.computePotentialEnergy(self.model, self.data, qp)
        spring = (
            0.5 * self.params["c"] * float(qp[self._ie] @ qp[self._ie])
            if self.elastic
            else 0.0
        )
        return float(kin + pot + spring)

    def closure_jacobian(self, q: np.ndarray) -> np.ndarray:
        """2 x nq Jacobian (our order) of tip_1 - tip_2, closed-form numpy."""
        q = np.asarray(q, dtype=float)
        p = self.params
        jac = np.zeros((2, self.nq))
        for chain, sign in ((0, 1.0), (1, -1.0)):
            ka, kp = self._our_a[chain], self._our_p[chain]
            qa, th = q[ka], q[ka] + q[kp]
            col_a = p["l1"] * _normal(qa) + p["l2"] * _normal(th)
            if self.elastic:
                ke = self._our_e[chain]
                col_a = col_a - q[ke] * _unit(qa)
                jac[:, ke] = sign * _normal(qa)
            jac[:, ka] = sign * col_a
            jac[:, kp] = sign * p["l2"] * _normal(th)
        return jac

    def assemble(
        self,
        qa: np.ndarray,
        qe: np.ndarray | None = None,
        dqa: np.ndarray | None = None,
        dqe: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Closed-loop (q, dq) from drive angles (and deflections), elbows outwards.

        The tip is the circle intersection on the left of the directed line
        elbow_1 -> elbow_2 (the "upper" assembly, tip above the elbows), so that
        qp_1 < 0 and qp_2 > 0. Passive rates solve the velocity closure.
        """
        p = self.params
        qa = np.asarray(qa, dtype=float)
        qe_v = np.zeros(2) if qe is None else np.asarray(qe, dtype=float)
        if not self.elastic and np.any(qe_v != 0.0):
            raise ValueError("qe given for the rigid model")
        base = np.array([[-p["a"], 0.0], [p["a"], 0.0]])
        elbows = base + p["l1"] * _unit(qa) + qe_v[:, None] * _normal(qa)
        chord = elbows[1] - elbows[0]
        dist = float(np.hypot(*chord))
        if not 0.0 < dist < 2.0 * p["l2"]:
            raise ValueError("five-bar cannot be assembled at these drive angles")
        h = np.sqrt(p["l2"] ** 2 - 0.25 * dist**2)
        tip = 0.5 * (elbows[0] + elbows[1]) + h * np.array([-chord[1], chord[0]]) / dist
        rel = tip - elbows
        qp_ = np.arctan2(rel[:, 1], rel[:, 0]) - qa
        qp_ = (qp_ + np.pi) % (2.0 * np.pi) - np.pi
        q = np.zeros(self.nq)
        q[self._our_a] = qa
        q[self._our_p] = qp_
        if self.elastic:
            q[self._our_e] = qe_v
        dq = np.zeros(self.nq)
        if dqa is not None:
            dq[self._our_a] = np.asarray(dqa, dtype=float)
        if self.elastic and dqe is not None:
            dq[self._our_e] = np.asarray(dqe, dtype=float)
        jac = self.closure_jacobian(q)
        dq[self._our_p] = np.linalg.solve(jac[:, self._our_p], -jac @ dq)
        return q, dq


def random_states(
    n: int, rng: np.random.Generator, elastic: bool, params: dict | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Draw ``n`` assembled random states ``(q, dq, tau_a, f_ext)``.

    Shapes are (n, nq), (n, nq), (n, 2), (n, 2); ``params`` as for PinFivebar.
    """
    fb = PinFivebar(params, elastic=elastic)
    qs = np.zeros((n, fb.nq))
    dqs = np.zeros((n, fb.nq))
    for k in range(n):
        qa = np.array([rng.uniform(1.8, 2.4), rng.uniform(0.7, 1.3)])
        dqa = rng.normal(0.0, 2.0, 2)
        qe = rng.uniform(-5e-5, 5e-5, 2) if elastic else None
        dqe = rng.normal(0.0, 0.01, 2) if elastic else None
        qs[k], dqs[k] = fb.assemble(qa, qe, dqa, dqe)
    tau_a = rng.normal(0.0, 2.0, (n, 2))
    f_ext = rng.normal(0.0, 5.0, (n, 2))
    return qs, dqs, tau_a, f_ext
