"""Check ``chain.chain_model`` against references it did not produce.

1. Planar arms built from parts (an RR arm; an RPR arm with an inclined prismatic joint,
   placement rotations and a revolute axis along -z) against a sympy Lagrangian written
   in this file from the centre-of-mass positions and body angles: M is the Hessian of
   the kinetic energy in dq, the Coriolis/centrifugal terms come from the Christoffel
   symbols of M, gravity from the gradient of the potential (gravity along -y). M, h,
   the tip r, J, J' dq and both energies must agree to 1e-12 relative.
2. The two-link arm with geared motors of Sciavicco-Siciliano (data and eq. (17) of
   shared seed 001), built with geared rotors, against the textbook's closed forms A11,
   A12, A22, H1, H2. The seed's OCR drops subscripts, exponents and minus signs; the
   formulas were read from it with the book's well-known structure (Sciavicco-Siciliano,
   two-link planar arm of the Lagrange formulation), which its garbled text matches term
   by term.
3. Properties of M (symmetric, positive definite) and a finite-difference check that the
   velocity part of h is Mdot dq - 1/2 d(dq^T M dq)/dq, also on a non-planar chain
   (planar arms cannot exercise w x I w, dw/dt or the rotation of I into the world), with
   and without geared rotors on skew axes (their gyroscopic terms).

Relative error of an array: max |ours - reference| / max |reference|, per state.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from math import cos, sin

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from dyncodegen.mechanism.parts import Body, Chain, Joint, rotor
from dyncodegen.symbolic.chain import chain_model

N_STATES = 20
RTOL = 1e-12
G0 = 9.81
GRAVITY = (0.0, -G0, 0.0)
OUTPUTS = ("M", "h", "r", "J", "Jdot_dq", "kinetic", "potential")

Arrays = dict[str, np.ndarray]


def _rel(ours: np.ndarray, ref: np.ndarray) -> float:
    """Norm-wise relative error max|ours - ref| / max|ref|."""
    ours, ref = np.asarray(ours, float), np.asarray(ref, float)
    scale = float(np.max(np.abs(ref)))
    err = float(np.max(np.abs(ours - ref)))
    return err / scale if scale > 0.0 else err


def _inertia(ixx: float, iyy: float, izz: float, ixy: float, ixz: float, iyz: float) -> tuple:
    """A full (symmetric) inertia tensor about the centre of mass."""
    return ((ixx, ixy, ixz), (ixy, iyy, iyz), (ixz, iyz, izz))


def _rot_z(angle: float) -> tuple:
    """Rotation matrix about z as nested tuples (a joint placement)."""
    c, s = cos(angle), sin(angle)
    return ((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0))


class OurModel:
    """``chain_model`` of a chain, compiled to a numeric CasADi function."""

    def __init__(self, chain: Chain, gravity: tuple = GRAVITY) -> None:
        """Build the symbolic model and wrap all its outputs in one function."""
        q = ca.SX.sym("q", chain.n)
        dq = ca.SX.sym("dq", chain.n)
        m = chain_model(chain, gravity, q, dq, 2)
        self.n = chain.n
        self._f = ca.Function("f", [q, dq], [getattr(m, k) for k in OUTPUTS])

    def __call__(self, q: np.ndarray, dq: np.ndarray) -> Arrays:
        """All outputs at one state, as numpy arrays (vectors flattened)."""
        out = self._f(q, dq)
        res = {k: np.array(v.full()) for k, v in zip(OUTPUTS, out, strict=True)}
        for k in ("h", "r", "Jdot_dq"):
            res[k] = res[k].ravel()
        for k in ("kinetic", "potential"):
            res[k] = res[k].reshape(())
        return res

    def mass(self, q: np.ndarray) -> np.ndarray:
        """M(q)."""
        return self(q, np.zeros(self.n))["M"]

    def bias(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """h(q, dq)."""
        return self(q, dq)["h"]


# --------------------------------------------------------------------------- sympy side
def _rot2(angle: sp.Expr) -> sp.Matrix:
    """Planar rotation matrix."""
    return sp.Matrix([[sp.cos(angle), -sp.sin(angle)], [sp.sin(angle), sp.cos(angle)]])


@dataclass
class PlanarBody:
    """A planar body for the reference: mass, z-inertia, com position and angle."""

    mass: float
    izz: float
    pos: sp.Matrix
    angle: sp.Expr


def lagrangian_reference(
    q: list[sp.Symbol], dq: list[sp.Symbol], bodies: list[PlanarBody], tip: sp.Matrix, g: tuple[float, float]
) -> Callable[[np.ndarray, np.ndarray], Arrays]:
    """Euler-Lagrange dynamics of planar bodies, lambdified to numpy."""
    qv, dqv = sp.Matrix(q), sp.Matrix(dq)
    n = len(q)
    gv = sp.Matrix(g)
    kin = sp.Integer(0)
    pot = sp.Integer(0)
    for b in bodies:
        v = b.pos.jacobian(qv) * dqv
        w = (sp.Matrix([b.angle]).jacobian(qv) * dqv)[0]
        kin += sp.Rational(1, 2) * (b.mass * (v.T * v)[0] + b.izz * w**2)
        pot -= b.mass * (gv.T * b.pos)[0]
    M = sp.hessian(kin, dqv)
    cor = sp.zeros(n, 1)
    for i in range(n):
        for j in range(n):
            for k in range(n):
                c_ijk = (sp.diff(M[i, j], q[k]) + sp.diff(M[i, k], q[j]) - sp.diff(M[j, k], q[i])) / 2
                cor[i] += c_ijk * dq[j] * dq[k]
    grav = sp.Matrix([sp.diff(pot, qi) for qi in q])
    h = cor + grav
    J = tip.jacobian(qv)
    jdot_dq = (J * dqv).jacobian(qv) * dqv
    exprs = [M, h, tip, J, jdot_dq, kin, pot]
    f = sp.lambdify([q, dq], exprs, modules="numpy")

    def ev(qn: np.ndarray, dqn: np.ndarray) -> Arrays:
        out = f(list(qn), list(dqn))
        res = {k: np.array(v, dtype=float) for k, v in zip(OUTPUTS, out, strict=True)}
        for k in ("h", "r", "Jdot_dq"):
            res[k] = res[k].ravel()
        return res

    return ev


# --------------------------------------------------------------------------- test arms
RR = {"a1": 0.9, "a2": 0.7, "m1": 3.2, "m2": 1.7, "c1": (0.41, 0.06, 0.03), "c2": (0.33, -0.04, -0.02),
      "I1": _inertia(0.02, 0.21, 0.23, 0.004, -0.003, 0.002), "I2": _inertia(0.01, 0.08, 0.09, -0.002, 0.001, 0.003)}


def rr_chain() -> Chain:
    """An RR planar arm with offset centres of mass and full inertia tensors."""
    p = RR
    return Chain("rr", (
        Joint("q1", "revolute", "actuated", bodies=(Body("link1", p["m1"], p["c1"], p["I1"]),)),
        Joint("q2", "revolute", "passive", origin=(p["a1"], 0.0, 0.0),
              bodies=(Body("link2", p["m2"], p["c2"], p["I2"]),)),
    ), tip=(p["a2"], 0.0, 0.0))


def rr_reference() -> Callable[[np.ndarray, np.ndarray], Arrays]:
    """Sympy Lagrangian of the RR arm of ``rr_chain``."""
    p = RR
    q1, q2, dq1, dq2 = sp.symbols("q1 q2 dq1 dq2", real=True)
    th1, th2 = q1, q1 + q2
    elbow = _rot2(th1) * sp.Matrix([p["a1"], 0])
    bodies = [
        PlanarBody(p["m1"], p["I1"][2][2], _rot2(th1) * sp.Matrix(p["c1"][:2]), th1),
        PlanarBody(p["m2"], p["I2"][2][2], elbow + _rot2(th2) * sp.Matrix(p["c2"][:2]), th2),
    ]
    tip = elbow + _rot2(th2) * sp.Matrix([p["a2"], 0])
    return lagrangian_reference([q1, q2], [dq1, dq2], bodies, tip, GRAVITY[:2])


RPR = {"o1": (0.25, 0.05, 0.0), "delta": -0.2, "beta": 0.3, "o2": (0.12, -0.08, 0.0), "gamma": 0.4,
       "m1": 2.5, "m2": 1.3, "m3": 0.8, "c1": (0.2, 0.03, 0.0), "c2": (0.15, -0.05, 0.01),
       "c3": (0.22, 0.04, -0.01), "tip": (0.45, 0.02, 0.0),
       "I1": _inertia(0.01, 0.05, 0.06, 0.001, 0.002, -0.001),
       "I2": _inertia(0.004, 0.02, 0.03, -0.001, 0.0005, 0.001),
       "I3": _inertia(0.002, 0.015, 0.017, 0.0007, -0.0004, 0.0002)}


def rpr_chain() -> Chain:
    """An RPR planar arm: inclined slider, placement rotations, last axis along -z."""
    p = RPR
    u = (cos(p["beta"]), sin(p["beta"]), 0.0)
    return Chain("rpr", (
        Joint("q1", "revolute", "actuated", bodies=(Body("link1", p["m1"], p["c1"], p["I1"]),)),
        Joint("q2", "prismatic", "passive", axis=u, origin=p["o1"], rotation=_rot_z(p["delta"]),
              bodies=(Body("slider", p["m2"], p["c2"], p["I2"]),)),
        Joint("q3", "revolute", "passive", axis=(0.0, 0.0, -1.0), origin=p["o2"], rotation=_rot_z(p["gamma"]),
              bodies=(Body("link3", p["m3"], p["c3"], p["I3"]),)),
    ), tip=p["tip"])


def rpr_reference() -> Callable[[np.ndarray, np.ndarray], Arrays]:
    """Sympy Lagrangian of the RPR arm of ``rpr_chain``."""
    p = RPR
    u = (cos(p["beta"]), sin(p["beta"]), 0.0)
    q1, q2, q3, dq1, dq2, dq3 = sp.symbols("q1 q2 q3 dq1 dq2 dq3", real=True)
    R1 = _rot2(q1)
    th2 = q1 + p["delta"]  # the slider's frame: placed, then translated (not turned) by q2
    slider = R1 * sp.Matrix(p["o1"][:2]) + q2 * _rot2(th2) * sp.Matrix(u[:2])
    wrist = slider + _rot2(th2) * sp.Matrix(p["o2"][:2])
    th3 = th2 + p["gamma"] - q3
    bodies = [
        PlanarBody(p["m1"], p["I1"][2][2], R1 * sp.Matrix(p["c1"][:2]), q1),
        PlanarBody(p["m2"], p["I2"][2][2], slider + _rot2(th2) * sp.Matrix(p["c2"][:2]), th2),
        PlanarBody(p["m3"], p["I3"][2][2], wrist + _rot2(th3) * sp.Matrix(p["c3"][:2]), th3),
    ]
    tip = wrist + _rot2(th3) * sp.Matrix(p["tip"][:2])
    return lagrangian_reference([q1, q2, q3], [dq1, dq2, dq3], bodies, tip, GRAVITY[:2])


def random_states(chain: Chain, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """N_STATES random (q, dq): angles in [-pi, pi], slider positions in [-0.5, 0.5] m."""
    rng = np.random.default_rng(seed)
    span = np.array([0.5 if j.kind == "prismatic" else np.pi for j in chain.joints])
    return [(rng.uniform(-1.0, 1.0, chain.n) * span, rng.uniform(-2.0, 2.0, chain.n)) for _ in range(N_STATES)]


ARMS = {"rr": (rr_chain, rr_reference), "rpr": (rpr_chain, rpr_reference)}


@pytest.fixture(scope="module", params=sorted(ARMS))
def arm(request: pytest.FixtureRequest) -> tuple[str, Chain, OurModel, Callable[[np.ndarray, np.ndarray], Arrays]]:
    """(name, chain, our compiled model, sympy reference) of one planar test arm."""
    make_chain, make_ref = ARMS[request.param]
    chain = make_chain()
    return request.param, chain, OurModel(chain), make_ref()


def test_planar_arm_matches_sympy_lagrangian(arm: tuple) -> None:
    """M, h, r, J, J' dq, kinetic and potential energy agree with the sympy Lagrangian."""
    name, chain, ours, ref = arm
    worst = dict.fromkeys(OUTPUTS, 0.0)
    for q, dq in random_states(chain, seed=1):
        a, b = ours(q, dq), ref(q, dq)
        for k in OUTPUTS:
            worst[k] = max(worst[k], _rel(a[k], b[k]))
    print(f"\n{name}: max relative errors " + ", ".join(f"{k}={v:.2e}" for k, v in worst.items()))
    bad = {k: v for k, v in worst.items() if not v <= RTOL}
    assert not bad, f"{name}: relative error above {RTOL}: {bad}"


