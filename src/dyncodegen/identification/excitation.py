"""Excitation trajectories: periodic finite Fourier series on the independent coordinates, optimised
for the condition number of the stacked base regressor (Swevers, Ganseman, Tukel, De Schutter, Van
Brussel 1997 give the form).

Coordinate i follows, with w = 2 pi / period and harmonics l = 1..L,

    q_i(t) = c_i + sum_l ( a_il sin(l w t) - b_il cos(l w t) ) / (l w)

so its rate is sum_l a_il cos(l w t) + b_il sin(l w t), and position, rate and acceleration are periodic.
The search is over (c, a, b) scaled to the recipe's workspace box (``m.workspace``):

- the box with a margin (``MARGIN`` of each side's width) holds by construction: a candidate whose
  bound sum_l sqrt(a_il^2 + b_il^2) / (l w) would leave it is scaled back;
- the poses keep a margin from singular ones: every condition estimate the methods compute (the same
  estimates the C checks against its COND_MAX = 1e9, ``forward``'s ``cond`` output) stays below
  ``cond_max``, by default COND_FACTOR times the largest at the home pose (the estimates mix units, so
  an absolute bound would mean something else on each robot: 7.7 at the five-bar's home, 135 at the
  TRIGLIDE's, 147 at the 3-RRR's), on the optimisation's samples and on the final, four times finer check;
- the objective is log cond of the stacked base regressor, with the accelerations the series gives and
  the tree states by assembly; a candidate that violates the singular margin is penalised.

The search is Nelder-Mead from the best of ``starts`` random candidates, for a fixed seed: deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from . import data as _data

MARGIN = 0.05
COND_FACTOR = 10.0
HARMONICS = 3
PERIOD = 4.0  # s
SAMPLES = 60  # per period, in the optimisation
COND_USELESS = 1e10  # a regressor this ill-conditioned identifies nothing: refused
SAMPLES_PER_HARMONIC = 10  # torques(): at least this many samples per period of the highest harmonic


@dataclass(frozen=True)
class Fourier:
    """A periodic trajectory of the independent coordinates (see the module docstring)."""

    period: float
    c: np.ndarray  # (ni,)
    a: np.ndarray  # (ni, L)
    b: np.ndarray  # (ni, L)

    def evaluate(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, rates and accelerations at the times t (rows)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        w = 2.0 * np.pi / self.period
        lw = w * np.arange(1, self.a.shape[1] + 1)
        s, co = np.sin(np.outer(t, lw)), np.cos(np.outer(t, lw))
        q = self.c + (s @ (self.a / lw).T) - (co @ (self.b / lw).T)
        dq = co @ self.a.T + s @ self.b.T
        ddq = -(s * lw) @ self.a.T + (co * lw) @ self.b.T
        return q, dq, ddq

    def reach(self) -> np.ndarray:
        """A bound on |q_i - c_i|: each harmonic's amplitude sqrt(a^2 + b^2) / (l w), summed."""
        lw = 2.0 * np.pi / self.period * np.arange(1, self.a.shape[1] + 1)
        return np.hypot(self.a, self.b) @ (1.0 / lw)

    def to_dict(self) -> dict[str, Any]:
        return {"period": self.period, "c": self.c, "a": self.a, "b": self.b}


@dataclass(frozen=True)
class Excitation:
    """An optimised trajectory, its cond, and the largest singular-pose estimate met on the fine check."""

    trajectory: Fourier
    cond: float
    cond_pose: float  # the largest condition estimate of the methods along the trajectory
    cond_max: float  # the bound it was kept below
    evaluations: int


def _box(m: Any) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = m.workspace[:, 0], m.workspace[:, 1]
    pad = MARGIN * (hi - lo)
    return lo + pad, hi - pad


def _make(x: np.ndarray, m: Any, period: float, L: int) -> Fourier:
    """The series of the search vector x (c in [0, 1] of the box, a and b in units of the box's width
    per period), scaled back into the box."""
    lo, hi = _box(m)
    ni = m.ni
    width = hi - lo
    c = lo + width * np.clip(x[:ni], 0.2, 0.8)
    ab = x[ni:].reshape(2, ni, L) * (width * 2.0 * np.pi / period)[None, :, None]
    f = Fourier(period, c, ab[0], ab[1])
    room = np.minimum(c - lo, hi - c)
    scale = np.minimum(1.0, room / np.maximum(f.reach(), 1e-300))
    return Fourier(period, c, f.a * scale[:, None], f.b * scale[:, None])


def pose_conditions(m: Any, Q: np.ndarray, dQ: np.ndarray) -> np.ndarray:
    """The largest condition estimate over the direct methods, per state (CasADi's ``cond`` outputs)."""
    sym = m.symbolic()
    n = len(Q)
    worst = np.zeros(n)
    zeros_u, zeros_f = np.zeros((m.nu, n)), np.zeros((m.nf, n))
    par = [np.repeat(np.asarray(m._par)[:, None], n, axis=1)] if m.runtime else []
    for method in m.direct_methods:
        fn = sym.functions[m._forward_fn[method]].function
        out = fn.map(n)(Q.T, dQ.T, zeros_u, zeros_f, *par)
        cond = np.array(out[-1])
        worst = np.maximum(worst, cond.max(axis=0))
    return worst


