"""The standard parameters (``mechanism.standard``): each frame's lumped mass, first moment and inertia
about its origin against textbook closed forms and a cloud of point masses, the map from recipe
parameters taken symbolically, and the mechanism rebuilt from symbols reproducing every recipe's tree."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from dyncodegen.mechanism import BUILDERS
from dyncodegen.mechanism.parts import Body, Inertial
from dyncodegen.mechanism.standard import INERTIAL, lump, standard_mechanism, standard_parameters
from dyncodegen.recipe import load_recipe
from dyncodegen.symbolic.closure import build_tree
from helpers import BAKED


def _values(name: str, **overrides: float) -> dict[str, float]:
    specs, values = standard_parameters(load_recipe(name, overrides or None).mechanism_parts())
    return {s.name: float(v) for s, v in zip(specs, values, strict=True)}


def test_fivebar_frames_are_the_textbook_rods() -> None:
    """Upper arm: a rod about its end (m l^2 / 3), the elbow mass at l1; the rotor apart (Ia); lower arm:
    a rod."""
    m1, l1, m2, l2, mj, Jm, me = 1.5, 0.3, 1.0, 0.4, 0.3, 0.01, 0.5
    v = _values("fivebar", mj=mj)
    for i in (1, 2):
        assert v[f"qa_{i}.m"] == pytest.approx(m1 + mj, rel=1e-15)
        assert v[f"qa_{i}.mx"] == pytest.approx(m1 * l1 / 2 + mj * l1, rel=1e-15)
        assert v[f"qa_{i}.Izz"] == pytest.approx(m1 * l1**2 / 3 + mj * l1**2, rel=1e-15)
        assert v[f"qa_{i}.Iyy"] == pytest.approx(m1 * l1**2 / 3 + mj * l1**2, rel=1e-15)
        assert v[f"qa_{i}.Ia"] == Jm
        assert v[f"qp_{i}.mx"] == pytest.approx(m2 * l2 / 2, rel=1e-15)
        assert v[f"qp_{i}.Izz"] == pytest.approx(m2 * l2**2 / 3, rel=1e-15)
        for f in ("my", "mz", "Ixx", "Ixy", "Ixz", "Iyz"):
            assert v[f"qa_{i}.{f}"] == 0.0 and v[f"qp_{i}.{f}"] == 0.0
    assert v["platform.m"] == me
    assert v["qa_1.fv"] == v["qa_1.fc"] == 0.0  # no friction unless the recipe gives it
    assert len(v) == 4 * len(INERTIAL) + 2 + 1 + 2 * 2


def test_lump_is_the_inertia_of_a_cloud_of_points() -> None:
    """Bodies with off-diagonal tensors and offset centres lumped by the parallel-axis theorem equal the
    same bodies as clouds of point masses summed directly: sum m (|r|^2 1 - r r'), sum m r."""
    rng = np.random.default_rng(5)
    bodies, pts, masses = [], [], []
    for k in range(3):
        cloud = rng.normal(size=(7, 3)) * 0.2
        mk = rng.random(7) + 0.1
        c = mk @ cloud / mk.sum()
        Ic = sum(m * ((r - c) @ (r - c) * np.eye(3) - np.outer(r - c, r - c)) for m, r in zip(mk, cloud, strict=True))
        bodies.append(Body(f"b{k}", float(mk.sum()), tuple(c), tuple(map(tuple, Ic))))
        pts.append(cloud)
        masses.append(mk)
    pts_all, m_all = np.vstack(pts), np.concatenate(masses)
    m, h, inertia = lump(bodies)
    want_I = sum(mm * (r @ r * np.eye(3) - np.outer(r, r)) for mm, r in zip(m_all, pts_all, strict=True))
    assert m == pytest.approx(m_all.sum(), rel=1e-14)
    assert np.allclose(h, m_all @ pts_all, rtol=0, atol=1e-14)
    assert np.allclose(np.array(inertia, dtype=float), want_I, rtol=0, atol=1e-14)
    # an Inertial part is taken as it is
    part = Inertial("x", 2.0, (0.1, 0.2, 0.3), ((1.0, 0.1, 0.0), (0.1, 2.0, 0.0), (0.0, 0.0, 3.0)))
    m2, h2, i2 = lump([*bodies, part])
    assert m2 == pytest.approx(m + 2.0) and h2[2] == pytest.approx(h[2] + 0.3)
    assert i2[0][1] == pytest.approx(inertia[0][1] + 0.1)


def test_recipe_to_standard_map_symbolically() -> None:
    """Built from symbols, the map shows which recipe parameter feeds which frame: m2 feeds both lower
    arms (mass, m l2 / 2, m l2^2 / 3), Jm only the rotors' Ia, me only the point mass."""
    r = load_recipe("fivebar")
    sym = {k: ca.SX.sym(k) for k in ("m1", "m2", "me", "Jm", "mj")}
    p = {**r.parameters, **sym}
    specs, values = standard_parameters(BUILDERS["fivebar"].build(p, False, "fivebar"))
    pi = ca.vertcat(*values)
    J = ca.Function("J", [], [ca.jacobian(pi, ca.vertcat(*sym.values()))])()["o0"].full()
    col = {k: J[:, n] for n, k in enumerate(sym)}
    names = [s.name for s in specs]
    nz = {k: {names[i]: round(c[i], 12) for i in np.flatnonzero(c)} for k, c in col.items()}
    l2, l1 = r.parameters["l2"], r.parameters["l1"]
    assert nz["m2"] == {f"qp_{i}.{f}": round(v, 12) for i in (1, 2) for f, v in
                        (("m", 1.0), ("mx", l2 / 2), ("Iyy", l2**2 / 3), ("Izz", l2**2 / 3))}
    assert nz["Jm"] == {"qa_1.Ia": 1.0, "qa_2.Ia": 1.0}
    assert nz["me"] == {"platform.m": 1.0}
    assert nz["mj"]["qa_1.mx"] == round(l1, 12)


@pytest.mark.parametrize("name", BAKED)
def test_standard_mechanism_is_the_recipes(name: str) -> None:
    """The mechanism rebuilt with a symbol per standard parameter, at the recipe's values, has the
    recipe's tree: mass matrix, bias (gravity and springs), closure Jacobian, energies."""
    mech = load_recipe(name).mechanism_parts()
    _, values = standard_parameters(mech)
    sm, pi, _ = standard_mechanism(mech)
    t0, t1 = build_tree(mech), build_tree(sm)

    def outs(t: object) -> list:
        M, h = t.tree_mass_bias()
        pot = sum(c.potential for c in t.chains) + t.potential_X
        return [M, h, t.C, t.Cdot_dq, pot]

    f0 = ca.Function("f0", [t0.q, t0.dq], outs(t0))
    f1 = ca.Function("f1", [t1.q, t1.dq, pi], outs(t1))
    rng = np.random.default_rng(3)
    for _ in range(3):
        q, dq = rng.normal(size=(2, t0.nq))
        for a, b in zip(f0(q, dq), f1(q, dq, [float(v) for v in values]), strict=True):
            a, b = a.full(), b.full()
            assert a.shape == b.shape  # a serial arm's C has no rows
            assert a.size == 0 or np.abs(a - b).max() <= 1e-13 * max(1.0, np.abs(a).max())