# --------------------------------------------------------------------------- textbook arm
# Sciavicco-Siciliano two-link planar arm with geared motors (seed 001, data of its [14]).
TB = {"a1": 1.0, "a2": 1.0, "l1": 0.5, "l2": 0.5, "m_l1": 50.0, "m_l2": 50.0, "I_l1": 10.0, "I_l2": 10.0,
      "k_r1": 100.0, "k_r2": 100.0, "m_m1": 5.0, "m_m2": 5.0, "I_m1": 0.01, "I_m2": 0.01}


def textbook(q: np.ndarray, dq: np.ndarray) -> Arrays:
    """Closed forms of Sciavicco-Siciliano for the two-link arm with motors (seed eq. (17)).

    A11 = I_l1 + m_l1 l1^2 + k_r1^2 I_m1 + I_l2 + m_l2 (a1^2 + l2^2 + 2 a1 l2 c2) + I_m2 + m_m2 a1^2
    A12 = I_l2 + m_l2 (l2^2 + a1 l2 c2) + k_r2 I_m2
    A22 = I_l2 + m_l2 l2^2 + k_r2^2 I_m2
    H1 = -m_l2 a1 l2 (2 dq1 dq2 + dq2^2) s2 + (m_l1 l1 + m_m2 a1 + m_l2 a1) g c1 + m_l2 l2 g c12
    H2 = m_l2 a1 l2 dq1^2 s2 + m_l2 l2 g c12
    The potential is the integral of the gravity terms, zero on the x axis; r, J, J' dq are
    the textbook's direct and differential kinematics of the tip.
    """
    p, g = TB, G0
    c1, s1, c2, s2 = cos(q[0]), sin(q[0]), cos(q[1]), sin(q[1])
    c12, s12 = cos(q[0] + q[1]), sin(q[0] + q[1])
    a1, a2, l1, l2, ml1, ml2 = p["a1"], p["a2"], p["l1"], p["l2"], p["m_l1"], p["m_l2"]
    a11 = (p["I_l1"] + ml1 * l1**2 + p["k_r1"] ** 2 * p["I_m1"] + p["I_l2"]
           + ml2 * (a1**2 + l2**2 + 2 * a1 * l2 * c2) + p["I_m2"] + p["m_m2"] * a1**2)
    a12 = p["I_l2"] + ml2 * (l2**2 + a1 * l2 * c2) + p["k_r2"] * p["I_m2"]
    a22 = p["I_l2"] + ml2 * l2**2 + p["k_r2"] ** 2 * p["I_m2"]
    h1 = (-ml2 * a1 * l2 * (2 * dq[0] * dq[1] + dq[1] ** 2) * s2
          + (ml1 * l1 + p["m_m2"] * a1 + ml2 * a1) * g * c1 + ml2 * l2 * g * c12)
    h2 = ml2 * a1 * l2 * dq[0] ** 2 * s2 + ml2 * l2 * g * c12
    pot = (ml1 * l1 + p["m_m2"] * a1 + ml2 * a1) * g * s1 + ml2 * l2 * g * s12
    A = np.array([[a11, a12], [a12, a22]])
    w12 = dq[0] + dq[1]
    return {
        "M": A,
        "h": np.array([h1, h2]),
        "r": np.array([a1 * c1 + a2 * c12, a1 * s1 + a2 * s12]),
        "J": np.array([[-a1 * s1 - a2 * s12, -a2 * s12], [a1 * c1 + a2 * c12, a2 * c12]]),
        "Jdot_dq": np.array([-a1 * c1 * dq[0] ** 2 - a2 * c12 * w12**2, -a1 * s1 * dq[0] ** 2 - a2 * s12 * w12**2]),
        "kinetic": np.array(0.5 * dq @ A @ dq),
        "potential": np.array(pot),
    }


