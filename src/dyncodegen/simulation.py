"""Fixed-step simulation through the generated C (``<name>_simulate``): options, checks, results.

The state a method integrates by default:

- ``lda``: the independent coordinates; the tree is assembled from them at every evaluation, so
  the closure holds to rounding and never drifts.
- ``scdd`` and ``scdd_lagged``: the tree, chains as separate states, the way the chapter does; the
  closure drifts at the integrator's accuracy. Defaults keep it bounded: Baumgarte gains for
  ``scdd`` (alpha = beta = BAUMGARTE_RATE / dt = 0.02 / dt) and, for ``scdd_lagged`` (which has no stabilised
  variant), projection back onto the closure after every step plus the affine-exact ``newton``
  closing of its loop; a tree-state run whose closure error passes CLOSURE_LIMIT stops with
  SimulationError. ``faithful=True`` switches all of that off: the chapter's behaviour.

For the FIVE-BAR's point end effector, X is chain 1's tip: the Baumgarte terms pull chain 2's end
towards chain 1's (c = r_2 - r_1), and chain 1's own end is the reported end-effector position.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import AssemblyError, SimulationError

INTEGRATORS = ("rk4", "imex_euler")
LAG_MODES = ("previous", "fixed_point", "relaxed", "newton")
STATES = ("independent", "tree")
# Baumgarte's alpha = beta = BAUMGARTE_RATE / dt: the closure error's own dynamics then has a
# double pole at -BAUMGARTE_RATE / dt, far inside RK4's stability region (-2.78 / dt) at any step.
# Measured on the five-bars (docs/simulation.md): larger gains hold a truncation-driven drift
# tighter but amplify the RK4 stages' own off-closure excursions (error ~ gain^2 where the faithful
# drift is at rounding level), and they cost velocity accuracy, about as gain^3 (tests/c/main.c runs:
# dq error 9e-13 at 0.02/dt, 1.2e-11 at 0.05/dt, 8e-10 at 0.2/dt). 0.02 keeps the closure below
# 2e-13 m at dt = 1e-4 and 2e-4 and the velocities within about 1e-12 of lda's.
BAUMGARTE_RATE = 0.02
# Tree-state runs stop (SimulationError) when a recorded state's closure error exceeds this, unless
# faithful=True or closure_limit=None: a drifting tree is reported, never returned silently.
CLOSURE_LIMIT = 1e-6  # m


@dataclass
class SimulationResult:
    """A recorded run: times (s), tree states (rows = recorded times) and what was asked for."""

    method: str
    dt: float
    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    closure_error: np.ndarray
    f_cut: np.ndarray | None = None
    lag_passes: np.ndarray | None = None
    lag_change: np.ndarray | None = None
    options: dict[str, Any] = field(default_factory=dict)


@dataclass
class Options:
    """Resolved simulation options (what the C receives), with the user's words kept for errors."""

    method: str
    state: str
    integrator: str
    baumgarte: tuple[float, float] | None
    project: bool
    lag: str
    lag_max_iter: int
    lag_tol: float
    lag_relax: float
    closure_limit: float | None = None

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def resolve(mech: Any, method: str, dt: float, integrator: str, state: str | None, baumgarte: Any,
            project: Any, lag: str | None, lag_max_iter: int, lag_tol: float, lag_relax: float,
            faithful: bool, closure_limit: Any = "auto") -> Options:
    """Defaults per method (module docstring), then every choice checked against what is generated."""
    have = mech.description["simulate"]
    if method not in have:
        raise ValueError(f"method: {method!r} cannot be simulated for {mech.name} (have: {', '.join(have)})")
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator: expected one of {', '.join(INTEGRATORS)}, got {integrator!r}")
    if state is None:
        state = "independent" if method == "lda" or integrator == "imex_euler" else "tree"
    if state not in STATES:
        raise ValueError(f"state: expected one of {', '.join(STATES)}, got {state!r}")
    tree = state == "tree"
    if integrator == "imex_euler" and tree:
        raise ValueError("integrator: 'imex_euler' integrates the independent coordinates; use state='independent'")
    if method == "lda" and tree:
        raise ValueError("state: lda is simulated on the independent coordinates only (its closure never drifts)")
    stabilisable = tree and method == "scdd" and mech.description.get("stabilised", False)
    if baumgarte == "auto":
        baumgarte = (BAUMGARTE_RATE / dt,) * 2 if stabilisable and not faithful else None
    elif baumgarte is not None:
        if faithful:
            raise ValueError("baumgarte: faithful=True runs without stabilisation; do not give gains too")
        try:
            alpha, beta = (float(v) for v in baumgarte)
        except (TypeError, ValueError):
            raise ValueError(f"baumgarte: expected None, 'auto' or (alpha, beta) in 1/s, got {baumgarte!r}") from None
        if not (math.isfinite(alpha) and math.isfinite(beta) and alpha >= 0 and beta >= 0):
            raise ValueError(f"baumgarte: alpha and beta must be finite and >= 0, got {baumgarte!r}")
        if not stabilisable:
            raise ValueError(f"baumgarte: only scdd on the tree state is stabilised (here: {method}, {state} state)")
        baumgarte = (alpha, beta)
    if project == "auto":
        project = tree and method == "scdd_lagged" and not faithful
    if not isinstance(project, bool):
        raise ValueError(f"project: expected True, False or 'auto', got {project!r}")
    if project and not tree:
        raise ValueError("project: only a tree state can leave the closure; the independent state never does")
    if project and faithful:
        raise ValueError("project: faithful=True runs without projection")
    if lag is None:
        lag = "previous" if faithful else "newton"
    if lag not in LAG_MODES:
        raise ValueError(f"lag: expected one of {', '.join(LAG_MODES)}, got {lag!r}")
    if not (isinstance(lag_max_iter, int) and lag_max_iter >= 1):
        raise ValueError(f"lag_max_iter: must be a whole number >= 1, got {lag_max_iter!r}")
    if not (isinstance(lag_tol, (int, float)) and lag_tol >= 0):
        raise ValueError(f"lag_tol: must be >= 0, got {lag_tol!r}")
    if not (isinstance(lag_relax, (int, float)) and 0 < lag_relax <= 2):
        raise ValueError(f"lag_relax: must lie in (0, 2], got {lag_relax!r}")
    if closure_limit == "auto":
        closure_limit = CLOSURE_LIMIT if tree and not faithful else None
    elif closure_limit is not None and not (isinstance(closure_limit, (int, float)) and closure_limit > 0):
        raise ValueError(f"closure_limit: expected None, 'auto' or a positive distance in m, got {closure_limit!r}")
    return Options(method, state, integrator, baumgarte, bool(project), lag, lag_max_iter, float(lag_tol),
                   float(lag_relax), None if closure_limit is None else float(closure_limit))


