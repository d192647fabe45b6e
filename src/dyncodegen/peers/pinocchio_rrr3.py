"""Independent Pinocchio reference model of the planar 3-RRR (rigid or elastic).

Built joint by joint from the geometry documented in ``docs/mechanisms.md`` (section "3-RRR: frames,
coordinates, signs") and a recipe's numbers; it deliberately imports nothing from :mod:`dyncodegen` (it may
read a recipe's TOML file, given its path), so a wrong length, axis, mass or inertia in the project's builder
or exporter shows up as a disagreement with it.

Mechanism (vertical xy-plane, gravity ``g`` along -y, angles counter-clockwise about +z from +x):

* chain i = 1, 2, 3 at azimuth ``t_i`` = 90, 210, 330 deg, ``e_i = (cos t_i, sin t_i)``;
* drive: revolute joint about +z at ``B_i = Rb e_i``; ``qa_i`` is the absolute upper-arm angle; the rotor
  inertia ``Jm`` is Pinocchio's ``model.armature`` on it;
* upper arm: slender rod (``l1``, ``m1``) along the joint's +x, centre at ``l1/2``;
* elastic variant: a prismatic joint ``qe_i`` along the upper arm's +y (left normal) at its end, carrying
  the elbow mass ``mj``; spring ``c`` and damper ``d`` added to the generalized forces. Rigid: ``mj`` at
  the upper arm's end;
* passive revolute ``qp_i`` at the elbow, relative to the undeflected upper arm; lower arm rod
  (``l2``, ``m2``); its end ``T_i`` is held to the platform joint ``A_i = P + Rp R(phi) e_i`` by a
  ``CONTACT_3D`` constraint (its z row is redundant in the plane; the proximal solver copes);
* platform: prismatic x, prismatic y, revolute phi about +z from the world origin, mass ``mp`` and inertia
  ``Ip`` about z at its centre ``P = (x, y)``; ``f_ext = (fx, fy, mz)`` acts at ``P``.

Tree coordinate order (ours): rigid ``qa_1, qp_1, qa_2, qp_2, qa_3, qp_3, x, y, phi``; elastic
``qa_1, qe_1, qp_1, ..., qa_3, qe_3, qp_3, x, y, phi``. Independent: ``x, y, phi`` (then ``qe_1..3``).
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pinocchio as pin

__all__ = ["ANGLES", "ELASTIC_PARAMS", "RIGID_PARAMS", "PinRrr3"]

RIGID_PARAMS = ("Rb", "Rp", "l1", "l2", "m1", "m2", "mp", "Ip", "Jm", "mj", "g")
ELASTIC_PARAMS = RIGID_PARAMS + ("c", "d")
#: Azimuths of the chains (base and platform joints), rad.
ANGLES = tuple(math.radians(a) for a in (90.0, 210.0, 330.0))

def _rod(mass: float, length: float) -> pin.Inertia:
    """Slender rod along local +x from the joint: centre at length/2, m l^2/12 about y and z, none about
    its axis (Pinocchio accepts the singular inertia)."""
    i_t = mass * length**2 / 12.0
    return pin.Inertia(mass, np.array([length / 2.0, 0.0, 0.0]), np.diag([0.0, i_t, i_t]))


def _point(mass: float, x: float = 0.0) -> pin.Inertia:
    """A point mass at local (x, 0, 0): no rotational inertia."""
    return pin.Inertia(mass, np.array([x, 0.0, 0.0]), np.zeros((3, 3)))


def _at(x: float, y: float = 0.0) -> pin.SE3:
    return pin.SE3(np.eye(3), np.array([x, y, 0.0]))


def _rot(phi: float) -> np.ndarray:
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[c, -s], [s, c]])


class PinRrr3:
    """The 3-RRR as a Pinocchio tree with three CONTACT_3D loop closures; numpy in our coordinate order.

    Attributes: ``params``, ``elastic``, ``names`` (our tree coordinates), ``independent``, ``nq``, ``ni``,
    ``model``, ``data``, ``constraint_models``, ``constraint_datas``.
    """

    dim = 2

    def __init__(self, params: Mapping[str, float], elastic: bool) -> None:
        """Build the model; ``params`` must hold exactly the documented parameters (``c``, ``d`` only when
        elastic; ``n_ek`` = 1 is accepted)."""
        self.elastic = bool(elastic)
        want = ELASTIC_PARAMS if self.elastic else RIGID_PARAMS
        params = dict(params)
        for k in ("fv", "fc"):  # a recipe's drive friction: this model has none
            if float(params.pop(k, 0.0)) != 0.0:
                raise ValueError(f"{k}: the hand-built 3-RRR models no drive friction")
        if params.pop("n_ek", 1) != 1:
            raise ValueError("the hand-built 3-RRR has one elastic coordinate per arm (n_ek = 1)")
        if set(params) != set(want):
            raise ValueError(f"3-RRR parameters: missing {sorted(set(want) - set(params))}, "
                             f"unknown {sorted(set(params) - set(want))}")
        self.params = {k: float(params[k]) for k in want}
        p = self.params
        model = pin.Model()
        model.name = "rrr3_elastic_reference" if self.elastic else "rrr3_reference"
        model.gravity = pin.Motion(np.array([0.0, -p["g"], 0.0]), np.zeros(3))
        ids: dict[str, int] = {}
        tips = [self._chain(model, i + 1, t, ids) for i, t in enumerate(ANGLES)]
        jx = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "x")
        jy = model.addJoint(jx, pin.JointModelPY(), pin.SE3.Identity(), "y")
        jphi = model.addJoint(jy, pin.JointModelRZ(), pin.SE3.Identity(), "phi")
        model.appendBodyToJoint(jphi, pin.Inertia(p["mp"], np.zeros(3), np.diag([p["Ip"] / 2, p["Ip"] / 2, p["Ip"]])),
                                pin.SE3.Identity())
        ids.update(x=jx, y=jy, phi=jphi)
        self.platform_joint = jphi
        self.tip_placement = _at(p["l2"])
        self.attachments = [_at(p["Rp"] * math.cos(t), p["Rp"] * math.sin(t)) for t in ANGLES]
        self.tip_frames = [model.addFrame(pin.Frame(f"tip_{i + 1}", j, self.tip_placement, pin.FrameType.OP_FRAME))
                           for i, j in enumerate(tips)]
        self.att_frames = [model.addFrame(pin.Frame(f"attachment_{i + 1}", jphi, a, pin.FrameType.OP_FRAME))
                           for i, a in enumerate(self.attachments)]
        self.platform_frame = model.addFrame(pin.Frame("platform", jphi, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
        self.tip_joints = tips
        self.names = [n for i in (1, 2, 3) for n in ([f"qa_{i}", f"qe_{i}", f"qp_{i}"] if self.elastic
                                                     else [f"qa_{i}", f"qp_{i}"])] + ["x", "y", "phi"]
        self.independent = ["x", "y", "phi"] + (["qe_1", "qe_2", "qe_3"] if self.elastic else [])
        self.actuated = ["qa_1", "qa_2", "qa_3"]
        self.elastic_names = ["qe_1", "qe_2", "qe_3"] if self.elastic else []
        self.nq, self.ni = len(self.names), len(self.independent)
        if model.nq != self.nq or model.nv != self.nq:
            raise AssertionError("every coordinate should be one 1-dof joint")
        self.iq = np.array([model.joints[ids[n]].idx_q for n in self.names])
        self.iv = np.array([model.joints[ids[n]].idx_v for n in self.names])
        self._k = {n: k for k, n in enumerate(self.names)}
        model.armature[self.iv[[self._k[n] for n in self.actuated]]] = p["Jm"]
        self.model, self.data = model, model.createData()
        self.constraint_models = pin.StdVec_RigidConstraintModel()
        for j, a in zip(tips, self.attachments, strict=True):
            cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, j, self.tip_placement, jphi, a,
                                          pin.ReferenceFrame.LOCAL)
            bg = cm.m_baumgarte_parameters
            if np.any(np.asarray(bg.Kp) != 0.0) or np.any(np.asarray(bg.Kd) != 0.0):
                raise RuntimeError("unexpected non-zero Baumgarte gains on a loop constraint")
            self.constraint_models.append(cm)
        self.constraint_datas = pin.StdVec_RigidConstraintData()
        for cm in self.constraint_models:
            self.constraint_datas.append(cm.createData())
        pin.initConstraintDynamics(model, self.data, self.constraint_models, self.constraint_datas)
        self.prox = pin.ProximalSettings(1e-14, 1e-12, 50)

    @classmethod
    def from_recipe(cls, path: str | Path) -> PinRrr3:
        """The reference for a 3-RRR recipe file (its ``elastic`` flag and ``[parameters]``)."""
        doc = tomllib.loads(Path(path).read_text())
        if doc.get("mechanism") != "rrr3":
            raise ValueError(f"{path}: not a 3-RRR recipe (mechanism = {doc.get('mechanism')!r})")
        return cls(doc["parameters"], bool(doc.get("elastic", False)))

    def _chain(self, model: pin.Model, i: int, t: float, ids: dict[str, int]) -> int:
        """Chain i's joints (ids into ``ids``, in our order); returns the lower arm's joint."""
        p = self.params
        ja = model.addJoint(0, pin.JointModelRZ(), _at(p["Rb"] * math.cos(t), p["Rb"] * math.sin(t)), f"qa_{i}")
        model.appendBodyToJoint(ja, _rod(p["m1"], p["l1"]), pin.SE3.Identity())
        ids[f"qa_{i}"] = ja
        parent, elbow = ja, _at(p["l1"])
        if self.elastic:
            je = model.addJoint(ja, pin.JointModelPY(), elbow, f"qe_{i}")
            model.appendBodyToJoint(je, _point(p["mj"]), pin.SE3.Identity())
            ids[f"qe_{i}"] = je
            parent, elbow = je, pin.SE3.Identity()
        elif p["mj"] != 0.0:
            model.appendBodyToJoint(ja, _point(p["mj"], p["l1"]), pin.SE3.Identity())
        jp = model.addJoint(parent, pin.JointModelRZ(), elbow, f"qp_{i}")
        model.appendBodyToJoint(jp, _rod(p["m2"], p["l2"]), pin.SE3.Identity())
        ids[f"qp_{i}"] = jp
        return jp

    # ------------------------------------------------------------------ maps
    def to_pin(self, q: np.ndarray, dq: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Our (q, dq) as Pinocchio (q, v)."""
        qp, vp = np.zeros(self.model.nq), np.zeros(self.model.nv)
        qp[self.iq] = np.asarray(q, dtype=float)
        if dq is not None:
            vp[self.iv] = np.asarray(dq, dtype=float)
        return qp, vp

    def index(self, names: list[str]) -> list[int]:
        """Positions of ``names`` in our tree coordinates."""
        return [self._k[n] for n in names]

    # ------------------------------------------------------------ kinematics
    def closure(self, q: np.ndarray) -> np.ndarray:
        """T_i - A_i, (x, y) per chain, stacked."""
        pin.framesForwardKinematics(self.model, self.data, self.to_pin(q)[0])
        return np.concatenate([self.data.oMf[ft].translation[:2] - self.data.oMf[fa].translation[:2]
                               for ft, fa in zip(self.tip_frames, self.att_frames, strict=True)])

    def constraint_jacobian(self, q: np.ndarray) -> np.ndarray:
        """d(T_i - A_i)/dq (6 x nq, our columns)."""
        qp, _ = self.to_pin(q)
        pin.computeJointJacobians(self.model, self.data, qp)
        pin.updateFramePlacements(self.model, self.data)
        rows = []
        for ft, fa in zip(self.tip_frames, self.att_frames, strict=True):
            jt = pin.getFrameJacobian(self.model, self.data, ft, pin.LOCAL_WORLD_ALIGNED)
            ja = pin.getFrameJacobian(self.model, self.data, fa, pin.LOCAL_WORLD_ALIGNED)
            rows.append((jt - ja)[:2])
        return np.vstack(rows)[:, self.iv]

    def projection(self, q: np.ndarray) -> np.ndarray:
        """W (nq x ni): tree rates from independent rates on the velocity closure, dq = W dq_ind."""
        C = self.constraint_jacobian(q)
        ind = self.index(self.independent)
        dep = [k for k in range(self.nq) if k not in ind]
        W = np.zeros((self.nq, self.ni))
        W[ind, range(self.ni)] = 1.0
        W[dep] = -np.linalg.solve(C[:, dep], C[:, ind])
        return W

    def assemble(self, q_ind: np.ndarray, dq_ind: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tree (q, dq) from the independent coordinates, in closed form, in the documented assembly mode
        (each elbow to the left of the line from B_i to A_i: qp_i < 0)."""
        p = self.params
        q_ind = np.asarray(q_ind, dtype=float)
        x, y, phi = q_ind[:3]
        qe = q_ind[3:] if self.elastic else np.zeros(3)
        q = np.zeros(self.nq)
        for i, t in enumerate(ANGLES):
            e = np.array([math.cos(t), math.sin(t)])
            d = np.array([x, y]) + p["Rp"] * _rot(phi) @ e - p["Rb"] * e  # from B_i to A_i
            delta, l1e = math.atan2(qe[i], p["l1"]), math.hypot(p["l1"], qe[i])  # the deflected upper arm
            cq = (d @ d - l1e**2 - p["l2"] ** 2) / (2.0 * l1e * p["l2"])
            if abs(cq) >= 1.0:
                raise ValueError(f"chain {i + 1} cannot reach its platform joint")
            rel = -math.acos(cq)
            qa = math.atan2(d[1], d[0]) - math.atan2(p["l2"] * math.sin(rel), l1e + p["l2"] * math.cos(rel)) - delta
            q[self._k[f"qa_{i + 1}"]] = qa
            q[self._k[f"qp_{i + 1}"]] = rel + delta
            if self.elastic:
                q[self._k[f"qe_{i + 1}"]] = qe[i]
        q[self.index(["x", "y", "phi"])] = (x, y, phi)
        return q, self.projection(q) @ np.asarray(dq_ind, dtype=float)

    # -------------------------------------------------------------- dynamics
    def generalized_forces(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray,
                           f_ext: np.ndarray | None = None) -> np.ndarray:
        """Drive torques, spring and damper, and f_ext = (fx, fy, mz) at P, in Pinocchio's v order."""
        qp, vp = self.to_pin(q, dq)
        out = np.zeros(self.model.nv)
        out[self.iv[self.index(self.actuated)]] = np.asarray(tau, dtype=float)
        if self.elastic:
            ie = self.iv[self.index(self.elastic_names)]
            out[ie] -= self.params["c"] * qp[self.iq[self.index(self.elastic_names)]] + self.params["d"] * vp[ie]
        if f_ext is not None:
            J = pin.computeFrameJacobian(self.model, self.data, qp, self.platform_frame, pin.LOCAL_WORLD_ALIGNED)
            out += J[[0, 1, 5]].T @ np.asarray(f_ext, dtype=float)
        return out

    def forward(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray, f_ext: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
        """Constrained accelerations (our order) and the cut forces f_i (force chain i exerts on the
        platform at A_i, world x, y; stacked), from Pinocchio's multipliers. No Baumgarte terms: the state
        must be assembled."""
        qp, vp = self.to_pin(q, dq)
        a = pin.constraintDynamics(self.model, self.data, qp, vp, self.generalized_forces(q, dq, tau, f_ext),
                                   self.constraint_models, self.constraint_datas, self.prox)
        lam = np.asarray(self.data.lambda_c).reshape(3, 3)
        # lambda_i: the force on chain i's tip (joint 1 of the constraint), in the tip frame's axes
        f = [-(self.data.oMi[j].rotation @ self.tip_placement.rotation @ lam[i])[:2]
             for i, j in enumerate(self.tip_joints)]
        return np.asarray(a)[self.iv], np.concatenate(f)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """The tree's mass matrix (rotor inertia included), our order."""
        M = pin.crba(self.model, self.data, self.to_pin(q)[0])
        M = np.triu(M) + np.triu(M, 1).T
        return M[np.ix_(self.iv, self.iv)]

    def reduced_mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """W' M W on the independent coordinates."""
        W = self.projection(q)
        return W.T @ self.mass_matrix(q) @ W

    def inverse(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray, f_ext: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
        """Drive torques (and, elastic, the generalized force the elastic rows need) for closure-consistent
        accelerations: W' [S_a S_e] [tau; r_e] = W' (M ddq + h - Q_passive - Q_ext)."""
        qp, vp = self.to_pin(q, dq)
        h = np.asarray(pin.nonLinearEffects(self.model, self.data, qp, vp))[self.iv]
        rest = self.generalized_forces(q, dq, np.zeros(3), f_ext)[self.iv]
        W = self.projection(q)
        cols = self.index(self.actuated + self.elastic_names)
        sol = np.linalg.solve(W[cols].T, W.T @ (self.mass_matrix(q) @ np.asarray(ddq, dtype=float) + h - rest))
        return sol[:3], sol[3:]

    def energy(self, q: np.ndarray, dq: np.ndarray) -> tuple[float, float]:
        """Kinetic (rotors included) and potential (gravity and springs) energy."""
        qp, vp = self.to_pin(q, dq)
        kin = pin.computeKineticEnergy(self.model, self.data, qp, vp)
        pot = pin.computePotentialEnergy(self.model, self.data, qp)
        if self.elastic:
            qe = qp[self.iq[self.index(self.elastic_names)]]
            pot += 0.5 * self.params["c"] * float(qe @ qe)
        return float(kin), float(pot)
