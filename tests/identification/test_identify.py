"""Identification by least squares (``identification.estimate``) on the rigid five-bar, and once on the
elastic one: noise-free recovery from our simulator's samples, prediction of another trajectory by the
identified model, torque noise against the reported standard errors, position noise through the
Savitzky-Golay differentiation, the consistent estimate, and bad data refused.

The truth is not the recipe: a set of standard parameters made from the recipe's by scaling each frame's
pseudo-inertia and adding a point mass at a random place in it (still a body), and friction on the drives;
the identification starts from the baked recipe, whose values are only its prior."""

from __future__ import annotations

import numpy as np
import pytest

import dyncodegen as dc
from dyncodegen.identification import consistent as cons
from dyncodegen.identification import excitation as ex
from dyncodegen.identification.estimate import identify

DT = 1e-3
PIECE = 250  # steps per simulated piece (open loop under computed torques drifts; each piece restarts on it)


@pytest.fixture(scope="module")
def setup() -> dict:
    m = dc.load("fivebar")
    std = dc.load("fivebar_standard")
    names, pi0 = std.standard_parameters()
    rng = np.random.default_rng(3)
    pi = pi0.copy()
    frames, nonneg = cons.structure(names)
    for k in frames:
        J = cons.pseudo_inertia(pi[k:k + 10]) * (1 + 0.3 * rng.uniform(-1, 1))
        c = np.r_[rng.uniform(-0.1, 0.1, 3), 1.0]
        pi[k:k + 10] = cons.frame_of(J + rng.uniform(0.1, 0.5) * np.outer(c, c))
    for k in nonneg:
        pi[k] = pi[k] * (1 + 0.3 * rng.uniform(-1, 1)) + (0.05 if names[k].endswith((".fv", ".fc")) else 0.0)
    truth = std.with_parameters(standard=pi)
    exc = ex.optimise(m, iterations=150)
    return {"m": m, "truth": truth, "pi": pi, "exc": exc, "samples": ex.torques(truth, exc.trajectory, DT)}


def _simulated(m: dc.runtime.Mechanism, s: dict) -> tuple[np.ndarray, ...]:
    """Our simulator's samples along the excitation: pieces of PIECE steps under the computed torques,
    each from the trajectory's state; the simulator's rates, its accelerations from ``forward``."""
    ind = [m.coordinates.index(c) for c in m.independent]
    Q, dQ, T = [], [], []
    for k in range(0, len(s["tau"]) - PIECE, PIECE):
        res = m.simulate("lda", s["q_ind"][k], s["dq_ind"][k], s["tau"][k:k + PIECE], PIECE * DT, DT)
        Q.append(res.q[:-1])
        dQ.append(res.dq[:-1])
        T.append(s["tau"][k:k + PIECE])
    Q, dQ, T = np.vstack(Q), np.vstack(dQ), np.vstack(T)
    A = m.forward_batch("lda", Q, dQ, T)
    return Q[:, ind], dQ[:, ind], A[:, ind], T


def _err(res, pi: np.ndarray) -> float:
    pb = res.basis.values(pi)
    return float(np.linalg.norm(res.base - pb) / np.linalg.norm(pb))


def test_noise_free_recovery_and_prediction(setup: dict) -> None:
    m, truth, pi = setup["m"], setup["truth"], setup["pi"]
    q, dq, ddq, tau = _simulated(truth, setup["samples"])
    res = identify(m, q, tau, dq, ddq)
    assert res.basis.rank == len(res.base) == 15  # docs/parameters.md: 11 inertial + 4 friction
    assert _err(res, pi) < 1e-8
    assert res.validation_rel < 1e-10
    assert np.all(res.rms < 1e-10 * np.abs(tau).max())
    # the identified model (the standard build bound to the consistent estimate) on another trajectory
    c = res.consistent()
    assert c.holds
    assert np.linalg.norm(res.basis.values(c.values) - res.base) <= 1e-9 * np.linalg.norm(res.base)
    other = ex.Fourier(3.0, m.workspace.mean(axis=1), 0.3 * np.array([[1.0, -0.5], [0.4, 0.8]]),
                       0.3 * np.array([[0.2, 0.6], [-0.7, 0.1]]))
    s2 = ex.torques(truth, other, 5e-3)
    s3 = ex.torques(res.mechanism(), other, 5e-3)
    assert np.abs(s3["tau"] - s2["tau"]).max() < 1e-8 * np.abs(s2["tau"]).max()
    # a known load: its share is y0, the same base parameters come back
    loaded = ex.torques(truth, setup["exc"].trajectory, DT, f_ext=[2.0, -3.0])
    assert loaded["f_ext"].shape == (len(loaded["tau"]), 2)
    res2 = identify(m, loaded["q_ind"], loaded["tau"], loaded["dq_ind"], loaded["ddq_ind"], f_ext=loaded["f_ext"])
    assert _err(res2, pi) < 1e-8
    # and what the base estimate predicts directly
    pred = res.predict(s2["q_ind"], s2["dq_ind"], s2["ddq_ind"])
    assert np.abs(pred - s2["tau"]).max() < 1e-8 * np.abs(s2["tau"]).max()


