"""The second seed's experiments on our models (issue 14): data, differentiation, the ANFIS route, the
regressor route, and a computed-torque controller on the simulator.

Everything is a function of a compiled mechanism (``arm2`` or ``pantograph``; any recipe whose drives are
its independent coordinates works) and a ``Spec`` of the ranges the data cover. Our C is the simulator and
the ground truth: the exact torques come from ``inverse``, A(theta) from ``mass_matrix``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...identification import anfis, differentiation, extraction
from ...identification import excitation as ex

DT = 1e-3  # s: the time series' sampling, 1 kHz as the issue asks
SUBSTEPS = 10  # RK4 steps of the simulator per sample
ModelAH = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]  # (q, dq) -> A (n, n), H (n,)


@dataclass(frozen=True)
class Spec:
    """The ranges the data cover, per independent coordinate: positions are the recipe's workspace box;
    rates and accelerations are drawn uniformly in +-``rates``, +-``accels``. ``step``: the query
    accelerations' size for the extraction (a_0 = 0, a_i = step_i e_i)."""

    rates: tuple[float, ...]
    accels: tuple[float, ...]
    step: tuple[float, ...]
    period: float = 4.0        # s, the time series' Fourier trajectory
    harmonics: int = 3
    fill: float = 0.8          # of the workspace box, the rates' and the accelerations' ranges a trajectory uses


SPECS: dict[str, Spec] = {
    "arm2": Spec(rates=(2.0, 2.0), accels=(5.0, 5.0), step=(2.5, 2.5), period=10.0),
    "pantograph": Spec(rates=(1.5, 0.15), accels=(6.0, 0.6), step=(3.0, 0.3), period=8.0),
}


def spec_for(m: Any) -> Spec:
    if m.recipe.mechanism not in SPECS:
        raise ValueError(f"{m.name}: the seed's experiments are set up for {', '.join(SPECS)} "
                         f"(mechanism {m.recipe.mechanism!r} has no ranges here)")
    return SPECS[m.recipe.mechanism]


# --------------------------------------------------------------------------------------------- data
def state_samples(m: Any, spec: Spec, n: int, seed: int = 0) -> dict[str, np.ndarray]:
    """n random states (positions in the workspace, rates and accelerations in the spec's ranges) and
    their exact drive torques: the seed's arm data, samples of eq. (17)."""
    rng = np.random.default_rng(seed)
    lo, hi = m.workspace[:, 0], m.workspace[:, 1]
    th = lo + (hi - lo) * rng.uniform(size=(n, m.ni))
    dth = np.asarray(spec.rates) * rng.uniform(-1, 1, (n, m.ni))
    ddth = np.asarray(spec.accels) * rng.uniform(-1, 1, (n, m.ni))
    return {"q": th, "dq": dth, "ddq": ddth, "tau": extraction.exact_torques(m)(th, dth, ddth)}


def trajectory(m: Any, spec: Spec, seed: int = 0) -> ex.Fourier:
    """A Fourier trajectory within ``fill`` of the workspace box, of the rates' and of the accelerations'
    ranges (its bounds, the sums over the harmonics, are scaled to them), so that a map trained on the
    random states can be queried along it."""
    rng = np.random.default_rng(seed)
    lo, hi = m.workspace[:, 0], m.workspace[:, 1]
    centre, half = (lo + hi) / 2, spec.fill * (hi - lo) / 2
    L, w = spec.harmonics, 2 * math.pi / spec.period
    a = rng.normal(size=(m.ni, L))
    b = rng.normal(size=(m.ni, L))
    l = np.arange(1, L + 1)
    size = np.hypot(a, b)
    # the bounds of q - c, q' and q'' (sum over the harmonics), each kept within `fill` of its range
    bounds = np.column_stack([(size / (l * w)).sum(axis=1) / half,
                              size.sum(axis=1) / (spec.fill * np.asarray(spec.rates)),
                              (size * l * w).sum(axis=1) / (spec.fill * np.asarray(spec.accels))])
    scale = (1.0 / bounds.max(axis=1))[:, None]
    return ex.Fourier(spec.period, centre, a * scale, b * scale)


