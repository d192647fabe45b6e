"""Friction on the drives (recipe parameters ``fv``, ``fc``; docs/parameters.md): it acts as a torque
-fv dq_a - fc tanh(dq_a / FRICTION_EPS) on each drive, so a model with friction under tau moves as the
same model without it under tau minus that torque; inverse and the regressor carry it."""

from __future__ import annotations

import numpy as np
import pytest

import dyncodegen as dc
from dyncodegen.mechanism.parts import FRICTION_EPS
from helpers import states

FRICTION = {"fv": 0.3, "fc": 0.2}


@pytest.mark.parametrize("name", ["fivebar", "rrr3_elastic"])
def test_friction_is_a_torque_on_the_drives(name: str) -> None:
    plain, rough = dc.load(name), dc.load(name, params=FRICTION)
    Q, dQ, TAU, FE = states(plain, 20, seed=61)
    drives = [plain.coordinates.index(n) for n in plain.actuated]
    for k in range(20):
        w = dQ[k][drives]
        loss = FRICTION["fv"] * w + FRICTION["fc"] * np.tanh(w / FRICTION_EPS)
        want = plain.forward("lda", Q[k], dQ[k], TAU[k] - loss, FE[k])
        for meth in ("lda", "scdd"):
            got = rough.forward(meth, Q[k], dQ[k], TAU[k], FE[k])
            assert np.abs(got - want).max() <= 1e-9 * max(1.0, np.abs(want).max()), meth
        tau = rough.inverse(Q[k], dQ[k], want, FE[k])
        assert np.abs(tau - TAU[k]).max() <= 1e-8 * max(1.0, np.abs(TAU[k]).max())
        names, pi = rough.standard_parameters()
        assert pi[names.index(f"{plain.actuated[0]}.fc")] == FRICTION["fc"]
        Y, y0 = rough.regressor(Q[k], dQ[k], want, FE[k])
        assert np.abs((Y @ pi + y0)[:rough.nu] - tau).max() <= 1e-10 * max(1.0, np.abs(tau).max())


def test_friction_defaults_to_none() -> None:
    """Without fv and fc a recipe has no friction, and its build key is what it was before they existed."""
    r = dc.recipe.load_recipe("fivebar")
    assert r.parameters["fv"] == r.parameters["fc"] == 0.0
    assert "fv" not in r.canonical()["parameters"]
    assert "fv" in dc.recipe.load_recipe("fivebar", FRICTION).canonical()["parameters"]
    with pytest.raises(dc.errors.RecipeError, match="must be >= 0"):
        dc.recipe.load_recipe("fivebar", {"fc": -1.0})
