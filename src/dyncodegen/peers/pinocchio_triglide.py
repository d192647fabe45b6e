"""Independent Pinocchio reference model of the TRIGLIDE, a linear delta (rigid or elastic).

Built joint by joint from the geometry documented in ``docs/mechanisms.md`` (section "TRIGLIDE: frames,
coordinates, signs") and a recipe's numbers; it deliberately imports nothing from :mod:`dyncodegen` (it may
read a recipe's TOML file, given its path), so a wrong length, axis, mass or inertia in the project's builder
or exporter shows up as a disagreement with it. Every joint frame here stays parallel to the world axes at
zero; the universal joint's axes are given in those axes (``RevoluteUnaligned``), not by a rotated placement
as the project's builder does.

Mechanism (+z up, gravity ``g`` along -z):

* chain i = 1, 2, 3 at azimuth ``t_i`` = 90, 210, 330 deg: ``e_i = (cos t_i, sin t_i, 0)``, ``r_i = -e_i``,
  ``a_i = e_z x r_i = (sin t_i, -cos t_i, 0)``;
* drive: a prismatic joint along +z at ``Rb e_i``, ``qa_i`` the height of its motor side (mass ``m_drive``);
  rigid: the carriage (``m_carriage``) rides on it too; elastic: a second prismatic joint ``qe_i`` along +z
  carries the carriage, with spring ``c`` and damper ``d`` added to the generalized forces;
* universal joint at the carriage: ``qp_i_1`` about ``a_i``, then ``qp_i_2`` about the first joint's
  ``e_z`` (``b_i`` in world axes); the rod (``L``, ``m_rod``, slender) points along ``r_i`` at zero;
* the rod's end is held to the platform joint ``A_i = P + Rp e_i`` by a ``CONTACT_3D`` constraint;
* platform: a 3-dof translation joint from the world origin (``x, y, z`` of its centre ``P``), mass ``mp``;
  ``f_ext = (fx, fy, fz)`` acts at ``P``.

Tree coordinate order (ours): rigid ``qa_1, qp_1_1, qp_1_2, ..., qa_3, qp_3_1, qp_3_2, x, y, z``; elastic
``qa_1, qe_1, qp_1_1, qp_1_2, ..., x, y, z``. Independent: ``x, y, z`` (then ``qe_1..3``).
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pinocchio as pin

__all__ = ["ANGLES", "ELASTIC_PARAMS", "RIGID_PARAMS", "PinTriglide"]

RIGID_PARAMS = ("Rb", "Rp", "L", "m_drive", "m_carriage", "m_rod", "mp", "Rdisc", "g")
ELASTIC_PARAMS = RIGID_PARAMS + ("c", "d")
#: Azimuths of the rails and platform joints, rad.
ANGLES = tuple(math.radians(a) for a in (90.0, 210.0, 330.0))
_EZ = np.array([0.0, 0.0, 1.0])


def _point(mass: float) -> pin.Inertia:
    """A point mass at the joint's origin: no rotational inertia."""
    return pin.Inertia(mass, np.zeros(3), np.zeros((3, 3)))


