"""The chapter's lagged SCDD: a fixed point at the exact accelerations, affine elsewhere."""

from __future__ import annotations

import numpy as np
import pytest

import dyncodegen as dc
from helpers import SCDD, rel_err, states


@pytest.mark.parametrize("name", SCDD)
def test_fixed_point_and_affine(name: str) -> None:
    m = dc.load(name)
    ind = [m.coordinates.index(n) for n in m.independent]
    Q, dQ, TAU, FE = states(m, 20, seed=31)
    exact = m.forward_batch("lda", Q, dQ, TAU, FE)
    back = m.forward_batch("scdd_lagged", Q, dQ, TAU, FE, DDQ_LAGGED=exact[:, ind])
    assert rel_err(back, exact) < 1e-9  # fed the exact accelerations, returns them
    rng = np.random.default_rng(32)
    for k in range(5):
        lag = exact[k, ind] + rng.normal(0, 1.0, m.ni)
        out = m.forward("scdd_lagged", Q[k], dQ[k], TAU[k], FE[k], ddq_lagged=lag)
        assert np.abs(out - exact[k]).max() > 1e-6  # fed anything else, returns something else
        A = m.lag_matrix(Q[k], dQ[k], TAU[k], FE[k])
        # affine: out = exact + A (lag - exact) on the independent coordinates
        assert rel_err(out[ind], exact[k, ind] + A @ (lag - exact[k, ind])) < 1e-8
        casadi = m.forward("scdd_lagged", Q[k], dQ[k], TAU[k], FE[k], ddq_lagged=lag, backend="casadi")
        assert rel_err(out, casadi) < 1e-12


def test_lagged_input_checked(fivebar: dc.runtime.Mechanism) -> None:
    q, dq = fivebar.assemble([2.0, 1.1], [0.0, 0.0])
    with pytest.raises(ValueError, match="ddq_lagged: scdd_lagged needs"):
        fivebar.forward("scdd_lagged", q, dq, [0, 0])
    with pytest.raises(ValueError, match="ddq_lagged: only scdd_lagged takes it"):
        fivebar.forward("lda", q, dq, [0, 0], ddq_lagged=[0, 0])
    with pytest.raises(ValueError, match="ddq_lagged: expected a vector of length 2"):
        fivebar.forward("scdd_lagged", q, dq, [0, 0], ddq_lagged=[0, 0, 0])


@pytest.mark.parametrize("m", [2, 3])
def test_force_direction_is_what_the_passive_joints_cannot_feel(m: int) -> None:
    """The chapter's lagged SCDD splits a chain's cut force along s with J_p' s = 0: the force the
    passive joints transmit without moving. At the loop's fixed point the accelerations do not depend on
    s (so the compiled checks above cannot see a wrong one); this checks it directly."""
    import casadi as ca

    from dyncodegen.methods.scdd_lagged import force_direction

    rng = np.random.default_rng(40 + m)
    for _ in range(5):
        J = rng.normal(size=(m, m - 1))
        s = np.array(ca.DM(force_direction(ca.SX(ca.DM(J)), m))).ravel()
        assert np.linalg.norm(s) > 1e-3
        assert np.abs(J.T @ s).max() <= 1e-14 * np.linalg.norm(s) * np.abs(J).max()
