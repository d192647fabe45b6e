"""The verification experiment's runs: what is simulated, from where, and the numbers it gives.

The scenario (the line, the timing, the steps, the recipes and the locked-rigid override) is
``studies.scenario``'s. Here: the configured runs (``RunSpec``, ``planned_runs``), the start in static
equilibrium, the rigid model's torque tables, one C simulation per run (``Trace``) and the numbers
of summary.json (``summarize``). ``run`` does all of it in that order; ``report.write`` puts the
result on disk.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ...codegen.simulator import BAUMGARTE_RATE, FAITHFUL_LAG
from ...codegen.simulator import METHODS as SIM_METHODS
from ...errors import StatusError
from ...mechanism import elastic as el
from ...runtime import statics
from .. import trajectory
from ..scenario import DTS, P_A, P_E, RECIPE, RIGID_RECIPE, T_MOVE, T_REST, locked_rigid_params

# The chapter's methods and exact SCDD, every one the simulator integrated before kkt. kkt is not in it yet:
# its free-motion checks are tests/simulation/test_kkt_swing.py; adding it here means regenerating
# docs/verification/ and a longer reproduction test.
METHODS = tuple(m for m in SIM_METHODS if m != "kkt")
BAUMGARTE_GAIN = BAUMGARTE_RATE  # alpha = beta = BAUMGARTE_GAIN / dt: the simulator's default gains
LAGGED_LOOP = FAITHFUL_LAG  # scdd_lagged fed the previous evaluation's accelerations: the chapter's loop
RECORD_DT = 1e-5  # s, interval of the recorded states the numbers are computed from
CSV_DT = 1e-4  # s, interval of traces.csv (keeps it to a few MB); here because every step must divide it
EQUILIBRIUM_TOL = 1e-12  # relative residual of the start equilibrium (rounding is ~1e-15)
LOCKED_TOL = 1e-9  # relative torque gap accepted between the rigid model and the locked elastic one


@dataclass(frozen=True)
class RunSpec:
    """One configured simulation: method, step, Baumgarte gains (None: not stabilized) and, for
    scdd_lagged, how its loop is closed (None: the simulator's default)."""

    method: str
    dt: float
    baumgarte: tuple[float, float] | None = None
    lag: str | None = None

    @property
    def key(self) -> str:
        """Column prefix in traces.csv and key in summary.json."""
        return f"{self.method}{'_baumgarte' if self.baumgarte else ''}_dt{self.dt:g}"

    @property
    def label(self) -> str:
        """Legend text."""
        lag = f" (loop: {self.lag})" if self.lag else ""
        return f"{self.method}{' + Baumgarte' if self.baumgarte else ''}{lag}, dt = {self.dt:g} s"


def planned_runs(methods: Sequence[str] = METHODS, dts: Sequence[float] = DTS) -> list[RunSpec]:
    """lda at each dt; scdd without and with Baumgarte (alpha = beta = BAUMGARTE_GAIN/dt); scdd_lagged without,
    its loop closed through the previous evaluation as in the chapter (LAGGED_LOOP)."""
    runs = []
    for dt in dts:
        for m in methods:
            if m not in METHODS:
                raise ValueError(f"methods: unknown method {m!r} (expected some of {', '.join(METHODS)})")
            runs.append(RunSpec(m, float(dt), lag=LAGGED_LOOP if m == "scdd_lagged" else None))
            if m == "scdd":
                runs.append(RunSpec(m, float(dt), (BAUMGARTE_GAIN / dt, BAUMGARTE_GAIN / dt)))
    return runs


@dataclass
class Trace:
    """What one run produced: recorded times (s), end effector X (m), arm forces c*qe (N), the arm
    forces of the rigid motion at the same times (N), closure error (m), cut forces if recorded."""

    spec: RunSpec
    status: str  # "ok", "diverged" or "not available"
    message: str = ""
    t: np.ndarray | None = None
    X: np.ndarray | None = None
    forces: np.ndarray | None = None
    forces_rigid: np.ndarray | None = None
    closure: np.ndarray | None = None
    f_cut: np.ndarray | None = None
    wall_s: float | None = None
    failed_step: int | None = None


@dataclass
class Summary:
    """The experiment's numbers (``data``, as written to summary.json) and its traces."""

    data: dict[str, Any]
    traces: list[Trace]
    # for the figures and tests: p_a, p_e, t_move, the two models, start and end tree poses, and per
    # step the record interval and the rigid motion's arm forces on it
    reference: dict[str, Any] = field(default_factory=dict)

    def recorded(self) -> list[Trace]:
        """The traces with recorded states (all but the runs that were not available)."""
        return [tr for tr in self.traces if tr.t is not None]


# -- helpers -------------------------------------------------------------------------------------
def whole(ratio: float) -> int | None:
    """round(ratio) if ratio is a whole number to rounding, else None."""
    k = int(round(ratio))
    return k if k >= 1 and abs(ratio - k) <= 1e-9 * max(1.0, ratio) else None


def _check_params(rigid: Any, elastic: Any) -> None:
    """The rigid model must be the elastic one with the elastic coordinates locked."""
    bad = [f"{k}: rigid {v!r} vs elastic {elastic.params.get(k)!r}" for k, v in rigid.params.items()
           if elastic.params.get(k) != v]
    if bad:
        raise ValueError(f"{rigid.name} and {elastic.name} differ in shared parameters: {'; '.join(bad)}")


def _chains(mech: Any) -> list[list[int]]:
    """Per chain, the positions of its elastic coordinates in ``mech.elastic`` (names qe_<i>[_k])."""
    groups: dict[int, list[int]] = {}
    for k, n in enumerate(mech.elastic):
        groups.setdefault(int(n.split("_")[1]), []).append(k)
    return [groups[i] for i in sorted(groups)]


def _last_deflections(mech: Any) -> list[int]:
    """Tree indices of each arm's last deflection point (where c is the stiffness)."""
    return [mech.coordinates.index(mech.elastic[g[-1]]) for g in _chains(mech)]


def _locked(elastic: Any, rigid: Any, motion: trajectory.Motion, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The elastic model's inverse dynamics along the rigid motion with the deflections held at zero:
    its drive torques (rows), which must be the rigid model's, and the arm forces c * q_e that would
    carry the loads of that motion (deflections K^-1 (-r_e) from the elastic rows' residual r_e)."""
    cols = [rigid.coordinates.index(n) if n in rigid.coordinates else -1 for n in elastic.coordinates]

    def tree(a: np.ndarray) -> np.ndarray:
        out = np.zeros((len(rows), elastic.nq))
        for j, c in enumerate(cols):
            if c >= 0:
                out[:, j] = a[rows, c]
        return out

    inv = elastic.symbolic().functions["inverse"].function.map(len(rows))
    out = inv(tree(motion.q).T, tree(motion.dq).T, tree(motion.ddq).T, np.zeros((elastic.nf, len(rows))))
    r_e = np.array(out[1]).T
    p = elastic.params
    n_ek = int(p.get("n_ek", 1))
    K = np.array(el.stiffness(p["l1"], p["c"], p["d"], n_ek)[0])
    forces = np.column_stack([p["c"] * np.linalg.solve(K, -r_e[:, g].T)[-1] for g in _chains(elastic)])
    return np.array(out[0]).T, forces


def line_distance(X: np.ndarray, p_a: np.ndarray, p_e: np.ndarray) -> np.ndarray:
    """Signed distance (m) of points X from the line through p_a and p_e, positive to its left
    (the path's deviation; the motion along the line is the tracking error's business)."""
    d = (p_e - p_a) / np.linalg.norm(p_e - p_a)
    return d[0] * (X[:, 1] - p_a[1]) - d[1] * (X[:, 0] - p_a[0])


def _every(m: trajectory.Motion, r: int) -> trajectory.Motion:
    """Every r-th sample of a motion."""
    return trajectory.Motion(*(getattr(m, f)[::r] for f in ("t", "X", "dX", "ddX", "q", "dq", "ddq", "q_ind",
                                                            "dq_ind")))


def _simulate(mech: Any, spec: RunSpec, q0: np.ndarray, tau: np.ndarray, t_end: float, every: int) -> Any:
    """mech.simulate with the options this run needs: no projection, Baumgarte only where asked; a
    method the recipe does not simulate makes the run unavailable."""
    if spec.method not in mech.description.get("simulate", [spec.method]):
        raise NotImplementedError(f"method: {spec.method!r} is not simulated for {mech.name} "
                                  f"(have: {', '.join(mech.description['simulate'])})")
    # the chapter's runs as far as they go: no projection, no closure limit
    kw: dict[str, Any] = {"integrator": "rk4", "record_every": every, "baumgarte": spec.baumgarte,
                          "project": False, "record_forces": True, "closure_limit": None}
    if spec.lag is not None:
        kw["lag"] = spec.lag
    return mech.simulate(spec.method, q0, np.zeros(mech.ni), tau, t_end, spec.dt, **kw)


def _difference(a: Trace, b: Trace | None, what: str) -> np.ndarray | None:
    """max over columns of |a - b| for the recorded quantity ``what``, over the times both recorded
    (a diverged run's partial rows are a prefix); None when there is nothing to compare."""
    x, y = getattr(a, what), None if b is None else getattr(b, what)
    if x is None or y is None or a.t is None or b is None or b.t is None:
        return None
    n = min(len(a.t), len(b.t))
    if n == 0 or not np.allclose(a.t[:n], b.t[:n], rtol=0.0, atol=1e-12):
        return None
    return np.abs(x[:n] - y[:n]).max(axis=1)


def _first(t: np.ndarray, flags: np.ndarray) -> float | None:
    """The first time at which ``flags`` holds, or None."""
    k = np.flatnonzero(flags)
    return float(t[k[0]]) if k.size else None

@dataclass(frozen=True)
class Start:
    """The experiment's start: the rigid IK at p_A, then at rest in the elastic model's static
    equilibrium under the first torques (no start jolt), and what the summary reports of it."""

    qk0: np.ndarray  # rigid model's independent coordinates at p_A (the IK's guess along the line)
    tau0: np.ndarray  # N m, the rigid model's torques at t = 0
    guess: np.ndarray  # the elastic model's independent coordinates of the rigid IK (deflections 0)
    q0: np.ndarray  # the equilibrium, independent coordinates
    q0_tree: np.ndarray  # the equilibrium, tree coordinates
    ddq0: np.ndarray  # accelerations there (rounding level)
    lam: np.ndarray  # eigenvalues of M^-1 K_t, descending (the linearized modes)
    X0: np.ndarray  # m, end effector


# -- the steps of run ----------------------------------------------------------------------------
def _scenario(p_a: Sequence[float], p_e: Sequence[float], t_move: float, t_rest: float,
              dts: Sequence[float]) -> tuple[np.ndarray, np.ndarray, float, list[float]]:
    """The checked scenario: (p_a, p_e, t_end, dts); ValueError when a step does not fit it."""
    pa, pe = np.asarray(p_a, dtype=float), np.asarray(p_e, dtype=float)
    if pa.shape != (2,) or pe.shape != (2,):
        raise ValueError(f"p_a, p_e: expected two points (x, y) in m, got shapes {pa.shape}, {pe.shape}")
    if not (math.isfinite(t_move) and t_move > 0):
        raise ValueError(f"t_move: must be a positive number of seconds, got {t_move!r}")
    if not (math.isfinite(t_rest) and t_rest >= 0):
        raise ValueError(f"t_rest: must be a nonnegative number of seconds, got {t_rest!r}")
    t_end = float(t_move + t_rest)
    steps = [float(dt) for dt in dts]
    if not steps:
        raise ValueError("dts: give at least one step size")
    for dt in steps:
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dts: a step must be a positive number of seconds, got {dt!r}")
        if whole(t_end / dt) is None:
            raise ValueError(f"dts: t_move + t_rest = {t_end} s is not a whole number of steps of {dt} s")
        if whole(CSV_DT / dt) is None:
            raise ValueError(f"dts: {dt} s does not divide the {CSV_DT} s interval of traces.csv")
    return pa, pe, t_end, steps


def _models(recipe: str | Path, rigid_recipe: str | Path, rigid_overrides: Mapping[str, Any] | None,
            log: Callable[[str], Any]) -> tuple[Any, Any]:
    """(elastic, rigid), compiled (``rigid_overrides`` None: the locked-rigid override of the scenario);
    ValueError before any build if ``recipe`` is not an elastic five-bar, and after the builds if the
    rigid model's parameters differ from the elastic one's."""
    from ... import load
    from ...recipe import load_recipe

    kind = load_recipe(recipe)  # before any build: the experiment is the chapter's, on an elastic five-bar
    if kind.mechanism != "fivebar" or not kind.elastic:
        raise ValueError(f"recipe: verify runs the chapter's experiment on an elastic five-bar (mechanism = "
                         f"\"fivebar\", elastic = true); {kind.name} is a {'elastic' if kind.elastic else 'rigid'} "
                         f"{kind.mechanism}")
    if rigid_overrides is None:
        rigid_overrides = locked_rigid_params(recipe, rigid_recipe)
    log(f"verify: loading {recipe} and the rigid {rigid_recipe} {dict(rigid_overrides)}")
    elastic = load(str(recipe))
    rigid = load(str(rigid_recipe), dict(rigid_overrides))
    _check_params(rigid, elastic)
    if not elastic.elastic or "c" not in elastic.params:
        raise ValueError(f"recipe: {elastic.name} has no elastic coordinates with a stiffness c")
    return elastic, rigid


def _start(elastic: Any, rigid: Any, pa: np.ndarray, pe: np.ndarray, t_move: float) -> Start:
    """The rigid IK at p_A, then the elastic equilibrium under the first torques, and its modes."""
    start = trajectory.line_motion(rigid, np.zeros(1), pa, pe, t_move)
    qk0 = start.q_ind[0]
    tau0 = trajectory.torques(rigid, start)[0]
    guess = np.array([qk0[rigid.independent.index(n)] if n in rigid.independent else 0.0 for n in elastic.independent])
    q0 = statics.equilibrium(elastic, tau0, guess, tol=EQUILIBRIUM_TOL)
    q0_tree, _ = elastic.assemble(q0, np.zeros(elastic.ni))
    ddq0 = elastic.forward("lda", q0_tree, np.zeros(elastic.nq), tau0)
    K_t = statics.tangent_stiffness(elastic, q0, tau0)
    lam = np.sort(np.linalg.eigvals(np.linalg.solve(elastic.mass_matrix(q0_tree), K_t)).real)[::-1]
    X0 = trajectory.end_effector(elastic, q0_tree[None, :])[0]
    return Start(qk0, tau0, guess, q0, q0_tree, ddq0, lam, X0)


def _torque_tables(elastic: Any, rigid: Any, start: Start, pa: np.ndarray, pe: np.ndarray, t_move: float,
                   t_end: float, dts: list[float], timings: dict[str, float], log: Callable[[str], Any]
                   ) -> tuple[dict[float, np.ndarray], dict[float, tuple[int, np.ndarray]]]:
    """Per step size: the torque table (zero-order hold of the values at the step starts) and, on the
    recorded states (every k-th step), the rigid motion's arm forces; ValueError if the rigid model is
    not the elastic one with its deflections locked. A step that is a multiple of a finer one reuses
    its samples (the same times to rounding)."""
    tables: dict[float, np.ndarray] = {}
    rigid_forces: dict[float, tuple[int, np.ndarray]] = {}
    motions: dict[float, trajectory.Motion] = {}
    for dt in sorted(dts):
        t1 = time.perf_counter()
        n = whole(t_end / dt)
        assert n is not None
        every = whole(RECORD_DT / dt) or 1
        finer = [(f, r) for f in motions if (r := whole(dt / f)) is not None]
        if finer:
            motion = _every(motions[finer[0][0]], finer[0][1])
        else:
            tk = np.arange(n + 1) * dt  # the step starts, and t_end for the last recorded state
            motion = trajectory.line_motion(rigid, tk, pa, pe, t_move, qk_guess=start.qk0)
        motions[dt] = motion
        tau = trajectory.torques(rigid, motion)
        tables[dt] = tau[:n]
        rows = np.arange(0, n + 1, every)
        tau_locked, f_locked = _locked(elastic, rigid, motion, rows)
        gap = float(np.abs(tau_locked - tau[rows]).max() / max(1.0, float(np.abs(tau).max())))
        if gap > LOCKED_TOL:
            raise ValueError(f"{rigid.name} is not {elastic.name} with its deflections locked: along the motion their "
                             f"drive torques differ by {gap:.2g} relative (e.g. n_ek > 1 spreads mj over the arm)")
        rigid_forces[dt] = (every, f_locked)
        timings[f"torques_dt{dt:g}_s"] = time.perf_counter() - t1
        log(f"verify: torques for dt = {dt:g} s: {n} steps ({time.perf_counter() - t1:.1f} s)")
    return tables, rigid_forces


def _trace(elastic: Any, spec: RunSpec, q0: np.ndarray, tau: np.ndarray, t_end: float,
           rigid_forces: tuple[int, np.ndarray], c: float, arms: list[int]) -> Trace:
    """One run simulated in C and what it recorded; a method the simulator lacks is "not available",
    a run that stops is "diverged" with the rows recorded before it."""
    every, f_rigid = rigid_forces
    t1 = time.perf_counter()
    tr = Trace(spec, "ok")
    res: Any = None
    try:
        res = _simulate(elastic, spec, q0, tau, t_end, every)
    except NotImplementedError as exc:
        tr.status, tr.message = "not available", str(exc)
    except StatusError as exc:  # SimulationError: the step, and the rows recorded before it
        tr.status, tr.message, tr.failed_step = "diverged", str(exc), getattr(exc, "step", exc.index)
        res = getattr(exc, "partial", None)
    tr.wall_s = time.perf_counter() - t1
    if res is not None:
        tr.t, tr.closure = np.asarray(res.t), np.asarray(res.closure_error)
        tr.X = trajectory.end_effector(elastic, res.q)
        tr.forces = c * np.asarray(res.q)[:, arms]
        tr.forces_rigid = f_rigid[: len(tr.t)]
        fc = getattr(res, "f_cut", None)
        tr.f_cut = None if fc is None else np.asarray(fc)
    return tr


# -- the experiment ------------------------------------------------------------------------------
def run(recipe: str | Path = RECIPE, out_dir: Path | None = None, p_a: Sequence[float] = P_A,
        p_e: Sequence[float] = P_E, t_move: float = T_MOVE, t_rest: float = T_REST, dts: Sequence[float] = DTS,
        methods: Sequence[str] = METHODS, rigid_recipe: str | Path = RIGID_RECIPE,
        rigid_overrides: Mapping[str, Any] | None = None, log: Callable[[str], Any] = print) -> Summary:
    """Run the experiment: the runs of ``planned_runs(methods, dts)`` from the equilibrium start, each
    recorded every RECORD_DT; returns their numbers and traces, and with ``out_dir`` writes the figures,
    traces.csv and the summaries there. ``rigid_overrides`` (default: ``locked_rigid_params(recipe,
    rigid_recipe)``) make the rigid model. Raises ValueError before any simulation if the rigid model is
    not the elastic one with its deflections locked, or a step does not fit the scenario."""
    pa, pe, t_end, steps = _scenario(p_a, p_e, t_move, t_rest, dts)
    specs = planned_runs(methods, steps)
    elastic, rigid = _models(recipe, rigid_recipe, rigid_overrides, log)
    c = float(elastic.params["c"])
    arms = _last_deflections(elastic)
    timings: dict[str, float] = {}

    t0 = time.perf_counter()
    start = _start(elastic, rigid, pa, pe, t_move)
    timings["start_s"] = time.perf_counter() - t0
    log(f"verify: start at rest in equilibrium under tau(0) = {start.tau0.round(6).tolist()} N m: deflections "
        f"{start.q0_tree[arms].tolist()} m, arm forces c*qe = {(c * start.q0_tree[arms]).round(6).tolist()} N")

    tables, rigid_forces = _torque_tables(elastic, rigid, start, pa, pe, t_move, t_end, steps, timings, log)
    traces: list[Trace] = []
    for spec in specs:
        tr = _trace(elastic, spec, start.q0, tables[spec.dt], t_end, rigid_forces[spec.dt], c, arms)
        if tr.status != "not available":
            timings[spec.key] = tr.wall_s
        log(f"verify: {spec.label}: {tr.status}" + (f" ({tr.wall_s:.2f} s)" if tr.status == "ok" else
                                                    f": {tr.message}"))
        traces.append(tr)

    data = summarize(elastic, rigid, traces, pa, pe, t_move, t_rest, steps, start, rigid_forces, c, arms)
    data["timings"] = {k: round(v, 3) for k, v in timings.items()}
    end_q = trajectory.line_motion(rigid, np.array([t_end]), pa, pe, t_move, qk_guess=start.qk0).q[0]
    on_records = {dt: (every * dt, f) for dt, (every, f) in rigid_forces.items()}
    summary = Summary(data, traces, {"p_a": pa, "p_e": pe, "t_move": t_move, "rigid": rigid, "elastic": elastic,
                                     "q_start": start.q0_tree, "q_end_rigid": end_q, "rigid_arm_forces": on_records})
    if out_dir is not None:
        from .report import write  # the figures' module imports matplotlib only when it draws

        for p in write(summary, Path(out_dir)):
            log(f"verify: wrote {p}")
    return summary


# -- the numbers ---------------------------------------------------------------------------------
def _run_numbers(tr: Trace, lda: dict[float, Trace], finest: float, pa: np.ndarray, pe: np.ndarray,
                 t_move: float) -> dict[str, Any]:
    """One run's row of summary.json: its configuration and status, and with recorded states its path,
    arm forces, closure error and differences from lda."""
    s = tr.spec
    row: dict[str, Any] = {"key": s.key, "label": s.label, "method": s.method, "dt": s.dt,
                           "baumgarte": list(s.baumgarte) if s.baumgarte else None, "lag": s.lag,
                           "status": tr.status,
                           "message": tr.message, "failed_step": tr.failed_step,
                           "failed_time_s": None if tr.failed_step is None else tr.failed_step * s.dt}
    if tr.t is None or tr.X is None or tr.forces is None or tr.closure is None:
        return row
    x_ref = trajectory.line(tr.t, pa, pe, t_move)[0]
    move = tr.t <= t_move + 1e-12
    vib = np.abs(tr.forces - tr.forces_rigid) if tr.forces_rigid is not None else None
    row.update({
        "t_end_s": float(tr.t[-1]),
        "max_path_deviation_m": float(np.abs(line_distance(tr.X, pa, pe)).max()),
        "max_tracking_error_m": float(np.linalg.norm(tr.X - x_ref, axis=1).max()),
        "max_tracking_error_move_m": float(np.linalg.norm(tr.X - x_ref, axis=1)[move].max()),
        "max_tracking_error_move_vs_delayed_reference_m": float(np.linalg.norm(
            tr.X - trajectory.line(tr.t - s.dt / 2, pa, pe, t_move)[0], axis=1)[move].max()),
        "arm_force_start_N": tr.forces[0].tolist(),
        "arm_force_min_N": tr.forces.min(axis=0).tolist(),
        "arm_force_max_N": tr.forces.max(axis=0).tolist(),
        "vibration_amplitude_N": None if vib is None else vib.max(axis=0).tolist(),
        "closure_error_end_m": float(tr.closure[-1]),
        "closure_error_max_m": float(tr.closure.max()),
    })
    same = lda.get(s.dt) if s.method != "lda" else None
    finer = lda.get(finest)
    d_same = _difference(tr, same, "forces")
    row["arm_force_diff_vs_lda_N"] = None if d_same is None else float(d_same.max())
    d_fine = _difference(tr, finer if finer is not tr else None, "forces")
    row["arm_force_diff_vs_finest_lda_N"] = None if d_fine is None else float(d_fine.max())
    d_cut = _difference(tr, same, "f_cut")
    row["cut_force_diff_vs_lda_N"] = None if d_cut is None else float(d_cut.max())
    # when a run leaves the closure, and lda's arm forces (None: never)
    row["closure_error_exceeds_1um_at_s"] = _first(tr.t, tr.closure > 1e-6)
    row["arm_forces_leave_lda_by_1mN_at_s"] = None if d_same is None else _first(tr.t, d_same > 1e-3)
    return row


def _start_numbers(elastic: Any, start: Start, pa: np.ndarray, rigid_forces: dict[float, tuple[int, np.ndarray]],
                   first_dt: float, c: float, arms: list[int]) -> dict[str, Any]:
    """The start's entry of summary.json: torques, poses, deflections, arm forces, modes."""
    lam = start.lam
    modes = {"frequencies_hz": [float(math.sqrt(v) / (2 * math.pi)) for v in lam if v > 0],
             "unstable_time_constants_s": [float(1 / math.sqrt(-v)) for v in lam if v < 0]}
    return {"tau0_Nm": start.tau0.tolist(), "q_ind_rigid_ik": start.guess.tolist(), "q_ind": start.q0.tolist(),
            "independent": elastic.independent, "deflections_m": start.q0_tree[arms].tolist(),
            "arm_forces_N": (c * start.q0_tree[arms]).tolist(),
            "rigid_arm_forces_N": rigid_forces[first_dt][1][0].tolist(),
            "end_effector_m": start.X0.tolist(), "offset_from_p_a_m": float(np.linalg.norm(start.X0 - pa)),
            "max_abs_ddq": float(np.abs(start.ddq0).max()), "modes": modes}


def summarize(elastic: Any, rigid: Any, traces: list[Trace], pa: np.ndarray, pe: np.ndarray, t_move: float,
              t_rest: float, dts: list[float], start: Start, rigid_forces: dict[float, tuple[int, np.ndarray]],
              c: float, arms: list[int]) -> dict[str, Any]:
    """The numbers of summary.json (without timings)."""
    lda = {tr.spec.dt: tr for tr in traces if tr.spec.method == "lda" and tr.status == "ok"}
    runs = [_run_numbers(tr, lda, min(dts), pa, pe, t_move) for tr in traces]
    return {
        "recipe": elastic.name,
        "rigid": {"recipe": rigid.name, "parameters": _given(rigid)},
        "parameters": _given(elastic),
        "scenario": {"p_a_m": pa.tolist(), "p_e_m": pe.tolist(), "t_move_s": t_move, "t_rest_s": t_rest,
                     "time_law": "quintic, zero rate and acceleration at both ends", "dts_s": dts,
                     "record_dt_s": RECORD_DT, "csv_dt_s": CSV_DT, "integrator": "rk4",
                     "baumgarte_gain": BAUMGARTE_GAIN,
                     "torques": f"{rigid.name} inverse dynamics at the step starts, held over each step",
                     "end_effector": "tip of chain 1",
                     "arm_force": "c * (last deflection of each upper arm), c the stiffness there"},
        "start": _start_numbers(elastic, start, pa, rigid_forces, dts[0], c, arms),
        "runs": runs,
    }


def _given(m: Any) -> dict[str, float]:
    """A model's parameters without the optional ones left at their defaults (friction: none), as the
    recipe gives them."""
    defaults = {s.name: s.default for s in m.recipe.specs if s.default is not None}
    return {k: v for k, v in m.params.items() if not (k in defaults and v == defaults[k])}
