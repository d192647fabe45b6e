"""The HEXA, rigid and elastic (n_ek = 1 and 2), against a reference built by hand.

The reference (``dyncodegen.peers.pinocchio_hexa``) is a Pinocchio model built joint by joint from
docs/mechanisms.md ("HEXA in detail") and the recipe's numbers; it imports nothing from the project.
It differs from the project's own description where it can: the platform is a free-flyer (quaternion,
body twist) rather than six 1-dof joints, the rotor is Pinocchio's armature rather than a body, the
loads enter as the free-flyer's body wrench, and each chain is assembled in closed form. So a wrong
length, axis, mass, inertia, sign, chain order or assembly mode in the builder shows here.

Each check states what a plausible bug produces; the bounds are 1e-9 of max(1, max|reference|)
(``rel_err``), the agreement seen is 1e-14 or better. Random assembled states of the workspace come
from the compiled model (``studies.sampling.states``), with drive torques and loads ``f_ext``
(a force at the platform frame's origin and a moment about it, world axes).
"""

from __future__ import annotations

import ast
import itertools
import math
import re
from pathlib import Path

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

import dyncodegen as dc  # noqa: E402
from dyncodegen.peers import pinocchio_hexa  # noqa: E402
from dyncodegen.peers.pinocchio_hexa import PinHexa, cardan_rate_matrix, rotation  # noqa: E402
from helpers import rel_err, states  # noqa: E402

pytestmark = [pytest.mark.pin]

REPO = Path(__file__).resolve().parents[2]
N_STATES = 5
TOL = 1e-9
# recipe name, its file, overrides; the ids name a HEXA recipe, so tests/conftest.py marks them slow
CASES = {"hexa": ("hexa", None), "hexa_elastic": ("hexa_elastic", None),
         "hexa_elastic-n_ek2": ("hexa_elastic", {"n_ek": 2})}


@pytest.fixture(scope="module", params=sorted(CASES))
def case(request: pytest.FixtureRequest) -> dict:
    """The compiled model, the reference, a few states and the reference's answers there."""
    name, over = CASES[request.param]
    m = dc.load(name, over)
    ref = PinHexa.from_recipe(REPO / "gen" / f"{name}.toml", over)
    assert ref.names == m.coordinates and ref.independent == list(m.independent)
    Q, dQ, TAU, FE = states(m, N_STATES, seed=1212)
    out = [ref.forward(Q[k], dQ[k], TAU[k], FE[k]) for k in range(N_STATES)]
    ind = [m.coordinates.index(n) for n in m.independent]
    return {"m": m, "ref": ref, "Q": Q, "dQ": dQ, "TAU": TAU, "FE": FE, "ind": ind,
            "ddq": [o[0] for o in out], "f_cut": [o[1] for o in out]}


def test_assembly_matches_the_reference(case: dict) -> None:
    """The compiled model's assembled states close the reference's loops, and the reference's own
    closed-form assembly (the doc's mode) finds the same tree coordinates and rates, at the states and
    at the 64 corners of the workspace box. A 1 mm error in
    a length or a point, a swapped chain pair, an axis or sign wrong, gives 1e-4 .. 1e-1 here."""
    ref, Q, dQ, ind = case["ref"], case["Q"], case["dQ"], case["ind"]
    for q, dq in zip(Q, dQ, strict=True):
        assert ref.closure_error(q) < 1e-12
        q2, dq2 = ref.assemble(q[ind], dq[ind])
        assert np.max(np.abs(q2 - q)) < 1e-12 and rel_err(dq2, dq) < 1e-12
    m, lo, hi = case["m"], case["m"].workspace[:, 0], case["m"].workspace[:, 1]
    for corner in itertools.product((0, 1), repeat=6):  # the mode holds over the whole box
        x = np.where(np.array(corner + (0,) * (m.ni - 6)) == 1, hi, lo)
        x[6:] = 0.0
        assert np.max(np.abs(m.assemble(x, np.zeros(m.ni))[0] - ref.assemble(x, np.zeros(m.ni))[0])) < 1e-12


