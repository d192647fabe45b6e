"""The 3-RRR (gen/rrr3.toml, gen/rrr3_elastic.toml) against a reference built by hand from docs/mechanisms.md
("3-RRR: frames, coordinates, signs") and the recipe's numbers: ``dyncodegen.peers.pinocchio_rrr3``, which
imports nothing of the project. Unlike tests/peers/test_recipes_vs_pinocchio.py (the project's own export of
the same description), a wrong length, axis, mass or inertia in ``mechanism/rrr3.py`` fails here.

Against the C, at 30 random assembled states of the workspace with drive torques and f_ext = (fx, fy, mz):
the assembly (the reference's loops close at the C's states; its closed form gives the C's tree state),
forward accelerations of every method, the cut forces against Pinocchio's multipliers, W' M W, and the
inverse dynamics. All agree to about 1e-14 (rel err max|a - b| / max(1, max|b|)); the bound is 1e-10.
What plausible bugs give (largest rel err in the forward accelerations, then in the cut forces), measured
with the builder changed in-process (CasADi backend): the platform's inertia about z Ip/2, 8e-2 and 0.2;
the rotor on the elbow joint instead of the drive (elastic), 0.4 and 0.25; the elbow mass on the
undeflected arm's end (elastic), 0.2 and 0.1. Changing one number of the reference against the C: Ip 1 %
off, 1.4e-3 and 3e-3; the rotor inertia left out, 0.14; the lower arm's mass 1 % off, 5e-3; gravity 0.1 %
off, 6e-4; the upper arm or the platform circle 1 mm off, a closure residual of 1e-3 m at the C's states.

The reference itself, independently of Pinocchio and of the C: its kinematics, mass matrix and gravity
against numpy formulas written from the same section (complex-step derivatives of positions and angles);
statics against virtual work on its closed-form assembly; the platform's Newton-Euler balance with its cut
forces; its energy along a short integration (no damping, no drive).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import dyncodegen as dc
from helpers import rel_err
from reference_checks import against_c, complex_jacobian, rk4_energy_drift, virtual_work_statics

pytestmark = [pytest.mark.pin]

pin = pytest.importorskip("pinocchio")
from dyncodegen.peers.pinocchio_rrr3 import ANGLES, PinRrr3  # noqa: E402

GEN = Path(__file__).resolve().parents[2] / "gen"
RECIPES = ["rrr3", "rrr3_elastic"]
N_STATES = 30
RTOL = 1e-10  # observed about 1e-14
ANGLE_NAMES = [f"q{k}_{i}" for i in (1, 2, 3) for k in ("a", "p")] + ["phi"]


def _reference(name: str, **changes: float) -> PinRrr3:
    ref = PinRrr3.from_recipe(GEN / f"{name}.toml")
    return PinRrr3({**ref.params, **changes}, ref.elastic) if changes else ref


@pytest.fixture(scope="module", params=RECIPES)
def compared(request: pytest.FixtureRequest) -> tuple[str, dict[str, float]]:
    """(recipe, worst rel err per check) of the compiled model against the reference."""
    name = request.param
    worst = against_c(dc.load(name), _reference(name), N_STATES, seed=31, angles=ANGLE_NAMES)
    print(name, {k: f"{v:.1e}" for k, v in worst.items()})
    return name, worst


def test_assembly(compared: tuple[str, dict[str, float]]) -> None:
    """The C's assembled states close the reference's loops, and the reference's closed form (in the documented
    assembly mode) gives the same tree coordinates and rates."""
    name, worst = compared
    assert worst["closure"] < 1e-13, name
    assert worst["assemble"] < 1e-12, name


def test_forward_every_method(compared: tuple[str, dict[str, float]]) -> None:
    name, worst = compared
    bad = {k: v for k, v in worst.items() if k.startswith("forward") and not v < RTOL}
    assert not bad, f"{name}: {bad}"


def test_cut_forces_against_multipliers(compared: tuple[str, dict[str, float]]) -> None:
    """f_cut (force chain i exerts on the platform, world x, y) against Pinocchio's lambda_c, every method."""
    name, worst = compared
    bad = {k: v for k, v in worst.items() if k.startswith("f_cut") and not v < RTOL}
    assert not bad, f"{name}: {bad}"


def test_mass_matrix_and_inverse(compared: tuple[str, dict[str, float]]) -> None:
    name, worst = compared
    bad = {k: worst[k] for k in ("mass_matrix", "energy", "inverse", "inverse, off the forward") if not worst[k] < RTOL}
    assert not bad, f"{name}: {bad}"


