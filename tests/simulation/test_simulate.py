"""Fixed-step simulation in C: RK4 order, solve_ivp, torque tables, input checks, divergence.

The methods, states, stabilisation, lag closings and the IMEX scheme: test_simulate_methods.py."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

import dyncodegen as dc
from dyncodegen.errors import AssemblyError, SimulationError

Q0 = [2.0, 1.1]


@pytest.fixture(scope="module")
def hold(fivebar: dc.runtime.Mechanism) -> np.ndarray:
    """Torques that hold the start pose against gravity, plus a small push: a smooth run."""
    q, dq = fivebar.assemble(Q0, [0.0, 0.0])
    return fivebar.inverse(q, dq, np.zeros(fivebar.nq)) + np.array([0.3, -0.2])


def test_rk4_order(fivebar: dc.runtime.Mechanism, hold: np.ndarray) -> None:
    """Halving the step cuts the error against a fine reference by about 16."""
    ref = fivebar.simulate("lda", Q0, [0.0, 0.0], hold, 0.3, 1e-5).q[-1]
    errs = [np.abs(fivebar.simulate("lda", Q0, [0.0, 0.0], hold, 0.3, dt).q[-1] - ref).max()
            for dt in (4e-3, 2e-3, 1e-3)]
    ratios = [errs[0] / errs[1], errs[1] / errs[2]]
    assert all(13 < r < 19 for r in ratios), ratios


def test_matches_solve_ivp(fivebar: dc.runtime.Mechanism, hold: np.ndarray) -> None:
    """scipy's adaptive integrator on Mechanism.ode agrees with the C integrator."""
    solve_ivp = pytest.importorskip("scipy.integrate").solve_ivp
    res = fivebar.simulate("lda", Q0, [0.0, 0.0], hold, 0.3, 1e-4, record_every=1000)
    sol = solve_ivp(fivebar.ode("lda", hold), (0.0, 0.3), np.array(Q0 + [0.0, 0.0]), rtol=1e-12, atol=1e-12,
                    t_eval=res.t)
    ind = [fivebar.coordinates.index(n) for n in fivebar.independent]
    assert np.abs(sol.y[:2].T - res.q[:, ind]).max() < 1e-9
    assert res.closure_error.max() < 1e-14  # lda integrates the independent coordinates: no drift
    assert res.t[-1] == pytest.approx(0.3)


def test_torque_table_zero_order_hold(fivebar: dc.runtime.Mechanism, hold: np.ndarray) -> None:
    """A table with the same row every step equals the constant torque; another row differs."""
    n = 300
    a = fivebar.simulate("lda", Q0, [0.0, 0.0], hold, 0.03, 1e-4)
    b = fivebar.simulate("lda", Q0, [0.0, 0.0], np.tile(hold, (n, 1)), 0.03, 1e-4)
    assert np.array_equal(a.q, b.q)
    table = np.tile(hold, (n, 1))
    table[150:] += 1.0
    c = fivebar.simulate("lda", Q0, [0.0, 0.0], table, 0.03, 1e-4)
    assert np.array_equal(c.q[:151], a.q[:151]) and not np.allclose(c.q[-1], a.q[-1])


def test_inputs_checked(fivebar: dc.runtime.Mechanism, hold: np.ndarray) -> None:
    sim = fivebar.simulate
    with pytest.raises(ValueError, match="dt: must be a positive"):
        sim("lda", Q0, [0, 0], hold, 0.1, 0.0)
    with pytest.raises(ValueError, match="t_end: must be a positive"):
        sim("lda", Q0, [0, 0], hold, -0.1, 1e-3)
    with pytest.raises(ValueError, match="not a whole number of steps"):
        sim("lda", Q0, [0, 0], hold, 0.10005, 1e-3)
    with pytest.raises(ValueError, match=r"tau: expected 2 torques or a table of shape \(100, 2\)"):
        sim("lda", Q0, [0, 0], np.zeros((99, 2)), 0.1, 1e-3)
    with pytest.raises(ValueError, match="record_every"):
        sim("lda", Q0, [0, 0], hold, 0.1, 1e-3, record_every=0)
    with pytest.raises(AssemblyError, match="start state"):
        sim("lda", [np.pi, 0.0], [0, 0], hold, 0.1, 1e-3)
    with pytest.raises(ValueError, match="method: 'euler' cannot be simulated"):
        sim("euler", Q0, [0, 0], hold, 0.1, 1e-3)
    with pytest.raises(ValueError, match="integrator: expected one of rk4, imex_euler"):
        sim("lda", Q0, [0, 0], hold, 0.1, 1e-3, integrator="euler")
    with pytest.raises(ValueError, match="state: lda is simulated on the independent"):
        sim("lda", Q0, [0, 0], hold, 0.1, 1e-3, state="tree")
    with pytest.raises(ValueError, match="baumgarte: only scdd and kkt on the tree state"):
        sim("lda", Q0, [0, 0], hold, 0.1, 1e-3, baumgarte=(1.0, 1.0))
    with pytest.raises(ValueError, match="baumgarte: alpha and beta must be finite"):
        sim("scdd", Q0, [0, 0], hold, 0.1, 1e-3, baumgarte=(-1.0, 1.0))
    with pytest.raises(ValueError, match="project: only a tree state"):
        sim("scdd", Q0, [0, 0], hold, 0.1, 1e-3, state="independent", project=True)
    with pytest.raises(ValueError, match="integrator: 'imex_euler' integrates the independent"):
        sim("scdd", Q0, [0, 0], hold, 0.1, 1e-3, integrator="imex_euler", state="tree")
    with pytest.raises(ValueError, match="lag: expected one of"):
        sim("scdd_lagged", Q0, [0, 0], hold, 0.1, 1e-3, lag="aitken")
    with pytest.raises(ValueError, match="lag_relax: must lie in"):
        sim("scdd_lagged", Q0, [0, 0], hold, 0.1, 1e-3, lag="relaxed", lag_relax=3.0)
    with pytest.raises(ValueError, match="faithful=True runs without stabilisation"):
        sim("scdd", Q0, [0, 0], hold, 0.1, 1e-3, faithful=True, baumgarte=(1.0, 1.0))
    bad = np.tile(hold, (100, 1))
    bad[40, 1] = np.nan
    with pytest.raises(ValueError, match="tau: row 40, column 1 is NaN"):
        sim("lda", Q0, [0, 0], bad, 0.1, 1e-3)
    with pytest.raises(ValueError, match="q0: contains NaN"):
        sim("lda", [np.nan, 1.1], [0, 0], hold, 0.1, 1e-3)
    with pytest.raises(ValueError, match="dq0: expected a vector of length 2"):
        sim("lda", Q0, [0, 0, 0], hold, 0.1, 1e-3)


