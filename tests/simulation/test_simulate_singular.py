"""Near a singular configuration a simulated run either stays accurate or stops with a clear
status, and never drifts on silently.

The property, checked on every run below (``check_accurate_or_clear_stop``): the run either
completes and agrees with an independent reference, or it raises SimulationError. In that case
the message names the status and the time, and ``.partial`` holds finite rows that agree with the
reference up to the stop.

The reference is Pinocchio's constraint dynamics in a Python RK4 loop over the tree state
(``simbench.pinocchio_rk4``). It runs at HALF the step on the same zero-order-hold torques, so its
own truncation error is ~16x below the runs it checks. Angles are compared modulo 2 pi: assemble
wraps the dependent angles, Pinocchio's tree state does not.

All runs use the rigid five-bar, dt = 1e-4 s, a row every step. Singularities of the default
geometry (a = 0.1, l1 = 0.3, l2 = 0.4, so 2 a + 2 l1 = 2 l2):
- a chain stretched or folded (sin qp_i = 0): its end-point Jacobian is singular, so SCDD's
  A_i = J M^-1 J' is too. L-D'A has nothing to invert there.
- the lower arms collinear (elbows 2 l2 apart, or coincident): L-D'A's projection degenerates.
  With this geometry, elbows 2 l2 apart is the fully spread pose qa = (pi, 0), where both chains
  are also folded.

The runs:
- ``pass``: chain 1 is swept to within PASS_DELTA = 1e-4 rad of stretched and back. The torques
  come from inverse dynamics along a joint-space plan. Both methods complete. The closest approach
  is measured and asserted to lie within a few times the distance at which SCDD refuses.
- ``cross``: the same sweep, but chain 1 goes slowly THROUGH the stretch (qp_1 changes sign).
  L-D'A completes. SCDD stops with ERR_SINGULAR where the reference is within 1e-4 rad of the
  stretch.
- ``fall``: from rest under gravity, no torque. At t ~ 0.33 s the arms swing through the fully
  spread pose: SCDD stops there (ERR_SINGULAR), L-D'A passes it accurately. At t ~ 0.46 s the
  elbows meet (the arms cross). L-D'A loses accuracy there: no solve is refused, but the step no
  longer resolves the motion, and the simulator's step-resolution check stops it with
  ERR_DIVERGED before any garbage row is recorded (before that check it ran on to
  ERR_NONFINITE_OUTPUT through rows off in energy by up to 1e25).

SCDD runs in two forms: on the tree state with the default Baumgarte gains, and faithful (no
Baumgarte). The default gains (alpha = beta = 0.05 / dt) hold the closure, but at speed they leave
a velocity error against the reference: 2.4e-9 rad/s in ``pass`` and 3.8e-7 rad/s in ``fall``.
The faithful runs have 7.8e-11 and 6.0e-8 rad/s there; the latter is RK4's truncation, the same
as Pinocchio's at dt. Hence the separate tolerances below.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

import dyncodegen as dc
from dyncodegen.errors import SimulationError, StatusError
from dyncodegen.runtime.simulation import SimulationResult

ca = pytest.importorskip("casadi")
pytest.importorskip("pinocchio")
simbench = pytest.importorskip("dyncodegen.studies.simbench")
pin_fb = pytest.importorskip("dyncodegen.peers.pinocchio_fivebar")

DT = 1e-4
SINGULAR, NONFINITE_OUTPUT, DIVERGED = 3, 6, 8
PASS_DELTA = 1e-4  # rad: the plan's closest approach of chain 1 to stretched (qp_1 = 0)
CROSS_RATE = 0.05  # rad/s: how fast the plan's qp_1 goes through 0
FALL_SPREAD_END = 0.40  # s: the fall cut after the spread pose (~0.33 s), before the elbows meet (~0.46 s)
FALL_END = 0.5  # s
# Largest errors against the reference accepted per run (q in rad, dq in rad/s). Measured in
# brackets (max over the rows; x86-64, gcc -O3):
TOL: dict[str, dict[str, tuple[float, float]]] = {
    "pass": {"lda": (2e-12, 3e-11),  # [2.7e-13, 3.8e-12]
             "scdd": (1e-10, 1e-8),  # [1.6e-11, 2.4e-9]: Baumgarte's offset, the same at 1e-2 rad
             "scdd faithful": (2e-11, 5e-10)},  # [2.6e-12, 7.8e-11]; 2.9e-13, 4.0e-12 at 1e-3 rad
    "cross": {"lda": (2e-12, 3e-11),  # [3.3e-13, 4.4e-12] (through qp_1 = 0)
              "scdd": (1e-10, 1e-8),  # [6.8e-12, 2.8e-9] up to the stop
              "scdd faithful": (2e-11, 5e-10)},  # [3.1e-13, 3.1e-11] up to the stop
    # at up to 18 rad/s near the spread pose, RK4's truncation dominates: the reference at dt
    # itself differs from the one at dt/2 by 3.0e-9 rad, 6.0e-8 rad/s
    "fall": {"lda": (1e-8, 2e-7),  # [1.1e-9, 2.6e-8] to 0.40 s; 2.2e-9, 5.1e-8 to FALL_GRACE before the stop
             "scdd": (5e-9, 2e-6),  # [7.6e-10, 3.8e-7] up to the stop
             "scdd faithful": (1e-9, 5e-7)},  # [8.5e-11, 6.0e-8] up to the stop (equal to Pinocchio at dt)
}
# The rows before L-D'A's stop in the fall that are not held to the tolerance: its error grows
# from 1e-7 rad/s at 4 ms before the stop to garbage (measured: 1e-3 rad/s 0.7 ms before it).
FALL_GRACE = 50  # rows (5 ms)
VARIANTS: dict[str, tuple[str, dict[str, Any]]] = {
    "lda": ("lda", {}),
    "scdd": ("scdd", {}),  # tree state, default Baumgarte
    "scdd faithful": ("scdd", {"baumgarte": None}),  # tree state, no stabilisation
}


@dataclass
class Case:
    """A run to test: tree start state, torque table (one row per step) and the reference."""

    name: str
    q0: np.ndarray
    dq0: np.ndarray
    tau: np.ndarray
    ref: SimulationResult  # Pinocchio RK4 at dt / 2, recorded at every dt

    @property
    def n(self) -> int:
        return len(self.tau)

    def head(self, n: int) -> Case:
        """The same case cut after n steps."""
        r = self.ref
        ref = SimulationResult(r.method, r.dt, r.t[:n + 1], r.q[:n + 1], r.dq[:n + 1], r.closure_error[:n + 1])
        return Case(self.name, self.q0, self.dq0, self.tau[:n], ref)


@dataclass
class Outcome:
    """One simulated run: its rows (all, or those before the stop), the stop, errors per row."""

    res: SimulationResult
    stop: SimulationError | None
    q_err: np.ndarray
    dq_err: np.ndarray


def _angle_diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a - b| modulo 2 pi, elementwise."""
    return np.abs((a - b + np.pi) % (2 * np.pi) - np.pi)