def test_torque_noise_within_three_standard_errors(setup: dict) -> None:
    """Gaussian noise of sigma = 0.01 N m (about 1 % of the torques) on both drives, 20 seeds: the error of
    every base parameter within 3 reported standard errors on at least 18 of them."""
    m, pi, s = setup["m"], setup["pi"], setup["samples"]
    sigma = 0.01
    inside = 0
    for seed in range(20):
        noisy = s["tau"] + np.random.default_rng(100 + seed).normal(0.0, sigma, s["tau"].shape)
        res = identify(m, s["q_ind"], noisy, s["dq_ind"], s["ddq_ind"])
        z = np.abs(res.base - res.basis.values(pi)) / res.std
        inside += bool(z.max() <= 3.0)
        assert np.allclose(res.sigma, sigma, rtol=0.1)  # the second step's weights found the noise
    assert inside >= 18, f"{inside} of 20 seeds within 3 standard errors"


@pytest.mark.parametrize("noise,polyorder,window,bound", [(1e-5, 4, None, 0.005), (1e-4, 4, None, 0.03),
                                                        (0.0, 2, 5, 1e-3)])
def test_position_noise_through_differentiation(setup: dict, noise: float, polyorder: int, window: int | None,
                                                bound: float) -> None:
    """Angles with Gaussian noise, rates from the default Savitzky-Golay fit (degree 4 over 0.2 s), and the
    seed's parabola (degree 2 over 5 samples) on clean angles: the relative error of the base parameters is
    reported (docs/identification.md), bounded here only loosely, and the consistent estimate is a body."""
    m, pi, s = setup["m"], setup["pi"], setup["samples"]
    q = s["q_ind"] + np.random.default_rng(7).normal(0.0, noise, s["q_ind"].shape)
    res = identify(m, q, s["tau"], dt=DT, polyorder=polyorder, window=window)
    w = 201 if window is None else window
    assert res.window == w and res.polyorder == polyorder and res.n_fit + res.n_holdout == len(q) - (w - 1)
    assert _err(res, pi) < bound
    assert res.consistent().holds


def test_position_noise_on_a_platform_robot() -> None:
    """The 3-RRR, whose independent coordinates are the platform's x, y (m) and phi (rad): noise of 1e-6 m
    on the translations and 1e-5 rad on the angle, rates by the default differentiation. Its own recipe is
    the truth (the excitation's torques are its inverse dynamics)."""
    from dyncodegen.identification.data import prismatic

    m = dc.load("rrr3")
    assert list(prismatic(m)) == [True, True, False]
    s = ex.torques(m, ex.optimise(m, iterations=100).trajectory, DT)
    sd = np.where(prismatic(m), 1e-6, 1e-5)
    q = s["q_ind"] + np.random.default_rng(8).normal(size=s["q_ind"].shape) * sd
    res = identify(m, q, s["tau"], dt=DT)
    assert _err(res, m.standard_parameters()[1]) < 0.05
    assert res.consistent().holds


