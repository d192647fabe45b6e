"""Geared rotors (``parts.rotor`` with a gear) against Pinocchio's mimic joints, on a spatial serial chain
with skew axes: the exporter makes each rotor a joint of its own on the link before, mimicking its drive
with the gear as scaling, and Pinocchio's ``crba`` and ``rnea`` then compute the rotors' inertia,
coupling and gyroscopic terms by themselves. Ours come from ``symbolic.chain`` (Jacobian columns for M,
the recursive pass for h); both must agree to rounding. (The shipped geared recipe, ``arm2``, meets
its export's forward dynamics in ``test_recipes_vs_pinocchio.py`` and its closed form in
``test_arm2_reference.py``.)"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from dyncodegen.mechanism.parts import MechanismDef, Platform
from dyncodegen.runtime.export import export
from dyncodegen.symbolic.closure import build_tree
from symbolic.test_chain_textbook import spatial_chain

pytestmark = [pytest.mark.pin]


def _serial(geared: bool) -> MechanismDef:
    chain = spatial_chain(geared=geared)
    n = chain.n
    return MechanismDef("geared", 3, (chain,), Platform("point", 0.3), (0.0, 0.0, -9.81),
                        tuple(j.name for j in chain.joints), (0.0,) * n)


@pytest.mark.parametrize("geared", [False, True])
def test_mass_matrix_and_bias_equal_pinocchio(geared: bool) -> None:
    mech = _serial(geared)
    t = build_tree(mech)
    M, h = t.tree_mass_bias()
    f = ca.Function("f", [t.q, t.dq], [M, h])
    ex = export(mech)
    assert ex.mimic == geared
    rng = np.random.default_rng(7)
    for _ in range(5):
        q, dq = rng.normal(size=(2, t.nq))
        ours_M, ours_h = (np.array(x) for x in f(q, dq))
        q_pin, v_pin = ex.to_pin(q, dq)
        theirs_M = pin.crba(ex.model, ex.data, q_pin)
        theirs_M = np.triu(theirs_M) + np.triu(theirs_M, 1).T
        theirs_M = theirs_M[np.ix_(ex.v_index, ex.v_index)]
        theirs_h = ex.from_pin_v(pin.rnea(ex.model, ex.data, q_pin, v_pin, np.zeros(ex.model.nv)))
        assert np.abs(ours_M - theirs_M).max() <= 1e-13 * np.abs(theirs_M).max()
        assert np.abs(ours_h.ravel() - theirs_h).max() <= 1e-12 * max(1.0, np.abs(theirs_h).max())


def test_the_gears_matter() -> None:
    """The geared and the plain chain differ well above rounding: the check above can fail."""
    a, b = (build_tree(_serial(g)) for g in (False, True))
    fa = ca.Function("a", [a.q], [a.tree_mass_bias()[0]])
    fb = ca.Function("b", [b.q], [b.tree_mass_bias()[0]])
    q = np.random.default_rng(8).normal(size=a.nq)
    assert np.abs(np.array(fa(q)) - np.array(fb(q))).max() > 1e-2