def _reference(m: dc.runtime.Mechanism, q0: np.ndarray, dq0: np.ndarray, tau: np.ndarray) -> SimulationResult:
    """Pinocchio RK4 at half the step on the same zero-order-hold torques, a row every DT."""
    return simbench.pinocchio_rk4(m, q0, dq0, np.repeat(tau, 2, axis=0), DT / 2, 2 * len(tau), record_every=2)


def _chain1_tree(p: dict[str, float]) -> Any:
    """The closed tree coordinates (qa_1, qp_1, qa_2, qp_2) from chain 1's (qa_1, qp_1): chain 2
    reaches chain 1's tip with qp_2 > 0 (elbows outwards, the assembly the recipe uses)."""
    a, l1, l2 = p["a"], p["l1"], p["l2"]
    th, ph = ca.SX.sym("qa_1"), ca.SX.sym("qp_1")
    tip = ca.vertcat(-a + l1 * ca.cos(th) + l2 * ca.cos(th + ph), l1 * ca.sin(th) + l2 * ca.sin(th + ph))
    d = tip - ca.vertcat(a, 0.0)
    qp2 = ca.acos((ca.dot(d, d) - l1**2 - l2**2) / (2 * l1 * l2))
    qa2 = ca.atan2(d[1], d[0]) - ca.atan2(l2 * ca.sin(qp2), l1 + l2 * ca.cos(qp2))
    return ca.Function("tree", [th, ph], [ca.vertcat(th, ph, qa2, qp2)])