def test_elastic_recovery_from_simulation() -> None:
    """The elastic five-bar under the rigid excitation's torques (pieces from undeflected states): its
    25 base parameters, the springs' and dampers' among them, from the simulator's samples."""
    rigid, m = dc.load("fivebar"), dc.load("fivebar_elastic")
    s = ex.torques(rigid, ex.optimise(rigid, iterations=60).trajectory, 1e-3)
    dt, up = 2e-4, 5
    iq = [m.independent.index(c) for c in rigid.independent]
    tau = np.repeat(s["tau"], up, axis=0)
    qi, dqi = np.zeros((len(tau), m.ni)), np.zeros((len(tau), m.ni))
    qi[:, iq], dqi[:, iq] = np.repeat(s["q_ind"], up, axis=0), np.repeat(s["dq_ind"], up, axis=0)
    ind = [m.coordinates.index(c) for c in m.independent]
    Q, dQ, T = [], [], []
    for k in range(0, len(tau) - 1000, 1000):
        r = m.simulate("lda", qi[k], dqi[k], tau[k:k + 1000], 1000 * dt, dt)
        Q.append(r.q[:-1])
        dQ.append(r.dq[:-1])
        T.append(tau[k:k + 1000])
    Q, dQ, T = np.vstack(Q), np.vstack(dQ), np.vstack(T)
    A = m.forward_batch("lda", Q, dQ, T)
    res = identify(m, Q[:, ind], T, dQ[:, ind], A[:, ind])
    assert res.basis.rank == 25
    assert _err(res, m.standard_parameters()[1]) < 1e-8
    assert {"K[qe_1,qe_1]", "D[qe_2,qe_2]"} <= set(res.names)


def test_bad_data_refused(setup: dict) -> None:
    m, s = setup["m"], setup["samples"]
    q, tau, dq, ddq = s["q_ind"], s["tau"], s["dq_ind"], s["ddq_ind"]
    bad = q.copy()
    bad[17, 1] = np.nan
    with pytest.raises(ValueError, match=r"q_ind: 1 values are NaN or inf, the first in row 17, column qa_2"):
        identify(m, bad, tau, dq, ddq)
    with pytest.raises(ValueError, match=r"tau: expected shape \(N, 2\)"):
        identify(m, q, tau[:, :1], dq, ddq)
    with pytest.raises(ValueError, match=r"tau: 99 samples, q_ind has"):
        identify(m, q, tau[:99], dq, ddq)
    with pytest.raises(ValueError, match="ddq_ind: missing"):
        identify(m, q, tau, dq)
    with pytest.raises(ValueError, match="pass them, or dt"):
        identify(m, q, tau)
    with pytest.raises(ValueError, match="not both"):
        identify(m, q, tau, dq, ddq, dt=DT)
    with pytest.raises(ValueError, match="samples to fit"):
        identify(m, q[:10], tau[:10], dq[:10], ddq[:10])
    with pytest.raises(ValueError, match="span less than the default window of 0.2 s"):
        identify(m, q[:150], tau[:150], dt=DT)
    with pytest.raises(ValueError, match="window of 201 needs at least 203"):
        identify(m, q[:202], tau[:202], dt=DT)
    with pytest.raises(ValueError, match="window: expected an odd number"):
        identify(m, q, tau, dt=DT, window=10)
    with pytest.raises(ValueError, match="window: expected an integer >= 7"):
        identify(m, q, tau, dt=DT, window=5)  # degree 4 needs 7 samples at least
    with pytest.raises(ValueError, match="window: differentiation only"):
        identify(m, q, tau, dq, ddq, window=11)
    for dt in (0.0, -1e-3, float("inf"), True, "1e-3"):
        with pytest.raises(ValueError, match="dt: expected a positive number"):
            identify(m, q, tau, dt=dt)
    with pytest.raises(ValueError, match="q_ind: expected real numbers, got complex"):
        identify(m, q + 1j, tau, dt=DT)
    with pytest.raises(ValueError, match="f_ext: 3999 samples, q_ind has 4000"):
        identify(m, q, tau, dt=DT, f_ext=np.zeros((3999, 2)))
    with pytest.raises(ValueError, match="weights: 10 samples, q_ind has 4000"):
        identify(m, q, tau, dq, ddq, weights=np.ones((10, 2)))
    with pytest.raises(ValueError, match="holdout: expected a fraction"):
        identify(m, q, tau, dq, ddq, holdout=1.5)
    with pytest.raises(ValueError, match="weights: must be positive"):
        identify(m, q, tau, dq, ddq, weights=[1.0, -1.0])
    # a motion of one drive only: the other arm's parameters are not excited, and named
    still = q.copy()
    still[:, 1] = q[0, 1]
    d1, d2 = dq.copy(), ddq.copy()
    d1[:, 1] = d2[:, 1] = 0.0
    with pytest.raises(ValueError, match=r"does not excite \d+ of the 15 base parameters \(.*qa_2"):
        identify(m, still, tau, d1, d2)