def test_home_as_documented() -> None:
    """The home pose's numbers the doc gives."""
    ref = _reference("rrr3")
    q, _ = ref.assemble(np.zeros(3), np.zeros(3))
    want = {"qa_1": -0.582364, "qa_2": 1.512031, "qa_3": 3.606426, "qp_1": -1.976864}
    for n, v in want.items():
        assert q[ref.names.index(n)] == pytest.approx(v, abs=1e-6), n
    assert np.all(q[ref.index(["qp_1", "qp_2", "qp_3"])] < 0.0)


# -- the reference against numpy formulas of the doc --------------------------------------------------------------
class Doc:
    """The 3-RRR's positions and angles, straight from the doc's formulas (complex-capable)."""

    def __init__(self, ref: PinRrr3) -> None:
        self.p, self.ref = ref.params, ref

    def _chain(self, q: np.ndarray, i: int) -> dict[str, np.ndarray]:
        p, k = self.p, self.ref.index
        t = ANGLES[i - 1]
        qa, qp = q[k([f"qa_{i}"])[0]], q[k([f"qp_{i}"])[0]]
        qe = q[k([f"qe_{i}"])[0]] if self.ref.elastic else 0.0 * qa
        B = p["Rb"] * np.array([np.cos(t), np.sin(t)])
        u, n = np.array([np.cos(qa), np.sin(qa)]), np.array([-np.sin(qa), np.cos(qa)])
        w = np.array([np.cos(qa + qp), np.sin(qa + qp)])
        E = B + p["l1"] * u + qe * n
        return {"c1": B + 0.5 * p["l1"] * u, "E": E, "c2": E + 0.5 * p["l2"] * w, "T": E + p["l2"] * w,
                "th1": qa, "th2": qa + qp}

    def platform(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x, y, phi = q[self.ref.index(["x", "y", "phi"])]
        return np.array([x, y]), phi

    def attachment(self, q: np.ndarray, i: int) -> np.ndarray:
        P, phi = self.platform(q)
        t = ANGLES[i - 1]
        return P + self.p["Rp"] * np.array([np.cos(t + phi), np.sin(t + phi)])

    def closure(self, q: np.ndarray) -> np.ndarray:
        return np.concatenate([self._chain(q, i)["T"] - self.attachment(q, i) for i in (1, 2, 3)])

    def masses(self, q: np.ndarray) -> list[tuple[float, np.ndarray]]:
        p = self.p
        out = [(p["mp"], self.platform(q)[0])]
        for i in (1, 2, 3):
            c = self._chain(q, i)
            out += [(p["m1"], c["c1"]), (p["mj"], c["E"]), (p["m2"], c["c2"])]
        return out

    def rotations(self, q: np.ndarray) -> list[tuple[float, np.ndarray]]:
        p = self.p
        out = [(p["Ip"], self.platform(q)[1])]
        for i in (1, 2, 3):
            c = self._chain(q, i)
            out += [(p["Jm"] + p["m1"] * p["l1"] ** 2 / 12, c["th1"]), (p["m2"] * p["l2"] ** 2 / 12, c["th2"])]
        return out

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        M = np.zeros((len(q), len(q)))
        for k, (m, _) in enumerate(self.masses(q)):
            J = complex_jacobian(lambda x, k=k: self.masses(x)[k][1], q)
            M += m * J.T @ J
        for k, (inertia, _) in enumerate(self.rotations(q)):
            j = complex_jacobian(lambda x, k=k: np.atleast_1d(self.rotations(x)[k][1]), q)
            M += inertia * j.T @ j
        return M

    def potential(self, q: np.ndarray) -> float:
        """Gravity (along -y) and springs."""
        v = sum(m * self.p["g"] * pos[1] for m, pos in self.masses(q))
        if self.ref.elastic:
            qe = q[self.ref.index(self.ref.elastic_names)]
            v = v + 0.5 * self.p["c"] * np.sum(qe**2)
        return v


def _random_states(ref: PinRrr3, n: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Assembled states of the reference's own (closed-form) assembly, inside the documented workspace."""
    rng = np.random.default_rng(seed)
    box = np.array([0.03, 0.03, 0.2] + [5e-5] * (ref.ni - 3))
    rates = np.array([0.3, 0.3, 0.3] + [0.01] * (ref.ni - 3))
    return [ref.assemble(rng.uniform(-box, box), rng.normal(0.0, 1.0, ref.ni) * rates) for _ in range(n)]


@pytest.mark.parametrize("name", RECIPES)
def test_reference_kinematics_and_inertia_against_the_doc(name: str) -> None:
    """Closure residual, its Jacobian, the tree mass matrix (rotors included) and the gravity and spring forces
    of the reference against the doc's formulas, at states off the closure too."""
    ref = _reference(name)
    doc = Doc(ref)
    rng = np.random.default_rng(5)
    for q, _dq in _random_states(ref, 5, seed=6):
        q_off = q + rng.normal(0.0, 0.05, ref.nq)  # not assembled: the geometric functions everywhere
        for x in (q, q_off):
            assert np.max(np.abs(ref.closure(x) - doc.closure(x))) < 1e-15
            assert rel_err(ref.constraint_jacobian(x), complex_jacobian(doc.closure, x)) < 1e-14
            assert rel_err(ref.mass_matrix(x), doc.mass_matrix(x)) < 1e-14
            gravity = np.asarray(pin.computeGeneralizedGravity(ref.model, ref.data, ref.to_pin(x)[0]))[ref.iv]
            springs = -ref.generalized_forces(x, np.zeros(ref.nq), np.zeros(3))[ref.iv]
            assert rel_err(gravity + springs, complex_jacobian(lambda y: np.atleast_1d(doc.potential(y)), x)[0]) < 1e-13


@pytest.mark.parametrize("name", RECIPES)
def test_reference_statics_by_virtual_work(name: str) -> None:
    """The reference's static torques (and, elastic, the force the deflections need) under gravity and a load
    f_ext = (fx, fy, mz) equal those of virtual work on the doc's potential."""
    ref = _reference(name)
    doc = Doc(ref)
    rng = np.random.default_rng(7)
    for q, _ in _random_states(ref, 3, seed=8):
        fe = rng.normal(0.0, 5.0, 3)
        q_ind = q[ref.index(ref.independent)]
        tau, res = ref.inverse(q, np.zeros(ref.nq), np.zeros(ref.nq), fe)
        tau_vw, res_vw = virtual_work_statics(ref, doc.potential, q_ind, fe)
        assert rel_err(np.concatenate([tau, res]), np.concatenate([tau_vw, res_vw])) < 1e-8


@pytest.mark.parametrize("name", RECIPES)
def test_reference_platform_balance(name: str) -> None:
    """The reference's cut forces close the platform's Newton-Euler equations of the doc:
    mp (x'', y'') = (fx, fy) + sum f_i + mp (0, -g), Ip phi'' = mz + sum (A_i - P) x f_i."""
    ref = _reference(name)
    doc, p = Doc(ref), ref.params
    rng = np.random.default_rng(9)
    for q, dq in _random_states(ref, 5, seed=10):
        tau, fe = rng.normal(0.0, 2.0, 3), rng.normal(0.0, 5.0, 3)
        ddq, f = ref.forward(q, dq, tau, fe)
        f = f.reshape(3, 2)
        P, _ = doc.platform(q)
        arms = [doc.attachment(q, i) - P for i in (1, 2, 3)]
        xy, phi = ddq[ref.index(["x", "y"])], ddq[ref.index(["phi"])][0]
        lin = p["mp"] * xy - fe[:2] - f.sum(axis=0) - p["mp"] * np.array([0.0, -p["g"]])
        rot = p["Ip"] * phi - fe[2] - sum(a[0] * fi[1] - a[1] * fi[0] for a, fi in zip(arms, f, strict=True))
        assert np.max(np.abs(lin)) < 1e-11 * max(1.0, np.max(np.abs(f))), lin
        assert abs(rot) < 1e-12 * max(1.0, np.max(np.abs(f))), rot


@pytest.mark.parametrize("name", RECIPES)
def test_reference_energy(name: str) -> None:
    """No drive, no load, no damping: the reference's energy (gravity and springs included) stays constant
    along an RK4 run, relative to its kinetic energy. A constraint doing work, or a bias term inconsistent
    with the mass matrix, would show at the first step."""
    ref = _reference(name, d=0.0) if name.endswith("elastic") else _reference(name)
    q_ind = np.array([0.01, -0.02, 0.1] + [3e-5, -2e-5, 1e-5][: ref.ni - 3])
    dq_ind = np.array([0.3, -0.2, 0.5] + [0.02, -0.01, 0.01][: ref.ni - 3])
    dt, steps = (2e-5, 300) if ref.elastic else (1e-3, 100)
    drift, kin0 = rk4_energy_drift(ref, q_ind, dq_ind, dt, steps)
    print(f"{name}: energy drift {drift / kin0:.1e} of the kinetic energy")
    assert drift < 1e-8 * kin0