def test_divergent_run_reports_when(fivebar: dc.runtime.Mechanism) -> None:
    """Falling under gravity with no torque, the five-bar reaches a singular pose: the run stops
    with the step and time instead of returning NaNs, and keeps what it recorded. Up to the stop
    the run stays accurate: it agrees with a run at half the step to RK4's accuracy."""
    with pytest.raises(SimulationError, match=r"in step \d+ \(from t = [0-9.]+ s\); last recorded state") as exc:
        fivebar.simulate("lda", Q0, [0.0, 0.0], [0.3, -0.2], 1.0, 1e-4)
    err = exc.value
    assert 0 < err.step < 10000 and err.time == pytest.approx(err.step * 1e-4)
    part = err.partial
    assert len(part.t) == err.step and np.all(np.isfinite(part.q))  # rows 0 .. step-1, all finite
    t_stop = part.t[-1]
    fine = None
    try:
        fine = fivebar.simulate("lda", Q0, [0.0, 0.0], [0.3, -0.2], 1.0, 5e-5, record_every=2)
    except SimulationError as e2:
        fine = e2.partial
    n = min(len(fine.t), len(part.t)) - 1
    assert fine.t[n] == pytest.approx(part.t[n]) and part.t[n] > 0.9 * t_stop
    # accuracy holds until close to the pose where the evaluation refuses: compare up to 90 % of it
    k = int(0.9 * n)
    assert np.abs(fine.q[:k] - part.q[:k]).max() < 1e-8


def test_result_repr_is_one_short_line(fivebar, hold) -> None:
    res = fivebar.simulate("lda", [2.0, 1.1], [0.0, 0.0], hold, 0.1, 1e-4, record_forces=True)
    text = repr(res)
    assert "\n" not in text and len(text) < 200
    assert text.startswith("<SimulationResult lda, 1001 rows of 4 coordinates, t = 0 .. 0.1 s") and "f_cut" in text


@pytest.mark.parametrize("recipe", ["fivebar", "fivebar_elastic"])
def test_c_defaults_are_pythons(recipe: str) -> None:
    """<p>_sim_options_default fills in what Mechanism.simulate resolves when given no options (for the
    default method), and the enumerations the C defines are the names the runtime and CLI accept."""
    from dyncodegen.cli import parser
    from dyncodegen.runtime.simulation import resolve

    m = dc.load(recipe)
    c = m.library.new("sim_options *")
    m.library.function("sim_options_default")(c)
    sim = m.description["sim"]
    method = sim["methods"][c.method]
    d = {k: v.default for k, v in inspect.signature(dc.runtime.Mechanism.simulate).parameters.items()}
    opt = resolve(m, method, 1e-4, d["integrator"], d["state"], d["baumgarte"], d["project"], d["lag"],
                  d["lag_max_iter"], d["lag_tol"], d["lag_relax"], d["faithful"])
    assert method == m.methods[0]
    assert (sim["states"][c.state], sim["integrators"][c.integrator], sim["lag_modes"][c.lag]) == \
        (opt.state, opt.integrator, opt.lag)
    assert (list(c.baumgarte), bool(c.project)) == ([0.0, 0.0], opt.project) and opt.baumgarte is None
    assert (c.lag_max_iter, c.lag_tol, c.lag_relax, c.resume) == (opt.lag_max_iter, opt.lag_tol, opt.lag_relax, 0)
    header = (m.build_info.sources / f"{m.name}.h").read_text()
    for kind, names in (("METHOD", sim["methods"]), ("STATE", sim["states"]), ("INTEGRATOR", sim["integrators"]),
                        ("LAG", sim["lag_modes"])):
        for k, name in enumerate(names):
            assert f"#define {m.name.upper()}_{kind}_{name.upper()} {k}" in header
    sub = parser()._subparsers._group_actions[0].choices["simulate"]  # noqa: SLF001
    choices = {a.dest: a.choices for a in sub._actions}  # noqa: SLF001
    assert list(choices["integrator"]) == sim["integrators"] and list(choices["lag"]) == sim["lag_modes"]
    assert list(choices["method"]) == sim["methods"]