def _planned_case(m: dc.runtime.Mechanism, name: str, qa1: Callable[[Any], Any], qp1: Callable[[Any], Any],
                  t_end: float) -> Case:
    """Chain 1 along (qa1(t), qp1(t)), chain 2 following. The drive torques come from the model's
    inverse dynamics, sampled at mid-step to keep the zero-order hold's error second order. They
    are only the input: the reference integrates the same table."""
    assert m.coordinates == ["qa_1", "qp_1", "qa_2", "qp_2"]
    t = ca.SX.sym("t")
    q = _chain1_tree(m.params)(qa1(t), qp1(t))
    dq = ca.jacobian(q, t)
    plan = ca.Function("plan", [t], [q, dq, ca.jacobian(dq, t)])
    n = int(round(t_end / DT))
    Q, dQ, ddQ = (np.array(x).T for x in plan.map(n)((np.arange(n) + 0.5) * DT))
    tau = np.array([m.inverse(Q[k], dQ[k], ddQ[k]) for k in range(n)])
    q0, dq0 = (np.array(x).ravel() for x in plan(0.0)[:2])
    qa, dqa = m.assemble(q0[[0, 2]], dq0[[0, 2]])  # the plan's start is the recipe's assembly
    assert np.abs(qa - q0).max() < 1e-12 and np.abs(dqa - dq0).max() < 1e-12
    return Case(name, q0, dq0, tau, _reference(m, q0, dq0, tau))


@pytest.fixture(scope="module")
def pass_case(fivebar: dc.runtime.Mechanism) -> Case:
    """0.2 s: qa_1 from 1.1 rad at 1 rad/s; qp_1 = -(PASS_DELTA + 30 (t - 0.1)^2) from -0.3 rad, nearest
    the stretch at t = 0.1 s while qa_1 still turns (joint rates up to 8.5 rad/s)."""
    return _planned_case(fivebar, "pass", lambda t: 1.1 + t, lambda t: -(PASS_DELTA + 30.0 * (t - 0.1) ** 2), 0.2)


@pytest.fixture(scope="module")
def cross_case(fivebar: dc.runtime.Mechanism) -> Case:
    """0.12 s: qp_1 = -v (0.1 - t) - c (0.1 - t)^3 from -0.3 rad through 0 at t = 0.1 s at v = CROSS_RATE."""
    c = (0.3 - CROSS_RATE * 0.1) / 0.1**3
    return _planned_case(fivebar, "cross", lambda t: 1.1 + t,
                         lambda t: -CROSS_RATE * (0.1 - t) - c * (0.1 - t) ** 3, 0.12)


@pytest.fixture(scope="module")
def fall_case(fivebar: dc.runtime.Mechanism) -> Case:
    """FALL_END s from rest at qa = (2.0, 1.1) under gravity, no torque."""
    q0, dq0 = fivebar.assemble([2.0, 1.1], [0.0, 0.0])
    tau = np.zeros((int(round(FALL_END / DT)), 2))
    return Case("fall", q0, dq0, tau, _reference(fivebar, q0, dq0, tau))


def simulate(m: dc.runtime.Mechanism, case: Case, variant: str) -> Outcome:
    """The case through Mechanism.simulate, its rows compared with the reference."""
    method, kw = VARIANTS[variant]
    try:
        res, stop = m.simulate(method, case.q0[[0, 2]], case.dq0[[0, 2]], case.tau, case.n * DT, DT, **kw), None
    except SimulationError as exc:
        assert exc.partial is not None, exc
        res, stop = exc.partial, exc
    k = len(res.t)
    q_err = _angle_diff(res.q, case.ref.q[:k]).max(axis=1)
    return Outcome(res, stop, q_err, np.abs(res.dq - case.ref.dq[:k]).max(axis=1))


