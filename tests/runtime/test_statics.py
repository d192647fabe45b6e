"""Static equilibrium (statics.equilibrium): the rest pose under constant drive torques."""

from __future__ import annotations

import numpy as np
import pytest

import dyncodegen as dc
from dyncodegen.errors import AssemblyError
from dyncodegen.runtime import statics
from dyncodegen.studies import trajectory
from dyncodegen.studies.scenario import P_A, RIGID_RECIPE, locked_rigid_params

POSE = np.array([2.0, 1.1])  # rigid five-bar, inside its workspace


@pytest.fixture(scope="module")
def rigid_mj() -> dc.runtime.Mechanism:
    """The rigid five-bar with the elastic one's elbow masses: its elastic coordinates locked."""
    return dc.load(RIGID_RECIPE, locked_rigid_params())


def _hold(m: dc.runtime.Mechanism, q_ind: np.ndarray, f_ext: np.ndarray | None = None) -> np.ndarray:
    q, dq = m.assemble(q_ind, np.zeros(m.ni))
    return m.inverse(q, dq, np.zeros(m.nq), f_ext)


def test_rigid_returns_the_pose_the_torques_came_from(fivebar: dc.runtime.Mechanism) -> None:
    """Torques from inverse dynamics at rest at a pose: the equilibrium from a guess 0.05 rad off is that pose."""
    tau = _hold(fivebar, POSE)
    q = statics.equilibrium(fivebar, tau, POSE + [0.05, -0.05], tol=1e-12)
    assert np.abs(q - POSE).max() < 1e-10


def test_rigid_with_external_load(fivebar: dc.runtime.Mechanism) -> None:
    f = np.array([3.0, -4.0])
    tau = _hold(fivebar, POSE, f)
    assert np.abs(statics.equilibrium(fivebar, tau, POSE + 0.03, f_ext=f, tol=1e-12) - POSE).max() < 1e-10
    # without the load the same torques hold another pose
    assert np.abs(statics.equilibrium(fivebar, tau, POSE + 0.03) - POSE).max() > 1e-3


@pytest.fixture(scope="module")
def elastic_start(fivebar_elastic: dc.runtime.Mechanism, rigid_mj: dc.runtime.Mechanism) -> dict:
    """The rigid model's holding torques at p_A and the elastic equilibrium under them."""
    X, dX, ddX = trajectory.line(np.zeros(1), P_A, P_A, 1.0)
    motion = trajectory.joint_motion(rigid_mj, np.zeros(1), X, dX, ddX)
    qk = motion.q_ind[0]
    tau = _hold(rigid_mj, qk)
    guess = np.array([qk[0], 0.0, qk[1], 0.0])
    q_ind = statics.equilibrium(fivebar_elastic, tau, guess, tol=1e-12)
    return {"tau": tau, "qk": qk, "q_ind": q_ind, "q": fivebar_elastic.assemble(q_ind, np.zeros(4))[0]}


def test_elastic_equilibrium_is_at_rest(fivebar_elastic: dc.runtime.Mechanism, elastic_start: dict) -> None:
    """Forward accelerations at the equilibrium: rounding level. Tolerance: 1e-11 g for each tree coordinate
    (times 1 m for angles), far below the ~1e-6 g a deflection error of 1e-12 m would cause."""
    m = fivebar_elastic
    ddq = m.forward("lda", elastic_start["q"], np.zeros(m.nq), elastic_start["tau"])
    assert np.abs(ddq).max() < 1e-11 * m.params["g"]
    ddq = m.forward("scdd", elastic_start["q"], np.zeros(m.nq), elastic_start["tau"])
    assert np.abs(ddq).max() < 1e-11 * m.params["g"]


def test_elastic_deflections_carry_the_rigid_models_elbow_loads(
        fivebar_elastic: dc.runtime.Mechanism, rigid_mj: dc.runtime.Mechanism, elastic_start: dict) -> None:
    """c * qe_i equals the lateral load on elbow i, found independently from the rigid model's statics: the force
    the lower arm puts on the elbow (-f_i - m2 g, by the lower arm's force balance with its cut force f_i on the
    end effector) plus the elbow mass's weight, along the upper arm's left normal. The geometries differ by the
    deflections (qe / l1 ~ 1e-5), so the tolerance is 1e-4 relative."""
    p = rigid_mj.params
    q_r, dq_r = rigid_mj.assemble(elastic_start["qk"], np.zeros(2))
    ddq, f_cut = rigid_mj.forward("lda", q_r, dq_r, elastic_start["tau"], return_forces=True)
    assert np.abs(ddq).max() < 1e-9  # the rigid model is at rest under its own holding torques
    c = fivebar_elastic.params["c"]
    q = elastic_start["q"]
    for i in (0, 1):
        qa = q_r[rigid_mj.coordinates.index(f"qa_{i + 1}")]
        normal = np.array([-np.sin(qa), np.cos(qa)])
        load = normal @ (-f_cut[2 * i:2 * i + 2] - np.array([0.0, (p["m2"] + p["mj"]) * p["g"]]))
        spring = c * q[fivebar_elastic.coordinates.index(f"qe_{i + 1}")]
        assert spring == pytest.approx(load, rel=1e-4), (i, spring, load)
        assert abs(load) > 5.0  # a real load: N, not rounding
    # deflections of a few µm, as the chapter's stiffness implies
    assert 1e-7 < np.abs(q[[1, 4]]).max() < 1e-5


