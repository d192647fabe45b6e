"""The simulator's options, each guarded by a reference that a wrong implementation cannot meet:

- ``f_ext``: a Python RK4 over ``Mechanism.ode`` with the same force (and the force must matter);
- Baumgarte's terms: from a start off the closure, the closure error follows the analytic solution of
  c'' + 2 alpha c' + beta^2 c = 0 (alpha = beta: critically damped, |c(t)| = |c0| (1 + alpha t) e^(-alpha t)
  from rest), integrated over the stabilised SCDD the tree-state simulator runs;
- ``record_forces`` with ``scdd_lagged``: the recorded cut forces are those of forward() at the recorded
  states (lda, another method);
- ``ode`` with a callable ``tau``: evaluated at the time it is asked for.
"""

from __future__ import annotations

import numpy as np
import pytest

import dyncodegen as dc

Q0 = [2.0, 1.1]
F_EXT = np.array([3.0, -4.0])  # N on the end effector


def _rk4(f, y: np.ndarray, dt: float, n: int) -> np.ndarray:
    out = [y]
    for k in range(n):
        t = k * dt
        k1 = f(t, y)
        k2 = f(t + dt / 2, y + dt / 2 * k1)
        k3 = f(t + dt / 2, y + dt / 2 * k2)
        k4 = f(t + dt, y + dt * k3)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(y)
    return np.array(out)


@pytest.mark.parametrize("recipe", ["fivebar", "rrr3"])
def test_f_ext_is_applied(recipe: str) -> None:
    m = dc.load(recipe)
    q0 = m.home if recipe != "fivebar" else np.array(Q0)
    dq0 = np.zeros(m.ni)
    q, dq = m.assemble(q0, dq0)
    tau = m.inverse(q, dq, np.zeros(m.nq))
    fe = F_EXT if m.nf == 2 else np.array([3.0, -4.0, 0.5])[: m.nf]
    dt, n = 1e-3, 100
    ind = [m.coordinates.index(c) for c in m.independent]
    ref = _rk4(m.ode("lda", tau, fe), np.concatenate([q0, dq0]), dt, n)
    res = m.simulate("lda", q0, dq0, tau, n * dt, dt, f_ext=fe)
    got = np.hstack([res.q[:, ind], res.dq[:, ind]])
    assert np.abs(got - ref).max() < 1e-11 * (1 + np.abs(ref).max())
    still = m.simulate("lda", q0, dq0, tau, n * dt, dt)  # held at rest without the force
    assert np.abs(still.q[-1] - res.q[0]).max() < 1e-9
    assert np.abs(res.q[-1] - res.q[0]).max() > 1e-4  # the force moves it


@pytest.mark.parametrize("alpha, beta", [(20.0, 20.0), (80.0, 80.0), (30.0, 60.0), (60.0, 30.0)])
def test_baumgarte_closure_dynamics(fivebar: dc.runtime.Mechanism, alpha: float, beta: float) -> None:
    """Tree state from rest, one passive joint turned off the closure by 1e-3 rad: the distance between
    the chain ends follows c'' + 2 alpha c' + beta^2 c = 0 from c'(0) = 0 (critically damped, under- and
    overdamped), while the mechanism moves. Gains with alpha != beta tell the two apart."""
    m = fivebar
    lib = m.library
    stab = lib.function("forward_scdd_stab")
    work = np.zeros(m.description["work_size"])
    q, _ = m.assemble(Q0, [0.0, 0.0])
    tau = np.array([0.5, -0.3])
    bg = np.array([alpha, beta])

    def f(_t: float, y: np.ndarray) -> np.ndarray:
        qq, dqq = np.ascontiguousarray(y[: m.nq]), np.ascontiguousarray(y[m.nq:])
        ddq = np.empty(m.nq)
        st = stab(lib.ptr(qq), lib.ptr(dqq), lib.ptr(tau), lib.ptr(None), lib.ptr(bg), lib.ptr(ddq), lib.ptr(None),
                  lib.ptr(work))
        assert st == 0
        return np.concatenate([dqq, ddq])

    q_off = q.copy()
    q_off[m.coordinates.index("qp_2")] += 1e-3
    dt, n = 1e-4, 1000
    ys = _rk4(f, np.concatenate([q_off, np.zeros(m.nq)]), dt, n)
    t = dt * np.arange(n + 1)
    c = m.closure_error_batch(ys[:, : m.nq])
    if alpha == beta:
        shape = (1 + alpha * t) * np.exp(-alpha * t)
    else:  # the roots r1, r2 of r^2 + 2 alpha r + beta^2 (complex when underdamped)
        root = np.sqrt(complex(alpha * alpha - beta * beta))
        r1, r2 = -alpha + root, -alpha - root
        shape = ((r2 * np.exp(r1 * t) - r1 * np.exp(r2 * t)) / (r2 - r1)).real
    want = c[0] * np.abs(shape)  # every component of c follows the same shape, so its norm does
    assert c[0] > 1e-4 and np.abs(ys[-1, : m.nq] - q_off).max() > 1e-3  # off the closure, and moving
    assert np.abs(c - want).max() < 1e-6 * c[0], np.abs(c - want).max() / c[0]
    # a damping term of alpha c' instead of 2 alpha c' would leave, at t = 2 / alpha, 0.2 c0 instead of
    # 0.41 c0; alpha and beta swapped or equal, an under- for an overdamped decay


def test_recorded_forces_of_the_lagged_loop(fivebar_elastic: dc.runtime.Mechanism) -> None:
    m = fivebar_elastic
    q0 = [2.2, 0.0, 1.0, 0.0]
    q, dq = m.assemble(q0, np.zeros(4))
    tau = m.inverse(q, dq, np.zeros(m.nq)) + np.array([0.3, -0.2])
    res = m.simulate("scdd_lagged", q0, np.zeros(4), tau, 0.005, 1e-5, record_every=100, record_forces=True)
    assert res.f_cut is not None and res.f_cut.shape == (len(res.t), m.ncut)
    for k in range(len(res.t)):
        _, fc = m.forward("lda", res.q[k], res.dq[k], tau, return_forces=True)
        assert np.abs(res.f_cut[k] - fc).max() < 1e-7 * (1 + np.abs(fc).max()), k
    assert np.abs(res.f_cut).max() > 1.0  # forces that are there


def test_ode_with_a_callable_tau(fivebar: dc.runtime.Mechanism) -> None:
    m = fivebar
    q, dq = m.assemble(Q0, [0.2, -0.1])
    y = np.concatenate([Q0, [0.2, -0.1]])

    def law(t: float) -> np.ndarray:
        return np.array([np.sin(3 * t), 1.0 - t])

    f = m.ode("lda", law)
    for t in (0.0, 0.3, 1.7):
        const = m.ode("lda", law(t))
        np.testing.assert_array_equal(f(t, y), const(t, y))
    assert np.abs(f(0.0, y) - f(1.7, y)).max() > 1e-3