def steps(t_end: float, dt: float) -> int:
    """The number of steps of dt in t_end, which must be whole."""
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt: must be a positive number of seconds, got {dt!r}")
    if not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and t_end > 0):
        raise ValueError(f"t_end: must be a positive number of seconds after the start (t = 0), got {t_end!r}")
    n = int(round(t_end / dt))
    if n < 1 or abs(n * dt - t_end) > 1e-9 * max(1.0, t_end):
        raise ValueError(f"t_end: {t_end} is not a whole number of steps of dt = {dt}")
    return n


def torque_table(tau: Any, n: int, nu: int) -> np.ndarray:
    """A constant torque vector or one row per step, as a (rows, nu) array."""
    table = np.ascontiguousarray(tau, dtype=np.float64)
    if table.shape == (nu,):
        return table.reshape(1, nu)
    if table.shape != (n, nu):
        raise ValueError(f"tau: expected {nu} torques or a table of shape ({n}, {nu}) (one row per step), "
                         f"got shape {table.shape}")
    if not np.all(np.isfinite(table)):
        bad = np.argwhere(~np.isfinite(table))[0]
        raise ValueError(f"tau: row {bad[0]}, column {bad[1]} is NaN or infinite")
    return table


class Runner:
    """Calls the C simulate for one Mechanism, in one call or in chunks that resume (progress)."""

    def __init__(self, mech: Any, opt: Options) -> None:
        self.m, self.opt = mech, opt
        ffi, lib, p = mech._ffi, mech._lib, mech.name
        self.fn = getattr(lib, f"{p}_simulate")
        self.work = np.zeros(getattr(lib, f"{p}_simulate_work_size")())
        self.copt = ffi.new(f"{p}_sim_options *")
        getattr(lib, f"{p}_sim_options_default")(self.copt)
        c = self.copt
        c.method = mech.description["sim_methods"].index(opt.method)
        c.state = STATES.index(opt.state)
        c.integrator = INTEGRATORS.index(opt.integrator)
        c.baumgarte = list(opt.baumgarte) if opt.baumgarte else [0.0, 0.0]
        c.project = int(opt.project)
        c.lag = LAG_MODES.index(opt.lag)
        c.lag_max_iter, c.lag_tol, c.lag_relax = opt.lag_max_iter, opt.lag_tol, opt.lag_relax
        self.steps_done = 0

    def run(self, q0: np.ndarray | None, dq0: np.ndarray | None, table: np.ndarray, n: int, dt: float,
            record_every: int, f_ext: np.ndarray | None, record_forces: bool) -> SimulationResult:
        """n steps from (q0, dq0), or from where the last chunk stopped when q0 is None."""
        m, opt = self.m, self.opt
        n_rec = n // record_every + 1
        qo, dqo = np.empty((n_rec, m.nq)), np.empty((n_rec, m.nq))
        fo = np.empty((n_rec, m.ncut)) if record_forces else None
        lo = np.zeros((n_rec, 2)) if opt.method == "scdd_lagged" else None
        failed = m._ffi.new("size_t *")
        self.copt.resume = int(q0 is None)
        st = self.fn(self.copt, n, float(dt), m._p(q0), m._p(dq0), m._p(table), table.shape[0], m._p(f_ext),
                     record_every, m._p(qo), m._p(dqo), m._p(fo), m._p(lo), m._p(self.work), failed)
        t0 = self.steps_done * dt
        if st:
            self._fail(st, int(failed[0]), q0, dq0, dt, t0, record_every, qo, dqo, fo, lo)
        res = self._result(dt, t0, record_every, qo, dqo, fo, lo)
        self._check_closure(res, dt, record_every)
        self.steps_done += n
        return res

    def _check_closure(self, res: SimulationResult, dt: float, every: int) -> None:
        """SimulationError at the first recorded state whose closure error passes the limit."""
        limit = self.opt.closure_limit
        if limit is None or res.closure_error.max(initial=0.0) <= limit:
            return
        k = int(np.argmax(res.closure_error > limit))
        partial = SimulationResult(res.method, res.dt, res.t[:k], res.q[:k], res.dq[:k], res.closure_error[:k],
                                   _head(res.f_cut, k), _head(res.lag_passes, k), _head(res.lag_change, k),
                                   res.options)
        step = self.steps_done + k * every
        raise SimulationError(self.m.status["ERR_CLOSURE"], f"{self.opt.method} ({self.opt.state} state): the "
                              f"closure error {res.closure_error[k]:.3g} m at t = {step * dt:.6g} s exceeds "
                              f"closure_limit = {limit:g} m (the chains drifted apart; closure_limit=None or "
                              "faithful=True lets the run go on)", step, step * dt, partial)

    def _result(self, dt: float, t0: float, every: int, qo: np.ndarray, dqo: np.ndarray, fo: np.ndarray | None,
                lo: np.ndarray | None) -> SimulationResult:
        err = self.m._closure_errors(qo) if len(qo) else np.empty(0)
        t = t0 + np.arange(len(qo)) * every * dt
        return SimulationResult(self.opt.method, float(dt), t, qo, dqo, err, fo,
                                None if lo is None else lo[:, 0].copy(), None if lo is None else lo[:, 1].copy(),
                                self.opt.as_dict())

    def _fail(self, st: int, k: int, q0: Any, dq0: Any, dt: float, t0: float, every: int, qo: np.ndarray,
              dqo: np.ndarray, fo: np.ndarray | None, lo: np.ndarray | None) -> None:
        m = self.m
        code = m.status
        if st == code["ERR_ARGUMENT"]:
            raise ValueError(f"simulate: the C simulator refused the options {self.opt.as_dict()}")
        if k == 0 and self.steps_done == 0 and st in (code["ERR_NO_ASSEMBLY"], code["ERR_NONFINITE_INPUT"]):
            if st == code["ERR_NO_ASSEMBLY"]:
                raise AssemblyError(f"simulate: the start state q0 = {np.asarray(q0).tolist()} does not assemble")
            m._raise("simulate", st, {"q0": q0, "dq0": dq0})
        rows = 0 if k == 0 else (k - 1) // every + 1
        partial = self._result(dt, t0, every, qo[:rows], dqo[:rows], _head(fo, rows), _head(lo, rows))
        self._check_closure(partial, dt, every)  # a drift past the limit came first: report that
        msg = m._ffi.string(getattr(m._lib, f"{m.name}_status_string")(st)).decode()
        if st == code["ERR_SINGULAR"] and self.opt.method == "scdd_lagged" and self.opt.lag == "newton":
            msg += (" (with lag='newton' this includes I - A of the lag map, singular where the map has an "
                    "eigenvalue 1, as on robots whose platform coordinates are independent: docs/lagged.md)")
        when = self.steps_done + k
        where = ""
        if rows:
            where = (f"; last recorded state at t = {partial.t[-1]:.6g} s: q = "
                     f"[{', '.join(f'{v:.6g}' for v in partial.q[-1])}], closure error "
                     f"{partial.closure_error[-1]:.3g} m")
        raise SimulationError(st, f"{self.opt.method} ({self.opt.state} state, {self.opt.integrator}): {msg} "
                                  f"in step {when} (from t = {when * dt:.6g} s){where}", when, when * dt, partial)


def _head(a: np.ndarray | None, rows: int) -> np.ndarray | None:
    return None if a is None else a[:rows]


def drop_first(res: SimulationResult) -> SimulationResult:
    """The same result without its first row (a resumed chunk repeats the previous chunk's last)."""
    def tail(a: np.ndarray | None) -> np.ndarray | None:
        return None if a is None else a[1:]

    return SimulationResult(res.method, res.dt, res.t[1:], res.q[1:], res.dq[1:], res.closure_error[1:],
                            tail(res.f_cut), tail(res.lag_passes), tail(res.lag_change), res.options)


def concat(parts: list[SimulationResult]) -> SimulationResult:
    """Chunks of one run joined in time order."""
    first = parts[0]

    def cat(name: str) -> np.ndarray | None:
        vals = [getattr(p, name) for p in parts]
        return None if vals[0] is None else np.concatenate(vals)

    return SimulationResult(first.method, first.dt, cat("t"), cat("q"), cat("dq"), cat("closure_error"),
                            cat("f_cut"), cat("lag_passes"), cat("lag_change"), first.options)
