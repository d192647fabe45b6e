"""Validate the Pinocchio five-bar peer against an independent numpy Lagrangian.

The reference below is derived only from point/rod positions:

* Jacobians of every mass point, body angle and tip by complex-step
  differentiation of the (complex-capable) position functions;
* M(q) = sum m J^T J + sum I j^T j (+ rotor inertia as a rotating body);
* Coriolis/centrifugal terms from the Lagrangian,
  h = Mdot dq - 1/2 d/dq (dq^T M dq), with dM/dq by 6th-order central
  differences;
* the loop closed with a Lagrange multiplier on tip_1 - tip_2 = 0:
  [[M, C^T], [C, 0]] [ddq; lam] = [Q - h; -Cdot dq].

For extra independence the reference carries the end-effector mass ``me`` and
the external force on the tip of chain 2, while the Pinocchio model carries
them on chain 1 (equivalent on the constraint manifold).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from dyncodegen.peers.pinocchio_fivebar import (
    CANONICAL_PARAMS,
    PinFivebar,
    random_states,
)

pytestmark = [pytest.mark.pin]

Vec = np.ndarray
N_STATES = 20
RTOL = 1e-8

# 6th-order central-difference weights for the first derivative
_FD_W = np.array([-1.0, 9.0, -45.0, 0.0, 45.0, -9.0, 1.0]) / 60.0
_FD_K = np.arange(-3, 4)


class RefFivebar:
    """Plain-numpy Lagrangian model of the same five-bar (no Pinocchio)."""

    def __init__(self, params: dict[str, float], elastic: bool) -> None:
        """Store parameters and our coordinate layout."""
        self.p = params
        self.elastic = elastic
        self.nq = 6 if elastic else 4
        # (qa, qe or None, qp) indices per chain, in our tree order
        self.chains = (
            ((0, 1, 2), (3, 4, 5)) if elastic else ((0, None, 1), (2, None, 3))
        )

    # ------------------------------------------------------------ geometry
    def _chain(self, q: Vec, i: int) -> dict[str, Vec]:
        """Positions/angles of chain i (complex-capable)."""
        p = self.p
        ka, ke, kp = self.chains[i]
        qa, qp = q[ka], q[kp]
        qe = q[ke] if ke is not None else 0.0 * qa
        base = np.array([-p["a"] if i == 0 else p["a"], 0.0])
        u = np.array([np.cos(qa), np.sin(qa)])
        nrm = np.array([-np.sin(qa), np.cos(qa)])
        th = qa + qp
        u2 = np.array([np.cos(th), np.sin(th)])
        elbow = base + p["l1"] * u + qe * nrm
        return {
            "c1": base + 0.5 * p["l1"] * u,
            "elbow": elbow,
            "c2": elbow + 0.5 * p["l2"] * u2,
            "tip": elbow + p["l2"] * u2,
            "th1": np.array([qa]),
            "th2": np.array([th]),
        }

    def points(self, q: Vec) -> list[tuple[float, Vec]]:
        """(mass, position) of all translational masses."""
        p = self.p
        out = []
        for i in range(2):
            g = self._chain(q, i)
            out += [(p["m1"], g["c1"]), (p["mj"], g["elbow"]), (p["m2"], g["c2"])]
        out.append((p["me"], self._chain(q, 1)["tip"]))  # me on chain 2 here
        return out

    def angles(self, q: Vec) -> list[tuple[float, Vec]]:
        """(rotational inertia about z, angle) of all rotating bodies (incl. rotors)."""
        p = self.p
        i1 = p["m1"] * p["l1"] ** 2 / 12.0
        i2 = p["m2"] * p["l2"] ** 2 / 12.0
        out = []
        for i in range(2):
            g = self._chain(q, i)
            out += [(i1 + p["Jm"], g["th1"]), (i2, g["th2"])]
        return out

    def tips(self, q: Vec) -> tuple[Vec, Vec]:
        """Tip positions of both chains."""
        return self._chain(q, 0)["tip"], self._chain(q, 1)["tip"]

    # ---------------------------------------------------------- derivatives
    def jac(self, f: Callable[[Vec], Vec], q: Vec, h: float = 1e-30) -> Vec:
        """Complex-step Jacobian of f at q."""
        cols = []
        for k in range(self.nq):
            qc = q.astype(complex)
            qc[k] += 1j * h
            cols.append(np.imag(f(qc)) / h)
        return np.stack(cols, axis=-1)

    def _dirdiff(
        self, f: Callable[[Vec], Vec], q: Vec, direction: Vec, h: float = 1e-3
    ) -> Vec:
        """6th-order central difference of f along ``direction``."""
        return (
            sum(w * f(q + k * h * direction) for w, k in zip(_FD_W, _FD_K, strict=True))
            / h
        )

    def _coords(self, q: Vec) -> Vec:
        """All mass-point coordinates and body angles stacked (complex-capable)."""
        return np.concatenate(
            [pos for _, pos in self.points(q)] + [ang for _, ang in self.angles(q)]
        )

    def _weights(self) -> Vec:
        """Mass / rotational inertia belonging to each entry of ``_coords``."""
        q0 = np.zeros(self.nq)
        w = [np.full(2, m) for m, _ in self.points(q0)]
        w += [np.full(1, inertia) for inertia, _ in self.angles(q0)]
        return np.concatenate(w)

    def mass_matrix(self, q: Vec) -> Vec:
        """M(q) = J^T diag(m, I) J from point and rotational kinetic energies."""
        jc = self.jac(self._coords, q)
        return jc.T @ (self._weights()[:, None] * jc)

    def potential(self, q: Vec) -> Vec:
        """Gravity + spring potential (complex-capable)."""
        v = sum(m * self.p["g"] * pos[1] for m, pos in self.points(q))
        if self.elastic:
            for _, ke, _ in self.chains:
                v = v + 0.5 * self.p["c"] * q[ke] ** 2
        return np.array([v])

    def energy(self, q: Vec, dq: Vec) -> float:
        """Total mechanical energy."""
        return float(0.5 * dq @ self.mass_matrix(q) @ dq + self.potential(q)[0])

    def closure(self, q: Vec) -> Vec:
        """Loop-closure residual tip_1 - tip_2."""
        t1, t2 = self.tips(q)
        return t1 - t2

    def forward(self, q: Vec, dq: Vec, tau_a: Vec, f_ext: Vec) -> tuple[Vec, Vec]:
        """Constrained accelerations and multiplier via the KKT system."""
        n = self.nq
        m = self.mass_matrix(q)
        dm = [
            self._dirdiff(self.mass_matrix, q, np.eye(n)[k]) for k in range(n)
        ]  # dM/dq_k
        mdot_dq = sum(dq[k] * dm[k] for k in range(n)) @ dq
        grad_t = np.array([0.5 * dq @ dm[k] @ dq for k in range(n)])
        grad_v = self.jac(self.potential, q)[0]
        forces = np.zeros(n)
        forces[[self.chains[0][0], self.chains[1][0]]] += tau_a
        if self.elastic:
            for _, ke, _ in self.chains:
                forces[ke] -= self.p["d"] * dq[ke]
        # f_ext acts on tip 2 here (Pinocchio model: tip 1)
        forces += self.jac(lambda x: self.tips(x)[1], q).T @ f_ext
        cj = self.jac(self.closure, q)
        cdot_dq = self._dirdiff(lambda x: self.jac(self.closure, x), q, dq) @ dq
        kkt = np.block([[m, cj.T], [cj, np.zeros((2, 2))]])
        rhs = np.concatenate([forces - mdot_dq + grad_t - grad_v, -cdot_dq])
        sol = np.linalg.solve(kkt, rhs)
        return sol[:n], sol[n:]


def _models(elastic: bool, params: dict | None = None) -> tuple[PinFivebar, RefFivebar]:
    """Pinocchio peer and numpy reference with identical parameters."""
    fb = PinFivebar(params, elastic=elastic)
    return fb, RefFivebar(fb.params, elastic)


def _rel(a: Vec, b: Vec) -> float:
    """Max-norm error of a relative to the max-norm of b."""
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


@pytest.mark.parametrize("elastic", [False, True])
def test_layout_and_params(elastic: bool) -> None:
    """Coordinate layout, parameter handling, gravity and zero Baumgarte gains."""
    fb = PinFivebar(elastic=elastic)
    assert fb.nq == (6 if elastic else 4)
    assert fb.model.nv == fb.nq and fb.model.nq == fb.nq
    assert sorted(fb.idx.tolist()) == list(range(fb.nq))
    assert fb.params["mj"] == (0.2 if elastic else 0.0)
    assert fb.params["c"] == CANONICAL_PARAMS["c"]
    assert np.allclose(fb.model.gravity.linear, [0.0, -9.81, 0.0])
    cm = fb.constraint_models[0]
    assert np.all(np.asarray(cm.m_baumgarte_parameters.Kp) == 0.0)
    assert np.all(np.asarray(cm.m_baumgarte_parameters.Kd) == 0.0)
    with pytest.raises(ValueError):
        PinFivebar({"bogus": 1.0}, elastic=elastic)


@pytest.mark.parametrize("elastic", [False, True])
def test_kinematics(elastic: bool) -> None:
    """Tips, closure Jacobian and assembly agree with the reference geometry."""
    fb, ref = _models(elastic)
    q, dq, _, _ = random_states(N_STATES, np.random.default_rng(1), elastic)
    for qk, dqk in zip(q, dq, strict=True):
        t1, t2 = fb.tips(qk)
        r1, r2 = ref.tips(qk)
        assert np.allclose(t1, r1, atol=1e-14) and np.allclose(t2, r2, atol=1e-14)
        assert np.linalg.norm(t1 - t2) < 1e-13  # assembled
        jc = ref.jac(ref.closure, qk)
        assert np.allclose(fb.closure_jacobian(qk), jc, atol=1e-13)
        assert np.linalg.norm(jc @ dqk) < 1e-12  # velocity closure
        kp = [c[2] for c in ref.chains]
        assert qk[kp[0]] < 0.0 < qk[kp[1]]  # elbows outwards
        assert t1[1] > 0.0


@pytest.mark.parametrize(
    ("elastic", "params"),
    [
        (False, None),
        (True, None),
        (False, {"mj": 0.3, "g": 3.0, "Jm": 0.05, "l2": 0.45}),
        (True, {"c": 2e5, "d": 5.0, "me": 0.0, "a": 0.12}),
    ],
)
def test_forward_matches_lagrangian(elastic: bool, params: dict | None) -> None:
    """Accelerations match the KKT Lagrangian; closure and energy consistent."""
    fb, ref = _models(elastic, params)
    rng = np.random.default_rng(2 + int(elastic))
    q, dq, tau, fext = random_states(N_STATES, rng, elastic, params)
    worst = 0.0
    for k in range(N_STATES):
        ddq = fb.forward(q[k], dq[k], tau[k], fext[k])
        ddq_ref, _ = ref.forward(q[k], dq[k], tau[k], fext[k])
        worst = max(worst, _rel(ddq, ddq_ref))
        # closure at acceleration level: C ddq + Cdot dq = 0
        cj = ref.jac(ref.closure, q[k])
        cdot_dq = ref._dirdiff(lambda x: ref.jac(ref.closure, x), q[k], dq[k]) @ dq[k]
        acc_res = cj @ ddq + cdot_dq
        assert np.linalg.norm(acc_res) <= 1e-9 * (1.0 + np.linalg.norm(cdot_dq))
        # energy consistency on assembled states
        e_ref = ref.energy(q[k], dq[k])
        assert abs(fb.energy(q[k], dq[k]) - e_ref) <= 1e-11 * (1.0 + abs(e_ref))
    print(f"elastic={elastic} params={params}: max rel err {worst:.2e}")
    assert worst < RTOL


def test_forward_without_fext_and_defaults() -> None:
    """f_ext=None behaves like a zero external force."""
    fb, ref = _models(False)
    q, dq = fb.assemble(np.array([2.1, 1.0]), dqa=np.array([0.5, -0.3]))
    ddq = fb.forward(q, dq, np.zeros(2))
    ddq_ref, _ = ref.forward(q, dq, np.zeros(2), np.zeros(2))
    assert _rel(ddq, ddq_ref) < RTOL
    assert np.array_equal(ddq, fb.forward(q, dq, np.zeros(2), np.zeros(2)))


def _rk4_energy_drift(elastic: bool, g: float, dt: float, steps: int) -> float:
    """Max relative energy deviation along an RK4 run from an assembled state."""
    fb = PinFivebar({"d": 0.0, "g": g}, elastic=elastic)
    q, dq = fb.assemble(
        np.array([2.0, 1.1]),
        np.array([3e-5, -4e-5]) if elastic else None,
        np.array([1.5, -2.0]),
        np.array([0.01, -0.005]) if elastic else None,
    )
    zero = np.zeros(2)

    def rhs(x: Vec) -> Vec:
        return np.concatenate([x[fb.nq :], fb.forward(x[: fb.nq], x[fb.nq :], zero)])

    x = np.concatenate([q, dq])
    e0 = fb.energy(q, dq)
    drift = 0.0
    for _ in range(steps):
        k1 = rhs(x)
        k2 = rhs(x + 0.5 * dt * k1)
        k3 = rhs(x + 0.5 * dt * k2)
        k4 = rhs(x + dt * k3)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        drift = max(drift, abs(fb.energy(x[: fb.nq], x[fb.nq :]) - e0))
    return drift / abs(e0)


@pytest.mark.parametrize("elastic", [False, True])
@pytest.mark.parametrize("g", [0.0, 9.81])
def test_energy_conservation(elastic: bool, g: float) -> None:
    """Energy is conserved by an RK4 run with d=0, tau=0, f_ext=0."""
    dt, steps = (2e-5, 1000) if elastic else (1e-3, 200)
    drift = _rk4_energy_drift(elastic, g, dt, steps)
    print(f"elastic={elastic} g={g}: relative energy drift {drift:.2e}")
    assert drift < 1e-7
