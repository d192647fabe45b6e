"""Every recipe: the methods agree, inverse(forward) = tau, the accelerations satisfy the
closure, the projected mass matrix is SPD, C equals CasADi, and (elastic) energy balances the dampers' work."""

from __future__ import annotations

import numpy as np
import pytest

import dyncodegen as dc
from dyncodegen.recipe import load_recipe
from helpers import BAKED, CLOSED, SCDD, rel_err, states

RECIPES = BAKED  # the runtime variants equal their baked twins (tests/helpers.py)
ELASTIC = [r for r in RECIPES if load_recipe(r).elastic]
_cache: dict[str, dc.runtime.Mechanism] = {}


def mech(name: str) -> dc.runtime.Mechanism:
    if name not in _cache:
        _cache[name] = dc.load(name)
    return _cache[name]


@pytest.mark.parametrize("name", RECIPES)
def test_methods_agree_and_inverse(name: str) -> None:
    m = mech(name)
    Q, dQ, TAU, FE = states(m, 60, seed=11)
    a, fa = m.forward_batch("lda", Q, dQ, TAU, FE, return_forces=True)
    if name in SCDD:  # arm2 and the pantograph have lda alone (their own reference tests check it)
        b, fb = m.forward_batch("scdd", Q, dQ, TAU, FE, return_forces=True)
        assert rel_err(a, b) < 1e-9 and rel_err(fa, fb) < 1e-9
    for k in range(60):
        tau, res = m.inverse(Q[k], dQ[k], a[k], FE[k], return_residual=True)
        assert np.abs(tau - TAU[k]).max() < 1e-8 * max(1.0, np.abs(TAU[k]).max())
        if m.ne:  # elastic rows balance spring forces of order c * 5e-5
            assert np.abs(res).max() < 1e-8 * max(1.0, m.params["c"] * 5e-5)


@pytest.mark.parametrize("name", CLOSED)
def test_accelerations_satisfy_closure(name: str) -> None:
    """Along q(t) = q + t dq + t^2/2 ddq the closure error grows like t^3, not t^2."""
    m = mech(name)
    Q, dQ, TAU, FE = states(m, 10, seed=12)
    for k in range(10):
        ddq = m.forward("scdd" if name in SCDD else "lda", Q[k], dQ[k], TAU[k], FE[k])
        t1, t2 = 5e-5, 1e-4
        errs = [m.closure_error(Q[k] + t * dQ[k] + 0.5 * t * t * ddq) for t in (t1, t2)]
        bump = 0.01 * max(1.0, np.abs(ddq).max())
        wrong = m.closure_error(Q[k] + t2 * dQ[k] + 0.5 * t2 * t2 * (ddq + bump))
        # cubic: ~8 (measured 5.6-8.8 on every recipe); quadratic would be 4. The errors, 1e-13 and up, sit
        # far above the rounding of closure_error (~1e-16 m), so the ratio is measured, never excused.
        assert errs[0] > 1e-14, f"{name}: closure error {errs[0]:.1e} too close to rounding to measure an order"
        assert errs[1] / errs[0] > 5.0
        assert wrong > 10 * errs[1]  # a wrong acceleration shows up at second order


@pytest.mark.parametrize("name", RECIPES)
def test_mass_matrix_spd(name: str) -> None:
    m = mech(name)
    Q, _, _, _ = states(m, 30, seed=13)
    for q in Q:
        Mc = m.mass_matrix(q)
        assert np.allclose(Mc, Mc.T, rtol=0, atol=1e-13 * np.abs(Mc).max())
        assert np.linalg.eigvalsh(Mc).min() > 0


@pytest.mark.parametrize("name", RECIPES)
def test_c_equals_casadi(name: str) -> None:
    m = mech(name)
    Q, dQ, TAU, FE = states(m, 5, seed=14)
    ind = [m.coordinates.index(n) for n in m.independent]
    for method in m.methods:
        for k in range(5):
            kw = {"ddq_lagged": dQ[k, ind] * 3.0} if method == "scdd_lagged" else {}
            c = m.forward(method, Q[k], dQ[k], TAU[k], FE[k], **kw)
            s = m.forward(method, Q[k], dQ[k], TAU[k], FE[k], backend="casadi", **kw)
            assert rel_err(c, s) < 1e-12