def time_series(m: Any, spec: Spec, seconds: float, seed: int = 0) -> dict[str, np.ndarray]:
    """Our C simulator along the trajectory, sampled at 1 kHz: one continuous run, the drives under
    computed torque with the true model (the seed moved its leg with a controller to collect data), the
    controller updated every RK4 step (1/SUBSTEPS ms) so that the torque, and with it the acceleration,
    steps only a little between updates. Each sample holds the simulator's positions and rates, the torque
    it applies from that instant, and ``forward``'s acceleration there under that torque."""
    traj = trajectory(m, spec, seed)
    gains = Gains()
    h = DT / SUBSTEPS
    n = int(round(seconds / DT)) * SUBSTEPS
    qd, dqd, ddqd = traj.evaluate(np.arange(n + 1) * h)
    inverse = extraction.exact_torques(m)
    ind = [m.coordinates.index(c) for c in m.independent]
    q, dq = qd[0].copy(), dqd[0].copy()
    Q, dQ, T = [], [], []
    for k in range(n):
        cmd = ddqd[k] + gains.kd * (dqd[k] - dq) + gains.kp * (qd[k] - q)
        tau = inverse(q[None], dq[None], cmd[None])[0]
        res = m.simulate("lda", q, dq, tau, h, h)
        if k % SUBSTEPS == 0:
            Q.append(res.q[0])
            dQ.append(res.dq[0])
            T.append(tau)
        q, dq = res.q[-1][ind], res.dq[-1][ind]
    Q, dQ, T = np.array(Q), np.array(dQ), np.array(T)
    A = m.forward_batch("lda", Q, dQ, T)
    return {"t": np.arange(len(Q)) * DT, "q": Q[:, ind], "dq": dQ[:, ind], "ddq": A[:, ind], "tau": T}


def noisy(q: np.ndarray, sigma: float, seed: int = 0) -> np.ndarray:
    """Positions with white Gaussian noise of standard deviation sigma (rad or m) on every coordinate."""
    if sigma == 0:
        return q.copy()
    return q + np.random.default_rng(seed + 1000).normal(0.0, sigma, q.shape)


def differentiation_errors(series: dict[str, np.ndarray], sigma: float, seed: int = 0) -> list[dict[str, Any]]:
    """RMS error of the rates and accelerations of each scheme (eqs. 7-8, 11-12) against the simulator's."""
    q = noisy(series["q"], sigma, seed)
    out = []
    for scheme in differentiation.SCHEMES:
        mo = differentiation.rates(q, DT, scheme)
        k = mo.keep
        for j in range(q.shape[1]):
            out.append({"noise": sigma, "scheme": scheme, "joint": j + 1,
                        "dq_rms": float(np.sqrt(np.mean((mo.dq[:, j] - series["dq"][k, j]) ** 2))),
                        "ddq_rms": float(np.sqrt(np.mean((mo.ddq[:, j] - series["ddq"][k, j]) ** 2))),
                        "dq_scale": float(np.sqrt(np.mean(series["dq"][k, j] ** 2))),
                        "ddq_scale": float(np.sqrt(np.mean(series["ddq"][k, j] ** 2)))})
    return out


def from_series(series: dict[str, np.ndarray], sigma: float, scheme: str = "parabola", seed: int = 0
                ) -> dict[str, np.ndarray]:
    """Samples as a user would have them: noisy positions, the seed's rates, the torques at those rows."""
    mo = differentiation.rates(noisy(series["q"], sigma, seed), DT, scheme)
    return {"q": mo.q, "dq": mo.dq, "ddq": mo.ddq, "tau": series["tau"][mo.keep]}


def subsample(d: dict[str, np.ndarray], n: int, seed: int = 0) -> dict[str, np.ndarray]:
    idx = np.sort(np.random.default_rng(seed).choice(len(d["q"]), size=min(n, len(d["q"])), replace=False))
    return {k: v[idx] for k, v in d.items()}


# ----------------------------------------------------------------------------------- the ANFIS route
@dataclass
class AnfisFit:
    """One ANFIS per joint, tau_j = f_j(theta, theta', theta''), with its training and validation RMSE."""

    models: list[anfis.Anfis]
    train_rmse: list[float]
    val_rmse: list[float]
    seconds: list[float]

    def torques(self, theta: np.ndarray, dtheta: np.ndarray, ddtheta: np.ndarray) -> np.ndarray:
        X = np.hstack([theta, dtheta, ddtheta])
        return np.column_stack([f(X) for f in self.models])


