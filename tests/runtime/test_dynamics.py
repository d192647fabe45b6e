"""Consistency of the generated dynamics with itself and with physics: energy, inverse,
mass matrix, C against CasADi, closure at acceleration level."""

from __future__ import annotations

import numpy as np
import pytest

import dyncodegen as dc
from helpers import rel_err, states

VARIANTS = ["fivebar", "fivebar_elastic"]


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("method", ["lda", "scdd"])
def test_c_equals_casadi(variant: str, method: str, request: pytest.FixtureRequest) -> None:
    """The compiled C and the CasADi function it came from agree to rounding."""
    m = request.getfixturevalue(variant)
    Q, dQ, TAU, FE = states(m, 20, seed=4)
    for k in range(20):
        c, fc = m.forward(method, Q[k], dQ[k], TAU[k], FE[k], return_forces=True)
        s, fs = m.forward(method, Q[k], dQ[k], TAU[k], FE[k], backend="casadi", return_forces=True)
        assert rel_err(c, s) < 1e-12 and rel_err(fc, fs) < 1e-12


@pytest.mark.parametrize("variant", VARIANTS)
def test_lda_and_scdd_agree(variant: str, request: pytest.FixtureRequest) -> None:
    """The two methods are different computations of the same accelerations and forces."""
    m = request.getfixturevalue(variant)
    Q, dQ, TAU, FE = states(m, 200, seed=5)
    a, fa = m.forward_batch("lda", Q, dQ, TAU, FE, return_forces=True)
    b, fb = m.forward_batch("scdd", Q, dQ, TAU, FE, return_forces=True)
    assert rel_err(a, b) < 1e-10 and rel_err(fa, fb) < 1e-10


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("method", ["lda", "scdd"])
def test_inverse_of_forward(variant: str, method: str, request: pytest.FixtureRequest) -> None:
    """inverse(forward(tau)) == tau, and the elastic rows need no extra force."""
    m = request.getfixturevalue(variant)
    Q, dQ, TAU, FE = states(m, 50, seed=6)
    for k in range(50):
        ddq = m.forward(method, Q[k], dQ[k], TAU[k], FE[k])
        tau, res = m.inverse(Q[k], dQ[k], ddq, FE[k], return_residual=True)
        scale = max(1.0, np.abs(TAU[k]).max())
        assert np.abs(tau - TAU[k]).max() < 1e-9 * scale
        assert res.shape == (m.ne,)
        # elastic rows balance spring forces of order c * |qe| ~ 270 N: relative to that
        assert m.ne == 0 or np.abs(res).max() < 1e-9 * max(1.0, m.params.get("c", 0.0) * 5e-5)


def test_mass_matrix_from_inverse_dynamics(fivebar: dc.runtime.Mechanism) -> None:
    """The second seed's identification: at fixed (q, dq) the torques for different
    accelerations differ only through the mass matrix, M_c = dTau dTheta^-1; it must equal the
    generated mass matrix, be symmetric and positive definite."""
    m = fivebar
    Q, dQ, _, _ = states(m, 10, seed=7)
    ia = [m.coordinates.index(n) for n in m.independent]
    rng = np.random.default_rng(8)
    for q, dq in zip(Q, dQ, strict=True):
        taus = rng.normal(0, 2, (m.ni + 1, m.nu))
        acc = np.array([m.forward("scdd", q, dq, t)[ia] for t in taus])
        tau_back = np.array([m.inverse(q, dq, m.forward("lda", q, dq, t)) for t in taus])
        dtheta, dtau = (acc[1:] - acc[0]).T, (tau_back[1:] - tau_back[0]).T
        Mid = dtau @ np.linalg.inv(dtheta)
        Mc = m.mass_matrix(q)
        assert rel_err(Mid, Mc) < 1e-9
        assert np.allclose(Mc, Mc.T, rtol=0, atol=1e-14 * np.abs(Mc).max())
        assert np.linalg.eigvalsh(Mc).min() > 0


def test_mass_matrix_spd_elastic(fivebar_elastic: dc.runtime.Mechanism) -> None:
    """The projected mass matrix of the elastic model is symmetric positive definite."""
    Q, _, _, _ = states(fivebar_elastic, 50, seed=9)
    for q in Q:
        Mc = fivebar_elastic.mass_matrix(q)
        assert np.allclose(Mc, Mc.T, rtol=0, atol=1e-14 * np.abs(Mc).max())
        assert np.linalg.eigvalsh(Mc).min() > 0


def test_energy_conserved_elastic() -> None:
    """d = 0, tau = 0, f_ext = 0, g = 0: total energy over 0.2 s with RK4 (dt = 5e-6) on the
    independent coordinates changes by less than 1e-6 relative; energy from Pinocchio too."""
    pin_fb = pytest.importorskip("dyncodegen.peers.pinocchio_fivebar")
    m = dc.load("fivebar_elastic", params={"d": 0.0, "g": 0.0})
    ref = pin_fb.PinFivebar(m.params, elastic=True)
    ia = [m.coordinates.index(n) for n in m.independent]
    tau = np.zeros(m.nu)

    def rhs(y: np.ndarray) -> np.ndarray:
        q, dq = m.assemble(y[: m.ni], y[m.ni:])
        return np.concatenate([y[m.ni:], m.forward("lda", q, dq, tau)[ia]])

    y = np.array([2.0, 3e-5, 1.1, -2e-5, 1.5, 0.02, -1.0, -0.01])
    dt, steps = 5e-6, 40000
    e0 = ref.energy(*m.assemble(y[:4], y[4:]))
    e_ours0 = sum(m.energy(*m.assemble(y[:4], y[4:])))
    assert abs(e_ours0 - e0) < 1e-10 * abs(e0)  # Pinocchio carries 1e-12 kg m^2 dummy inertias
    for _ in range(steps):
        k1 = rhs(y)
        k2 = rhs(y + 0.5 * dt * k1)
        k3 = rhs(y + 0.5 * dt * k2)
        k4 = rhs(y + dt * k3)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    e1 = ref.energy(*m.assemble(y[:4], y[4:]))
    assert abs(e1 - e0) < 1e-6 * abs(e0), f"energy drift {abs(e1 - e0) / abs(e0):.2e}"


def test_parameter_override_changes_dynamics(fivebar: dc.runtime.Mechanism) -> None:
    """params= overrides reach the generated code (and Pinocchio agrees with the new value)."""
    pin_fb = pytest.importorskip("dyncodegen.peers.pinocchio_fivebar")
    heavy = dc.load("fivebar", params={"me": 2.0, "mj": 0.3})
    assert heavy.params["me"] == 2.0 and heavy.build_info.key != fivebar.build_info.key
    ref = pin_fb.PinFivebar(heavy.params, elastic=False)
    Q, dQ, TAU, FE = states(heavy, 10, seed=10)
    for k in range(10):
        got = heavy.forward("scdd", Q[k], dQ[k], TAU[k], FE[k])
        assert rel_err(got, ref.forward(Q[k], dQ[k], TAU[k], FE[k])) < 1e-9