@pytest.mark.parametrize("name", ELASTIC)
def test_energy_balance(name: str) -> None:
    """No drive torque, no load: RK4 (dt = 2e-6) over 4 ms on the independent coordinates (lda,
    assembled each stage), with the work of the dampers integrated alongside: the total energy plus the
    dissipated work stays constant to 1e-9 of the largest kinetic energy on the way (the energy that
    moves; the total includes gravity's arbitrary datum). The dampers are the recipe's: d on each
    deflection rate (n_ek = 1), so the power lost is d * sum(dqe^2), from the recipe, not the model.
    Measured: 2e-13 to 8e-12 of it; a force off by 1e-6 of its size, or a damping off by 1 %, shows
    far above 1e-9. (The shipped build, not a d = 0 one: no extra compile of a HEXA.)"""
    m = mech(name)
    assert m.params.get("n_ek", 1) == 1 and m.params["d"] > 0
    ia = [m.coordinates.index(n) for n in m.independent]
    ie = [m.independent.index(n) for n in m.elastic]
    tau = np.zeros(m.nu)
    rng = np.random.default_rng(15)
    lo, hi = m.workspace[:, 0], m.workspace[:, 1]
    y = np.concatenate([lo + (hi - lo) * rng.uniform(0.3, 0.7, m.ni), 0.1 * rng.normal(size=m.ni), [0.0]])

    def rhs(y: np.ndarray) -> np.ndarray:
        q, dq = m.assemble(y[: m.ni], y[m.ni: 2 * m.ni])
        lost = m.params["d"] * float(np.sum(y[m.ni: 2 * m.ni][ie] ** 2))
        return np.concatenate([y[m.ni: 2 * m.ni], m.forward("lda", q, dq, tau)[ia], [lost]])

    def energy(y: np.ndarray) -> tuple[float, float]:
        return m.energy(*m.assemble(y[: m.ni], y[m.ni: 2 * m.ni]))

    e0, dt = sum(energy(y)), 2e-6
    kinetic, drift = energy(y)[0], 0.0
    for _ in range(2000):
        k1 = rhs(y)
        k2 = rhs(y + 0.5 * dt * k1)
        k3 = rhs(y + 0.5 * dt * k2)
        k4 = rhs(y + dt * k3)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        kin, pot = energy(y)
        kinetic, drift = max(kinetic, kin), max(drift, abs(kin + pot + y[-1] - e0))
    assert kinetic > 1e-4  # it moves
    assert y[-1] > 1e-3 * kinetic  # the dampers take a share (seen: 1.6 % to 18 %) that a wrong d would show
    assert drift < 1e-9 * kinetic, f"{name}: energy drift {drift / kinetic:.2e} of the kinetic energy"


@pytest.mark.parametrize("name", RECIPES)
def test_workspace_corners_assemble(name: str) -> None:
    """The workspace box's corners assemble (closed form or Newton from home): all of them up
    to 64, else 64 chosen at random."""
    import itertools

    m = mech(name)
    corners = np.array(list(itertools.product(*[(lo, hi) for lo, hi in m.workspace])))
    if len(corners) > 64:
        corners = corners[np.random.default_rng(16).choice(len(corners), 64, replace=False)]
    for corner in corners:
        q, _ = m.assemble(corner, np.zeros(m.ni))
        assert m.closure_error(q) < 1e-10


@pytest.mark.parametrize("name", [r for r in CLOSED if not load_recipe(r).mechanism == "fivebar"])
def test_far_pose_refused(name: str) -> None:
    """Far outside the workspace the Newton assembly does not converge: a clear error."""
    from dyncodegen.errors import AssemblyError

    m = mech(name)
    far = m.home.copy()
    far += 5.0  # metres (and radians) away: no chain reaches
    with pytest.raises(AssemblyError, match="closure has no solution"):
        m.assemble(far, np.zeros(m.ni))
