"""Near a singular pose a method either stays accurate or returns ERR_SINGULAR, never
inaccurate numbers. Two singularities of the five-bar:
- the two lower arms aligned (elbows 2*l2 apart): L-D'A's drive-coordinate projection and
  its mass matrix degenerate; exact SCDD does not invert anything singular there;
- a chain stretched (qp_i = 0): that chain's end-point Jacobian is singular, so SCDD's
  A_i = J M^-1 J' is; L-D'A is unaffected.
States are made with numpy and Pinocchio only, and compared with Pinocchio's solution."""

from __future__ import annotations

import numpy as np
import pytest

import dyncodegen as dc
from dyncodegen.errors import StatusError
from helpers import rel_err

pin_fb = pytest.importorskip("dyncodegen.peers.pinocchio_fivebar")
brentq = pytest.importorskip("scipy.optimize").brentq
SINGULAR = 3
ACCURACY = 1e-7  # what the header promises for an accepted state near a singularity


def _u(t: float) -> np.ndarray:
    return np.array([np.cos(t), np.sin(t)])


def _consistent_rates(ref: object, q: np.ndarray) -> np.ndarray:
    """Rates in the null space of Pinocchio's closure Jacobian."""
    ns = np.linalg.svd(ref.closure_jacobian(q))[2][-2:]
    return ns.T @ np.array([0.7, -0.4])


def _outcome(m: dc.runtime.Mechanism, method: str, q: np.ndarray, dq: np.ndarray, tau: np.ndarray,
             want: np.ndarray) -> float | None:
    """Relative error against the reference, or None when the method refused (ERR_SINGULAR)."""
    try:
        return rel_err(m.forward(method, q, dq, tau), want)
    except StatusError as exc:
        assert exc.status == SINGULAR, exc
        return None


@pytest.fixture(scope="module")
def short_arms() -> dc.runtime.Mechanism:
    """l2 = 0.35 m so the elbows can be 2*l2 apart inside the drives' range."""
    return dc.load("fivebar", params={"l2": 0.35})


def aligned_state(m: dc.runtime.Mechanism, ref: object, gap: float) -> tuple[np.ndarray, np.ndarray]:
    """Elbows (1 - gap) * 2*l2 apart: the lower arms nearly aligned."""
    p = m.params

    def dist(qa2: float) -> float:
        e1 = np.array([-p["a"], 0.0]) + p["l1"] * _u(2.4)
        e2 = np.array([p["a"], 0.0]) + p["l1"] * _u(qa2)
        return float(np.linalg.norm(e2 - e1) - 2 * p["l2"] * (1 - gap))

    qa2 = brentq(dist, -0.5, 1.2, xtol=1e-15)
    q, _ = ref.assemble(np.array([2.4, qa2]), dqa=np.zeros(2))
    return q, _consistent_rates(ref, q)


def stretched_state(m: dc.runtime.Mechanism, ref: object, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """Chain 1 stretched up to qp_1 = -eps; chain 2 reaches the same point elbow-out."""
    p = m.params
    a, l1, l2 = p["a"], p["l1"], p["l2"]
    x = np.array([-a, 0.0]) + l1 * _u(1.3) + l2 * _u(1.3 - eps)
    d = x - np.array([a, 0.0])
    qp2 = np.arccos((d @ d - l1**2 - l2**2) / (2 * l1 * l2))
    qa2 = np.arctan2(d[1], d[0]) - np.arctan2(l2 * np.sin(qp2), l1 + l2 * np.cos(qp2))
    q = np.array([1.3, -eps, qa2, qp2])
    t1, t2 = ref.tips(q)
    assert np.linalg.norm(t1 - t2) < 1e-14
    return q, _consistent_rates(ref, q)


def test_aligned_lower_arms(short_arms: dc.runtime.Mechanism) -> None:
    m = short_arms
    ref = pin_fb.PinFivebar(m.params)
    tau = np.array([0.5, -0.3])
    q, dq = aligned_state(m, ref, 1e-6)
    want = ref.forward(q, dq, tau)
    assert _outcome(m, "lda", q, dq, tau, want) < 1e-9  # close, still accurate: not stopped
    q, dq = aligned_state(m, ref, 1e-12)
    want = ref.forward(q, dq, tau)
    assert _outcome(m, "lda", q, dq, tau, want) is None  # would lose ~7 digits: refused
    assert _outcome(m, "scdd", q, dq, tau, want) < 1e-9  # nothing singular for SCDD here


def test_stretched_chain(fivebar: dc.runtime.Mechanism) -> None:
    m = fivebar
    ref = pin_fb.PinFivebar(m.params)
    tau = np.array([0.5, -0.3])
    q, dq = stretched_state(m, ref, 1e-3)
    want = ref.forward(q, dq, tau)
    assert _outcome(m, "scdd", q, dq, tau, want) < 1e-9
    q, dq = stretched_state(m, ref, 1e-7)
    want = ref.forward(q, dq, tau)
    assert _outcome(m, "scdd", q, dq, tau, want) is None
    assert _outcome(m, "lda", q, dq, tau, want) < 1e-9  # nothing singular for L-D'A here


@pytest.mark.parametrize("kind", ["aligned", "stretched"])
def test_approach_never_silently_inaccurate(kind: str, fivebar: dc.runtime.Mechanism,
                                            short_arms: dc.runtime.Mechanism) -> None:
    """Walking towards the singular pose, every accepted result is within ACCURACY, and the
    method that meets the singularity does refuse before the end."""
    m = short_arms if kind == "aligned" else fivebar
    ref = pin_fb.PinFivebar(m.params)
    tau = np.array([0.5, -0.3])
    refused = {"lda": False, "scdd": False}
    for e in np.logspace(-2, -14, 25):
        q, dq = aligned_state(m, ref, e) if kind == "aligned" else stretched_state(m, ref, e)
        want = ref.forward(q, dq, tau)
        for method in ("lda", "scdd"):
            err = _outcome(m, method, q, dq, tau, want)
            if err is None:
                refused[method] = True
            else:
                assert err < ACCURACY, f"{kind}, {method}, distance {e:.1e}: accepted with error {err:.1e}"
    assert refused["lda" if kind == "aligned" else "scdd"]


@pytest.mark.parametrize("bad", [0, 3, 4, 6])
def test_batch_reports_the_singular_state(bad: int, fivebar: dc.runtime.Mechanism) -> None:
    """A batch (run two states at a time) stops at the refused state and names its index."""
    m = fivebar
    ref = pin_fb.PinFivebar(m.params)
    good, gdq = stretched_state(m, ref, 1e-2)
    sing, sdq = stretched_state(m, ref, 1e-9)
    Q = np.tile(good, (7, 1))
    dQ = np.tile(gdq, (7, 1))
    Q[bad], dQ[bad] = sing, sdq
    with pytest.raises(StatusError) as exc:
        m.forward_batch("scdd", Q, dQ, np.zeros((7, 2)))
    assert exc.value.status == SINGULAR and exc.value.index == bad