def _izz(value: float) -> tuple:
    """Inertia tensor with only a z component."""
    return ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, value))


def textbook_chain() -> Chain:
    """The seed's arm from our parts, with geared rotors (``parts.rotor``).

    Rotor 1 sits on the fixed base and turns at k_r1 dq1; motor 2 is a point mass m_m2 at the elbow on
    link 1, and its rotor turns at dq1 + k_r2 dq2 (link 1's rate plus k_r2 times the joint's): the
    coupling k_r2 I_m2 in A12 that no rigid body on link 1 or link 2 can give (A12 and A22 would get the
    same rotor term) comes from the gear.
    """
    p = TB
    link1 = Body("link1", p["m_l1"], (p["l1"], 0.0, 0.0), _izz(p["I_l1"]))
    motor2 = Body("motor2", p["m_m2"], (p["a1"], 0.0, 0.0))
    link2 = Body("link2", p["m_l2"], (p["l2"], 0.0, 0.0), _izz(p["I_l2"]))
    return Chain("siciliano", (
        Joint("q1", "revolute", "actuated", bodies=(rotor("rotor1", p["I_m1"], p["k_r1"]), link1, motor2)),
        Joint("q2", "revolute", "actuated", origin=(p["a1"], 0.0, 0.0),
              bodies=(rotor("rotor2", p["I_m2"], p["k_r2"]), link2)),
    ), tip=(p["a2"], 0.0, 0.0))


