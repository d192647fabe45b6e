"""The closed mechanism's regressor (method.md section 9), every recipe, through the C: Y pi + y0 with
the recipe's standard parameters is the inverse dynamics (drive torques and elastic rows), y0 is the
load's share, and a motion the closure does not allow is refused."""

from __future__ import annotations

import numpy as np
import pytest

import dyncodegen as dc
from dyncodegen.recipe import recipe_names
from helpers import states

RECIPES = recipe_names()
_cache: dict[str, dc.runtime.Mechanism] = {}


def mech(name: str) -> dc.runtime.Mechanism:
    if name not in _cache:
        _cache[name] = dc.load(name)
    return _cache[name]


@pytest.mark.parametrize("name", RECIPES)
def test_regressor_is_the_inverse_dynamics(name: str) -> None:
    """At random workspace states, for the accelerations ``forward`` gives (elastic rows zero) and for a
    closure-consistent motion no torque makes (2 a - b, from two torque sets: elastic rows non-zero)."""
    m = mech(name)
    names, pi = m.standard_parameters()
    assert len(names) == m.npi == len(set(names)) == pi.size
    Q, dQ, TAU, FE = states(m, 20, seed=31)
    elastic_seen = 0.0
    for k in range(20):
        a = m.forward("lda", Q[k], dQ[k], TAU[k], FE[k])
        b = m.forward("lda", Q[k], dQ[k], TAU[k - 1], FE[k - 1])
        for ddq in (a, 2 * a - b):
            Y, y0 = m.regressor(Q[k], dQ[k], ddq, FE[k])
            assert Y.shape == (m.nu + m.ne, m.npi) and y0.shape == (m.nu + m.ne,)
            tau, res = m.inverse(Q[k], dQ[k], ddq, FE[k], return_residual=True)
            pred = Y @ pi + y0
            assert np.abs(pred[:m.nu] - tau).max() <= 1e-10 * max(1.0, np.abs(tau).max()), name
            if m.ne:
                assert np.abs(pred[m.nu:] - res).max() <= 1e-10 * max(1.0, np.abs(res).max()), name
                elastic_seen = max(elastic_seen, float(np.abs(res).max()))
    if m.ne:  # the second motion does load the elastic rows, so they were checked at non-zero values
        assert elastic_seen > 1e-3


@pytest.mark.parametrize("name", RECIPES)
def test_y0_is_the_loads_share(name: str) -> None:
    """The inverse dynamics is affine in f_ext: y0 = inverse(f_ext) - inverse(no load), and the
    regressor itself does not depend on the load."""
    m = mech(name)
    Q, dQ, TAU, FE = states(m, 5, seed=32)
    for k in range(5):
        ddq = m.forward("lda", Q[k], dQ[k], TAU[k], FE[k])
        Y, y0 = m.regressor(Q[k], dQ[k], ddq, FE[k])
        Y_free, y0_free = m.regressor(Q[k], dQ[k], ddq)
        assert np.array_equal(Y, Y_free) and not y0_free.any()
        t1, r1 = m.inverse(Q[k], dQ[k], ddq, FE[k], return_residual=True)
        t0, r0 = m.inverse(Q[k], dQ[k], ddq, return_residual=True)
        want = np.concatenate([t1 - t0, r1 - r0])
        assert np.abs(y0 - want).max() <= 1e-9 * max(1.0, np.abs(want).max())


def test_regressor_refuses_bad_arguments(fivebar: dc.runtime.Mechanism) -> None:
    q, dq = fivebar.assemble([2.0, 1.1], [0.3, -0.2])
    ddq = fivebar.forward("lda", q, dq, [0.5, 0.5])
    with pytest.raises(ValueError, match="ddq: expected a vector of length 4"):
        fivebar.regressor(q, dq, ddq[:3])
    with pytest.raises(ValueError, match="f_ext: expected a vector of length 2"):
        fivebar.regressor(q, dq, ddq, [1.0])
    bad = ddq.copy()
    bad[1] += 1.0  # the passive acceleration no longer matches the drives
    with pytest.raises(ValueError, match="violate the closure"):
        fivebar.regressor(q, dq, bad)
    with pytest.raises(ValueError, match="NaN|not finite|nonfinite|non-finite"):
        fivebar.regressor(q, dq * np.nan, ddq)
