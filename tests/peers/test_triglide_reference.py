"""The TRIGLIDE (gen/triglide.toml, gen/triglide_elastic.toml) against a reference built by hand from
docs/mechanisms.md ("TRIGLIDE: frames, coordinates, signs") and the recipe's numbers:
``dyncodegen.peers.pinocchio_triglide``, which imports nothing of the project and builds the universal joint
from its documented axes in world axes (not, as the builder does, from a rotated placement). Unlike
tests/peers/test_recipes_vs_pinocchio.py (the project's own export of the same description), a wrong length,
axis, sign, mass or inertia in ``mechanism/triglide.py`` fails here.

Against the C, at 30 random assembled states of the workspace with drive forces and f_ext = (fx, fy, fz):
the assembly (the reference's loops close at the C's states; its closed form gives the C's tree state),
forward accelerations of every method, the cut forces against Pinocchio's multipliers, W' M W, and the
inverse dynamics. All agree to about 1e-14 (rel err max|a - b| / max(1, max|b|)); the bound is 1e-10.
What plausible bugs give (largest rel err in the forward accelerations, then in the cut forces), measured
with the builder changed in-process (CasADi backend): the rod given an inertia m L^2/12 about its own axis,
8e-5 and 5e-4; the carriage's mass on the motor side instead of beyond the compliance (elastic), 1.1 and
1.8. Changing one number of the reference against the C: the rod's mass 1 % off, 8e-4 and 1e-3; the drive's
mass 1 % off, 4e-3; the platform's mass 1 % off, 1e-3; the rod or the platform radius 1 mm off, a closure
residual of about 1e-3 m at the C's states (Rb and Rp enter the dynamics only through the closure: the
assembly check is the one that sees them).

The reference itself, independently of Pinocchio and of the C: its kinematics, mass matrix and gravity
against numpy formulas written from the same section (complex-step derivatives of positions and of the rod's
direction); statics against virtual work on its closed-form assembly; the platform's balance with its cut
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
from dyncodegen.peers.pinocchio_triglide import ANGLES, PinTriglide  # noqa: E402

GEN = Path(__file__).resolve().parents[2] / "gen"
RECIPES = ["triglide", "triglide_elastic"]
N_STATES = 30
RTOL = 1e-10  # observed about 1e-14
ANGLE_NAMES = [f"qp_{i}_{k}" for i in (1, 2, 3) for k in (1, 2)]


def _reference(name: str, **changes: float) -> PinTriglide:
    ref = PinTriglide.from_recipe(GEN / f"{name}.toml")
    return PinTriglide({**ref.params, **changes}, ref.elastic) if changes else ref


@pytest.fixture(scope="module", params=RECIPES)
def compared(request: pytest.FixtureRequest) -> tuple[str, dict[str, float]]:
    """(recipe, worst rel err per check) of the compiled model against the reference."""
    name = request.param
    worst = against_c(dc.load(name), _reference(name), N_STATES, seed=41, angles=ANGLE_NAMES)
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
    """f_cut (force rod i exerts on the platform, world axes) against Pinocchio's lambda_c, every method."""
    name, worst = compared
    bad = {k: v for k, v in worst.items() if k.startswith("f_cut") and not v < RTOL}
    assert not bad, f"{name}: {bad}"


def test_mass_matrix_and_inverse(compared: tuple[str, dict[str, float]]) -> None:
    name, worst = compared
    bad = {k: worst[k] for k in ("mass_matrix", "energy", "inverse", "inverse, off the forward") if not worst[k] < RTOL}
    assert not bad, f"{name}: {bad}"


def test_home_as_documented() -> None:
    """The home pose's numbers the doc gives."""
    ref = _reference("triglide")
    q, _ = ref.assemble(np.array([0.0, 0.0, -0.4]), np.zeros(3))
    assert np.max(np.abs(ref.closure(q))) < 1e-15
    for i in (1, 2, 3):
        k = ref.index([f"qa_{i}", f"qp_{i}_1", f"qp_{i}_2"])
        assert q[k] == pytest.approx([0.0, 0.927295, 0.0], abs=1e-6)


# -- the reference against numpy formulas of the doc --------------------------------------------------------------
EZ = np.array([0.0, 0.0, 1.0])