def _directions(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """e_i (outwards), r_i (inwards), a_i = e_z x r_i (the universal joint's first axis)."""
    e = np.array([math.cos(t), math.sin(t), 0.0])
    return e, -e, np.cross(_EZ, -e)


class PinTriglide:
    """The TRIGLIDE as a Pinocchio tree with three CONTACT_3D loop closures; numpy in our coordinate order.

    Attributes: ``params``, ``elastic``, ``names`` (our tree coordinates), ``independent``, ``nq``, ``ni``,
    ``model``, ``data``, ``constraint_models``, ``constraint_datas``.
    """

    dim = 3

    def __init__(self, params: Mapping[str, float], elastic: bool) -> None:
        """Build the model; ``params`` must hold exactly the documented parameters (``c``, ``d`` only when
        elastic)."""
        self.elastic = bool(elastic)
        want = ELASTIC_PARAMS if self.elastic else RIGID_PARAMS
        params = dict(params)
        for k in ("fv", "fc"):  # a recipe's drive friction: this model has none
            if float(params.pop(k, 0.0)) != 0.0:
                raise ValueError(f"{k}: the hand-built TRIGLIDE models no drive friction")
        if set(params) != set(want):
            raise ValueError(f"TRIGLIDE parameters: missing {sorted(set(want) - set(params))}, "
                             f"unknown {sorted(set(params) - set(want))}")
        self.params = {k: float(params[k]) for k in want}
        p = self.params
        model = pin.Model()
        model.name = "triglide_elastic_reference" if self.elastic else "triglide_reference"
        model.gravity = pin.Motion(np.array([0.0, 0.0, -p["g"]]), np.zeros(3))
        ids: dict[str, tuple[int, int]] = {}  # our name -> (joint id, component)
        self.tip_joints = [self._chain(model, i + 1, t, ids) for i, t in enumerate(ANGLES)]
        jp = model.addJoint(0, pin.JointModelTranslation(), pin.SE3.Identity(), "platform")
        i_d = p["mp"] * p["Rdisc"] ** 2  # a disc about its centre; it never turns, so this never acts
        model.appendBodyToJoint(jp, pin.Inertia(p["mp"], np.zeros(3), np.diag([i_d / 4, i_d / 4, i_d / 2])),
                                pin.SE3.Identity())
        ids.update(x=(jp, 0), y=(jp, 1), z=(jp, 2))
        self.platform_joint = jp
        self.tip_placements = [pin.SE3(np.eye(3), p["L"] * _directions(t)[1]) for t in ANGLES]
        self.attachments = [pin.SE3(np.eye(3), p["Rp"] * _directions(t)[0]) for t in ANGLES]
        self.tip_frames = [model.addFrame(pin.Frame(f"tip_{i + 1}", j, pl, pin.FrameType.OP_FRAME))
                           for i, (j, pl) in enumerate(zip(self.tip_joints, self.tip_placements, strict=True))]
        self.att_frames = [model.addFrame(pin.Frame(f"attachment_{i + 1}", jp, a, pin.FrameType.OP_FRAME))
                           for i, a in enumerate(self.attachments)]
        self.platform_frame = model.addFrame(pin.Frame("platform", jp, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
        per = (lambda i: [f"qa_{i}", f"qe_{i}", f"qp_{i}_1", f"qp_{i}_2"]) if self.elastic else (
            lambda i: [f"qa_{i}", f"qp_{i}_1", f"qp_{i}_2"])
        self.names = [n for i in (1, 2, 3) for n in per(i)] + ["x", "y", "z"]
        self.independent = ["x", "y", "z"] + (["qe_1", "qe_2", "qe_3"] if self.elastic else [])
        self.actuated = ["qa_1", "qa_2", "qa_3"]
        self.elastic_names = ["qe_1", "qe_2", "qe_3"] if self.elastic else []
        self.nq, self.ni = len(self.names), len(self.independent)
        if model.nq != self.nq or model.nv != self.nq:
            raise AssertionError("the tree should have one q and one v per coordinate")
        self.iq = np.array([model.joints[ids[n][0]].idx_q + ids[n][1] for n in self.names])
        self.iv = np.array([model.joints[ids[n][0]].idx_v + ids[n][1] for n in self.names])
        self._k = {n: k for k, n in enumerate(self.names)}
        self.model, self.data = model, model.createData()
        self.constraint_models = pin.StdVec_RigidConstraintModel()
        for j, tip, a in zip(self.tip_joints, self.tip_placements, self.attachments, strict=True):
            cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, j, tip, jp, a, pin.ReferenceFrame.LOCAL)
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
    def from_recipe(cls, path: str | Path) -> PinTriglide:
        """The reference for a TRIGLIDE recipe file (its ``elastic`` flag and ``[parameters]``)."""
        doc = tomllib.loads(Path(path).read_text())
        if doc.get("mechanism") != "triglide":
            raise ValueError(f"{path}: not a TRIGLIDE recipe (mechanism = {doc.get('mechanism')!r})")
        return cls(doc["parameters"], bool(doc.get("elastic", False)))

    def _chain(self, model: pin.Model, i: int, t: float, ids: dict[str, tuple[int, int]]) -> int:
        """Chain i's joints (into ``ids``, in our order); returns the rod's joint."""
        p = self.params
        e, r, a = _directions(t)
        ja = model.addJoint(0, pin.JointModelPZ(), pin.SE3(np.eye(3), p["Rb"] * e), f"qa_{i}")
        model.appendBodyToJoint(ja, _point(p["m_drive"]), pin.SE3.Identity())
        ids[f"qa_{i}"] = (ja, 0)
        carriage = ja
        if self.elastic:
            carriage = model.addJoint(ja, pin.JointModelPZ(), pin.SE3.Identity(), f"qe_{i}")
            ids[f"qe_{i}"] = (carriage, 0)
        model.appendBodyToJoint(carriage, _point(p["m_carriage"]), pin.SE3.Identity())
        j1 = model.addJoint(carriage, pin.JointModelRevoluteUnaligned(a), pin.SE3.Identity(), f"qp_{i}_1")
        j2 = model.addJoint(j1, pin.JointModelRevoluteUnaligned(_EZ), pin.SE3.Identity(), f"qp_{i}_2")
        ids[f"qp_{i}_1"], ids[f"qp_{i}_2"] = (j1, 0), (j2, 0)
        i_t = p["m_rod"] * p["L"] ** 2 / 12.0  # about every axis normal to the rod, none along it
        model.appendBodyToJoint(j2, pin.Inertia(p["m_rod"], 0.5 * p["L"] * r, i_t * (np.eye(3) - np.outer(r, r))),
                                pin.SE3.Identity())
        return j2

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
        """T_i - A_i per chain, stacked."""
        pin.framesForwardKinematics(self.model, self.data, self.to_pin(q)[0])
        return np.concatenate([self.data.oMf[ft].translation - self.data.oMf[fa].translation
                               for ft, fa in zip(self.tip_frames, self.att_frames, strict=True)])

    def constraint_jacobian(self, q: np.ndarray) -> np.ndarray:
        """d(T_i - A_i)/dq (9 x nq, our columns)."""
        qp, _ = self.to_pin(q)
        pin.computeJointJacobians(self.model, self.data, qp)
        pin.updateFramePlacements(self.model, self.data)
        rows = []
        for ft, fa in zip(self.tip_frames, self.att_frames, strict=True):
            jt = pin.getFrameJacobian(self.model, self.data, ft, pin.LOCAL_WORLD_ALIGNED)
            ja = pin.getFrameJacobian(self.model, self.data, fa, pin.LOCAL_WORLD_ALIGNED)
            rows.append((jt - ja)[:3])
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
        (every carriage above its platform joint)."""
        p = self.params
        q_ind = np.asarray(q_ind, dtype=float)
        P = q_ind[:3]
        qe = q_ind[3:] if self.elastic else np.zeros(3)
        q = np.zeros(self.nq)
        for i, t in enumerate(ANGLES):
            e, r, a = _directions(t)
            A = P + p["Rp"] * e
            d = A[:2] - p["Rb"] * e[:2]  # horizontal, from the rail to A_i
            if d @ d >= p["L"] ** 2:
                raise ValueError(f"rod {i + 1} cannot reach its platform joint")
            s = A[2] + math.sqrt(p["L"] ** 2 - d @ d)  # the carriage's height
            u = (A - (p["Rb"] * e + s * _EZ)) / p["L"]
            q[self._k[f"qa_{i + 1}"]] = s - qe[i]
            q[self._k[f"qp_{i + 1}_1"]] = math.atan2(-u[2], u @ r)
            q[self._k[f"qp_{i + 1}_2"]] = math.asin(u @ a)
            if self.elastic:
                q[self._k[f"qe_{i + 1}"]] = qe[i]
        q[self.index(["x", "y", "z"])] = P
        return q, self.projection(q) @ np.asarray(dq_ind, dtype=float)

    # -------------------------------------------------------------- dynamics
    def generalized_forces(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray,
                           f_ext: np.ndarray | None = None) -> np.ndarray:
        """Drive forces, spring and damper, and f_ext = (fx, fy, fz) at P, in Pinocchio's v order."""
        qp, vp = self.to_pin(q, dq)
        out = np.zeros(self.model.nv)
        out[self.iv[self.index(self.actuated)]] = np.asarray(tau, dtype=float)
        if self.elastic:
            ie = self.iv[self.index(self.elastic_names)]
            out[ie] -= self.params["c"] * qp[self.iq[self.index(self.elastic_names)]] + self.params["d"] * vp[ie]
        if f_ext is not None:
            J = pin.computeFrameJacobian(self.model, self.data, qp, self.platform_frame, pin.LOCAL_WORLD_ALIGNED)
            out += J[:3].T @ np.asarray(f_ext, dtype=float)
        return out

    def forward(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray, f_ext: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
        """Constrained accelerations (our order) and the cut forces f_i (force rod i exerts on the platform
        at A_i, world axes; stacked), from Pinocchio's multipliers. No Baumgarte terms: the state must be
        assembled."""
        qp, vp = self.to_pin(q, dq)
        a = pin.constraintDynamics(self.model, self.data, qp, vp, self.generalized_forces(q, dq, tau, f_ext),
                                   self.constraint_models, self.constraint_datas, self.prox)
        lam = np.asarray(self.data.lambda_c).reshape(3, 3)
        # lambda_i: the force on rod i's end (joint 1 of the constraint), in the tip frame's axes
        f = [-(self.data.oMi[j].rotation @ pl.rotation @ lam[i])
             for i, (j, pl) in enumerate(zip(self.tip_joints, self.tip_placements, strict=True))]
        return np.asarray(a)[self.iv], np.concatenate(f)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """The tree's mass matrix, our order."""
        M = pin.crba(self.model, self.data, self.to_pin(q)[0])
        M = np.triu(M) + np.triu(M, 1).T
        return M[np.ix_(self.iv, self.iv)]

    def reduced_mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """W' M W on the independent coordinates."""
        W = self.projection(q)
        return W.T @ self.mass_matrix(q) @ W

    def inverse(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray, f_ext: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
        """Drive forces (and, elastic, the generalized force the elastic rows need) for closure-consistent
        accelerations: W' [S_a S_e] [tau; r_e] = W' (M ddq + h - Q_passive - Q_ext)."""
        qp, vp = self.to_pin(q, dq)
        h = np.asarray(pin.nonLinearEffects(self.model, self.data, qp, vp))[self.iv]
        rest = self.generalized_forces(q, dq, np.zeros(3), f_ext)[self.iv]
        W = self.projection(q)
        cols = self.index(self.actuated + self.elastic_names)
        sol = np.linalg.solve(W[cols].T, W.T @ (self.mass_matrix(q) @ np.asarray(ddq, dtype=float) + h - rest))
        return sol[:3], sol[3:]

    def energy(self, q: np.ndarray, dq: np.ndarray) -> tuple[float, float]:
        """Kinetic and potential (gravity and springs) energy."""
        qp, vp = self.to_pin(q, dq)
        kin = pin.computeKineticEnergy(self.model, self.data, qp, vp)
        pot = pin.computePotentialEnergy(self.model, self.data, qp)
        if self.elastic:
            qe = qp[self.iq[self.index(self.elastic_names)]]
            pot += 0.5 * self.params["c"] * float(qe @ qe)
        return float(kin), float(pot)