def test_siciliano_arm_with_geared_motors() -> None:
    """Our parts against the textbook closed forms of the seed's geared two-link arm, to 1e-12 relative:
    M in full (I_m2 in A11, k_r2 I_m2 in A12, k_r2^2 I_m2 in A22), H1 and H2 (Coriolis, centrifugal,
    gravity with m_m2 at the elbow; the spin axes are parallel, so the rotors add nothing to H), both
    energies, and the tip r, J, J' dq."""
    chain = textbook_chain()
    ours = OurModel(chain)
    worst: dict[str, float] = {}
    for q, dq in random_states(chain, seed=2):
        a, b = ours(q, dq), textbook(q, dq)
        for k in OUTPUTS:
            worst[k] = max(worst.get(k, 0.0), _rel(a[k], b[k]))
    print("\nsiciliano: max relative errors " + ", ".join(f"{k}={v:.2e}" for k, v in worst.items()))
    bad = {k: v for k, v in worst.items() if not v <= RTOL}
    assert not bad, f"relative error above {RTOL}: {bad}"


def test_geared_rotor_is_not_a_rigid_body() -> None:
    """The gear is what makes the coupling: the same rotors as rigid bodies turning with their joints
    (gear 1, inertia k_r^2 I_m) miss A12's k_r2 I_m2 and add k_r2^2 I_m2 there instead, so the textbook's
    A12 is off by (k_r2^2 - k_r2) I_m2 = 99 kg m^2."""
    p = TB
    plain = Chain("plain", tuple(replace(j, bodies=tuple(
        rotor(b.name, b.gear ** 2 * b.inertia[2][2]) if b.armature else b for b in j.bodies))
        for j in textbook_chain().joints), tip=(p["a2"], 0.0, 0.0))
    ours = OurModel(plain)
    for q, dq in random_states(plain, seed=2):
        M = ours(q, dq)["M"]
        assert abs(M[0, 1] - textbook(q, dq)["M"][0, 1] - (p["k_r2"] ** 2 - p["k_r2"]) * p["I_m2"]) < 1e-9