def check_accurate_or_clear_stop(m: dc.runtime.Mechanism, out: Outcome, case: Case, variant: str,
                                 grace: int = 0) -> None:
    """Completed and within TOL of the reference, or stopped with the status and the time in the
    message and finite rows within TOL up to the stop (except the last ``grace`` rows)."""
    tol_q, tol_dq = TOL[case.name][variant]
    what = f"{case.name}, {variant}"
    rows = len(out.res.t)
    if out.stop is None:
        assert rows == case.n + 1, what
    else:
        e = out.stop
        doc = {s["code"]: s["doc"] for s in m.description["statuses"]}[e.status]
        msg = str(e)
        assert doc in msg, f"{what}: the message does not name status {e.status} ({doc!r}): {msg}"
        when = re.search(r"in step (\d+) \(from t = ([0-9.e+-]+) s\)", msg)
        assert when is not None, f"{what}: no step and time in {msg!r}"
        assert int(when.group(1)) == e.step and e.time == pytest.approx(e.step * DT)
        assert float(when.group(2)) == pytest.approx(e.time, rel=1e-5)
        assert rows == e.step and np.all(np.isfinite(out.res.q)) and np.all(np.isfinite(out.res.dq)), what
    held = slice(0, max(rows - grace, 0))
    worst_q, worst_dq = out.q_err[held].max(), out.dq_err[held].max()
    assert worst_q <= tol_q and worst_dq <= tol_dq, (
        f"{what}: {'completed' if out.stop is None else 'stopped'} with errors q {worst_q:.2e} rad "
        f"(tol {tol_q:.0e}), dq {worst_dq:.2e} rad/s (tol {tol_dq:.0e}) against the reference")


def _refusal_distance(m: dc.runtime.Mechanism, qa1: float) -> float:
    """The largest |qp_1| at which forward_scdd refuses (ERR_SINGULAR) the closed pose with this
    qa_1 at rest, on a log grid from 1e-3 down to 1e-6 rad."""
    tree = _chain1_tree(m.params)
    refused = []
    for eps in np.logspace(-3, -6, 61):
        q = np.array(tree(qa1, -eps)).ravel()
        try:
            m.forward("scdd", q, np.zeros(4), np.zeros(2))
        except StatusError as exc:
            assert exc.status == SINGULAR, exc
            refused.append(eps)
    assert refused, "forward_scdd refused none of the poses down to 1e-6 rad from stretched"
    return float(max(refused))


def _chain1_jacobian_cond(p: dict[str, float], q: np.ndarray) -> float:
    """Condition number of chain 1's tip Jacobian d tip / d (qa_1, qp_1) (geometry only)."""
    l1, l2, th, th12 = p["l1"], p["l2"], q[0], q[0] + q[1]
    J = np.array([[-l1 * np.sin(th) - l2 * np.sin(th12), -l2 * np.sin(th12)],
                  [l1 * np.cos(th) + l2 * np.cos(th12), l2 * np.cos(th12)]])
    return float(np.linalg.cond(J))


def _elbow_distance(p: dict[str, float], q: np.ndarray) -> np.ndarray:
    """Distance between the elbows, per row of tree states: 2 l2 or 0 where the lower arms are collinear."""
    q = np.atleast_2d(q)
    e1 = np.stack([-p["a"] + p["l1"] * np.cos(q[:, 0]), p["l1"] * np.sin(q[:, 0])], axis=1)
    e2 = np.stack([p["a"] + p["l1"] * np.cos(q[:, 2]), p["l1"] * np.sin(q[:, 2])], axis=1)
    return np.linalg.norm(e2 - e1, axis=1)


def _lower_arm_margin(p: dict[str, float], q: np.ndarray) -> np.ndarray:
    """2 l2 minus the elbow distance, per row: 0 where the lower arms are collinear and spread."""
    return 2 * p["l2"] - _elbow_distance(p, q)


