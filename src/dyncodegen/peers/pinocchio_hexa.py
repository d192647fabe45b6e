"""Independent Pinocchio reference model of the HEXA (6-RUS), rigid or elastic (any n_ek).

Built joint by joint from ``docs/mechanisms.md`` ("HEXA in detail") and a recipe's numbers; it
imports nothing from :mod:`dyncodegen` (it reads a recipe TOML with tomllib when given one). Where
the project's own description models the platform as six 1-dof joints, this one makes it a
free-flyer (quaternion, body-frame twist) and maps the doc's Cardan coordinates to it; the drive's
rotor is Pinocchio's armature, the loads are applied as the free-flyer's body wrench, and assembly
is a closed form per chain. So a wrong length, axis, mass, inertia, sign or ordering in the
project's builder shows up as a disagreement with this model.

Coordinates ("doc coordinates", the project's tree order): chain by chain ``qa_i``, the
deflections (``qe_i``, or ``qe_i_1 .. qe_i_n``), ``qp_i_1``, ``qp_i_2``; then ``x, y, z, rx, ry,
rz`` with ``R = Rx(rx) Ry(ry) Rz(rz)``. Every public method takes and returns these; the
Pinocchio vectors (``q_pin`` with the platform's position and quaternion last, ``v_pin`` with its
body-frame linear and angular velocity last) stay inside.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

__all__ = ["PARAMETERS", "PinHexa", "layout", "stiffness"]

#: The recipe parameters the model reads (the elastic ones only when elastic).
PARAMETERS = ("Rb", "sb", "psi", "Rp", "sp", "l1", "l2", "m1", "m2", "mp", "Rdisc", "Jm", "mj", "g")
ELASTIC_PARAMETERS = ("c", "d", "n_ek")

_EZ = np.array([0.0, 0.0, 1.0])


def _er(t: float) -> np.ndarray:
    return np.array([math.cos(t), math.sin(t), 0.0])


def _et(t: float) -> np.ndarray:
    return np.array([-math.sin(t), math.cos(t), 0.0])


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def layout(p: dict[str, float]) -> list[dict[str, Any]]:
    """Per chain i = 1..6 (docs/mechanisms.md, HEXA in detail): pair k, side s, drive point B (world),
    drive frame D (columns x_D, y_D, z_D in world) and platform point C (platform axes)."""
    out = []
    for k in range(3):
        t = math.radians(90.0 + 120.0 * k)
        for s in (-1.0, 1.0):
            B = p["Rb"] * _er(t) + s * p["sb"] * _et(t)
            a = t + math.pi + s * p["psi"]
            x_d, y_d = _er(a), -_EZ
            D = np.column_stack([x_d, y_d, np.cross(x_d, y_d)])
            phi = t + s * math.radians(60.0)
            C = math.sqrt(p["Rp"] ** 2 - p["sp"] ** 2) * _er(phi) - s * p["sp"] * _et(phi)
            out.append({"i": 2 * k + 1 + (s > 0), "k": k, "s": s, "t": t, "B": B, "D": D, "C": C})
    return out


def stiffness(l1: float, c: float, d: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """K and D over one arm's n deflections: the cantilever's flexibility inverted (EI = c l1^3 / 3),
    D = (d / c) K."""
    x = np.arange(1, n + 1) * l1 / n
    ei = c * l1**3 / 3.0
    F = np.empty((n, n))
    for j in range(n):
        for m in range(n):
            lo, hi = min(x[j], x[m]), max(x[j], x[m])
            F[j, m] = lo**2 * (3.0 * hi - lo) / (6.0 * ei)
    K = np.linalg.inv(F)
    K = 0.5 * (K + K.T)
    return K, (d / c) * K


def cardan_rate_matrix(r: np.ndarray) -> np.ndarray:
    """E(r): world angular velocity = E(r) dr for R = Rx(rx) Ry(ry) Rz(rz)."""
    Rx, Rxy = _rx(r[0]), _rx(r[0]) @ _ry(r[1])
    return np.column_stack([[1.0, 0.0, 0.0], Rx[:, 1], Rxy[:, 2]])


def _cardan_bias(r: np.ndarray, dr: np.ndarray) -> np.ndarray:
    """dE/dt dr: the part of the world angular acceleration at zero Cardan accelerations."""
    Rx, Rxy = _rx(r[0]), _rx(r[0]) @ _ry(r[1])
    w_x = dr[0] * np.array([1.0, 0.0, 0.0])
    w_xy = w_x + dr[1] * Rx[:, 1]
    return dr[1] * np.cross(w_x, Rx[:, 1]) + dr[2] * np.cross(w_xy, Rxy[:, 2])


def rotation(r: np.ndarray) -> np.ndarray:
    """The platform's orientation R = Rx(rx) Ry(ry) Rz(rz)."""
    return _rx(r[0]) @ _ry(r[1]) @ _rz(r[2])