# --------------------------------------------------------------------------- properties
def _unit(v: tuple[float, float, float]) -> tuple[float, float, float]:
    """v / |v|."""
    n = float(np.linalg.norm(v))
    return (v[0] / n, v[1] / n, v[2] / n)


def _rot_x(angle: float) -> tuple:
    """Rotation matrix about x as nested tuples."""
    c, s = cos(angle), sin(angle)
    return ((1.0, 0.0, 0.0), (0.0, c, -s), (0.0, s, c))


def spatial_chain(geared: bool = False) -> Chain:
    """A non-planar RRPR chain with skew axes, so w x I w and dw/dt are exercised; ``geared`` adds geared
    rotors on the skew revolute joints q2 and q4, whose axes the joints before turn (gyroscopic terms)."""
    chain = Chain("spatial", (
        Joint("q1", "revolute", "actuated",
              bodies=(Body("b1", 2.0, (0.1, 0.05, 0.2), _inertia(0.05, 0.04, 0.03, 0.005, -0.004, 0.003)),)),
        Joint("q2", "revolute", "passive", axis=_unit((0.3, 1.0, 0.2)), origin=(0.1, 0.2, 0.3),
              rotation=_rot_x(0.5),
              bodies=(Body("b2", 1.5, (0.3, -0.1, 0.05), _inertia(0.02, 0.06, 0.05, -0.003, 0.002, 0.004)),)),
        Joint("q3", "prismatic", "passive", axis=_unit((0.2, 0.3, 1.0)), origin=(0.4, 0.0, -0.1),
              rotation=_rot_z(0.7),
              bodies=(Body("b3", 0.8, (0.02, 0.1, -0.05), _inertia(0.01, 0.012, 0.008, 0.001, 0.0015, -0.002)),)),
        Joint("q4", "revolute", "passive", axis=(1.0, 0.0, 0.0), origin=(0.0, 0.15, 0.25),
              bodies=(Body("b4", 0.6, (0.05, 0.12, 0.08), _inertia(0.006, 0.004, 0.005, 0.0008, -0.0006, 0.0004)),)),
    ), tip=(0.1, 0.2, 0.05))
    if not geared:
        return chain
    joints = list(chain.joints)
    for k, gear in ((1, 30.0), (3, -12.0)):
        a = np.array(joints[k].axis)
        tensor = tuple(tuple(float(v) for v in row) for row in 2e-4 * np.outer(a, a))
        joints[k] = replace(joints[k], bodies=(Body("rotor", 0.0, inertia=tensor, armature=True, gear=gear),
                                               *joints[k].bodies))
    return replace(chain, joints=tuple(joints))


