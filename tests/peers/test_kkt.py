"""kkt, the constraint-space method (docs/method.md section 5), through the C: against Pinocchio's
constraint dynamics at random workspace states of every recipe, and at the poses where lda or scdd refuse.

The singular poses are built here from the five-bar's documented geometry (docs/mechanisms.md: bases at
(-a, 0) and (a, 0), upper arms l1 at angle qa_i, lower arms l2 at qa_i + qp_i) and checked closed by the
hand-built Pinocchio five-bar (``peers/pinocchio_fivebar.py``), which is also the reference there:
- chain 1 exactly stretched (qp_1 = 0) and exactly folded (qp_1 = pi): its Jacobian J_1 is singular, so
  scdd's J_1 M^-1 J_1' is, and scdd refuses with ERR_SINGULAR;
- the elbows on top of each other (cos qa_1 = a / l1, qa_2 = pi - qa_1), where the lower arms are collinear:
  the five-bar's parallel singularity, where lda's passive block is singular and lda refuses; and 1e-6 rad
  from it, where lda still answers with a condition near 1e7.
The rates there lie in the null space of the closure Jacobian (the reference's closed-form one).
"""

from __future__ import annotations

import numpy as np
import pytest

import dyncodegen as dc
from dyncodegen.errors import StatusError
from helpers import CLOSED, rel_err, states

pytestmark = [pytest.mark.pin]
pytest.importorskip("pinocchio")
pin_fb = pytest.importorskip("dyncodegen.peers.pinocchio_fivebar")

TOL = 1e-9  # relative (helpers.rel_err), the issue's


@pytest.mark.parametrize("name", CLOSED)
def test_kkt_matches_pinocchio_at_random_states(name: str) -> None:
    """Tree accelerations at 30 random assembled states (drive torques and loads random too)."""
    m = dc.load(name)
    ref = m.to_pinocchio()
    Q, dQ, TAU, FE = states(m, 30, seed=41)
    worst = max(rel_err(m.forward("kkt", Q[k], dQ[k], TAU[k], FE[k]), ref.forward(Q[k], dQ[k], TAU[k], FE[k]))
                for k in range(len(Q)))
    assert worst <= TOL, f"{name}: {worst:.2e}"


def _unit(angle: float) -> np.ndarray:
    return np.array([np.cos(angle), np.sin(angle)])


def _tree_from_elbows(p: dict, qa1: float, qa2: float, left: bool = True) -> np.ndarray:
    """(qa_1, qp_1, qa_2, qp_2) with the tip where the lower arms' circles about the elbows meet, on the left
    of elbow 1 -> elbow 2 (``left``) or on its right."""
    e1 = np.array([-p["a"], 0.0]) + p["l1"] * _unit(qa1)
    e2 = np.array([p["a"], 0.0]) + p["l1"] * _unit(qa2)
    chord = e2 - e1
    d = float(np.hypot(*chord))
    normal = np.array([-chord[1], chord[0]]) / d * (1.0 if left else -1.0)
    tip = 0.5 * (e1 + e2) + np.sqrt(p["l2"] ** 2 - 0.25 * d * d) * normal
    return np.array([qa1, np.arctan2(*(tip - e1)[::-1]) - qa1, qa2, np.arctan2(*(tip - e2)[::-1]) - qa2])


def _tree_from_chain1(p: dict, qa1: float, qp1: float) -> np.ndarray:
    """(qa_1, qp_1, qa_2, qp_2) with chain 1 as given and chain 2 reaching its tip, elbow outwards."""
    tip = np.array([-p["a"], 0.0]) + p["l1"] * _unit(qa1) + p["l2"] * _unit(qa1 + qp1)
    d = tip - np.array([p["a"], 0.0])
    qp2 = np.arccos((d @ d - p["l1"] ** 2 - p["l2"] ** 2) / (2 * p["l1"] * p["l2"]))
    qa2 = np.arctan2(d[1], d[0]) - np.arctan2(p["l2"] * np.sin(qp2), p["l1"] + p["l2"] * np.cos(qp2))
    return np.array([qa1, qp1, qa2, qp2])


