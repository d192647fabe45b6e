"""Both methods against an independent engine: a five-bar built by hand in Pinocchio."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import rel_err, states

pytestmark = [pytest.mark.pin]

pin_fb = pytest.importorskip("dyncodegen.peers.pinocchio_fivebar")

N = 121  # odd: the batch runs pairs of states, then a single one


@pytest.mark.parametrize("variant", ["fivebar", "fivebar_elastic"])
@pytest.mark.parametrize("method", ["lda", "scdd"])
def test_forward_matches_pinocchio(variant: str, method: str, request: pytest.FixtureRequest) -> None:
    """At 120 random assembled states, max relative error <= 1e-9 (C and batch paths)."""
    m = request.getfixturevalue(variant)
    ref = pin_fb.PinFivebar(m.params, elastic=bool(m.elastic))
    Q, dQ, TAU, FE = states(m, N, seed=1)
    batch = m.forward_batch(method, Q, dQ, TAU, FE)
    worst = 0.0
    for k in range(N):
        want = ref.forward(Q[k], dQ[k], TAU[k], FE[k])
        got = m.forward(method, Q[k], dQ[k], TAU[k], FE[k])
        worst = max(worst, rel_err(got, want), rel_err(batch[k], want))
    assert worst <= 1e-9, f"{variant}/{method}: max relative error {worst:.3e}"


@pytest.mark.parametrize("variant", ["fivebar", "fivebar_elastic"])
def test_assemble_closes_the_loop_in_pinocchio(variant: str, request: pytest.FixtureRequest) -> None:
    """Our assembled states put Pinocchio's two tips together, elbows outwards, with
    consistent velocities (the closure Jacobian times dq is zero)."""
    m = request.getfixturevalue(variant)
    ref = pin_fb.PinFivebar(m.params, elastic=bool(m.elastic))
    Q, dQ, _, _ = states(m, 30, seed=2)
    names = m.coordinates
    for q, dq in zip(Q, dQ, strict=True):
        t1, t2 = ref.tips(q)
        assert np.linalg.norm(t1 - t2) < 1e-12
        assert np.abs(ref.closure_jacobian(q) @ dq).max() < 1e-12
        assert q[names.index("qp_1")] < 0 < q[names.index("qp_2")]
        assert m.closure_error(q) < 1e-12


@pytest.mark.parametrize("variant", ["fivebar", "fivebar_elastic"])
def test_cut_forces_balance_the_end_effector(variant: str, request: pytest.FixtureRequest) -> None:
    """Newton on the end-effector point: me * a = f_ext + sum of cut forces - me g, with the
    point's acceleration taken from Pinocchio; both methods give the same forces."""
    m = request.getfixturevalue(variant)
    ref = pin_fb.PinFivebar(m.params, elastic=bool(m.elastic))
    Q, dQ, TAU, FE = states(m, 20, seed=3)
    me, g = m.params["me"], m.params["g"]
    for k in range(20):
        ddq, fl = m.forward("lda", Q[k], dQ[k], TAU[k], FE[k], return_forces=True)
        _, fs = m.forward("scdd", Q[k], dQ[k], TAU[k], FE[k], return_forces=True)
        h = 1e-4
        q0, v0 = Q[k], dQ[k]
        pts = [ref.tips(q0 + t * v0 + 0.5 * t * t * ddq)[0] for t in (h, 0.0, -h)]
        acc = (pts[0] - 2 * pts[1] + pts[2]) / h**2
        total = FE[k] + fl[:2] + fl[2:] + np.array([0.0, -me * g])
        assert np.allclose(me * acc, total, rtol=0, atol=1e-3 * max(1.0, np.abs(total).max()))
        assert rel_err(fs, fl) < 1e-9
