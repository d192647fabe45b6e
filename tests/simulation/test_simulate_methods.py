"""Simulation by every method and state: tree-state SCDD and its closure drift, Baumgarte,
projection, the lagged loop's closings, chunked runs, recorded forces, and the IMEX scheme.

References are independent of the code under test where possible: another method (lda on the
independent coordinates), a finer step, the closure's own definition, forward() at recorded states.
"""

from __future__ import annotations

import numpy as np
import pytest

import dyncodegen as dc
from dyncodegen.errors import SimulationError

Q0_E = [2.2, 0.0, 1.0, 0.0]  # elastic five-bar: qa_1, qe_1, qa_2, qe_2
Q0_R = [2.0, 1.1]


def _hold(m: dc.runtime.Mechanism, q_ind: list[float]) -> np.ndarray:
    """Drive torques that hold the pose at rest (rigid part) plus a small push: a smooth run."""
    q, dq = m.assemble(q_ind, np.zeros(m.ni))
    return m.inverse(q, dq, np.zeros(m.nq)) + np.array([0.3, -0.2])


def test_scdd_tree_state_drifts_and_baumgarte_bounds_it(fivebar_elastic: dc.runtime.Mechanism) -> None:
    """scdd on the tree (faithful) follows lda but leaves the closure; Baumgarte pulls it back."""
    m = fivebar_elastic
    tau = _hold(m, Q0_E)
    ref = m.simulate("lda", Q0_E, np.zeros(4), tau, 0.1, 1e-5, record_every=100)
    free = m.simulate("scdd", Q0_E, np.zeros(4), tau, 0.1, 1e-5, record_every=100, faithful=True)
    stab = m.simulate("scdd", Q0_E, np.zeros(4), tau, 0.1, 1e-5, record_every=100)
    assert ref.closure_error.max() < 1e-15
    assert free.options["baumgarte"] is None and stab.options["baumgarte"] == (0.02 / 1e-5, 0.02 / 1e-5)
    assert np.abs(free.q - ref.q).max() < 1e-9 and np.abs(stab.q - ref.q).max() < 1e-9
    assert stab.closure_error.max() < 1e-14
    # At 1e-5 the faithful drift is at rounding level; at larger steps RK4's truncation shows and
    # grows about 2^5 per doubling of the step, while Baumgarte keeps it near rounding.
    drift = {}
    for dt in (1e-4, 2e-4):
        n = int(round(0.1 / dt))
        free = m.simulate("scdd", Q0_E, np.zeros(4), tau, 0.1, dt, record_every=n // 10, faithful=True)
        stab = m.simulate("scdd", Q0_E, np.zeros(4), tau, 0.1, dt, record_every=n // 10)
        drift[dt] = free.closure_error[-1]
        assert stab.closure_error.max() < drift[dt] / 10
    assert 16 < drift[2e-4] / drift[1e-4] < 64, drift


def test_scdd_projection_keeps_the_closure(fivebar_elastic: dc.runtime.Mechanism) -> None:
    m = fivebar_elastic
    tau = _hold(m, Q0_E)
    res = m.simulate("scdd", Q0_E, np.zeros(4), tau, 0.05, 4e-5, baumgarte=None, project=True, record_every=25)
    ref = m.simulate("lda", Q0_E, np.zeros(4), tau, 0.05, 4e-5, record_every=25)
    assert res.closure_error.max() < 1e-15
    assert np.abs(res.q - ref.q).max() < 1e-9


def test_lagged_newton_equals_exact_scdd(fivebar_elastic: dc.runtime.Mechanism) -> None:
    """Closing the lagged loop by the affine-exact Newton step gives the exact SCDD trajectory."""
    m = fivebar_elastic
    tau = _hold(m, Q0_E)
    a = m.simulate("scdd", Q0_E, np.zeros(4), tau, 0.05, 1e-5, record_every=100, baumgarte=None)
    b = m.simulate("scdd_lagged", Q0_E, np.zeros(4), tau, 0.05, 1e-5, record_every=100, project=False)
    assert b.options["lag"] == "newton" and np.all(b.lag_passes == 2 + m.ni)
    assert b.lag_change.max() < 1e-12
    assert np.abs(a.q - b.q).max() < 1e-12


def test_lagged_relaxed_converges_where_the_map_contracts(fivebar: dc.runtime.Mechanism) -> None:
    """Rigid five-bar around Q0_R: the lag map's spectral radius is below 1, so the relaxed
    iteration converges to the exact SCDD; the plain fixed point needs more passes than allowed."""
    m = fivebar
    tau = _hold(m, Q0_R)
    q, dq = m.assemble(Q0_R, [0.0, 0.0])
    assert max(abs(np.linalg.eigvals(m.lag_matrix(q, dq, tau)))) < 1.0
    exact = m.simulate("scdd", Q0_R, [0, 0], tau, 0.1, 1e-4, record_every=10, baumgarte=None)
    rel = m.simulate("scdd_lagged", Q0_R, [0, 0], tau, 0.1, 1e-4, record_every=10, lag="relaxed", project=False)
    assert np.abs(rel.q - exact.q).max() < 1e-10 and rel.lag_change.max() <= 1e-12
    with pytest.raises(SimulationError, match="did not converge"):
        m.simulate("scdd_lagged", Q0_R, [0, 0], tau, 0.1, 1e-4, lag="fixed_point", lag_max_iter=5)


def test_faithful_lagged_loop_diverges_on_the_elastic_model(fivebar_elastic: dc.runtime.Mechanism) -> None:
    """The chapter's loop (previous evaluation's accelerations) with a spectral radius above 1:
    the run stops with a status and the time, keeping the rows before it."""
    m = fivebar_elastic
    tau = _hold(m, Q0_E)
    with pytest.raises(SimulationError) as exc:
        m.simulate("scdd_lagged", Q0_E, np.zeros(4), tau, 0.7, 1e-5, faithful=True, record_every=10)
    err = exc.value
    assert err.step > 0 and len(err.partial.t) > 0 and np.all(np.isfinite(err.partial.q))
    assert err.partial.closure_error[-1] > err.partial.closure_error[0]


@pytest.mark.parametrize("method, kw", [("lda", {}), ("scdd", {}), ("scdd_lagged", {}),
                                        ("scdd_lagged", {"faithful": True}), ("scdd", {"project": True})])
def test_chunked_run_equals_one_call(fivebar_elastic: dc.runtime.Mechanism, method: str, kw: dict) -> None:
    """With progress the C resumes from its own work array: byte-identical to one call."""
    m = fivebar_elastic
    tau = _hold(m, Q0_E)
    seen: list[float] = []
    a = m.simulate(method, Q0_E, np.zeros(4), tau, 0.01, 1e-5, record_every=7, **kw)
    b = m.simulate(method, Q0_E, np.zeros(4), tau, 0.01, 1e-5, record_every=7, progress=lambda d, t: seen.append(d),
                   **kw)
    assert np.array_equal(a.q, b.q) and np.array_equal(a.dq, b.dq) and np.allclose(a.t, b.t)
    assert len(seen) >= 5 and seen[-1] == pytest.approx(0.01)


def test_recorded_forces_match_forward(fivebar_elastic: dc.runtime.Mechanism) -> None:
    m = fivebar_elastic
    tau = _hold(m, Q0_E)
    for method in ("lda", "scdd"):
        res = m.simulate(method, Q0_E, np.zeros(4), tau, 0.01, 1e-5, record_every=250, record_forces=True,
                         baumgarte=None)
        for k in range(len(res.t)):
            _, fc = m.forward("lda", res.q[k], res.dq[k], tau, return_forces=True)
            assert np.abs(res.f_cut[k] - fc).max() < 1e-7 * (1 + np.abs(fc).max())


def test_imex_first_order_on_the_rigid_model(fivebar: dc.runtime.Mechanism) -> None:
    """IMEX Euler is first order: halving the step about halves the error."""
    m = fivebar
    tau = _hold(m, Q0_R)
    ref = m.simulate("lda", Q0_R, [0, 0], tau, 0.2, 1e-5).q[-1]
    errs = [np.abs(m.simulate("lda", Q0_R, [0, 0], tau, 0.2, dt, integrator="imex_euler").q[-1] - ref).max()
            for dt in (4e-4, 2e-4, 1e-4)]
    ratios = [errs[0] / errs[1], errs[1] / errs[2]]
    assert all(1.7 < r < 2.3 for r in ratios), ratios


def test_imex_stays_stable_where_rk4_fails() -> None:
    """A 1000x stiffer elastic five-bar (c = 5.464e9 N/m): at dt = 1e-4 RK4 blows up, IMEX Euler
    stays bounded and converges at first order to the stiff model's RK4 run at a step small enough
    for RK4: drive-angle errors 6.9e-6 and 3.4e-6 rad at 2e-4 and 1e-4 s, on a motion of 1.7e-3 rad
    (a scheme that stood still, or one of another order, fails)."""
    m = dc.load("fivebar_elastic", {"c": 5.464e9})
    tau = _hold(m, Q0_E)
    with pytest.raises(SimulationError):
        m.simulate("lda", Q0_E, np.zeros(4), tau, 0.05, 1e-4)
    ref = m.simulate("lda", Q0_E, np.zeros(4), tau, 0.05, 2e-6, record_every=2500)
    kin = [m.coordinates.index(c) for c in ("qa_1", "qa_2")]
    assert np.abs(ref.q[:, kin] - ref.q[0, kin]).max() > 1e-3  # it moves
    errs = []
    for dt in (2e-4, 1e-4):
        imex = m.simulate("lda", Q0_E, np.zeros(4), tau, 0.05, dt, integrator="imex_euler",
                          record_every=int(round(5e-3 / dt)))
        errs.append(np.abs(imex.q[:, kin] - ref.q[:, kin]).max())
    assert errs[1] < 1e-5 and 1.7 < errs[0] / errs[1] < 2.3, errs
    defl = [m.coordinates.index(c) for c in m.elastic]
    assert np.abs(imex.q[:, defl]).max() < 1e-7


def test_drifting_tree_is_not_returned_silently(fivebar_elastic: dc.runtime.Mechanism) -> None:
    """Torques far beyond the model's range (3e4 N m) whip the tree apart faster than dt = 1e-5
    resolves the closure (measured: 9.5e-6 m within 0.01 s, every step still resolved): with the
    defaults the run stops at the first recorded state beyond closure_limit; the rows before it are
    within it. (Far larger torques trip the step-resolution check first, ERR_DIVERGED.)"""
    m = fivebar_elastic
    tau = _hold(m, Q0_E) + np.array([3e4, -3e4])
    with pytest.raises(SimulationError, match="exceeds closure_limit") as exc:
        m.simulate("scdd", Q0_E, np.zeros(4), tau, 0.01, 1e-5, record_every=10)
    part = exc.value.partial
    assert part.closure_error.max(initial=0.0) <= 1e-6 and exc.value.time > 0
    # switched off, the same run goes on, and what it returns has drifted: that is what the limit reports
    res = m.simulate("scdd", Q0_E, np.zeros(4), tau, 0.01, 1e-5, record_every=10, closure_limit=None)
    assert res.closure_error.max() > 1e-6
    with pytest.raises(ValueError, match="closure_limit: expected None"):
        m.simulate("scdd", Q0_E, np.zeros(4), tau, 0.01, 1e-5, closure_limit=-1.0)


def _python_rk4_tree(m: dc.runtime.Mechanism, method: str, q: np.ndarray, dq: np.ndarray, tau: np.ndarray,
                     dt: float, n: int) -> np.ndarray:
    """Classic RK4 in Python on the tree state over the public ``forward`` (libm's sin and cos at
    every stage). scdd_lagged closes its loop through the previous evaluation, as the C does."""
    nq, ind = m.nq, [m.coordinates.index(c) for c in m.independent]
    lag = m.forward("scdd", q, dq, tau)[ind]

    def f(y: np.ndarray) -> np.ndarray:
        nonlocal lag
        if method == "scdd_lagged":
            ddq = m.forward(method, y[:nq], y[nq:], tau, ddq_lagged=lag)
            lag = ddq[ind]
        else:
            ddq = m.forward(method, y[:nq], y[nq:], tau)
        return np.concatenate([y[nq:], ddq])

    y, out = np.concatenate([q, dq]), []
    for _ in range(n):
        k1 = f(y)
        k2 = f(y + 0.5 * dt * k1)
        k3 = f(y + 0.5 * dt * k2)
        k4 = f(y + dt * k3)
        y = y + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        out.append(y)
    return np.array(out)


@pytest.mark.parametrize("method", ["scdd", "scdd_lagged"])
@pytest.mark.parametrize("dt, dq_ind, n", [(1e-4, [0.5, -0.3], 20), (2e-2, [12.0, -10.0], 3)])
def test_tree_stages_match_a_python_rk4(fivebar: dc.runtime.Mechanism, method: str, dt: float,
                                        dq_ind: list[float], n: int) -> None:
    """The C integrator gives its tree-state kernels sin and cos of q at the RK4 stages by the
    angle-addition formula from the step's start; a Python RK4 over forward() (libm at every stage)
    reproduces its states to rounding. In the second case some stage increments exceed the
    series' 0.1 rad bound (dt/2 * 12 rad/s), where the C falls back to libm, and others do not."""
    tau = _hold(fivebar, Q0_R)
    q, dq = fivebar.assemble(Q0_R, dq_ind)
    ref = _python_rk4_tree(fivebar, method, q, dq, tau, dt, n)
    assert np.abs(ref[-1, :fivebar.nq] - ref[0, :fivebar.nq]).max() > (0.1 if dt > 1e-3 else 1e-5)  # it moves
    res = fivebar.simulate(method, Q0_R, dq_ind, tau, n * dt, dt, faithful=True)
    got = np.hstack([res.q[1:], res.dq[1:]])
    scale = 1.0 + np.abs(ref).max(axis=0)
    assert np.abs(got - ref).max(axis=0).max() / scale.max() < 1e-13, np.abs(got - ref).max()