@pytest.mark.parametrize("method", ["lda", "scdd", "scdd_lagged", "kkt"])
def test_forward_matches_the_reference(case: dict, method: str) -> None:
    """Tree accelerations of every method (the lagged SCDD fed the reference's independent
    accelerations). A mass, inertia or rotor off by 10 % changes them by about 1e-2 .. 1e-1."""
    m, c = case["m"], case
    worst = 0.0
    for k in range(N_STATES):
        kw = {"ddq_lagged": c["ddq"][k][c["ind"]]} if method == "scdd_lagged" else {}
        got = m.forward(method, c["Q"][k], c["dQ"][k], c["TAU"][k], c["FE"][k], **kw)
        worst = max(worst, rel_err(got, c["ddq"][k]))
    assert worst < TOL, f"{method}: {worst:.2e}"


@pytest.mark.parametrize("method", ["lda", "scdd", "scdd_lagged", "kkt"])
def test_cut_forces_match_the_reference_multipliers(case: dict, method: str) -> None:
    """f_cut (the force each chain exerts on the platform, world axes) against Pinocchio's constraint
    multipliers turned into the same: the sign flipped or the rod's axes for world axes would give
    errors of order the forces themselves (tens of N)."""
    m, c = case["m"], case
    worst = 0.0
    for k in range(N_STATES):
        kw = {"ddq_lagged": c["ddq"][k][c["ind"]]} if method == "scdd_lagged" else {}
        _, f = m.forward(method, c["Q"][k], c["dQ"][k], c["TAU"][k], c["FE"][k], return_forces=True, **kw)
        worst = max(worst, rel_err(f, c["f_cut"][k]))
    assert worst < TOL, f"{method}: {worst:.2e}"


def test_reference_cut_forces_move_the_platform(case: dict) -> None:
    """The reference's cut forces, by the platform's Newton-Euler equations (a closed form, not
    Pinocchio): mp a_O = mp g + f + sum f_i and, about O, I w' + w x I w = m + sum (R C_i) x f_i."""
    ref, p = case["ref"], case["ref"].p
    I_p = p["mp"] * p["Rdisc"] ** 2 * np.diag([0.25, 0.25, 0.5])
    for k in range(N_STATES):
        q, dq, ddq, fe = case["Q"][k], case["dQ"][k], case["ddq"][k], case["FE"][k]
        f = case["f_cut"][k].reshape(6, 3)
        R, r, dr = rotation(q[-3:]), q[-3:], dq[-3:]
        E = cardan_rate_matrix(r)
        w = E @ dr
        eps = 1e-6  # dE/dt dr by a central difference along the motion (E is smooth)
        dw = E @ ddq[-3:] + (cardan_rate_matrix(r + eps * dr) - cardan_rate_matrix(r - eps * dr)) @ dr / (2 * eps)
        force = p["mp"] * np.array([0.0, 0.0, -p["g"]]) + fe[:3] + f.sum(axis=0)
        assert rel_err(p["mp"] * ddq[-6:-3], force) < 1e-12
        I_w = R @ I_p @ R.T
        moment = fe[3:] + sum(np.cross(R @ ch["C"], f[i]) for i, ch in enumerate(ref.chains))
        assert rel_err(I_w @ dw + np.cross(w, I_w @ w), moment) < 1e-8


def test_inverse_matches_the_reference(case: dict) -> None:
    """Drive torques (and, elastic, the elastic rows' residual force) for accelerations the reference
    made with other torques and loads, under this state's f_ext: a load applied at the wrong point or
    in platform axes, or a wrong drive inertia, shows at the size of the torques (N m)."""
    m, ref, c = case["m"], case["ref"], case
    rng = np.random.default_rng(7)
    worst = 0.0
    for k in range(N_STATES):
        q, dq = c["Q"][k], c["dQ"][k]
        ddq, _ = ref.forward(q, dq, rng.normal(0, 2, 6), rng.normal(0, 5, 6))
        tau, r_e, _ = ref.inverse(q, dq, ddq, c["FE"][k])
        got, res = m.inverse(q, dq, ddq, c["FE"][k], return_residual=True)
        worst = max(worst, rel_err(got, tau), rel_err(res, r_e) if r_e.size else 0.0)
        assert rel_err(ref.inverse(q, dq, c["ddq"][k], c["FE"][k])[0], c["TAU"][k]) < 1e-12  # forward's tau
    assert worst < TOL, f"{worst:.2e}"