def test_tangent_stiffness_is_the_hessian_of_the_potential(
        fivebar_elastic: dc.runtime.Mechanism, elastic_start: dict) -> None:
    """About a rest pose under constant torques the linearized motion's stiffness is the Hessian of
    Pi(q_ind) = V(assemble(q_ind)) - tau . q_a (gravity and springs; the closure is holonomic), here by
    central differences of the generated energy: another route than statics' differences of forward
    dynamics. The deflection diagonal is c plus a load-dependent geometric part of about -20 N/m (4e-6 of c):
    that part is compared on its own, so dropping it (K_ee = c) fails."""
    m = fivebar_elastic
    q_ind, tau = elastic_start["q_ind"], elastic_start["tau"]
    K = statics.tangent_stiffness(m, q_ind, tau)
    assert np.abs(K - K.T).max() < 1e-6 * np.abs(K).max()
    ia = [m.independent.index(n) for n in m.actuated]

    def pi(x: np.ndarray) -> float:
        q, _ = m.assemble(x, np.zeros(m.ni))
        return m.energy(q, np.zeros(m.nq))[1] - float(tau @ x[ia])

    h = np.array([1e-5 if n in m.elastic else 1e-4 for n in m.independent])  # rounding ~ 1e-15 V / h^2
    H = np.empty_like(K)
    for i in range(m.ni):
        for j in range(m.ni):
            ei, ej = np.eye(m.ni)[i] * h[i], np.eye(m.ni)[j] * h[j]
            H[i, j] = (pi(q_ind + ei + ej) - pi(q_ind + ei - ej) - pi(q_ind - ei + ej)
                       + pi(q_ind - ei - ej)) / (4 * h[i] * h[j])
    c = m.params["c"]
    for i in range(m.ni):
        for j in range(m.ni):
            if i == j and m.independent[i] in m.elastic:
                geometric = H[i, i] - c
                assert abs(geometric) > 5.0  # a real load-dependent part
                assert K[i, i] - c == pytest.approx(geometric, rel=5e-3), (i, K[i, i] - c, geometric)
            else:
                assert K[i, j] == pytest.approx(H[i, j], rel=1e-4, abs=1e-6), (i, j, K[i, j], H[i, j])


def test_bad_inputs_raise(fivebar: dc.runtime.Mechanism, fivebar_elastic: dc.runtime.Mechanism) -> None:
    tau = _hold(fivebar, POSE)
    eq = statics.equilibrium
    with pytest.raises(ValueError, match=r"tau: expected a vector of length 2"):
        eq(fivebar, [1.0, 2.0, 3.0], POSE)
    with pytest.raises(ValueError, match=r"q_guess: expected a vector of length 4"):
        eq(fivebar_elastic, tau, POSE)
    with pytest.raises(ValueError, match=r"f_ext: expected a vector of length 2"):
        eq(fivebar, tau, POSE, f_ext=[1.0])
    with pytest.raises(ValueError, match=r"tau: contains NaN"):
        eq(fivebar, [np.nan, 0.0], POSE)
    with pytest.raises(ValueError, match=r"tol: must be a positive"):
        eq(fivebar, tau, POSE, tol=0.0)
    with pytest.raises(ValueError, match=r"max_iter: must be a whole number"):
        eq(fivebar, tau, POSE, max_iter=0)
    with pytest.raises(AssemblyError, match=r"equilibrium: the guess q_ind = .* does not assemble"):
        eq(fivebar, tau, [np.pi, 0.0])
    with pytest.raises(ValueError, match=r"equilibrium: no convergence in 1 Newton steps .* residual left in qa_"):
        eq(fivebar, tau, POSE + 0.2, max_iter=1)


def test_equilibrium_angles_nearest_the_guess(fivebar) -> None:
    """From a far guess Newton lands on an equilibrium a turn away (qa_1 = -2.46 from a guess of 3.02):
    the angles come back shifted by whole turns to lie within pi of the guess, still at rest there."""
    from dyncodegen.runtime.statics import residual

    m = fivebar
    q, dq = m.assemble(m.home, np.zeros(m.ni))
    tau = m.inverse(q, dq, np.zeros(m.nq))
    guess = np.array([3.023, 1.45])
    rest = m.equilibrium(tau, guess)
    assert np.all(np.abs(rest - guess) <= np.pi)
    assert np.abs(residual(m, rest, tau)).max() < 1e-8
    # the pose is a different branch from home, not home itself told another way
    assert np.abs(rest - m.home).max() > 0.5