def fit_anfis(d: dict[str, np.ndarray], epochs: int, val_fraction: float = 0.25,
              progress: Callable[[int, int, int, float, float], None] | None = None) -> AnfisFit:
    """Train one ANFIS per joint on (1 - val_fraction) of the samples drawn at random (a fixed draw),
    validate on the rest.
    ``progress(joint, epoch, epochs, train, val)`` after every epoch."""
    import time

    X = np.hstack([d["q"], d["dq"], d["ddq"]])
    n_val = int(round(val_fraction * len(X)))
    order = np.random.default_rng(0).permutation(len(X))  # a time series' samples: not its last quarter
    fit, val = np.sort(order[n_val:]), np.sort(order[:n_val])
    models, tr, va, secs = [], [], [], []
    for j in range(d["tau"].shape[1]):
        t0 = time.perf_counter()
        cb = None if progress is None else (lambda e, t, v, j=j: progress(j + 1, e, epochs, t, v))
        mj = anfis.fit(X[fit], d["tau"][fit, j], epochs=epochs, X_val=X[val], y_val=d["tau"][val, j], progress=cb)
        secs.append(time.perf_counter() - t0)
        models.append(mj)
        tr.append(float(np.sqrt(np.mean((mj(X[fit]) - d["tau"][fit, j]) ** 2))))
        va.append(float(np.sqrt(np.mean((mj(X[val]) - d["tau"][val, j]) ** 2))))
    return AnfisFit(models, tr, va, secs)


def queries(spec: Spec, scale: float = 1.0) -> np.ndarray:
    return np.vstack([np.zeros(len(spec.step)), np.diag(np.asarray(spec.step) * scale)])


def extraction_table(m: Any, torques: extraction.TorqueMap, theta: np.ndarray, dtheta: np.ndarray,
                     q_acc: np.ndarray, rmse: list[float] | None = None) -> dict[str, Any]:
    """A from the map at each (theta, theta') beside the model's A; with ``rmse``, also the fallback (33)."""
    ext = extraction.extract(torques, theta, dtheta, q_acc)
    model = np.array([m.mass_matrix(q) for q in extraction_tree(m, theta)])
    out = {"theta": theta, "A": ext.A, "A_model": model, "H": ext.H, "extraction": ext,
           "H_model": extraction.exact_torques(m)(theta, dtheta, np.zeros_like(theta))}
    if rmse is not None:
        out["A_fallback"] = extraction.fallback(ext, rmse)
    return out


def extraction_tree(m: Any, theta: np.ndarray) -> np.ndarray:
    """Tree coordinates of positions given in the independent ones (assembly)."""
    return m.assemble_batch(theta, np.zeros_like(theta))[0]


# -------------------------------------------------------------------------------- the regressor route
def regressor_route(m: Any, d: dict[str, np.ndarray]) -> Any:
    """Base parameters by least squares (``identify``) from the samples' positions, rates and torques."""
    from ...identification.estimate import identify

    return identify(m, d["q"], d["tau"], d["dq"], d["ddq"])


def regressor_sg(m: Any, series: dict[str, np.ndarray], sigma: float, seed: int = 0) -> Any:
    """The regressor route as ``identify`` runs it on positions alone: its own Savitzky-Golay rates (the
    default, degree 4 over 0.2 s) from the noisy positions of the whole series."""
    from ...identification.estimate import identify

    return identify(m, noisy(series["q"], sigma, seed), series["tau"], dt=DT)


def base_torques(m: Any, ident: Any) -> extraction.TorqueMap:
    """The identified model as a torque map: tau = Y_b(q, q', q'') pi_b with the estimated base parameters,
    the regressor's base columns at the tree states of each sample (assembly). It is affine in q'', so the
    extraction gives its A exactly; this is A "rebuilt from the base parameters" without going through a
    standard-parameter estimate (the consistent one, ``Identification.mechanism()``, stops at 3.4e-5 of A
    on the pantograph from exact data)."""
    from ...identification.data import Motion, tree_states

    cols, x = ident.basis.columns, ident.base

    def torques(theta: np.ndarray, dtheta: np.ndarray, ddtheta: np.ndarray) -> np.ndarray:
        Q, dQ, ddQ = tree_states(m, Motion(theta, dtheta, ddtheta, slice(0, len(theta)), None))
        Y, y0 = m.regressor_batch(Q, dQ, ddQ)
        return Y[:, : m.nu][:, :, cols] @ x + y0[:, : m.nu]

    return torques