def test_mass_matrix_and_energy_match_the_reference(case: dict) -> None:
    """W' M W on the independent coordinates, and the kinetic and potential energies: a missing
    rotor or elbow mass, a wrong platform inertia, changes entries by 1e-3 .. 1e-1 (kg, kg m)."""
    m, ref = case["m"], case["ref"]
    for q, dq in zip(case["Q"], case["dQ"], strict=True):
        M = ref.mass_matrix(q)
        assert rel_err(m.mass_matrix(q), M) < TOL
        assert rel_err(np.array(m.energy(q, dq)), np.array(ref.energy(q, dq))) < TOL


# ---------------------------------------------------------------- the reference on its own (no C)
def _rk4_energy_balance(ref: PinHexa, dt: float, steps: int, seed: int) -> tuple[float, float]:
    """Integrate the reference (RK4 in the doc's coordinates) under constant random torques and
    loads, with the work of the drives, the loads and the dampers; returns the energy balance's
    error E(T) - E(0) - W(T) and the scale max(kinetic energy, |E(T) - E(0)|)."""
    rng = np.random.default_rng(seed)
    ni = len(ref.independent)
    half = np.array([0.05] * 3 + [math.radians(10.0)] * 3 + [5e-5] * (ni - 6))  # the recipes' workspace
    rates = rng.normal(0, 1, ni) * np.array([0.3] * 6 + [0.01] * (ni - 6))
    q, dq = ref.assemble(ref.home() + rng.uniform(-half, half), rates)
    tau, fe = rng.normal(0, 2, 6), rng.normal(0, 5, 6)
    ia = [ref.names.index(f"qa_{i}") for i in range(1, 7)]

    def power(q: np.ndarray, dq: np.ndarray) -> float:
        p = tau @ dq[ia] + fe[:3] @ dq[-6:-3] + fe[3:] @ (cardan_rate_matrix(q[-3:]) @ dq[-3:])
        if ref.n_ek:
            e = np.array([ref.names.index(n) for n in ref.elastic_names]).reshape(6, ref.n_ek)
            p -= sum(dq[row] @ ref.D @ dq[row] for row in e)
        return float(p)

    def f(y: tuple) -> tuple:
        q, dq, _ = y
        return dq, ref.forward(q, dq, tau, fe)[0], power(q, dq)

    e0 = sum(ref.energy(q, dq))
    y = (q, dq, 0.0)
    for _ in range(steps):
        k1 = f(y)
        k2 = f(tuple(a + dt / 2 * b for a, b in zip(y, k1, strict=True)))
        k3 = f(tuple(a + dt / 2 * b for a, b in zip(y, k2, strict=True)))
        k4 = f(tuple(a + dt * b for a, b in zip(y, k3, strict=True)))
        y = tuple(a + dt / 6 * (b1 + 2 * b2 + 2 * b3 + b4) for a, b1, b2, b3, b4 in zip(y, k1, k2, k3, k4, strict=True))
    kin, pot = ref.energy(y[0], y[1])
    assert ref.closure_error(y[0]) < 1e-9
    return kin + pot - e0 - y[2], max(kin, abs(kin + pot - e0))


@pytest.mark.parametrize("recipe, over, dt", [("hexa", None, 1e-3), ("hexa_elastic", None, 1e-5)],
                         ids=["rigid", "elastic"])
def test_reference_energy_balance(recipe: str, over: dict | None, dt: float) -> None:
    """The reference's dynamics, forces and energy agree with each other: over 40 RK4 steps the
    energy gained is the work of the drives, the loads and the dampers (seen: 3e-11 elastic, 4e-10
    rigid, of the scale). Loads applied in platform axes, a spring force of the wrong sign, or a rotor
    left out of the energy, give 5e-4 .. 0.2."""
    ref = PinHexa.from_recipe(REPO / "gen" / f"{recipe}.toml", over)
    err, scale = _rk4_energy_balance(ref, dt, 40, seed=5)
    assert abs(err) < 1e-8 * scale, f"{err:.2e} of {scale:.2e}"


