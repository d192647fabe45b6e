"""Fixed-step simulation through the generated C (``<name>_simulate``): options, checks, results.

The state a method integrates by default:

- ``lda``: the independent coordinates; the tree is assembled from them at every evaluation, so
  the closure holds to rounding and never drifts.
- ``kkt``: the tree, with Baumgarte gains (as ``scdd``) and no projection (``project=True`` is refused: the
  closed-form assembly would put the tree on its one branch wherever the motion went). It follows motions
  through folded chains and parallel singularities, and stops (ERR_SINGULAR) near a rank loss of C
  (RANK_MAX). It is ``Mechanism.default_method`` wherever the recipe builds it.
- ``scdd`` and ``scdd_lagged``: the tree, chains as separate states, the way the chapter does; the
  closure drifts at the integrator's accuracy. Defaults keep it bounded: Baumgarte gains for
  ``scdd`` (alpha = beta = BAUMGARTE_RATE / dt = 0.02 / dt) and, for ``scdd_lagged`` (which has no
  stabilised variant), projection back onto the closure after every step plus the affine-exact ``newton``
  closing of its loop; a tree-state run whose closure error passes CLOSURE_LIMIT stops with
  SimulationError. ``faithful=True`` switches all of that off: the chapter's behaviour.

The choices and the defaults they share with the C are defined in ``dyncodegen.codegen.simulator``.

For the FIVE-BAR's point end effector, X is chain 1's tip: the Baumgarte terms pull chain 2's end
towards chain 1's (c = r_2 - r_1), and chain 1's own end is the reported end-effector position.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..codegen.simulator import (
    BAUMGARTE_RATE,
    DEFAULTS,
    FAITHFUL_LAG,
    INTEGRATOR_STATES,
    INTEGRATORS,
    LAG_MODES,
    METHOD_STATES,
    RANK_MAX,
    STATES,
    default_state,
)
from ..errors import AssemblyError, SimulationError

# Tree-state runs stop (SimulationError) when a recorded state's closure error exceeds this, unless
# faithful=True or closure_limit=None: a drifting tree is reported, never returned silently.
CLOSURE_LIMIT = 1e-6  # m
# A run is cut into pieces of about PIECE_SECONDS of C each (the C resumes exactly where it stopped), so
# Ctrl-C stops it within about that long and progress is reported; the first piece is FIRST_PIECE steps.
PIECE_SECONDS = 0.25
FIRST_PIECE = 64
# The recorded output of one call may take at most min(MAX_BYTES, half the available memory) unless
# max_bytes says otherwise: a run whose size is known is refused before it starts, not when memory runs out.
MAX_BYTES = 4 << 30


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
    conditioning: np.ndarray | None = None  # record_conditioning: the integrated method's estimates per row

    def __repr__(self) -> str:
        """One line: method, rows, time span, the largest closure error (not the arrays)."""
        span = f"t = {self.t[0]:.6g} .. {self.t[-1]:.6g} s" if len(self.t) else "no rows"
        err = f", largest closure error {self.closure_error.max():.3g} m" if len(self.closure_error) else ""
        extra = "".join(f", {k}" for k in ("f_cut", "lag_passes") if getattr(self, k) is not None)
        return (f"<SimulationResult {self.method}, {len(self.t)} rows of {self.q.shape[1] if self.q.ndim == 2 else 0} "
                f"coordinates, {span} (dt {self.dt:g} s){err}{extra}>")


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
        state = default_state(method, integrator)
    if state not in STATES:
        raise ValueError(f"state: expected one of {', '.join(STATES)}, got {state!r}")
    tree = state == "tree"
    if state not in INTEGRATOR_STATES[integrator]:
        raise ValueError(f"integrator: {integrator!r} integrates the {' or '.join(INTEGRATOR_STATES[integrator])} "
                         f"coordinates, not the {state} state; use state='independent'")
    if state not in METHOD_STATES[method]:
        raise ValueError(f"state: {method} is simulated on the {' or '.join(METHOD_STATES[method])} coordinates "
                         "only (its closure never drifts)")
    stabilisable = tree and method in mech.description.get("stabilised", [])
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
            names = mech.description.get("stabilised", [])
            if not names:
                raise ValueError(f"baumgarte: {mech.name} has no stabilised method (no closure, or neither scdd "
                                 "nor kkt built)")
            have, verb = " and ".join(names), "are" if len(names) > 1 else "is"
            raise ValueError(f"baumgarte: only {have} on the tree state {verb} stabilised "
                             f"(here: {method}, {state} state)")
        baumgarte = (alpha, beta)
    if project == "auto":
        project = tree and method == "scdd_lagged" and not faithful
    if project is True and method == "kkt" and tree:
        raise ValueError("project: kkt's tree state is held on the closure by Baumgarte; re-assembling it from the "
                         "independent coordinates would put it on the closed form's branch wherever the motion "
                         "went (docs/singularities.md)")
    if not isinstance(project, bool):
        raise ValueError(f"project: expected True, False or 'auto', got {project!r}")
    if project and not tree:
        raise ValueError("project: only a tree state can leave the closure; the independent state never does")
    if project and faithful:
        raise ValueError("project: faithful=True runs without projection")
    if lag is None:
        lag = FAITHFUL_LAG if faithful else DEFAULTS.lag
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
    ratio = t_end / dt
    if not ratio < 2.0**62:
        raise ValueError(f"t_end: {t_end} s is {ratio:.3g} steps of dt = {dt}, more than any run can take")
    n = int(round(ratio))
    if n < 1 or abs(n * dt - t_end) > 1e-9 * max(1.0, t_end):
        raise ValueError(f"t_end: {t_end} is not a whole number of steps of dt = {dt}")
    return n


def torque_table(tau: Any, n: int, nu: int) -> np.ndarray:
    """A constant torque vector or one row per step, as a (rows, nu) array."""
    try:
        table = np.ascontiguousarray(tau, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"tau: expected numbers, got {type(tau).__name__}") from None
    if table.shape == (nu,):
        if not np.all(np.isfinite(table)):
            raise ValueError(f"tau: entry {int(np.argmax(~np.isfinite(table)))} is NaN or infinite")
        return table.reshape(1, nu)
    if table.shape != (n, nu):
        raise ValueError(f"tau: expected {nu} torques or a table of shape ({n}, {nu}) (one row per step), "
                         f"got shape {table.shape}")
    if not np.all(np.isfinite(table)):
        bad = np.argwhere(~np.isfinite(table))[0]
        raise ValueError(f"tau: row {bad[0]}, column {bad[1]} is NaN or infinite")
    return table


def record_every_checked(record_every: Any, n: int) -> int:
    """``record_every`` checked (a whole number >= 1) and capped at n + 1, which records the start only,
    as any larger value does (so a huge value never overflows the C's size_t)."""
    if isinstance(record_every, bool) or not isinstance(record_every, (int, np.integer)) or record_every < 1:
        raise ValueError(f"record_every: must be a whole number >= 1, got {record_every!r}")
    return int(min(int(record_every), n + 1))


def available_memory() -> int | None:
    """Bytes of memory available to new allocations (Linux: MemAvailable), or None when unknown."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def default_max_bytes() -> int:
    """The smaller of MAX_BYTES and half the available memory."""
    avail = available_memory()
    return MAX_BYTES if avail is None else min(MAX_BYTES, avail // 2)


def _size(nbytes: float) -> str:
    for unit, scale in (("TiB", 1 << 40), ("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if nbytes >= scale:
            return f"{nbytes / scale:.3g} {unit}"
    return f"{int(nbytes)} bytes"


# The estimates ``record_conditioning`` keeps for each method: those of the matrices it inverts
# (``Mechanism.conditioning``); the lagged SCDD builds lda's projection W, so it gets lda's.
CONDITIONING_OF = {"lda": "lda", "scdd": "scdd", "scdd_lagged": "lda", "kkt": "kkt"}


def conditioning_columns(mech: Any, method: str) -> int:
    """How many estimates ``record_conditioning`` keeps per row for ``method`` (0: it inverts nothing)."""
    return dict(mech._conditioning_outputs()).get(CONDITIONING_OF[method], 0)


def row_bytes(mech: Any, opt: Options, record_forces: bool, record_conditioning: bool = False) -> int:
    """Bytes one recorded row takes: t, q, dq, the closure error, and f_cut, the lag record and the condition
    estimates when asked."""
    return 8 * (2 + 2 * mech.nq + (mech.ncut if record_forces else 0) + (2 if opt.method == "scdd_lagged" else 0)
                + (conditioning_columns(mech, opt.method) if record_conditioning else 0))


def fill_recording(mech: Any, runner: Runner, rec: Recording, record_conditioning: bool, *args: Any) -> None:
    """``runner.fill(rec, *args)``; with ``record_conditioning``, the partial result a failed or interrupted run
    raises with gets its condition estimates too."""
    try:
        runner.fill(rec, *args)
    except (SimulationError, KeyboardInterrupt) as exc:
        if record_conditioning:
            attach_conditioning(mech, getattr(exc, "partial", None))
        raise


def attach_conditioning(mech: Any, res: SimulationResult | None) -> None:
    """Fill ``res.conditioning`` with the integrated method's estimates at every recorded row."""
    if res is None:
        return
    key = CONDITIONING_OF[res.method]
    cols = conditioning_columns(mech, res.method)
    if not cols or not len(res.q):
        res.conditioning = np.zeros((len(res.q), cols))
        return
    res.conditioning = mech.conditioning_batch(res.q)[key]


def check_size(rows: int, per_row: int, max_bytes: Any, what: str) -> None:
    """ValueError before the run when its recorded output would exceed max_bytes (None: the default)."""
    if max_bytes is None:
        limit = default_max_bytes()
    elif isinstance(max_bytes, bool) or not isinstance(max_bytes, (int, float, np.integer)) or not max_bytes > 0:
        raise ValueError(f"max_bytes: expected a positive number of bytes or None, got {max_bytes!r}")
    else:
        limit = max_bytes
    need = rows * per_row
    if need > limit:
        raise ValueError(f"{what}: the recorded output would take {_size(need)} ({rows:,} rows of {per_row} bytes), "
                         f"more than max_bytes = {_size(limit)}; record fewer rows (a larger record_every), run it "
                         "in pieces with simulate_chunks(..., chunk_steps=...), or pass a larger max_bytes")


@dataclass
class Recording:
    """The rows of one result, allocated up front: row r holds the state at step (row0 + r) * every."""

    q: np.ndarray
    dq: np.ndarray
    f: np.ndarray | None
    lag: np.ndarray | None
    err: np.ndarray
    row0: int
    every: int

    @classmethod
    def allocate(cls, mech: Any, rows: int, forces: bool, lagged: bool, row0: int, every: int) -> Recording:
        return cls(np.empty((rows, mech.nq)), np.empty((rows, mech.nq)), np.empty((rows, mech.ncut)) if forces
                   else None, np.zeros((rows, 2)) if lagged else None, np.zeros(rows), row0, every)

    def result(self, opt: Options, dt: float, rows: int, copy: bool = False) -> SimulationResult:
        """The first ``rows`` rows as a SimulationResult: views of the whole recording when it is complete,
        copies for a part (``copy``: a partial result does not keep the whole buffer alive)."""
        t = (self.row0 + np.arange(rows)) * self.every * dt
        lag = self.lag

        def part(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else (a[:rows].copy() if copy else a[:rows])

        return SimulationResult(opt.method, float(dt), t, part(self.q), part(self.dq), part(self.err),
                                part(self.f), None if lag is None else lag[:rows, 0].copy(),
                                None if lag is None else lag[:rows, 1].copy(), opt.as_dict())

    def rows_through(self, step: int) -> int:
        """How many of its rows lie at steps <= ``step`` (absolute)."""
        return max(0, min(len(self.err), step // self.every - self.row0 + 1))


class Runner:
    """Calls the C simulate for one Mechanism in pieces that resume exactly where the last stopped
    (about PIECE_SECONDS each): results are byte-identical to one call, progress can be reported,
    and Ctrl-C stops a run within about a piece, raising KeyboardInterrupt with the rows so far on
    ``.partial``."""

    def __init__(self, mech: Any, opt: Options) -> None:
        self.m, self.opt = mech, opt
        c_lib = self.c = mech.library
        self.fn = c_lib.function("simulate")
        self.work = np.zeros(c_lib.function("simulate_work_size")())
        self.copt = c_lib.new("sim_options *")
        c_lib.function("sim_options_default")(self.copt)
        c = self.copt
        sim = mech.description["sim"]  # the C enumerations, from the same definitions as ours
        c.method = sim["methods"].index(opt.method)
        c.state = sim["states"].index(opt.state)
        c.integrator = sim["integrators"].index(opt.integrator)
        c.baumgarte = list(opt.baumgarte) if opt.baumgarte else [0.0, 0.0]
        c.project = int(opt.project)
        c.lag = sim["lag_modes"].index(opt.lag)
        c.lag_max_iter, c.lag_tol, c.lag_relax = opt.lag_max_iter, opt.lag_tol, opt.lag_relax
        self.steps_done = 0  # steps since the start of the run (the torque table's row of the next step)
        self.started = False
        self.per = FIRST_PIECE

    def fill(self, rec: Recording, steps: int, q0: np.ndarray, dq0: np.ndarray, table: np.ndarray, dt: float,
             f_ext: np.ndarray | None, progress: Callable[[int], None] | None = None, max_piece: int | None = None
             ) -> None:
        """Advance ``steps`` steps from where the run stands (from (q0, dq0) on the first call), writing
        the rows of the recorded steps among them into ``rec``."""
        base = self.steps_done
        try:
            while self.steps_done < base + steps:
                k = self._piece(base + steps, rec.every, max_piece)
                t0 = time.perf_counter()
                a = self.steps_done
                self._piece_call(rec, k, q0, dq0, table, dt, f_ext)
                elapsed = time.perf_counter() - t0
                self._check_closure(rec, rec.rows_through(a - 1), rec.rows_through(a + k), dt)
                self.steps_done = a + k
                if elapsed > 0:
                    self.per = max(1, int(k * PIECE_SECONDS / elapsed))
                if progress is not None:
                    progress(self.steps_done)
        except KeyboardInterrupt:
            # the rows of every step reached (a scratch piece ending on a recorded step writes its row)
            rows = rec.rows_through(self.steps_done) if self.steps_done > base else 0
            exc = KeyboardInterrupt(f"simulate: interrupted at step {self.steps_done} (t = {self.steps_done * dt:.6g} "
                                    f"s); the {rows} rows recorded before are on .partial")
            exc.partial = rec.result(self.opt, dt, rows, copy=True)  # type: ignore[attr-defined]
            raise exc from None

    def _piece(self, end: int, every: int, max_piece: int | None) -> int:
        """Length of the next piece: about PIECE_SECONDS, ending on a recorded step or at ``end``."""
        per = self.per if max_piece is None else min(self.per, max_piece)
        a = self.steps_done
        if a % every == 0:
            k = (per // every) * every or per
        else:  # inside a recording interval: at most up to its next recorded step
            k = min(per, every - a % every)
        return max(1, min(k, end - a))

    def _piece_call(self, rec: Recording, k: int, q0: np.ndarray, dq0: np.ndarray, table: np.ndarray, dt: float,
                    f_ext: np.ndarray | None) -> None:
        """One C call of k steps. A piece that starts on a recorded step writes its rows straight into
        rec (its first row replaces the previous piece's last, computed with this step's torque as one
        call would); one that starts between recorded steps records into scratch, of which only a row
        at a recorded step it ends on is kept."""
        m, every, a = self.m, rec.every, self.steps_done
        aligned = a % every == 0
        if aligned:
            r0 = a // every - rec.row0
            qo, dqo, fo, lo = rec.q[r0:], rec.dq[r0:], _tail(rec.f, r0), _tail(rec.lag, r0)
            step_every = every
        else:
            qo, dqo = np.empty((2, m.nq)), np.empty((2, m.nq))
            fo = None if rec.f is None else np.empty((2, m.ncut))
            lo = None if rec.lag is None else np.zeros((2, 2))
            step_every = k
        rows = table if table.shape[0] == 1 else table[a:a + k]
        failed, p = self.c.new("size_t *"), self.c.ptr
        first = not self.started
        self.copt.resume = int(self.started)
        par = [self.m._par_ptr] if self.m.runtime else []  # the bound runtime parameters
        st = self.fn(self.copt, k, float(dt), p(q0 if first else None), p(dq0 if first else None), p(rows),
                     rows.shape[0], p(f_ext), *par, step_every, p(qo), p(dqo), p(fo), p(lo), p(self.work), failed)
        self.started = True
        if st:
            self._fail(st, rec, a, int(failed[0]), first, q0, dq0, dt)
        end = a + k
        if not aligned and end % every == 0 and 0 <= end // every - rec.row0 < len(rec.err):
            r = end // every - rec.row0
            rec.q[r], rec.dq[r] = qo[1], dqo[1]
            if fo is not None and rec.f is not None:
                rec.f[r] = fo[1]
            if lo is not None and rec.lag is not None:
                rec.lag[r] = lo[1]
        self._errors(rec, rec.rows_through(a - 1), rec.rows_through(end))

    def _errors(self, rec: Recording, lo: int, hi: int) -> None:
        """Closure errors of rows [lo, hi) (those written but not yet measured are among them)."""
        lo, hi = max(0, lo), min(hi, len(rec.err))
        if hi > lo:
            rec.err[lo:hi] = self.m.closure_error_batch(rec.q[lo:hi])

    def _check_closure(self, rec: Recording, lo: int, hi: int, dt: float) -> None:
        """SimulationError at the first recorded state of rows [lo, hi) whose closure error passes the limit."""
        limit = self.opt.closure_limit
        lo, hi = max(0, lo), min(hi, len(rec.err))
        if limit is None or hi <= lo or rec.err[lo:hi].max() <= limit:
            return
        r = lo + int(np.argmax(rec.err[lo:hi] > limit))
        step = (rec.row0 + r) * rec.every
        raise SimulationError(self.m.status["ERR_CLOSURE"], f"{self.opt.method} ({self.opt.state} state): the "
                              f"closure error {rec.err[r]:.3g} m at t = {step * dt:.6g} s exceeds "
                              f"closure_limit = {limit:g} m (the chains drifted apart; closure_limit=None or "
                              "faithful=True lets the run go on)", step, step * dt,
                              rec.result(self.opt, dt, r, copy=True))

    def _fail(self, st: int, rec: Recording, a: int, j: int, first: bool, q0: Any, dq0: Any, dt: float) -> None:
        """The exception for status ``st`` at step j of the piece that started at step a."""
        m = self.m
        code = m.status
        if st == code["ERR_ARGUMENT"]:
            raise ValueError(f"simulate: the C simulator refused the options {self.opt.as_dict()}")
        if j == 0 and first and st in (code["ERR_NO_ASSEMBLY"], code["ERR_NONFINITE_INPUT"]):
            if st == code["ERR_NO_ASSEMBLY"]:
                raise AssemblyError(f"simulate: the start state q0 = {np.asarray(q0).tolist()} does not assemble")
            raise self.c.error("simulate", st, {"q0": q0, "dq0": dq0})
        when = a + j  # the step that failed
        rows = rec.rows_through(when - 1)  # the rows of the steps before it, as one call records them
        self._errors(rec, rec.rows_through(a - 1), rows)
        self._check_closure(rec, rec.rows_through(a - 1), rows, dt)  # a drift past the limit came first
        partial = rec.result(self.opt, dt, rows, copy=True)
        msg = self.c.status_text(st)
        if st == code["ERR_SINGULAR"] and self.opt.method == "scdd_lagged" and self.opt.lag == "newton":
            msg += (" (with lag='newton' this includes I - A of the lag map, singular where the map has an "
                    "eigenvalue 1, as on robots whose platform coordinates are independent: docs/lagged.md)")
        if st == code["ERR_SINGULAR"] and self.opt.method == "kkt" and self.opt.baumgarte:
            msg += (f" (with Baumgarte, kkt also stops where its estimate of C M^-1 C' passes RANK_MAX = "
                    f"{RANK_MAX:g}: near a rank loss of the closure Jacobian, where assembly branches meet "
                    "and the motion is no longer determined to working accuracy; docs/singularities.md)")
        hint = ""
        if (st in (code["ERR_SINGULAR"], code["ERR_DIVERGED"], code["ERR_NO_ASSEMBLY"]) and self.opt.method != "kkt"
                and "kkt" in m.methods):
            hint = ("; near a singular pose, kkt on the tree state follows the motion through folded chains and "
                    "parallel singularities: simulate('kkt', ...) (docs/singularities.md)")
        where = ""
        if rows:
            where = (f"; last recorded state at t = {partial.t[-1]:.6g} s: q = "
                     f"[{', '.join(f'{v:.6g}' for v in partial.q[-1])}], closure error "
                     f"{partial.closure_error[-1]:.3g} m")
        raise SimulationError(st, f"{self.opt.method} ({self.opt.state} state, {self.opt.integrator}): {msg} "
                                  f"in step {when} (from t = {when * dt:.6g} s){where}{hint}", when, when * dt, partial)


def _tail(a: np.ndarray | None, rows: int) -> np.ndarray | None:
    return None if a is None else a[rows:]