def identified_A_H(m: Any, ident: Any, theta: np.ndarray, dtheta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A and H of the identified base parameters (``base_torques``)."""
    f = base_torques(m, ident)
    A = extraction.extract(f, theta, dtheta, extraction.default_queries(m.ni, 1.0)).A
    return A, f(theta, dtheta, np.zeros_like(theta))


def identified_model(m: Any, ident: Any) -> ModelAH:
    def f(q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        A, H = identified_A_H(m, ident, q[None], dq[None])
        return A[0], H[0]
    return f


def model_A_H(mech: Any, theta: np.ndarray, dtheta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A(theta) and H(theta, theta') of a compiled model (the true one, or an identified one)."""
    Q = extraction_tree(mech, theta)
    A = np.array([mech.mass_matrix(q) for q in Q])
    H = extraction.exact_torques(mech)(theta, dtheta, np.zeros_like(theta))
    return A, H


# -------------------------------------------------------------------------------------- the controller
@dataclass(frozen=True)
class Gains:
    """Computed torque plus PD: ddq_cmd = ddq_d + Kd (dq_d - dq) + Kp (q_d - q), Kp = w^2, Kd = 2 zeta w."""

    bandwidth: float = 20.0   # rad/s
    zeta: float = 1.0         # critical damping

    @property
    def kp(self) -> float:
        return self.bandwidth ** 2

    @property
    def kd(self) -> float:
        return 2 * self.zeta * self.bandwidth


def track(m: Any, traj: ex.Fourier, model: ModelAH | None, gains: Gains, seconds: float,
          period: float = DT, substeps: int = 10, A_pd: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Track ``traj`` on the simulator, the controller stepping every ``period`` s from Python (zero-order
    hold: the simulator runs one control period at constant torque, ``substeps`` RK4 steps, and resumes
    from its end state). ``model`` None: PD alone, tau = A_pd (Kp e + Kd e') with A_pd the model's A at the
    start (no gravity or velocity terms): the same bandwidth at the start pose."""
    n = int(round(seconds / period))
    t = np.arange(n + 1) * period
    qd, dqd, ddqd = traj.evaluate(t)
    ind = [m.coordinates.index(c) for c in m.independent]
    q, dq = qd[0].copy(), dqd[0].copy()
    err = np.zeros((n + 1, m.ni))
    taus = np.zeros((n, m.nu))
    Q, dQ = np.zeros((n + 1, m.nq)), np.zeros((n + 1, m.nq))
    Q[0], dQ[0] = m.assemble(q, dq)
    for k in range(n):
        e, de = qd[k] - q, dqd[k] - dq
        err[k] = e
        if model is None:
            tau = A_pd @ (gains.kp * e + gains.kd * de)
        else:
            A, H = model(q, dq)
            tau = A @ (ddqd[k] + gains.kd * de + gains.kp * e) + H
        taus[k] = tau
        res = m.simulate("lda", q, dq, tau, period, period / substeps, record_every=substeps)
        Q[k + 1], dQ[k + 1] = res.q[-1], res.dq[-1]
        q, dq = Q[k + 1][ind], dQ[k + 1][ind]
    err[n] = qd[n] - q
    return {"t": t, "q_d": qd, "error": err, "tau": taus, "Q": Q, "dQ": dQ}


def true_model(m: Any) -> ModelAH:
    def f(q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        A, H = model_A_H(m, q[None], dq[None])
        return A[0], H[0]
    return f


def anfis_model(fit: AnfisFit, spec: Spec, rmse: list[float] | None = None) -> ModelAH:
    """A and H extracted from the learned maps at the current state (n + 1 queries per joint)."""
    qa = queries(spec)

    def f(q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ext = extraction.extract(fit.torques, q[None], dq[None], qa)
        A = ext.A[0] if rmse is None else extraction.fallback(ext, rmse)[0]
        return A, ext.H_of(A[None] if rmse is not None else None)[0].mean(axis=1)
    return f
