"""Independent Pinocchio reference model of the pantograph leg.

Built joint by joint from the geometry documented in ``docs/mechanisms.md`` (section "pantograph: the
second seed's leg") and a recipe's numbers; it imports nothing from :mod:`dyncodegen`, so a wrong length,
axis, mass or inertia in the project's builder or exporter shows up as a disagreement with it.

Mechanism (+z up, gravity ``g`` along -z). The hip joint ``theta`` turns the leg frame about world z; in
the leg frame, x points outwards and the leg's plane is y = e. In that plane (coordinates u along x,
w along z, from the hip pivot V = (0, e, 0)) every joint turns about +y, so a bar at angle q from +u
points along (cos q, -sin q): angles grow downwards.

* the carriage (mass ``ms``) slides along x on the line through (0, e, -d) by ``r``: the point H;
* the upper bar from V (``q_vk``, absolute in the plane, length ``a``, mass ``m1``) to the knee K;
* the lower bar from K (``q_kf``, relative to the upper bar, length ``b``, mass ``m2``) to the foot F (mass
  ``mf``);
* the short bar from N, a / k along the upper bar (``q_nh``, relative to the upper bar, length b / k,
  mass ``m3``), whose end is held at H;
* the bar from H (``q_hm``, absolute in the plane: the carriage does not turn, length a (1 - 1/k), mass
  ``m4``), whose end is held at M, b / k along the lower bar;
* every bar is a uniform slender rod (inertia m l^2 / 12 about both transverse axes); the hip yoke adds
  ``Jh`` about z.

So F - V = k (H - V): F = (k r, -k d) in the plane. Tree coordinates (ours): ``theta, r, q_hm, q_vk, q_kf,
q_nh``; independent and actuated: ``theta, r``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pinocchio as pin

__all__ = ["PARAMS", "PinPantograph"]

PARAMS = ("a", "b", "k", "d", "e", "m1", "m2", "m3", "m4", "ms", "mf", "Jh", "g")
NAMES = ["theta", "r", "q_hm", "q_vk", "q_kf", "q_nh"]


def _rod(mass: float, length: float) -> pin.Inertia:
    """A uniform slender rod along local +x from the joint."""
    it = mass * length**2 / 12.0
    return pin.Inertia(mass, np.array([length / 2.0, 0.0, 0.0]), np.diag([0.0, it, it]))


class PinPantograph:
    """The leg as a Pinocchio tree with two CONTACT_3D loop closures; numpy in our coordinate order."""

    names = NAMES
    independent = ["theta", "r"]
    ni = 2

    def __init__(self, params: Mapping[str, float]) -> None:
        params = dict(params)
        for key in ("fv", "fc"):  # a recipe's drive friction: this model has none
            if float(params.pop(key, 0.0)) != 0.0:
                raise ValueError(f"{key}: the hand-built pantograph models no drive friction")
        if set(params) != set(PARAMS):
            raise ValueError(f"pantograph parameters: missing {sorted(set(PARAMS) - set(params))}, "
                             f"unknown {sorted(set(params) - set(PARAMS))}")
        p = self.p = {k: float(params[k]) for k in PARAMS}
        a, b, k, d, e = p["a"], p["b"], p["k"], p["d"], p["e"]
        model = pin.Model()
        model.gravity = pin.Motion(np.array([0.0, 0.0, -p["g"]]), np.zeros(3))
        I3 = np.eye(3)
        jt = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "theta")
        model.appendBodyToJoint(jt, pin.Inertia(0.0, np.zeros(3), np.diag([0.0, 0.0, p["Jh"]])), pin.SE3.Identity())
        jr = model.addJoint(jt, pin.JointModelPX(), pin.SE3(I3, np.array([0.0, e, -d])), "r")
        model.appendBodyToJoint(jr, pin.Inertia(p["ms"], np.zeros(3), np.zeros((3, 3))), pin.SE3.Identity())
        jhm = model.addJoint(jr, pin.JointModelRY(), pin.SE3.Identity(), "q_hm")
        model.appendBodyToJoint(jhm, _rod(p["m4"], a * (1 - 1 / k)), pin.SE3.Identity())
        jvk = model.addJoint(jt, pin.JointModelRY(), pin.SE3(I3, np.array([0.0, e, 0.0])), "q_vk")
        model.appendBodyToJoint(jvk, _rod(p["m1"], a), pin.SE3.Identity())
        jkf = model.addJoint(jvk, pin.JointModelRY(), pin.SE3(I3, np.array([a, 0.0, 0.0])), "q_kf")
        model.appendBodyToJoint(jkf, _rod(p["m2"], b), pin.SE3.Identity())
        model.appendBodyToJoint(jkf, pin.Inertia(p["mf"], np.array([b, 0.0, 0.0]), np.zeros((3, 3))),
                                pin.SE3.Identity())
        jnh = model.addJoint(jvk, pin.JointModelRY(), pin.SE3(I3, np.array([a / k, 0.0, 0.0])), "q_nh")
        model.appendBodyToJoint(jnh, _rod(p["m3"], b / k), pin.SE3.Identity())
        self.model, self.data = model, model.createData()
        self.v = np.array([model.joints[model.getJointId(n)].idx_v for n in NAMES])
        holds = [(jhm, [a * (1 - 1 / k), 0, 0], jkf, [b / k, 0, 0]), (jnh, [b / k, 0, 0], jr, [0, 0, 0])]
        self.holds = holds
        self.cms = pin.StdVec_RigidConstraintModel()
        for j1, p1, j2, p2 in holds:
            cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, j1, pin.SE3(I3, np.array(p1, float)),
                                          j2, pin.SE3(I3, np.array(p2, float)), pin.ReferenceFrame.LOCAL)
            bg = cm.m_baumgarte_parameters
            if np.any(np.asarray(bg.Kp) != 0.0) or np.any(np.asarray(bg.Kd) != 0.0):
                raise RuntimeError("Pinocchio's constraint gains are not zero by default any more")
            self.cms.append(cm)
        self.cds = pin.StdVec_RigidConstraintData()
        for cm in self.cms:
            self.cds.append(cm.createData())
        pin.initConstraintDynamics(model, self.data, self.cms, self.cds)
        self.prox = pin.ProximalSettings(1e-14, 1e-12, 50)
        self.foot_frame = model.addFrame(pin.Frame("foot", jkf, pin.SE3(I3, np.array([b, 0.0, 0.0])),
                                                   pin.FrameType.OP_FRAME))
        self.data = model.createData()
        pin.initConstraintDynamics(model, self.data, self.cms, self.cds)

    def _pin(self, x: np.ndarray) -> np.ndarray:
        out = np.zeros(self.model.nv)
        out[self.v] = x
        return out

    def assemble(self, qi: np.ndarray, dqi: np.ndarray | None = None) -> np.ndarray:
        """Tree coordinates from (theta, r): F = (k r, -k d) in the plane, the triangle V-K-F with the knee
        forward, the short bar parallel to the lower bar and the bar from H parallel to the upper one."""
        p = self.p
        theta, r = float(qi[0]), float(qi[1])
        fu, fw = p["k"] * r, -p["k"] * p["d"]
        dist = math.hypot(fu, fw)
        knee = math.acos((dist**2 - p["a"] ** 2 - p["b"] ** 2) / (2 * p["a"] * p["b"]))
        # angle of VF downwards from +u, less the angle between VF and the upper bar (law of cosines)
        upper = math.atan2(-fw, fu) - math.acos((p["a"] ** 2 + dist**2 - p["b"] ** 2) / (2 * p["a"] * dist))
        return np.array([theta, r, upper, upper, knee, knee])

    def points(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """World positions of V, H and the foot F, and the residual of each loop (world)."""
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, self._pin(q))
        pin.updateFramePlacements(model, data)
        out = {"F": data.oMf[self.foot_frame].translation.copy()}
        out["V"] = data.oMi[model.getJointId("q_vk")].translation.copy()
        out["H"] = data.oMi[model.getJointId("r")].translation.copy()
        out["loops"] = np.concatenate([data.oMi[j1].act(np.array(p1, float)) - data.oMi[j2].act(np.array(p2, float))
                                       for j1, p1, j2, p2 in self.holds])
        return out

    def projection(self, q: np.ndarray) -> np.ndarray:
        """W (6 x 2): tree rates per unit independent rate, from the loops' Jacobian (least squares on its
        six rows, four independent: the rows normal to the plane are zero)."""
        model, data = self.model, self.data
        qp = self._pin(q)
        pin.computeJointJacobians(model, data, qp)
        rows = []
        for j1, p1, j2, p2 in self.holds:
            J = []
            for j, pt in ((j1, p1), (j2, p2)):
                Jj = pin.getJointJacobian(model, data, j, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
                arm = data.oMi[j].rotation @ np.array(pt, float)
                J.append(Jj[:3] - pin.skew(arm) @ Jj[3:])
            rows.append((J[0] - J[1])[:, self.v])
        C = np.vstack(rows)
        ind, dep = [0, 1], [2, 3, 4, 5]
        W = np.zeros((6, 2))
        W[ind, [0, 1]] = 1.0
        W[dep] = np.linalg.lstsq(C[:, dep], -C[:, ind], rcond=None)[0]
        return W

    def forward(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray, f_ext: np.ndarray) -> np.ndarray:
        """Tree accelerations by Pinocchio's constraint dynamics; tau on (theta, r), f_ext at the foot."""
        model, data = self.model, self.data
        qp, vp = self._pin(q), self._pin(dq)
        u = self._pin(np.concatenate([tau, np.zeros(4)])) + self._foot_force(qp, f_ext)
        ddq = pin.constraintDynamics(model, data, qp, vp, u, self.cms, self.cds, self.prox)
        return np.asarray(ddq)[self.v]

    def _foot_force(self, qp: np.ndarray, f_ext: np.ndarray) -> np.ndarray:
        J = pin.computeFrameJacobian(self.model, self.data, qp, self.foot_frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        return J[:3].T @ np.asarray(f_ext, float)

    def reduced_mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """W' M W on (theta, r)."""
        M = pin.crba(self.model, self.data, self._pin(q))
        M = np.triu(M) + np.triu(M, 1).T
        M = M[np.ix_(self.v, self.v)]
        W = self.projection(q)
        return W.T @ M @ W

    def energy(self, q: np.ndarray, dq: np.ndarray) -> tuple[float, float]:
        """Kinetic energy and the potential of gravity (zero at z = 0)."""
        qp, vp = self._pin(q), self._pin(dq)
        kin = pin.computeKineticEnergy(self.model, self.data, qp, vp)
        pot = pin.computePotentialEnergy(self.model, self.data, qp)
        return float(kin), float(pot)
