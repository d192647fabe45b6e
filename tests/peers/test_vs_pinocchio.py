"""Both methods against an independent engine: a five-bar built by hand in Pinocchio."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import rel_err, states

pytestmark = [pytest.mark.pin]

pin = pytest.importorskip("pinocchio")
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
def test_cut_forces_are_pinocchios_and_balance_the_end_effector(variant: str, request: pytest.FixtureRequest) -> None:
    """Chain 2's cut force is Pinocchio's loop-closure multiplier (data.lambda_c: the force on the constraint's
    first placement, chain 1's tip, in that placement's axes, rotated here to the world); chain 1's closes
    Newton's law on the end-effector point, me a = f_ext + f_1 + f_2 - me g, with a, the point's acceleration,
    from Pinocchio's kinematics (classical acceleration of the tip frame). Both to 1e-9 of the forces: a
    force of the wrong chain, sign or frame, or a dropped gravity or load term, is off by O(1)."""
    m = request.getfixturevalue(variant)
    ref = pin_fb.PinFivebar(m.params, elastic=bool(m.elastic))
    Q, dQ, TAU, FE = states(m, 20, seed=3)
    me, g = m.params["me"], m.params["g"]
    cm = ref.constraint_models[0]
    for k in range(20):
        ddq, fl = m.forward("lda", Q[k], dQ[k], TAU[k], FE[k], return_forces=True)
        _, fs = m.forward("scdd", Q[k], dQ[k], TAU[k], FE[k], return_forces=True)
        assert rel_err(fs, fl) < 1e-9
        ref.forward(Q[k], dQ[k], TAU[k], FE[k])
        lam = np.array(ref.data.lambda_c)
        qp, vp = ref.to_pin(Q[k], dQ[k])
        ap = np.zeros(ref.model.nv)
        ap[ref.idx] = ddq
        pin.forwardKinematics(ref.model, ref.data, qp, vp, ap)
        pin.updateFramePlacements(ref.model, ref.data)
        R1 = (ref.data.oMi[cm.joint1_id] * cm.joint1_placement).rotation
        scale = max(1.0, np.abs(fl).max())
        assert np.abs(fl[2:] - (R1 @ lam)[:2]).max() < 1e-9 * scale, (k, fl[2:], (R1 @ lam)[:2])
        acc = pin.getFrameClassicalAcceleration(ref.model, ref.data, ref.tip_frames[0],
                                                pin.ReferenceFrame.LOCAL_WORLD_ALIGNED).linear[:2]
        total = FE[k] + fl[:2] + fl[2:] + np.array([0.0, -me * g])
        assert np.abs(me * acc - total).max() < 1e-9 * scale, (k, me * acc, total)