def _singular_poses(p: dict) -> dict[str, np.ndarray]:
    qa1 = float(np.arccos(p["a"] / p["l1"]))
    return {"stretched": _tree_from_chain1(p, 1.3, 0.0), "folded": _tree_from_chain1(p, -1.0, np.pi),
            "parallel": _tree_from_elbows(p, qa1, np.pi - qa1),
            "1e-6 rad from parallel": _tree_from_elbows(p, qa1, np.pi - qa1 + 1e-6)}


@pytest.mark.parametrize("pose", ["stretched", "folded", "parallel", "1e-6 rad from parallel"])
def test_kkt_at_the_five_bars_singular_poses(pose: str) -> None:
    m = dc.load("fivebar")
    ref = pin_fb.PinFivebar(m.params)
    assert ref.names == m.coordinates
    q = _singular_poses(m.params)[pose]
    t1, t2 = ref.tips(q)
    assert np.abs(t1 - t2).max() < 1e-12  # closed
    rng = np.random.default_rng(5)
    null = np.linalg.svd(ref.closure_jacobian(q))[2][2:]  # the closure's tangent space
    worst = 0.0
    for _ in range(5):
        dq = 2.0 * rng.normal(size=2) @ null
        tau, fe = rng.normal(0.0, 2.0, 2), rng.normal(0.0, 5.0, 2)
        want = ref.forward(q, dq, tau, fe)
        worst = max(worst, rel_err(m.forward("kkt", q, dq, tau, fe), want))
    assert worst <= TOL, f"{pose}: {worst:.2e}"
    refuses = {"stretched": "scdd", "folded": "scdd", "parallel": "lda"}.get(pose)
    if refuses:  # the method that inverts what this pose makes singular
        with pytest.raises(StatusError) as exc:
            m.forward(refuses, q, dq, tau, fe)
        assert exc.value.status == m.status["ERR_SINGULAR"]
    est = m.conditioning(q)
    assert est["kkt"][0] < 100  # regular at both kinds
    if pose == "1e-6 rad from parallel":  # lda still answers, but its block is near singular
        assert est["lda"][0] > 1e5


def test_conditioning_reports_what_each_method_inverts() -> None:
    """Mechanism.conditioning: one entry per method that inverts something (none on a serial arm, no scdd
    where loops close inside a chain); kkt's estimate of C M^-1 C' is a lower bound of its 2-norm condition
    number, here built from the hand-built five-bar's closure Jacobian and Pinocchio's mass matrix (crba),
    and it is huge at the spread pose, where C loses rank."""
    import pinocchio as pin

    assert dc.load("arm2").conditioning(np.zeros(2)) == {}
    leg = dc.load("pantograph")
    assert sorted(leg.conditioning(leg.assemble(leg.home, np.zeros(2))[0])) == ["kkt", "lda"]
    m = dc.load("fivebar")
    ref = pin_fb.PinFivebar(m.params)
    Q, _, _, _ = states(m, 10, seed=43)
    for q in [*Q, _singular_poses(m.params)["stretched"]]:
        est = m.conditioning(q)
        assert [len(est[k]) for k in ("lda", "scdd", "kkt")] == [1, 2, 1]
        qp, _ = ref.to_pin(q)
        M = pin.crba(ref.model, ref.data, qp)
        M = np.triu(M) + np.triu(M, 1).T
        M = M[np.ix_(ref.idx, ref.idx)]
        C = ref.closure_jacobian(q)
        A = C @ np.linalg.solve(M, C.T)
        assert 1.0 <= est["kkt"][0] <= np.linalg.cond(A) * (1 + 1e-9)
    spread = np.array([np.pi, np.pi, 0.0, np.pi])  # both chains folded onto the x axis, tips at the origin
    assert m.conditioning(spread)["kkt"][0] > 1e9
