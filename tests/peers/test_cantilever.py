"""Several elastic coordinates per arm (the op-count issue's scaling study): the cantilever
stiffness, and the dynamics against Pinocchio (side branches in its tree).

The n_ek = 2 and 3 models are evaluated through CasADi (``tests/symbolic_mechanism.py``), the functions the
C is emitted from: compiling a HEXA with 3 points per arm takes minutes, and emitting and compiling are
checked on every shipped recipe elsewhere (``test_c_equals_casadi``; the HEXA with n_ek = 2 is compiled and
checked against a hand-built reference in ``test_hexa_reference.py``)."""

from __future__ import annotations

import numpy as np
import pytest

from dyncodegen.mechanism.elastic import stiffness
from dyncodegen.recipe import load_recipe
from helpers import rel_err, states
from symbolic_mechanism import SymbolicMechanism

pytestmark = [pytest.mark.pin]


def test_stiffness_is_the_inverse_cantilever_flexibility() -> None:
    """Beam theory, independently: a unit force at point k of a cantilever (EI) deflects point j
    by x_j^2 (3 x_k - x_j) / (6 EI) (j <= k); the tip's own flexibility is l^3 / (3 EI) = 1/c."""
    l, c, d = 0.3, 5.464e6, 50.0
    K, D = (np.array(m) for m in stiffness(l, c, d, 4))
    ei = c * l**3 / 3
    x = np.arange(1, 5) * l / 4
    for k in range(4):  # deflection under a unit load at x_k, from the textbook formula
        w = np.array([(min(xj, x[k]) ** 2 * (3 * max(xj, x[k]) - min(xj, x[k]))) / (6 * ei) for xj in x])
        assert np.allclose(K @ w, np.eye(4)[k], atol=1e-9)
    assert np.linalg.inv(K)[3, 3] == pytest.approx(1 / c, rel=1e-12)
    assert np.allclose(D, d / c * K, rtol=1e-14)
    assert stiffness(l, c, d, 1) == (((c,),), ((d,),))


@pytest.mark.parametrize("name", ["fivebar_elastic", "hexa_elastic"])
def test_two_and_three_points_match_pinocchio(name: str) -> None:
    for n_ek in (2, 3):
        m = SymbolicMechanism(name, {"n_ek": n_ek})
        assert len(m.elastic) == len(m.actuated) * n_ek
        ref = m.to_pinocchio()
        Q, dQ, TAU, FE = states(m, 10, seed=41)
        for k in range(10):
            want = ref.forward(Q[k], dQ[k], TAU[k], FE[k])
            for meth in ("lda", "scdd"):
                assert rel_err(m.forward(meth, Q[k], dQ[k], TAU[k], FE[k]), want) < 1e-8


def test_n_ek_must_be_a_whole_number() -> None:
    from dyncodegen.errors import RecipeError

    with pytest.raises(RecipeError, match="whole number"):
        load_recipe("fivebar_elastic", {"n_ek": 1.5})
    with pytest.raises(RecipeError, match="whole number"):
        load_recipe("fivebar_elastic", {"n_ek": 0})
