"""Base parameters (``identification.base``): the textbook count of a planar two-link arm at chain level,
the regrouping reproducing the stacked regressor, determinism, a closed loop regrouping differently from
its open tree, and bad stacks refused."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import dyncodegen as dc
from dyncodegen.identification import base_from_stack
from dyncodegen.mechanism.parts import Chain, Inertial, Joint, rotor
from dyncodegen.mechanism.standard import INERTIAL
from dyncodegen.recipe import load_recipe
from dyncodegen.symbolic.chain import chain_model
from dyncodegen.symbolic.regressor import standard_tree, tree_regressor


def _two_link(gravity: tuple[float, float, float]) -> tuple[np.ndarray, list[str]]:
    """The stacked regressor of a planar RR arm (z axes, link 1 of length 0.7) with a symbol for each
    link's ten standard parameters and each rotor's Ia, at 100 random (q, dq, ddq)."""
    pi = ca.SX.sym("pi", 22)
    names = [f"{j}.{f}" for j in ("q1", "q2") for f, _, _ in INERTIAL] + ["q1.Ia", "q2.Ia"]

    def frame(k: int, name: str) -> Inertial:
        v = [pi[10 * k + i] for i in range(10)]
        t = ((v[4], v[5], v[6]), (v[5], v[7], v[8]), (v[6], v[8], v[9]))
        return Inertial(name, v[0], (v[1], v[2], v[3]), t)

    j1 = Joint("q1", "revolute", "actuated", bodies=(frame(0, "q1"), rotor("r1", pi[20])))
    j2 = Joint("q2", "revolute", "actuated", origin=(0.7, 0.0, 0.0), bodies=(frame(1, "q2"), rotor("r2", pi[21])))
    q, dq, ddq = ca.SX.sym("q", 2), ca.SX.sym("dq", 2), ca.SX.sym("ddq", 2)
    cm = chain_model(Chain("arm", (j1, j2)), gravity, q, dq, 2)
    Y = ca.jacobian(ca.mtimes(cm.M, ddq) + cm.h, pi)
    f = ca.Function("Y", [q, dq, ddq], [Y])
    rng = np.random.default_rng(1)
    return np.vstack([np.array(f(*rng.normal(size=(3, 2)))) for _ in range(100)]), names


@pytest.mark.parametrize("gravity,count", [((0.0, -9.81, 0.0), 6), ((0.0, 0.0, 0.0), 4), ((0.0, 0.0, -9.81), 4)])
def test_planar_two_link_arm_has_the_textbook_count(gravity: tuple, count: int) -> None:
    """Khalil and Dombre's planar RR arm: ZZ1R, MX1R, MY1, ZZ2, MX2, MY2 with gravity in the plane (the
    rotors' Ia merge into the ZZ of their links); without it (or with gravity along the axes) MX1R and MY1
    do not act: four."""
    W, names = _two_link(gravity)
    b = base_from_stack(W, names)
    assert b.rank == count
    leads = {names[c] for c in b.columns}
    assert {"q2.mx", "q2.my"} <= leads and len({"q2.Izz", "q2.Ia"} & leads) == 1
    if count == 6:
        assert {"q1.mx", "q1.my"} <= leads
    # ZZ1R = ZZ1 + Ia1 + l1^2 m2: one base parameter holds q1's Izz, its rotor and 0.49 q2.m
    zz1 = next(k for k in range(b.rank) if {"q1.Izz", "q1.Ia"} & set(b.combination(k)))
    combo = b.combination(zz1)
    assert combo.get("q2.m", 0.0) == pytest.approx(0.49 * combo.get("q1.Izz", combo.get("q1.Ia")), rel=1e-9)


def test_regrouping_reproduces_the_regressor() -> None:
    """W pi = W_base (K pi) for any pi: the dropped columns are the regrouped combinations of the base ones."""
    W, names = _two_link((0.0, -9.81, 0.0))
    b = base_from_stack(W, names)
    pi = np.random.default_rng(2).normal(size=len(names))
    assert np.abs(W @ pi - W[:, b.columns] @ b.values(pi)).max() <= 1e-10 * np.abs(W @ pi).max()


def test_five_bar_closed_loop_against_its_open_tree(fivebar: dc.runtime.Mechanism) -> None:
    """The rigid five-bar: its open tree (two planar RR arms, the end-effector mass on arm 1) has 12 base
    parameters; closing the loop regroups one more (11; and the drives' friction, 4 more, in both).
    Deterministic for a seed."""
    mech = load_recipe("fivebar").mechanism_parts()
    t, pi, specs = standard_tree(mech)
    dd = ca.SX.sym("ddq", t.nq)
    f = ca.Function("f", [t.q, t.dq, dd], [tree_regressor(t, pi, dd)])
    rng = np.random.default_rng(0)
    tree = base_from_stack(np.vstack([np.array(f(*rng.normal(size=(3, t.nq)))) for _ in range(100)]),
                           [s.name for s in specs])
    closed = fivebar.base_parameters()
    assert (tree.rank, closed.rank) == (12 + 4, 11 + 4)
    assert {n for n in closed.names if n.endswith((".fv", ".fc"))} == {"qa_1.fv", "qa_1.fc", "qa_2.fv", "qa_2.fc"}
    again = fivebar.base_parameters()
    assert np.array_equal(closed.K, again.K) and closed.names == again.names
    assert any("platform.m" in n for n in tree.names) and any("platform.m" in n for n in closed.names)


def test_bad_stacks_are_refused() -> None:
    W, names = _two_link((0.0, -9.81, 0.0))
    with pytest.raises(ValueError, match="expected 22 columns"):
        base_from_stack(W[:, :5], names)
    with pytest.raises(ValueError, match="NaN"):
        base_from_stack(np.where(W > 1.0, np.nan, W), names)
    with pytest.raises(ValueError, match="stack more samples"):
        base_from_stack(W[:10], names)
    with pytest.raises(ValueError, match="nothing is identifiable"):
        base_from_stack(np.zeros_like(W), names)