def _altered(name: str, change: str) -> object:
    """The builder's parts for ``name`` with one documented choice made the other way."""
    from dataclasses import replace

    from dyncodegen.recipe import load_recipe

    base = load_recipe(name).mechanism_parts()
    u1 = [j.name for j in base.chains[0].joints].index("qp_1_1")  # the universal joint's first axis
    att = base.platform.attachments
    if change == "chain order within a pair":
        ch = list(base.chains)
        ch[0::2], ch[1::2] = base.chains[1::2], base.chains[0::2]
        return replace(base, chains=tuple(ch))
    if change == "the other point of the platform pair":
        return replace(base, platform=replace(base.platform, attachments=tuple(
            att[i + 1 if i % 2 == 0 else i - 1] for i in range(6))))
    chains = []
    for i, c in enumerate(base.chains):
        js = list(c.joints)
        if change == "sign of qa":
            js[0] = replace(js[0], axis=(0.0, 0.0, -1.0))
        elif change == "sign of qe":
            js[1] = replace(js[1], axis=(0.0, -1.0, 0.0))
        elif change == "universal joint axes swapped":
            js[u1], js[u1 + 1] = replace(js[u1], axis=(1.0, 0.0, 0.0)), replace(js[u1 + 1], axis=(0.0, 0.0, 1.0))
        elif change == "drive axis along the tangent":  # and the arm radial
            t = math.radians(90 + 120 * (i // 2))
            z = np.array([-math.sin(t), math.cos(t), 0.0])
            z *= np.sign(np.array(js[0].rotation)[:, 2] @ z)
            y = np.array([0.0, 0.0, -1.0])
            js[0] = replace(js[0], rotation=tuple(map(tuple, np.column_stack([np.cross(y, z), y, z]))))
        else:
            raise AssertionError(change)
        chains.append(replace(c, joints=tuple(js)))
    return replace(base, chains=tuple(chains))


@pytest.mark.parametrize("name, change", [
    ("hexa", "chain order within a pair"), ("hexa", "sign of qa"), ("hexa", "drive axis along the tangent"),
    ("hexa", "universal joint axes swapped"), ("hexa", "the other point of the platform pair"),
    ("hexa_elastic", "sign of qe")], ids=lambda v: v.replace(" ", "_"))
def test_the_reference_tells_each_documented_choice(name: str, change: str) -> None:
    """Each discrete choice the doc now fixes matters: the builder's parts with that choice made the
    other way (exported to Pinocchio by the project's exporter, no C) fail the reference's assembled
    states by 1e-4 m (qe's sign, at 5e-5 m deflections) to 0.3 m, and the unaltered parts pass."""
    from dyncodegen.recipe import load_recipe
    from dyncodegen.runtime.export import export

    ref = PinHexa.from_recipe(REPO / "gen" / f"{name}.toml")
    rng = np.random.default_rng(3)
    ni = len(ref.independent)
    half = np.array([0.05] * 3 + [math.radians(10.0)] * 3 + [5e-5] * (ni - 6))
    qs = [ref.assemble(ref.home() + rng.uniform(-half, half), np.zeros(ni))[0] for _ in range(3)]
    assert max(export(load_recipe(name).mechanism_parts()).closure_error(q) for q in qs) < 1e-12
    assert max(export(_altered(name, change)).closure_error(q) for q in qs) > 1e-5


def test_the_doc_table_is_the_reference_layout() -> None:
    """docs/mechanisms.md's table of drive points, arm directions, drive axes and platform points is
    the layout the reference builds (so the doc and the reference cannot drift apart)."""
    text = (REPO / "docs" / "mechanisms.md").read_text()
    section = text[text.index("## HEXA in detail"):]
    rows = re.findall(r"^\| (\d) \| (\d), ([+-]1) \| \(([-\d.]+), ([-\d.]+), 0\) \| (\d+) deg \| `e_r\((\d+) deg\)` \| "
                      r"(\d+) deg \|$", section, re.M)
    assert len(rows) == 6
    ref = PinHexa.from_recipe(REPO / "gen" / "hexa.toml")
    for row, ch in zip(rows, ref.chains, strict=True):
        i, k, s, bx, by, a, zd, c = row
        assert (int(i), int(k), float(s)) == (ch["i"], ch["k"], ch["s"])
        assert np.allclose([float(bx), float(by)], ch["B"][:2], atol=1e-4)
        for deg, v in ((a, ch["D"][:, 0]), (zd, ch["D"][:, 2])):
            assert np.allclose(v, [math.cos(math.radians(int(deg))), math.sin(math.radians(int(deg))), 0.0])
        t = math.radians(int(c))
        assert np.allclose(ch["C"], ref.p["Rp"] * np.array([math.cos(t), math.sin(t), 0.0]), atol=1e-15)


def test_the_reference_imports_nothing_from_the_project() -> None:
    tree = ast.parse(Path(pinocchio_hexa.__file__).read_text())
    names = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    names += [n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
    names += ["." for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.level]
    assert not [n for n in names if n.startswith("dyncodegen") or n == "."], names
