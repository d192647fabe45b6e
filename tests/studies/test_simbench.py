"""The simulation benchmark's peers agree with our C RK4 on the rigid five-bar scenario.

Tolerances are measured figures with margin (mujoco 4.0.1, pin 4.1.0): ours vs the Pinocchio
tree-state RK4 loop 2e-13 (q) / 7e-13 (dq) at 1 s; MuJoCo vs ours 4e-10 (q) / 5e-7 (dq) over the
run, closure error 7e-11 m; MuJoCo's accelerations within 1.2e-4 relative of ours at assembled
states (the soft connect constraint). No test asserts on wall time.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

pytest.importorskip("pinocchio")
pytest.importorskip("mujoco")

import dyncodegen as dc  # noqa: E402
from dyncodegen.peers.mujoco_fivebar import MujocoFivebar  # noqa: E402
from dyncodegen.studies import simbench, trajectory  # noqa: E402

pytestmark = [pytest.mark.study]

REC = 100  # record every 10 ms


@pytest.fixture(scope="module")
def setup() -> dict[str, Any]:
    mech = dc.load("fivebar")
    q0i, dq0i, tau, dt, n = simbench.scenario(mech)
    q0, dq0 = mech.assemble(q0i, dq0i)
    ours = mech.simulate("lda", q0i, dq0i, tau, n * dt, dt, record_every=REC)
    return {"mech": mech, "q0": q0, "dq0": dq0, "tau": tau, "dt": dt, "n": n, "ours": ours,
            "mj": MujocoFivebar.from_mechanism(mech, dt)}


def _at(res: Any, tc: float) -> int:
    i = int(np.argmin(np.abs(res.t - tc)))
    assert abs(res.t[i] - tc) < 1e-12
    return i


def test_scenario(setup: dict[str, Any]) -> None:
    s = setup
    assert s["tau"].shape == (10_000, 2) and s["dt"] == 1e-4 and s["n"] == 10_000
    assert np.all(s["dq0"] == 0.0)
    x0 = trajectory.end_effector(s["mech"], s["q0"][None])[0]
    assert np.allclose(x0, simbench.P_A, atol=1e-12)


def test_pinocchio_rk4_agrees_with_ours(setup: dict[str, Any]) -> None:
    """Acceptance check: the same trajectory to 1e-9 at 0.3 s and 1 s (measured 2e-13 / 7e-13),
    although ours integrates the independent state and the Pinocchio loop the tree state."""
    s = setup
    pino = simbench.pinocchio_rk4(s["mech"], s["q0"], s["dq0"], s["tau"], s["dt"], s["n"], REC)
    ours = s["ours"]
    assert np.array_equal(pino.t, ours.t)
    for tc in simbench.COMPARE_AT:
        i = _at(ours, tc)
        q_err, dq_err = np.abs(pino.q[i] - ours.q[i]).max(), np.abs(pino.dq[i] - ours.dq[i]).max()
        print(f"t = {tc} s: |q_pin - q_ours| = {q_err:.2e}, |dq_pin - dq_ours| = {dq_err:.2e}")
        assert q_err < 1e-9 and dq_err < 1e-9
    # the tree-state loop drifts off the closure at rounding level only; ours holds it exactly
    assert pino.closure_error.max() < 1e-12
    assert ours.closure_error.max() < 1e-13


def test_pinocchio_rk4_agrees_with_ours_scdd(setup: dict[str, Any]) -> None:
    """The benchmark's fastest run of ours (scdd on the tree, default Baumgarte, the RK4 stages'
    sin and cos by angle addition) against the same Pinocchio loop: 1e-9 at 0.3 s and 1 s
    (measured q 4.7e-14 / 2.2e-13, dq 1.7e-11 / 6.9e-13; the Baumgarte terms account for the
    velocity difference at 0.3 s)."""
    s = setup
    pino = simbench.pinocchio_rk4(s["mech"], s["q0"], s["dq0"], s["tau"], s["dt"], s["n"], REC)
    q0i = s["q0"][[s["mech"].coordinates.index(c) for c in s["mech"].independent]]
    ours = s["mech"].simulate("scdd", q0i, np.zeros(2), s["tau"], s["n"] * s["dt"], s["dt"], record_every=REC)
    for tc in simbench.COMPARE_AT:
        i = _at(ours, tc)
        assert np.abs(pino.q[i] - ours.q[i]).max() < 1e-9 and np.abs(pino.dq[i] - ours.dq[i]).max() < 1e-9
    assert ours.closure_error.max() < 1e-12


def test_mujoco_trajectory_close_to_ours(setup: dict[str, Any]) -> None:
    """Soft constraint: within 5e-9 rad (q) and 5e-6 rad/s (dq) of ours over the whole run
    (measured 4e-10, 5e-7); its closure error (measured 6.6e-11 m) is reported, below 1e-9 m,
    and not smaller than ours."""
    s, mj = setup, setup["mj"]
    mj.reset(s["q0"], s["dq0"])
    res = mj.run(s["tau"], REC)
    ours = s["ours"]
    assert np.allclose(res.t, ours.t, rtol=0, atol=1e-12)
    q_err, dq_err = np.abs(res.q - ours.q).max(), np.abs(res.dq - ours.dq).max()
    print(f"MuJoCo vs ours over the run: q {q_err:.2e}, dq {dq_err:.2e}; "
          f"MuJoCo closure error max {res.closure_error.max():.2e} m, ours {ours.closure_error.max():.2e} m")
    assert q_err < 5e-9 and dq_err < 5e-6
    assert res.closure_error.max() < 1e-9
    assert ours.closure_error.max() <= res.closure_error.max()


def test_mujoco_loop_equals_rollout(setup: dict[str, Any]) -> None:
    """Both ways of stepping MuJoCo give the same states (the first 0.2 s)."""
    s, mj = setup, setup["mj"]
    runs = []
    for how in ("rollout", "loop"):
        mj.reset(s["q0"], s["dq0"])
        runs.append(mj.run_states(s["tau"][:2000], 50, how))
    for a, b in zip(runs[0], runs[1], strict=True):
        np.testing.assert_array_equal(a, b)


def test_mujoco_accelerations_match_ours(setup: dict[str, Any]) -> None:
    """At random assembled states, qacc after mj_forward is within 5e-4 of ours relative to the
    largest acceleration (measured up to 1.2e-4 over 200 states: the soft closure)."""
    mech, mj = setup["mech"], setup["mj"]
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(50):
        qi = rng.uniform(mech.workspace[:, 0], mech.workspace[:, 1])
        q, dq = mech.assemble(qi, rng.uniform(-3.0, 3.0, 2))
        tau = rng.uniform(-10.0, 10.0, 2)
        a, b = mech.forward("lda", q, dq, tau), mj.accelerations(q, dq, tau)
        worst = max(worst, float(np.abs(a - b).max() / np.abs(a).max()))
    print(f"MuJoCo vs ours accelerations: worst relative difference {worst:.2e}")
    assert worst < 5e-4


def test_run_and_markdown() -> None:
    """``run`` reports every figure; ``format_markdown`` tabulates them (one repeat, no timing checks)."""
    out = simbench.run(log=lambda _msg: None, repeats=1, pinocchio_repeats=1)
    for key in ("ours", "ours_scdd", "mujoco", "mujoco_loop", "pinocchio"):
        assert out["time"][key] > 0
    assert set(out["ratio"]) == {"mujoco", "mujoco_loop", "pinocchio", "mujoco_vs_scdd", "pinocchio_vs_scdd"}
    assert out["closure_error"]["ours"] <= out["closure_error"]["mujoco"]
    assert out["closure_error"]["ours_scdd"] <= out["closure_error"]["mujoco"]  # tree state, Baumgarte
    assert out["diff_pinocchio"][1.0]["q"] < 1e-9
    assert out["diff_scdd"][1.0]["q"] < 1e-9  # the tree-state scdd run follows the lda one
    md = simbench.format_markdown(out)
    assert md.count("\n|") == 7 and "MuJoCo" in md and "Pinocchio" in md


@pytest.mark.parametrize("kw", [{"repeats": 0}, {"repeats": 2.5}, {"pinocchio_repeats": 0}])
def test_run_refuses_bad_repeats(kw: dict[str, Any]) -> None:
    with pytest.raises(ValueError, match="repeats: must be a whole number >= 1"):
        simbench.run(log=lambda _msg: None, **kw)