class Doc:
    """The TRIGLIDE's points and rod directions, straight from the doc's formulas (complex-capable)."""

    def __init__(self, ref: PinTriglide) -> None:
        self.p, self.ref = ref.params, ref

    def _chain(self, q: np.ndarray, i: int) -> dict[str, np.ndarray]:
        p, k = self.p, self.ref.index
        t = ANGLES[i - 1]
        e = np.array([np.cos(t), np.sin(t), 0.0])
        r, a = -e, np.array([np.sin(t), -np.cos(t), 0.0])
        qa, th, ps = q[k([f"qa_{i}", f"qp_{i}_1", f"qp_{i}_2"])]
        s = qa + (q[k([f"qe_{i}"])[0]] if self.ref.elastic else 0.0)
        C = p["Rb"] * e + s * EZ
        u = np.cos(ps) * (np.cos(th) * r - np.sin(th) * EZ) + np.sin(ps) * a
        return {"D": p["Rb"] * e + qa * EZ, "C": C, "c": C + 0.5 * p["L"] * u, "T": C + p["L"] * u, "u": u}

    def platform(self, q: np.ndarray) -> np.ndarray:
        return q[self.ref.index(["x", "y", "z"])]

    def closure(self, q: np.ndarray) -> np.ndarray:
        P = self.platform(q)
        return np.concatenate([self._chain(q, i)["T"] - P - self.p["Rp"] * np.array([np.cos(t), np.sin(t), 0.0])
                               for i, t in zip((1, 2, 3), ANGLES, strict=True)])

    def masses(self, q: np.ndarray) -> list[tuple[float, np.ndarray]]:
        p = self.p
        out = [(p["mp"], self.platform(q))]
        for i in (1, 2, 3):
            c = self._chain(q, i)
            out += [(p["m_drive"], c["D"]), (p["m_carriage"], c["C"]), (p["m_rod"], c["c"])]
        return out

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """sum m J' J over the points, and I_t Ju' Ju per rod: a slender rod's rotational kinetic energy is
        I_t |u'|^2 / 2 (no inertia about its axis)."""
        M = np.zeros((len(q), len(q)))
        for k, (m, _) in enumerate(self.masses(q)):
            J = complex_jacobian(lambda x, k=k: self.masses(x)[k][1], q)
            M += m * J.T @ J
        i_t = self.p["m_rod"] * self.p["L"] ** 2 / 12
        for i in (1, 2, 3):
            Ju = complex_jacobian(lambda x, i=i: self._chain(x, i)["u"], q)
            M += i_t * Ju.T @ Ju
        return M

    def potential(self, q: np.ndarray) -> float:
        """Gravity (along -z) and springs."""
        v = sum(m * self.p["g"] * pos[2] for m, pos in self.masses(q))
        if self.ref.elastic:
            qe = q[self.ref.index(self.ref.elastic_names)]
            v = v + 0.5 * self.p["c"] * np.sum(qe**2)
        return v


def _random_states(ref: PinTriglide, n: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Assembled states of the reference's own (closed-form) assembly, inside the documented workspace."""
    rng = np.random.default_rng(seed)
    centre = np.array([0.0, 0.0, -0.4] + [0.0] * (ref.ni - 3))
    box = np.array([0.05, 0.05, 0.05] + [5e-5] * (ref.ni - 3))
    rates = np.array([0.3, 0.3, 0.3] + [0.01] * (ref.ni - 3))
    return [ref.assemble(centre + rng.uniform(-box, box), rng.normal(0.0, 1.0, ref.ni) * rates) for _ in range(n)]


@pytest.mark.parametrize("name", RECIPES)
def test_reference_kinematics_and_inertia_against_the_doc(name: str) -> None:
    """Closure residual, its Jacobian, the tree mass matrix and the gravity and spring forces of the reference
    against the doc's formulas, at states off the closure too."""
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
    """The reference's static drive forces (and, elastic, the force the compliances need) under gravity and a
    load f_ext = (fx, fy, fz) equal those of virtual work on the doc's potential."""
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
    """The reference's cut forces close the platform's equation of the doc: mp P'' = f_ext + sum f_i + mp g."""
    ref = _reference(name)
    p = ref.params
    rng = np.random.default_rng(9)
    for q, dq in _random_states(ref, 5, seed=10):
        tau, fe = rng.normal(0.0, 2.0, 3), rng.normal(0.0, 5.0, 3)
        ddq, f = ref.forward(q, dq, tau, fe)
        lin = p["mp"] * ddq[ref.index(["x", "y", "z"])] - fe - f.reshape(3, 3).sum(axis=0) + p["mp"] * p["g"] * EZ
        assert np.max(np.abs(lin)) < 1e-11 * max(1.0, np.max(np.abs(f))), lin


@pytest.mark.parametrize("name", RECIPES)
def test_reference_energy(name: str) -> None:
    """No drive, no load, no damping: the reference's energy (gravity and springs included) stays constant
    along an RK4 run, relative to its kinetic energy."""
    ref = _reference(name, d=0.0) if name.endswith("elastic") else _reference(name)
    q_ind = np.array([0.01, -0.02, -0.38] + [3e-5, -2e-5, 1e-5][: ref.ni - 3])
    dq_ind = np.array([0.3, -0.2, 0.5] + [0.02, -0.01, 0.01][: ref.ni - 3])
    dt, steps = (2e-5, 300) if ref.elastic else (1e-3, 100)
    drift, kin0 = rk4_energy_drift(ref, q_ind, dq_ind, dt, steps)
    print(f"{name}: energy drift {drift / kin0:.1e} of the kinetic energy")
    assert drift < 1e-8 * kin0