# -- passing close to the stretch ---------------------------------------------------------------

@pytest.mark.parametrize("variant", list(VARIANTS))
def test_pass_near_the_stretch_completes_accurately(fivebar: dc.runtime.Mechanism, pass_case: Case,
                                                   variant: str) -> None:
    out = simulate(fivebar, pass_case, variant)
    check_accurate_or_clear_stop(fivebar, out, pass_case, variant)
    assert out.stop is None, f"{variant} stopped passing {PASS_DELTA} rad from the stretch: {out.stop}"
    assert np.abs(out.res.q[:, 1]).min() < 1.5 * PASS_DELTA  # this run itself came that close


def test_the_pass_comes_within_a_few_times_the_refusal_distance(fivebar: dc.runtime.Mechanism,
                                                                pass_case: Case) -> None:
    """The closest approach of the simulated motion (not of the plan) is measured three ways:
    |qp_1|, the distance at which SCDD refuses at that pose, and the condition number of chain 1's
    tip Jacobian. Measured: 9.99e-5 rad, refusal from 5.0e-5 rad, cond 5.4e4."""
    out = simulate(fivebar, pass_case, "lda")
    i = int(np.argmin(np.abs(out.res.q[:, 1])))
    closest, q = abs(out.res.q[i, 1]), out.res.q[i]
    assert 0.9 * PASS_DELTA < closest < 1.5 * PASS_DELTA and out.res.q[:, 1].max() < 0  # near, not through
    assert out.res.t[i] == pytest.approx(0.1, abs=2e-3)
    refused = _refusal_distance(fivebar, float(q[0]))
    assert closest < 4 * refused, f"closest approach {closest:.2e} rad, SCDD refuses below {refused:.2e} rad"
    assert _chain1_jacobian_cond(fivebar.params, q) > 2e4
    # and the scdd run is still accurate there, at the closest row itself
    s = simulate(fivebar, pass_case, "scdd faithful")
    assert s.q_err[i] <= TOL["pass"]["scdd faithful"][0] and s.dq_err[i] <= TOL["pass"]["scdd faithful"][1]


# -- going through the stretch ------------------------------------------------------------------

def test_lda_goes_through_the_stretch(fivebar: dc.runtime.Mechanism, cross_case: Case) -> None:
    out = simulate(fivebar, cross_case, "lda")
    check_accurate_or_clear_stop(fivebar, out, cross_case, "lda")
    assert out.stop is None
    qp1 = out.res.q[:, 1]
    assert qp1[0] < 0 < qp1[-1] and np.abs(qp1).min() < 1e-5  # through qp_1 = 0, not around it


@pytest.mark.parametrize("variant", ["scdd", "scdd faithful"])
def test_scdd_stops_at_the_stretch_with_a_clear_status(fivebar: dc.runtime.Mechanism, cross_case: Case,
                                                       variant: str) -> None:
    out = simulate(fivebar, cross_case, variant)
    check_accurate_or_clear_stop(fivebar, out, cross_case, variant)
    e = out.stop
    assert e is not None and e.status == SINGULAR and "singular" in str(e), e
    # it stopped at the stretch, not before: the reference's chain 1 is within 1e-4 rad of it there
    # (measured 6.0e-5 rad at t = 0.0988 s)
    assert abs(cross_case.ref.q[e.step, 1]) < 1e-4


# -- falling through the spread pose into the crossed arms -------------------------------------

def test_fall_lda_passes_the_spread_pose(fivebar: dc.runtime.Mechanism, fall_case: Case) -> None:
    """The arms swing through the fully spread pose: L-D'A passes it accurately. Measured closest
    approach: the elbows 3.8e-4 m short of 2 l2, so each lower arm is 0.031 rad from collinear."""
    case = fall_case.head(int(round(FALL_SPREAD_END / DT)))
    out = simulate(fivebar, case, "lda")
    check_accurate_or_clear_stop(fivebar, out, case, "lda")
    assert out.stop is None
    assert _lower_arm_margin(fivebar.params, out.res.q).min() < 1e-3
    ref_e = pin_fb.PinFivebar(fivebar.params)
    e0 = ref_e.energy(case.q0, case.dq0)
    drift = max(abs(ref_e.energy(q, dq) - e0) for q, dq in zip(out.res.q, out.res.dq, strict=True))
    assert drift < 1e-8 * abs(e0)  # no torque, no damping: energy is conserved (measured 5.1e-8 J of 15.4 J)