def evaluate(m: Any, traj: Fourier, basis: Any, n: int) -> tuple[float, float]:
    """(cond of the stacked base regressor, largest pose condition) over n samples of one period; inf when
    a pose does not assemble."""
    t = np.arange(n) * traj.period / n
    q, dq, ddq = traj.evaluate(t)
    try:
        Q, dQ, ddQ = _data.tree_states(m, _data.Motion(q, dq, ddq, slice(0, n), None))
    except ValueError:  # a pose the assembly or the forward dynamics refuses (tree_states names it)
        return float("inf"), float("inf")
    Y, _ = m.regressor_batch(Q, dQ, ddQ)
    Wb = Y[:, :, basis.columns].reshape(-1, basis.rank)
    return float(np.linalg.cond(Wb)), float(pose_conditions(m, Q, dQ).max())


def optimise(m: Any, harmonics: int = HARMONICS, period: float = PERIOD, cond_max: float | None = None,
             samples: int = SAMPLES, starts: int = 20, iterations: int = 600, seed: int = 0,
             progress: Any = None) -> Excitation:
    """The trajectory of lowest regressor condition found (see the module docstring)."""
    if m.ne:
        raise ValueError(f"{m.name}: elastic coordinates cannot be prescribed by the drives alone; excite the "
                         "rigid recipe, or simulate the elastic one under the excitation's torques")
    for name, v, low in (("harmonics", harmonics, 1), ("samples", samples, 4), ("starts", starts, 1),
                         ("iterations", iterations, 1), ("seed", seed, 0)):
        _data._integer(v, name, low)
    period = _data.positive(period, "period")
    if cond_max is None:
        q, dq = m.assemble(m.home, np.zeros(m.ni))
        cond_max = COND_FACTOR * float(pose_conditions(m, q[None], dq[None]).max())
    if _data.positive(cond_max, "cond_max", "") <= 1.0:
        raise ValueError(f"cond_max: expected a bound above 1, got {cond_max!r}")
    import scipy.optimize

    basis = m.base_parameters()
    rng = np.random.default_rng(seed)
    nx = m.ni * (1 + 2 * harmonics)
    count = [0]

    def cost(x: np.ndarray) -> float:
        count[0] += 1
        c, pose = evaluate(m, _make(x, m, period, harmonics), basis, samples)
        if not np.isfinite(c):
            return 1e3
        return float(np.log(c) + (10.0 * np.log(pose / cond_max) ** 2 if pose > cond_max else 0.0))

    def start() -> np.ndarray:
        return np.concatenate([rng.uniform(0.35, 0.65, m.ni), rng.normal(0.0, 0.3, nx - m.ni)])

    candidates = [start() for _ in range(starts)]
    scores = [cost(x) for x in candidates]
    best = candidates[int(np.argmin(scores))]
    if progress:
        progress(f"excite: best of {starts} starts, log cond {min(scores):.3g}; refining ({iterations} evaluations)")
    sol = scipy.optimize.minimize(cost, best, method="Nelder-Mead",
                                  options={"maxfev": iterations, "xatol": 1e-4, "fatol": 1e-6, "adaptive": True})
    traj = _make(sol.x, m, period, harmonics)
    c, _ = evaluate(m, traj, basis, samples)
    _, pose = evaluate(m, traj, basis, 4 * samples)
    if pose > cond_max:
        raise ValueError(f"{m.name}: no trajectory found that keeps the condition estimates below cond_max = "
                         f"{cond_max:g} (reached {pose:.3g}); raise cond_max or shorten the harmonics")
    if not c < COND_USELESS:
        raise ValueError(f"{m.name}: the best trajectory found leaves the regressor's condition at {c:.3g}: "
                         f"it does not excite every base parameter (period {period:g} s; try 1-20 s)")
    return Excitation(traj, c, pose, cond_max, count[0])


def check_sampling(period: Any, harmonics: Any, dt: Any) -> float:
    """dt, checked: positive, finite, and resolving the highest harmonic with SAMPLES_PER_HARMONIC samples."""
    dt = _data.positive(dt, "dt")
    highest = _data.positive(period, "period") / _data._integer(harmonics, "harmonics", 1)
    if dt > highest / SAMPLES_PER_HARMONIC:
        raise ValueError(f"dt: {dt:g} s resolves the highest harmonic (period {highest:g} s) with fewer than "
                         f"{SAMPLES_PER_HARMONIC} samples; use dt <= {highest / SAMPLES_PER_HARMONIC:g} s")
    return dt


def torques(m: Any, traj: Fourier, dt: float, periods: int = 1, f_ext: Any = None) -> dict[str, np.ndarray]:
    """Samples every dt over ``periods`` periods: times, independent motion, the drive torques of the
    inverse dynamics (the C's ``inverse``, at the Mechanism's bound parameters) under the constant load
    ``f_ext`` (then also returned per sample, as ``identify`` takes it). The trajectory starts moving at
    t = 0 (rates and accelerations are periodic, not zero): a run from rest needs a run-in first."""
    dt = check_sampling(traj.period, traj.a.shape[1], dt)
    periods = _data._integer(periods, "periods", 1)
    n = int(round(periods * traj.period / dt))
    t = np.arange(n) * dt
    q, dq, ddq = traj.evaluate(t)
    Q, dQ, ddQ = _data.tree_states(m, _data.Motion(q, dq, ddq, slice(0, n), None))
    fe = None if f_ext is None else np.asarray(f_ext, dtype=float)
    tau = np.array([m.inverse(Q[k], dQ[k], ddQ[k], fe) for k in range(n)]).reshape(n, m.nu)
    out = {"t": t, "q_ind": q, "dq_ind": dq, "ddq_ind": ddq, "tau": tau}
    if fe is not None:
        out["f_ext"] = np.broadcast_to(fe, (n, m.nf)).copy()
    return out