def read_recipe(path: str | Path, overrides: dict[str, Any] | None = None) -> tuple[dict[str, float], bool]:
    """A HEXA recipe's parameters (with overrides) and whether it is elastic."""
    data = tomllib.loads(Path(path).read_text())
    if data.get("mechanism") != "hexa":
        raise ValueError(f"{path}: not a HEXA recipe (mechanism = {data.get('mechanism')!r})")
    params = {k: float(v) for k, v in data["parameters"].items()}
    params.update({k: float(v) for k, v in (overrides or {}).items()})
    return params, bool(data["elastic"])


class PinHexa:
    """The HEXA as a Pinocchio tree (six chains and a free-flying platform) with six CONTACT_3D cuts.

    Attributes: ``names`` (doc tree coordinates), ``independent``, ``actuated``, ``elastic_names``,
    ``n_ek`` (0 rigid), ``model``, ``data``, ``constraint_models``, ``constraint_datas``.
    """

    def __init__(self, params: dict[str, float], elastic: bool) -> None:
        """``params``: a HEXA recipe's [parameters] (c, d, n_ek needed when elastic)."""
        need = PARAMETERS + (ELASTIC_PARAMETERS if elastic else ())
        for k in ("fv", "fc"):  # a recipe's drive friction: this model has none
            if float(params.get(k, 0.0)) != 0.0:
                raise ValueError(f"{k}: the hand-built HEXA models no drive friction")
        missing = [k for k in need if k not in params]
        if missing:
            raise ValueError(f"HEXA parameters missing: {missing}")
        self.p = p = {k: float(params[k]) for k in need}
        self.elastic = bool(elastic)
        self.n_ek = int(p["n_ek"]) if elastic else 0
        if elastic and (self.n_ek != p["n_ek"] or self.n_ek < 1):
            raise ValueError(f"n_ek must be a whole number >= 1, got {p['n_ek']}")
        self.chains = layout(p)
        model = pin.Model()
        model.name = "hexa_reference"
        model.gravity = pin.Motion(np.array([0.0, 0.0, -p["g"]]), np.zeros(3))
        self.names: list[str] = []
        self._jid: dict[str, int] = {}
        self._rods: list[int] = []
        for ch in self.chains:
            self._rods.append(self._add_chain(model, ch))
        self._ff = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "platform")
        i_d = p["mp"] * p["Rdisc"] ** 2
        model.appendBodyToJoint(self._ff, pin.Inertia(p["mp"], np.zeros(3), np.diag([i_d / 4, i_d / 4, i_d / 2])),
                                pin.SE3.Identity())
        self.names += ["x", "y", "z", "rx", "ry", "rz"]
        self.elastic_names = [n for n in self.names if n.startswith("qe")]
        self.independent = ["x", "y", "z", "rx", "ry", "rz"] + self.elastic_names
        self.actuated = [f"qa_{i}" for i in range(1, 7)]
        self.model = model
        self._maps()
        model.armature[self._v[self._ia]] = p["Jm"]
        self.data = model.createData()
        self._tip = pin.SE3(np.eye(3), np.array([0.0, p["l2"], 0.0]))
        self.constraint_models = pin.StdVec_RigidConstraintModel()
        self.constraint_datas = pin.StdVec_RigidConstraintData()
        for jr, ch in zip(self._rods, self.chains, strict=True):
            cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, jr, self._tip, self._ff,
                                          pin.SE3(np.eye(3), ch["C"]), pin.ReferenceFrame.LOCAL)
            if np.any(np.asarray(cm.m_baumgarte_parameters.Kp) != 0.0) or np.any(
                    np.asarray(cm.m_baumgarte_parameters.Kd) != 0.0):
                raise RuntimeError("unexpected non-zero Baumgarte gains on a cut")
            self.constraint_models.append(cm)
            self.constraint_datas.append(cm.createData())
        pin.initConstraintDynamics(model, self.data, self.constraint_models, self.constraint_datas)
        self.prox = pin.ProximalSettings(1e-14, 1e-12, 50)
        if elastic:
            self.K, self.D = stiffness(p["l1"], p["c"], p["d"], self.n_ek)

    @classmethod
    def from_recipe(cls, path: str | Path, overrides: dict[str, Any] | None = None) -> PinHexa:
        """The model of a recipe file (gen/hexa.toml, gen/hexa_elastic.toml), with overrides."""
        params, elastic = read_recipe(path, overrides)
        return cls(params, elastic)

    # ------------------------------------------------------------------ building
    def _joint(self, model: pin.Model, parent: int, jm: Any, placement: pin.SE3, name: str) -> int:
        jid = model.addJoint(parent, jm, placement, name)
        self._jid[name] = jid
        self.names.append(name)
        return jid

    def _add_chain(self, model: pin.Model, ch: dict[str, Any]) -> int:
        """Drive, deflections, universal joint and rod of one chain; returns the rod's joint."""
        p, i, n = self.p, ch["i"], self.n_ek
        ja = self._joint(model, 0, pin.JointModelRZ(), pin.SE3(ch["D"], ch["B"]), f"qa_{i}")
        i_1 = p["m1"] * p["l1"] ** 2 / 12.0
        model.appendBodyToJoint(ja, pin.Inertia(p["m1"], np.array([p["l1"] / 2, 0.0, 0.0]),
                                                np.diag([0.0, i_1, i_1])), pin.SE3.Identity())
        if n == 0:
            model.appendBodyToJoint(ja, pin.Inertia(p["mj"], np.array([p["l1"], 0.0, 0.0]), np.zeros((3, 3))),
                                    pin.SE3.Identity())
            parent, at_elbow = ja, pin.SE3(np.eye(3), np.array([p["l1"], 0.0, 0.0]))
        else:
            names = [f"qe_{i}"] if n == 1 else [f"qe_{i}_{j}" for j in range(1, n + 1)]
            for j, name in enumerate(names, start=1):
                je = self._joint(model, ja, pin.JointModelPY(), pin.SE3(np.eye(3), np.array([j * p["l1"] / n, 0, 0])),
                                 name)
                model.appendBodyToJoint(je, pin.Inertia(p["mj"] / n, np.zeros(3), np.zeros((3, 3))),
                                        pin.SE3.Identity())
            parent, at_elbow = je, pin.SE3.Identity()
        j1 = self._joint(model, parent, pin.JointModelRZ(), at_elbow, f"qp_{i}_1")
        j2 = self._joint(model, j1, pin.JointModelRX(), pin.SE3.Identity(), f"qp_{i}_2")
        i_2 = p["m2"] * p["l2"] ** 2 / 12.0
        model.appendBodyToJoint(j2, pin.Inertia(p["m2"], np.array([0.0, p["l2"] / 2, 0.0]),
                                                np.diag([i_2, 0.0, i_2])), pin.SE3.Identity())
        return j2

    def _maps(self) -> None:
        """Index maps between the doc's coordinates and Pinocchio's q and v."""
        model = self.model
        chain_names = self.names[:-6]
        self._q = np.array([model.joints[self._jid[n]].idx_q for n in chain_names], dtype=int)
        self._v = np.array([model.joints[self._jid[n]].idx_v for n in chain_names], dtype=int)
        ff = model.joints[self._ff]
        self._ffq, self._ffv = ff.idx_q, ff.idx_v
        if model.nq != len(chain_names) + 7 or model.nv != len(chain_names) + 6:
            raise AssertionError("unexpected Pinocchio sizes")
        self._ia = np.array([chain_names.index(n) for n in (f"qa_{i}" for i in range(1, 7))])
        self._ie = np.array([chain_names.index(n) for n in chain_names if n.startswith("qe")], dtype=int)
        self._dep = np.array([k for k, n in enumerate(chain_names) if not n.startswith("qe")], dtype=int)

    # ------------------------------------------------------------------ coordinate maps
    @property
    def nq(self) -> int:
        """Number of doc tree coordinates."""
        return len(self.names)

    def home(self) -> np.ndarray:
        """The independent coordinates at home: platform centred, level, at the height z0 where
        every arm is horizontal, no deflection."""
        p, ch = self.p, self.chains[0]
        h = np.linalg.norm((ch["B"] + p["l1"] * ch["D"][:, 0] - ch["C"])[:2])
        return np.array([0.0, 0.0, -math.sqrt(p["l2"] ** 2 - h**2)] + [0.0] * (len(self.independent) - 3))

    def to_pin(self, q: Any, dq: Any = None) -> tuple[np.ndarray, np.ndarray]:
        """Doc (q, dq) as Pinocchio (q_pin, v_pin)."""
        q = np.asarray(q, dtype=float)
        qp, vp = np.zeros(self.model.nq), np.zeros(self.model.nv)
        qp[self._q] = q[:-6]
        R = rotation(q[-3:])
        qp[self._ffq:self._ffq + 3] = q[-6:-3]
        qp[self._ffq + 3:self._ffq + 7] = pin.Quaternion(R).coeffs()  # x, y, z, w
        if dq is not None:
            dq = np.asarray(dq, dtype=float)
            vp[self._v] = dq[:-6]
            vp[self._ffv:self._ffv + 3] = R.T @ dq[-6:-3]
            vp[self._ffv + 3:self._ffv + 6] = R.T @ cardan_rate_matrix(q[-3:]) @ dq[-3:]
        return qp, vp

    def _ddq_from_pin(self, q: np.ndarray, dq: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Pinocchio accelerations as doc accelerations (the free-flyer's body-frame derivatives to
        world position and Cardan second derivatives)."""
        R = rotation(q[-3:])
        v_lin = R.T @ dq[-6:-3]
        w_b = R.T @ cardan_rate_matrix(q[-3:]) @ dq[-3:]
        out = np.empty(self.nq)
        out[:-6] = a[self._v]
        out[-6:-3] = R @ (a[self._ffv:self._ffv + 3] + np.cross(w_b, v_lin))
        dw = R @ a[self._ffv + 3:self._ffv + 6]
        out[-3:] = np.linalg.solve(cardan_rate_matrix(q[-3:]), dw - _cardan_bias(q[-3:], dq[-3:]))
        return out

    def _pin_from_ddq(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Doc accelerations as Pinocchio accelerations (inverse of ``_ddq_from_pin``)."""
        R = rotation(q[-3:])
        v_lin = R.T @ dq[-6:-3]
        w_b = R.T @ cardan_rate_matrix(q[-3:]) @ dq[-3:]
        a = np.zeros(self.model.nv)
        a[self._v] = ddq[:-6]
        a[self._ffv:self._ffv + 3] = R.T @ ddq[-6:-3] - np.cross(w_b, v_lin)
        a[self._ffv + 3:self._ffv + 6] = R.T @ (cardan_rate_matrix(q[-3:]) @ ddq[-3:]
                                                  + _cardan_bias(q[-3:], dq[-3:]))
        return a

    # ------------------------------------------------------------------ kinematics
    def _kinematics(self, qp: np.ndarray) -> None:
        pin.forwardKinematics(self.model, self.data, qp)
        pin.updateGlobalPlacements(self.model, self.data)

    def tips_and_targets(self, q: Any) -> tuple[np.ndarray, np.ndarray]:
        """World rod ends T_i and platform points O + R C_i, (6, 3) each."""
        q = np.asarray(q, dtype=float)
        qp, _ = self.to_pin(q)
        self._kinematics(qp)
        tips = np.array([(self.data.oMi[j] * self._tip).translation for j in self._rods])
        R = rotation(q[-3:])
        targets = np.array([q[-6:-3] + R @ ch["C"] for ch in self.chains])
        return tips, targets

    def closure_error(self, q: Any) -> float:
        """Largest distance between a rod's end and its platform point."""
        tips, targets = self.tips_and_targets(q)
        return float(np.max(np.linalg.norm(tips - targets, axis=1)))

    def _cut_jacobian(self, qp: np.ndarray) -> np.ndarray:
        """18 x nv: world velocity of each rod end minus that of its platform point."""
        pin.computeJointJacobians(self.model, self.data, qp)
        pin.updateGlobalPlacements(self.model, self.data)
        rows = []
        for jr, ch in zip(self._rods, self.chains, strict=True):
            J_t = pin.getFrameJacobian(self.model, self.data, jr, self._tip, pin.LOCAL_WORLD_ALIGNED)[:3]
            J_c = pin.getFrameJacobian(self.model, self.data, self._ff, pin.SE3(np.eye(3), ch["C"]),
                                       pin.LOCAL_WORLD_ALIGNED)[:3]
            rows.append(J_t - J_c)
        return np.vstack(rows)

    def assemble(self, x_ind: Any, dx_ind: Any) -> tuple[np.ndarray, np.ndarray]:
        """Doc (q, dq) from the independent coordinates and rates, chain by chain in closed form
        (the doc's assembly mode: elbow above the drive-to-platform-point line, |qp_2| < 90 deg)."""
        x_ind, dx_ind = np.asarray(x_ind, dtype=float), np.asarray(dx_ind, dtype=float)
        p, n = self.p, self.n_ek
        pose, qe = x_ind[:6], x_ind[6:].reshape(6, n) if n else np.zeros((6, 0))
        R = rotation(pose[3:])
        q = []
        for c, ch in enumerate(self.chains):
            T = pose[:3] + R @ ch["C"]
            d = ch["D"].T @ (T - ch["B"])  # drive axes
            e_n = qe[c, -1] if n else 0.0
            rho, beta = math.hypot(p["l1"], e_n), math.atan2(e_n, p["l1"])
            kappa = (d @ d + rho**2 - p["l2"] ** 2) / (2.0 * rho)
            h = math.hypot(d[0], d[1])
            if abs(kappa) > h:
                raise ValueError(f"chain {ch['i']}: the rod cannot reach its platform point")
            qa = math.atan2(d[1], d[0]) - math.acos(kappa / h) - beta
            Ra = _rz(qa)
            E = np.array([p["l1"], e_n, 0.0])  # elbow in arm axes (drive origin)
            u = (Ra.T @ d - E) / p["l2"]  # rod direction in arm axes
            q += [qa, *qe[c], math.atan2(-u[0], u[1]), math.asin(max(-1.0, min(1.0, u[2])))]
        q = np.array(q + list(pose))
        dq = np.zeros(self.nq)
        dq[-6:] = dx_ind[:6]
        dq[self._ie] = dx_ind[6:]
        qp, vp = self.to_pin(q, dq)
        J = self._cut_jacobian(qp)
        J_dep = J[:, self._v[self._dep]]
        dq[self._dep] = np.linalg.solve(J_dep, -J @ vp)
        return q, dq

    def independent_basis(self, q: Any) -> np.ndarray:
        """W_pin (nv x ni): the Pinocchio velocity of each unit independent rate on the closure."""
        q = np.asarray(q, dtype=float)
        qp, _ = self.to_pin(q)
        J = self._cut_jacobian(qp)
        J_dep = J[:, self._v[self._dep]]
        cols = []
        for k in range(len(self.independent)):
            dq = np.zeros(self.nq)
            if k < 6:
                dq[self.nq - 6 + k] = 1.0
            else:
                dq[self._ie[k - 6]] = 1.0
            _, vp = self.to_pin(q, dq)
            vp[self._v[self._dep]] = np.linalg.solve(J_dep, -J @ vp)
            cols.append(vp)
        return np.column_stack(cols)

    # ------------------------------------------------------------------ forces
    def _tau(self, q: np.ndarray, qp: np.ndarray, vp: np.ndarray, tau: Any, f_ext: Any) -> np.ndarray:
        """Drive torques, springs and dampers, and f_ext as the free-flyer's body wrench (v-space)."""
        out = np.zeros(self.model.nv)
        out[self._v[self._ia]] = np.asarray(tau, dtype=float)
        if self.n_ek:
            for c in range(6):
                sl = self._v[self._ie[c * self.n_ek:(c + 1) * self.n_ek]]
                out[sl] -= self.K @ qp[self._q[self._ie[c * self.n_ek:(c + 1) * self.n_ek]]] + self.D @ vp[sl]
        if f_ext is not None:
            f = np.asarray(f_ext, dtype=float)
            R = rotation(q[-3:])
            out[self._ffv:self._ffv + 3] += R.T @ f[:3]
            out[self._ffv + 3:self._ffv + 6] += R.T @ f[3:]
        return out

    # ------------------------------------------------------------------ dynamics
    def forward(self, q: Any, dq: Any, tau: Any, f_ext: Any = None) -> tuple[np.ndarray, np.ndarray]:
        """Constrained forward dynamics (no stabilisation): doc accelerations, and the cut forces
        [f_1; ...; f_6], the force each rod exerts on the platform, world axes."""
        q, dq = np.asarray(q, dtype=float), np.asarray(dq, dtype=float)
        qp, vp = self.to_pin(q, dq)
        t = self._tau(q, qp, vp, tau, f_ext)
        a = pin.constraintDynamics(self.model, self.data, qp, vp, t, self.constraint_models,
                                   self.constraint_datas, self.prox)
        lam = np.array(self.data.lambda_c).reshape(6, 3)
        # lambda_c: the force on joint 1 (the rod) at its tip, in the tip frame's (the rod's) axes; the
        # platform feels the opposite
        f_cut = np.concatenate([-(self.data.oMi[jr].rotation @ lam[c]) for c, jr in enumerate(self._rods)])
        return self._ddq_from_pin(q, dq, np.array(a)), f_cut

    def inverse(self, q: Any, dq: Any, ddq: Any, f_ext: Any = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Drive torques, elastic-row forces and cut forces (world, on the platform) that produce the
        closure-consistent doc accelerations ``ddq``: rnea = S_a tau + S_e r_e + passive + external +
        J_cut' lambda, solved exactly."""
        q, dq, ddq = (np.asarray(x, dtype=float) for x in (q, dq, ddq))
        qp, vp = self.to_pin(q, dq)
        a = self._pin_from_ddq(q, dq, ddq)
        rhs = pin.rnea(self.model, self.data, qp, vp, a) - self._tau(q, qp, vp, np.zeros(6), f_ext)
        J = self._cut_jacobian(qp)
        nv = self.model.nv
        S = np.zeros((nv, 6 + len(self._ie)))
        S[self._v[self._ia], np.arange(6)] = 1.0
        S[self._v[self._ie], 6 + np.arange(len(self._ie))] = 1.0
        A = np.hstack([S, J.T])  # J' lambda: lambda is the force on the rod ends, world axes
        x = np.linalg.solve(A, rhs)
        return x[:6], x[6:6 + len(self._ie)], -x[6 + len(self._ie):]

    def mass_matrix(self, q: Any) -> np.ndarray:
        """W' M W on the independent coordinates (x, y, z, rx, ry, rz, qe...)."""
        q = np.asarray(q, dtype=float)
        qp, _ = self.to_pin(q)
        M = pin.crba(self.model, self.data, qp)
        M = np.triu(M) + np.triu(M, 1).T
        W = self.independent_basis(q)
        return W.T @ M @ W

    def energy(self, q: Any, dq: Any) -> tuple[float, float]:
        """Kinetic energy (rotors included) and potential energy (gravity and springs)."""
        q = np.asarray(q, dtype=float)
        qp, vp = self.to_pin(q, dq)
        kin = pin.computeKineticEnergy(self.model, self.data, qp, vp)
        pot = pin.computePotentialEnergy(self.model, self.data, qp)
        if self.n_ek:
            e = q[self._ie].reshape(6, self.n_ek)
            pot += 0.5 * float(sum(row @ self.K @ row for row in e))
        return float(kin), float(pot)