@pytest.mark.parametrize("variant", ["scdd", "scdd faithful"])
def test_fall_scdd_stops_at_the_spread_pose(fivebar: dc.runtime.Mechanism, fall_case: Case, variant: str) -> None:
    """At the spread pose both chains fold (sin qp_i -> 0): SCDD stops there with ERR_SINGULAR."""
    out = simulate(fivebar, fall_case, variant)
    check_accurate_or_clear_stop(fivebar, out, fall_case, variant)
    e = out.stop
    assert e is not None and e.status == SINGULAR and "singular" in str(e), e
    q = fall_case.ref.q[e.step]  # measured at t = 0.3294 s: margin 4.4e-4 m, |sin qp| 0.036, 7e-4
    assert _lower_arm_margin(fivebar.params, q)[0] < 1e-3 and np.abs(np.sin(q[[1, 3]])).max() < 0.1


def test_fall_lda_stops_where_the_elbows_meet(fivebar: dc.runtime.Mechanism, fall_case: Case) -> None:
    """After the spread pose the arms cross and the elbows meet (the lower arms collinear again,
    L-D'A's singularity). The reference goes through: Pinocchio's tree state conserves energy to
    3e-10 there. L-D'A stops with a status and the time, within ~0.5 ms of the meeting. Its rows
    are accurate up to a few ms before the stop. Measured: the reference's elbows are closest
    (8.9e-5 m) at 0.4643 s; L-D'A stops in step 4646 (0.4646 s) with ERR_NONFINITE_OUTPUT, the
    reference's elbows then 1.5e-3 m apart; with the step-resolution check it stops a few steps
    earlier with ERR_DIVERGED."""
    out = simulate(fivebar, fall_case, "lda")
    check_accurate_or_clear_stop(fivebar, out, fall_case, "lda", grace=FALL_GRACE)
    e = out.stop
    assert e is not None and e.status in (SINGULAR, NONFINITE_OUTPUT, DIVERGED), e
    assert _elbow_distance(fivebar.params, fall_case.ref.q[e.step])[0] < 5e-3


def test_fall_lda_rows_before_the_stop_are_physical(fivebar: dc.runtime.Mechanism, fall_case: Case) -> None:
    """With no torque and no damping, every row a run records must conserve energy (Pinocchio's, an
    independent model), measured against the largest kinetic energy of the fall (22 J; the total holds
    gravity's arbitrary datum). Rows up to 5 ms before the stop: to 1e-8 (measured 2.6e-9). The last rows
    approach the meeting elbows, where the step no longer resolves the motion: to 1e-2 (measured 1.4e-3
    in the last one), and a step that cannot be taken accurately stops the run instead of being recorded
    (before that check garbage rows were off by up to 1e25)."""
    out = simulate(fivebar, fall_case, "lda")
    ref_e = pin_fb.PinFivebar(fivebar.params)
    e0 = ref_e.energy(fall_case.q0, fall_case.dq0)
    kin = max(fivebar.energy(q, dq)[0] for q, dq in zip(fall_case.ref.q, fall_case.ref.dq, strict=True))
    off = np.array([abs(ref_e.energy(q, dq) - e0) / kin for q, dq in zip(out.res.q, out.res.dq, strict=True)])
    calm = len(off) - int(round(5e-3 / DT))
    assert kin > 10.0 and calm > len(off) // 2
    assert off[:calm].max() < 1e-8, f"a recorded row is off in energy by {off[:calm].max():.1e} of the kinetic"
    assert off.max() < 1e-2, f"a recorded row near the stop is off in energy by {off.max():.1e} of the kinetic"