PROPERTY_MODELS: dict[str, Callable[[], Chain]] = {
    "rr": rr_chain,
    "rpr": rpr_chain,
    "spatial": spatial_chain,
    "siciliano": textbook_chain,
    "spatial_geared": lambda: spatial_chain(geared=True),
}


@pytest.fixture(scope="module", params=sorted(PROPERTY_MODELS))
def model(request: pytest.FixtureRequest) -> tuple[str, Chain, OurModel]:
    """(name, chain, our compiled model) for the property checks."""
    chain = PROPERTY_MODELS[request.param]()
    return request.param, chain, OurModel(chain)


def test_mass_matrix_symmetric_positive_definite(model: tuple[str, Chain, OurModel]) -> None:
    """M(q) is symmetric to rounding and has positive eigenvalues at random states."""
    name, chain, ours = model
    asym, min_eig = 0.0, np.inf
    for q, _ in random_states(chain, seed=3):
        M = ours.mass(q)
        asym = max(asym, _rel(M, M.T))
        eig = np.linalg.eigvalsh(0.5 * (M + M.T))
        min_eig = min(min_eig, float(eig[0] / eig[-1]))
    print(f"\n{name}: max asymmetry {asym:.2e}, min eig/max eig {min_eig:.3e}")
    assert asym <= 1e-14
    assert min_eig > 0.0


# 4th-order central difference, step 1e-3: truncation ~1e-13 and rounding ~1e-13 relative
# of the O(1) derivatives, so 1e-9 leaves margin without hiding a wrong term (>= 1e-3).
_FD_H = 1e-3
_FD_W = np.array([1.0, -8.0, 8.0, -1.0]) / (12.0 * _FD_H)
_FD_S = np.array([-2.0, -1.0, 1.0, 2.0]) * _FD_H
FD_RTOL = 1e-9


def test_velocity_terms_match_lagrangian_identity(model: tuple[str, Chain, OurModel]) -> None:
    """h(q,dq) - h(q,0) = Mdot dq - 1/2 d(dq^T M dq)/dq, by finite differences of M.

    Also: the kinetic energy is dq^T M dq / 2 and h(q, 0) is the gradient of the
    potential energy (finite differences).
    """
    name, chain, ours = model
    n = ours.n
    worst = {"velocity": 0.0, "kinetic": 0.0, "gravity": 0.0}
    for q, dq in random_states(chain, seed=4):
        out = ours(q, dq)
        hv = out["h"] - ours.bias(q, np.zeros(n))
        mdot = sum(w * ours.mass(q + s * dq) for w, s in zip(_FD_W, _FD_S, strict=True))
        grad = np.zeros(n)
        dV = np.zeros(n)
        for i in range(n):
            e = np.eye(n)[i]
            grad[i] = sum(w * dq @ ours.mass(q + s * e) @ dq for w, s in zip(_FD_W, _FD_S, strict=True))
            dV[i] = sum(w * ours(q + s * e, dq)["potential"] for w, s in zip(_FD_W, _FD_S, strict=True))
        worst["velocity"] = max(worst["velocity"], _rel(hv, mdot @ dq - 0.5 * grad))
        worst["kinetic"] = max(worst["kinetic"], _rel(out["kinetic"], 0.5 * dq @ out["M"] @ dq))
        worst["gravity"] = max(worst["gravity"], _rel(ours.bias(q, np.zeros(n)), dV))
    print(f"\n{name}: max relative errors " + ", ".join(f"{k}={v:.2e}" for k, v in worst.items()))
    assert worst["velocity"] <= FD_RTOL
    assert worst["gravity"] <= FD_RTOL
    assert worst["kinetic"] <= RTOL
