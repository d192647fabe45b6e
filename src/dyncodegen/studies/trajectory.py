"""Reference motions: a straight end-effector line under a quintic time law, its joint motion by
inverse kinematics, and the drive torques that produce it (the model's inverse dynamics).

Used by ``dyncodegen verify`` (the chapter's experiment) and by the simulation benchmark. Works for
any recipe whose kinematic independent coordinates (the independent ones that are not elastic)
are as many as the end-effector coordinates X; elastic coordinates are held at zero.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

NEWTON_STEPS = 12  # from the previous sample's solution; quadratic convergence needs far fewer
IK_TOL = 1e-12  # m, largest end-effector position error accepted from the inverse kinematics


def quintic(t: np.ndarray, duration: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Path parameter s(t) in [0, 1] with zero rate and acceleration at both ends, and its
    first two time derivatives; held at 1 after ``duration``."""
    if not duration > 0:
        raise ValueError(f"duration: must be positive, got {duration!r}")
    u = np.clip(np.asarray(t, dtype=float) / duration, 0.0, 1.0)
    s = u**3 * (10 - 15 * u + 6 * u**2)
    ds = 30 * u**2 * (1 - u) ** 2 / duration
    dds = 60 * u * (1 - u) * (1 - 2 * u) / duration**2
    return s, ds, dds


@dataclass
class Motion:
    """Sampled reference motion: times, end-effector X (rows), and tree q, dq, ddq."""

    t: np.ndarray
    X: np.ndarray
    dX: np.ndarray
    ddX: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    q_ind: np.ndarray
    dq_ind: np.ndarray


def line(t: np.ndarray, p_a: Sequence[float], p_e: Sequence[float], t_move: float,
         back: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """X, X', X'' along the straight line p_a -> p_e in t_move (quintic), then at rest; with
    ``back`` the motion returns p_e -> p_a over the next t_move."""
    pa, pe = np.asarray(p_a, dtype=float), np.asarray(p_e, dtype=float)
    t = np.asarray(t, dtype=float)
    s, ds, dds = quintic(t, t_move)
    if back:
        s2, ds2, dds2 = quintic(np.clip(t - t_move, 0.0, None), t_move)
        s, ds, dds = s - s2, ds - ds2, dds - dds2
    d = pe - pa
    return pa + np.outer(s, d), np.outer(ds, d), np.outer(dds, d)


class _Kinematics:
    """CasADi functions of the kinematic independent coordinates qk (elastic ones at zero)."""

    def __init__(self, mech: Any) -> None:
        sm = mech.symbolic()
        tree = sm.tree
        ind = [mech.coordinates.index(n) for n in mech.independent]
        self.kin = [k for k, i in enumerate(ind) if mech.coordinates[i] not in mech.elastic]
        nx = int(tree.X.numel())
        if len(self.kin) != nx:
            raise ValueError(f"{mech.name}: {len(self.kin)} kinematic independent coordinates for {nx} "
                             "end-effector coordinates; the line needs as many of each")
        qk, dqk, ddqk = (ca.SX.sym(n, nx) for n in ("qk", "dqk", "ddqk"))
        qi = ca.SX.zeros(mech.ni)
        qi[self.kin] = qk
        q = sm.functions["assemble"].function(qi, ca.SX.zeros(mech.ni))[0]
        X = ca.Function("X", [tree.q], [tree.X])(q)
        Jx = ca.jacobian(X, qk)
        Jq = ca.jacobian(q, qk)
        dq = ca.mtimes(Jq, dqk)
        ddq = ca.mtimes(Jq, ddqk) + ca.mtimes(ca.jacobian(dq, qk), dqk)
        xdot_vp = ca.mtimes(ca.jacobian(ca.mtimes(Jx, dqk), qk), dqk)
        self.pose = ca.Function("pose", [qk], [X, Jx, q])
        self.rates = ca.Function("rates", [qk, dqk, ddqk], [q, dq, ddq, ca.mtimes(Jx, dqk),
                                                            ca.mtimes(Jx, ddqk) + xdot_vp])
        vp = ca.Function("vp", [qk, dqk], [xdot_vp])
        dX, ddX = ca.SX.sym("dX", nx), ca.SX.sym("ddX", nx)
        v = ca.solve(Jx, dX)
        self.solve_rates = ca.Function("solve_rates", [qk, dX, ddX], [v, ca.solve(Jx, ddX - vp(qk, v))])
        self.nx = nx


def joint_motion(mech: Any, t: np.ndarray, X: np.ndarray, dX: np.ndarray, ddX: np.ndarray,
                 qk_guess: Sequence[float] | None = None) -> Motion:
    """Inverse kinematics along sampled X(t): Newton from the previous sample, checked to IK_TOL."""
    k = _Kinematics(mech)
    n = len(t)
    if X.shape != (n, k.nx):
        raise ValueError(f"X: expected shape ({n}, {k.nx}), got {X.shape}")
    ind = [mech.coordinates.index(c) for c in mech.independent]
    guess = np.asarray(mech.home, dtype=float)[k.kin] if qk_guess is None else np.asarray(qk_guess, dtype=float)
    QK = np.empty((n, k.nx))
    qk = guess.copy()
    for j in range(n):
        for _ in range(NEWTON_STEPS):
            x, J, _q = k.pose(qk)
            r = np.array(x).ravel() - X[j]
            if np.abs(r).max() < IK_TOL:
                break
            qk = qk - np.linalg.solve(np.array(J), r)
        else:
            raise ValueError(f"inverse kinematics: X = {X[j].tolist()} (sample {j}, t = {t[j]:.6g} s) is not "
                             f"reached within {IK_TOL} m (left {np.abs(r).max():.2e} m)")
        QK[j] = qk
    rates = k.solve_rates.map(n)
    dQK, ddQK = (np.array(a).T for a in rates(QK.T, dX.T, ddX.T))
    q, dq, ddq, _, _ = (np.array(a).T for a in k.rates.map(n)(QK.T, dQK.T, ddQK.T))
    return Motion(np.asarray(t, float), X, dX, ddX, q, dq, ddq, q[:, ind], dq[:, ind])


def line_motion(mech: Any, t: np.ndarray, p_a: Sequence[float], p_e: Sequence[float], t_move: float,
                back: bool = False, qk_guess: Sequence[float] | None = None) -> Motion:
    """The joint motion along the quintic straight line of ``line`` (inverse kinematics): the
    open-loop path of the simulation benchmark, the lag study and the verification."""
    return joint_motion(mech, t, *line(t, p_a, p_e, t_move, back=back), qk_guess=qk_guess)


def torques(mech: Any, motion: Motion) -> np.ndarray:
    """Drive torques (rows = samples) from the mechanism's inverse dynamics along the motion."""
    inv = mech.symbolic().functions["inverse"].function.map(len(motion.t))
    out = inv(motion.q.T, motion.dq.T, motion.ddq.T, np.zeros((mech.nf, len(motion.t))))
    return np.array(out[0]).T


def end_effector(mech: Any, q: np.ndarray) -> np.ndarray:
    """End-effector coordinates X (rows) of tree states q (rows); for a point end effector this
    is chain 1's tip."""
    tree = mech.symbolic().tree
    f = ca.Function("X", [tree.q], [tree.X]).map(len(q))
    return np.array(f(np.asarray(q, float).T)).T
