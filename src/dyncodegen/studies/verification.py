"""The chapter's verification experiment (section 5.3) on the elastic FIVE-BAR.

A straight end-effector line p_A -> p_E (quintic time law, then at rest); drive torques from the
*rigid* model's inverse dynamics along it, sampled at each step's start and held over the step;
applied open-loop to the elastic model, started at rest in static equilibrium under the first
torques (no start jolt). Each configured run (method, step, Baumgarte or not) is simulated in C;
the outputs are the chapter's three figures (path, arm forces, closure error), the traces as CSV
and the numbers as summary.md / summary.json.

Runs whose method the compiled simulator does not offer yet are recorded as "not available"; a
run that diverges is recorded with the step and time at which it stopped.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import textwrap
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from ..errors import DyncodegenError, StatusError
from ..mechanism import elastic as el
from ..runtime import statics
from ..runtime.simulation import BAUMGARTE_RATE
from . import trajectory

RECIPE = "fivebar_elastic"
RIGID_RECIPE = "fivebar"
RIGID_OVERRIDES: Mapping[str, float] = MappingProxyType({"mj": 0.2})  # the elbow masses, as in the elastic model
P_A, P_E = (-0.15, 0.45), (0.15, 0.45)  # m
T_MOVE, T_REST = 0.5, 0.2  # s
DTS = (1e-4, 1e-5, 5e-6)  # s: 1e-4 shows RK4's truncation in the closure drift, the finer ones rounding
METHODS = ("lda", "scdd", "scdd_lagged")
BAUMGARTE_GAIN = BAUMGARTE_RATE  # alpha = beta = BAUMGARTE_GAIN / dt: the simulator's default gains
LAGGED_LOOP = "previous"  # scdd_lagged fed the previous evaluation's accelerations: the chapter's loop
RECORD_DT = 1e-5  # s, interval of the recorded states the numbers are computed from
CSV_DT = 1e-4  # s, interval of traces.csv (keeps it to a few MB)
CLOSURE_FLOOR = 1e-18  # m, closure errors below (exact zeros) are shown and compared at this floor
CLOSURE_WINDOW = 1e-3  # s, fig4 draws the largest closure error of each window (rounding noise is a band)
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


# -- helpers -------------------------------------------------------------------------------------
def _whole(ratio: float) -> int | None:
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


def _line_distance(X: np.ndarray, p_a: np.ndarray, p_e: np.ndarray) -> np.ndarray:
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


# -- the experiment ------------------------------------------------------------------------------
def run(recipe: str | Path = RECIPE, out_dir: Path | None = None, p_a: Sequence[float] = P_A,
        p_e: Sequence[float] = P_E, t_move: float = T_MOVE, t_rest: float = T_REST, dts: Sequence[float] = DTS,
        methods: Sequence[str] = METHODS, rigid_recipe: str | Path = RIGID_RECIPE,
        rigid_overrides: Mapping[str, Any] = RIGID_OVERRIDES, log: Callable[[str], Any] = print) -> Summary:
    """Run the experiment: the runs of ``planned_runs(methods, dts)`` from the equilibrium start, each
    recorded every RECORD_DT; returns their numbers and traces, and with ``out_dir`` writes the figures,
    traces.csv and the summaries there. Raises ValueError before any simulation if the rigid model is
    not the elastic one with its deflections locked, or a step does not fit the scenario."""
    from .. import load

    pa, pe = np.asarray(p_a, dtype=float), np.asarray(p_e, dtype=float)
    if pa.shape != (2,) or pe.shape != (2,):
        raise ValueError(f"p_a, p_e: expected two points (x, y) in m, got shapes {pa.shape}, {pe.shape}")
    if not (math.isfinite(t_move) and t_move > 0):
        raise ValueError(f"t_move: must be a positive number of seconds, got {t_move!r}")
    if not (math.isfinite(t_rest) and t_rest >= 0):
        raise ValueError(f"t_rest: must be a nonnegative number of seconds, got {t_rest!r}")
    t_end = float(t_move + t_rest)
    dts = [float(dt) for dt in dts]
    if not dts:
        raise ValueError("dts: give at least one step size")
    for dt in dts:
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dts: a step must be a positive number of seconds, got {dt!r}")
        if _whole(t_end / dt) is None:
            raise ValueError(f"dts: t_move + t_rest = {t_end} s is not a whole number of steps of {dt} s")
        if _whole(CSV_DT / dt) is None:
            raise ValueError(f"dts: {dt} s does not divide the {CSV_DT} s interval of traces.csv")
    specs = planned_runs(methods, dts)

    from ..recipe import load_recipe

    kind = load_recipe(recipe)  # before any build: the experiment is the chapter's, on an elastic five-bar
    if kind.mechanism != "fivebar" or not kind.elastic:
        raise ValueError(f"recipe: verify runs the chapter's experiment on an elastic five-bar (mechanism = "
                         f"\"fivebar\", elastic = true); {kind.name} is a {'elastic' if kind.elastic else 'rigid'} "
                         f"{kind.mechanism}")
    log(f"verify: loading {recipe} and the rigid {rigid_recipe} {dict(rigid_overrides)}")
    elastic = load(str(recipe))
    rigid = load(str(rigid_recipe), dict(rigid_overrides))
    _check_params(rigid, elastic)
    if not elastic.elastic or "c" not in elastic.params:
        raise ValueError(f"recipe: {elastic.name} has no elastic coordinates with a stiffness c")
    c = float(elastic.params["c"])
    arms = _last_deflections(elastic)
    timings: dict[str, float] = {}

    # start: the rigid IK at p_A, then the elastic equilibrium under the first torques
    t0 = time.perf_counter()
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
    timings["start_s"] = time.perf_counter() - t0
    log(f"verify: start at rest in equilibrium under tau(0) = {tau0.round(6).tolist()} N m: deflections "
        f"{q0_tree[arms].tolist()} m, arm forces c*qe = {(c * q0_tree[arms]).round(6).tolist()} N")

    # torques per step size (zero-order hold of the values at the step starts) and the rigid motion's arm
    # forces; a step that is a multiple of a finer one reuses its samples (the same times to rounding)
    tables: dict[float, np.ndarray] = {}
    rigid_forces: dict[float, tuple[int, np.ndarray]] = {}
    motions: dict[float, trajectory.Motion] = {}
    for dt in sorted(dts):
        t1 = time.perf_counter()
        n = _whole(t_end / dt)
        assert n is not None
        every = _whole(RECORD_DT / dt) or 1
        finer = [(f, r) for f in motions if (r := _whole(dt / f)) is not None]
        if finer:
            motion = _every(motions[finer[0][0]], finer[0][1])
        else:
            tk = np.arange(n + 1) * dt  # the step starts, and t_end for the last recorded state
            motion = trajectory.line_motion(rigid, tk, pa, pe, t_move, qk_guess=qk0)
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

    traces: list[Trace] = []
    for spec in specs:
        every, f_rigid = rigid_forces[spec.dt]
        t1 = time.perf_counter()
        tr = Trace(spec, "ok")
        res: Any = None
        try:
            res = _simulate(elastic, spec, q0, tables[spec.dt], t_end, every)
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
        if tr.status != "not available":
            timings[spec.key] = tr.wall_s
        log(f"verify: {spec.label}: {tr.status}" + (f" ({tr.wall_s:.2f} s)" if tr.status == "ok" else
                                                    f": {tr.message}"))
        traces.append(tr)

    data = _summarize(elastic, rigid, traces, pa, pe, t_move, t_rest, dts, tau0, guess, q0, q0_tree, ddq0, X0, lam,
                      rigid_forces, c, arms)
    data["timings"] = {k: round(v, 3) for k, v in timings.items()}
    end_q = trajectory.line_motion(rigid, np.array([t_end]), pa, pe, t_move, qk_guess=qk0).q[0]
    on_records = {dt: (every * dt, f) for dt, (every, f) in rigid_forces.items()}
    summary = Summary(data, traces, {"p_a": pa, "p_e": pe, "t_move": t_move, "rigid": rigid, "elastic": elastic,
                                     "q_start": q0_tree, "q_end_rigid": end_q, "rigid_arm_forces": on_records})
    if out_dir is not None:
        for p in write(summary, Path(out_dir)):
            log(f"verify: wrote {p}")
    return summary


def _summarize(elastic: Any, rigid: Any, traces: list[Trace], pa: np.ndarray, pe: np.ndarray, t_move: float,
               t_rest: float, dts: list[float], tau0: np.ndarray, guess: np.ndarray, q0: np.ndarray,
               q0_tree: np.ndarray, ddq0: np.ndarray, X0: np.ndarray, lam: np.ndarray,
               rigid_forces: dict[float, tuple[int, np.ndarray]], c: float, arms: list[int]) -> dict[str, Any]:
    """The numbers of summary.json (without timings)."""
    finest = min(dts)
    lda = {tr.spec.dt: tr for tr in traces if tr.spec.method == "lda" and tr.status == "ok"}
    modes = {"frequencies_hz": [float(math.sqrt(v) / (2 * math.pi)) for v in lam if v > 0],
             "unstable_time_constants_s": [float(1 / math.sqrt(-v)) for v in lam if v < 0]}
    runs = []
    for tr in traces:
        s = tr.spec
        row: dict[str, Any] = {"key": s.key, "label": s.label, "method": s.method, "dt": s.dt,
                               "baumgarte": list(s.baumgarte) if s.baumgarte else None, "lag": s.lag,
                               "status": tr.status,
                               "message": tr.message, "failed_step": tr.failed_step,
                               "failed_time_s": None if tr.failed_step is None else tr.failed_step * s.dt}
        if tr.t is not None and tr.X is not None and tr.forces is not None and tr.closure is not None:
            x_ref = trajectory.line(tr.t, pa, pe, t_move)[0]
            move = tr.t <= t_move + 1e-12
            vib = np.abs(tr.forces - tr.forces_rigid) if tr.forces_rigid is not None else None
            row.update({
                "t_end_s": float(tr.t[-1]),
                "max_path_deviation_m": float(np.abs(_line_distance(tr.X, pa, pe)).max()),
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
        runs.append(row)
    return {
        "recipe": elastic.name,
        "rigid": {"recipe": rigid.name, "parameters": rigid.params},
        "parameters": elastic.params,
        "scenario": {"p_a_m": pa.tolist(), "p_e_m": pe.tolist(), "t_move_s": t_move, "t_rest_s": t_rest,
                     "time_law": "quintic, zero rate and acceleration at both ends", "dts_s": dts,
                     "record_dt_s": RECORD_DT, "csv_dt_s": CSV_DT, "integrator": "rk4",
                     "baumgarte_gain": BAUMGARTE_GAIN,
                     "torques": f"{rigid.name} inverse dynamics at the step starts, held over each step",
                     "end_effector": "tip of chain 1",
                     "arm_force": "c * (last deflection of each upper arm), c the stiffness there"},
        "start": {"tau0_Nm": tau0.tolist(), "q_ind_rigid_ik": guess.tolist(), "q_ind": q0.tolist(),
                  "independent": elastic.independent, "deflections_m": q0_tree[arms].tolist(),
                  "arm_forces_N": (c * q0_tree[arms]).tolist(),
                  "rigid_arm_forces_N": rigid_forces[dts[0]][1][0].tolist(),
                  "end_effector_m": X0.tolist(), "offset_from_p_a_m": float(np.linalg.norm(X0 - pa)),
                  "max_abs_ddq": float(np.abs(ddq0).max()), "modes": modes},
        "runs": runs,
    }


# -- outputs -------------------------------------------------------------------------------------
_COLORS = {"lda": "C0", "scdd": "C1", "scdd_baumgarte": "C2", "scdd_lagged": "C3"}
_STYLES = ("-", "--", ":", "-.")


def _style(tr: Trace, dts: list[float]) -> dict[str, Any]:
    kind = tr.spec.method + ("_baumgarte" if tr.spec.baumgarte else "")
    rank = sorted(dts, reverse=True).index(tr.spec.dt) if tr.spec.dt in dts else 0
    label = tr.spec.label + (f" (diverged at t = {_t_fail(tr):.4g} s)" if tr.status == "diverged" else "")
    width = 2.4 if tr.spec.method == "lda" else 1.0  # wider, beneath: visible under runs that agree
    z = 1.0 if tr.status != "ok" else 2.0 if tr.spec.method == "lda" else 3.0
    return {"color": _COLORS.get(kind, "k"), "linestyle": _STYLES[rank % len(_STYLES)], "linewidth": width,
            "label": label, "zorder": z}


def _legend(fig: Any, ax: Any, bottom: float = 0.0) -> float:
    """One legend for the figure, below the axes; returns the height it takes (figure fraction)."""
    handles, labels = ax.get_legend_handles_labels()
    ncol = 3 if fig.get_figwidth() >= 12 else 2
    rows = -(-len(labels) // ncol)
    height = 0.035 * rows * 6.0 / fig.get_figheight() + 0.02
    fig.legend(handles, labels, loc="lower center", ncol=ncol, fontsize=7, bbox_to_anchor=(0.5, bottom),
               frameon=False)
    return bottom + height


def _t_fail(tr: Trace) -> float:
    return float(tr.failed_step * tr.spec.dt) if tr.failed_step is not None else float("nan")


def _fit(ax: Any, ys: list[np.ndarray], traces: list[Trace]) -> None:
    """Limit the y axis to the runs that completed (diverged ones leave it) and mark the failures."""
    if ys and any(tr.status == "diverged" for tr in traces):
        lo, hi = min(float(np.min(y)) for y in ys), max(float(np.max(y)) for y in ys)
        pad = 0.08 * (hi - lo) if hi > lo else 1.0
        ax.set_ylim(lo - pad, hi + pad)
    for tr in traces:
        if tr.status == "diverged":
            ax.axvline(_t_fail(tr), color=_COLORS.get(tr.spec.method, "k"), linestyle=":", linewidth=0.8)


def write(summary: Summary, out_dir: Path) -> list[Path]:
    """fig2_path.png, fig3_arm_forces.png, fig4_closure.png, traces.csv, summary.md, summary.json."""
    from ..outputs import ensure_dir

    ensure_dir(out_dir, "--out")
    paths = [_fig_path(summary, out_dir / "fig2_path.png"), _fig_forces(summary, out_dir / "fig3_arm_forces.png"),
             _fig_closure(summary, out_dir / "fig4_closure.png"), _csv(summary, out_dir / "traces.csv")]
    p = out_dir / "summary.json"
    p.write_text(json.dumps(summary.data, indent=2) + "\n")
    paths.append(p)
    p = out_dir / "summary.md"
    p.write_text(_markdown(summary.data))
    paths.append(p)
    return paths


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> Path:
    fig.savefig(path, dpi=130, metadata={"Software": None})
    _pyplot().close(fig)
    return path


def _with_data(summary: Summary) -> list[Trace]:
    return [tr for tr in summary.traces if tr.t is not None]


def _dts(summary: Summary) -> list[float]:
    return list(summary.data["scenario"]["dts_s"])


def _linkage(mech: Any, q: np.ndarray) -> np.ndarray:
    """Base 1, elbow 1, end effector, elbow 2, base 2 of a five-bar tree state (elbows undeflected)."""
    p = mech.params
    X = trajectory.end_effector(mech, q[None, :])[0]
    pts = []
    for i, side in ((1, -1.0), (2, 1.0)):
        qa = q[mech.coordinates.index(f"qa_{i}")]
        base = np.array([side * p["a"], 0.0])
        pts.append([base, base + p["l1"] * np.array([math.cos(qa), math.sin(qa)])])
    return np.array([pts[0][0], pts[0][1], X, pts[1][1], pts[1][0]])


def _fig_path(summary: Summary, path: Path) -> Path:
    plt = _pyplot()
    ref = summary.reference
    pa, pe, t_move = ref["p_a"], ref["p_e"], ref["t_move"]
    fig, (ax, ax_n, ax_t) = plt.subplots(1, 3, figsize=(15, 4.8))
    for mech, q, what in ((ref["elastic"], ref["q_start"], "start"), (ref["rigid"], ref["q_end_rigid"], "end")):
        pts = _linkage(mech, q) * 1e3
        ax.plot(pts[:, 0], pts[:, 1], "-o", color="0.75", markersize=3, linewidth=1.2, zorder=0,
                label=f"five-bar at the {what}")
    ax.plot(*(np.array([pa, pe]) * 1e3).T, "k-", linewidth=2.5, label="reference line")
    dts = _dts(summary)
    traces = _with_data(summary)
    ys: dict[str, list[np.ndarray]] = {"n": [], "t": []}
    for tr in traces:
        st = _style(tr, dts)
        assert tr.X is not None and tr.t is not None
        dist = _line_distance(tr.X, pa, pe) * 1e6
        err = np.linalg.norm(tr.X - trajectory.line(tr.t, pa, pe, t_move)[0], axis=1) * 1e6
        ax.plot(tr.X[:, 0] * 1e3, tr.X[:, 1] * 1e3, **st)
        ax_n.plot(tr.t, dist, **st)
        ax_t.plot(tr.t, err, **st)
        if tr.status == "ok":
            ys["n"].append(dist)
            ys["t"].append(err)
    _fit(ax_n, ys["n"], traces)
    _fit(ax_t, ys["t"], traces)
    box = np.array([_linkage(ref["elastic"], ref["q_start"]), _linkage(ref["rigid"], ref["q_end_rigid"])]) * 1e3
    ax.set(xlim=(box[..., 0].min() - 30, box[..., 0].max() + 30), ylim=(box[..., 1].min() - 30,
                                                                        box[..., 1].max() + 30))
    ax.set(xlabel="x (mm)", ylabel="y (mm)", title="End-effector path (Fig. 2)", aspect="equal")
    ax_n.set(xlabel="t (s)", ylabel="distance (µm)", title="Distance from the reference line (+: above)")
    ax_t.set(xlabel="t (s)", ylabel="error (µm)", title="Distance from the reference point at the same time")
    for a in (ax_n, ax_t):
        a.axvline(t_move, color="0.6", linewidth=0.8)
        a.grid(alpha=0.3)
    fig.suptitle(f"{summary.data['recipe']}: rigid-model torques applied open-loop (move ends at the gray line; "
                 "a run that diverged is drawn until it leaves the axes, its stop dotted)")
    fig.tight_layout(rect=(0, _legend(fig, ax), 1, 1))
    return _save(fig, path)


def _fig_forces(summary: Summary, path: Path) -> Path:
    plt = _pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(13, 7.5), sharex=True)
    dts = _dts(summary)
    traces = _with_data(summary)
    for i in range(2):
        ax, ax_v = axes[0, i], axes[1, i]
        rigid_drawn = False
        ys: dict[str, list[np.ndarray]] = {"f": [], "v": []}
        for tr in traces:
            assert tr.forces is not None and tr.t is not None
            st = _style(tr, dts)
            ax.plot(tr.t, tr.forces[:, i], **st)
            if tr.status == "ok":
                ys["f"].append(tr.forces[:, i])
            if tr.forces_rigid is not None:
                vib = tr.forces[:, i] - tr.forces_rigid[:, i]
                ax_v.plot(tr.t, vib, **st)
                if tr.status == "ok":
                    ys["v"].append(vib)
                if not rigid_drawn:
                    ax.plot(tr.t, tr.forces_rigid[:, i], color="k", linestyle=(0, (4, 4)), linewidth=0.8,
                            label="rigid motion (deflections locked)")
                    rigid_drawn = True
        _fit(ax, ys["f"], traces)
        _fit(ax_v, ys["v"], traces)
        ax.set(ylabel=f"c q_e{i + 1} (N)", title=f"Force in upper arm {i + 1} ({'left' if i == 0 else 'right'})")
        ax_v.set(xlabel="t (s)", ylabel=f"c q_e{i + 1} - rigid motion's (N)", title=f"Arm {i + 1}: vibration")
        for a in (ax, ax_v):
            a.axvline(summary.reference["t_move"], color="0.6", linewidth=0.8)
            a.grid(alpha=0.3)
    fig.suptitle("Lateral forces in the elastic upper arms, c * q_e (Fig. 3); a run that diverged is drawn until "
                 "it leaves the axes, its stop dotted")
    fig.tight_layout(rect=(0, _legend(fig, axes[0, 0]), 1, 1))
    return _save(fig, path)


def _fig_closure(summary: Summary, path: Path) -> Path:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(10, 6))
    dts = _dts(summary)
    for tr in _with_data(summary):
        assert tr.closure is not None and tr.t is not None
        w = max(1, int(round(CLOSURE_WINDOW / (tr.t[1] - tr.t[0])))) if len(tr.t) > 1 else 1
        m = len(tr.t) // w * w
        if m == 0:
            continue
        env = np.maximum(tr.closure[:m].reshape(-1, w).max(axis=1), CLOSURE_FLOOR)
        ax.semilogy(tr.t[:m].reshape(-1, w)[:, -1], env, **_style(tr, dts))
    ax.axhline(1e-14, color="0.5", linewidth=0.8, linestyle=":", label="1e-14 m (the chapter's L-D'A level)")
    ax.set(xlabel="t (s)", ylabel="distance between the chain tips (m)", ylim=(CLOSURE_FLOOR / 3, None),
           title="Closure error (Fig. 4)")
    ax.grid(alpha=0.3, which="both")
    caption = (f"Largest closure error over each {CLOSURE_WINDOW * 1e3:g} ms; values below {CLOSURE_FLOOR:g} m "
               f"(exact zeros) drawn at {CLOSURE_FLOOR:g} m.")
    missing: dict[tuple[str, str], list[str]] = {}
    for r in summary.data["runs"]:
        if r["status"] != "ok":
            kind = r["label"].split(", dt =")[0]
            missing.setdefault((r["status"], kind), []).append(f"{r['dt']:g}")
    for (status, kind), dt in missing.items():
        caption += f" {kind} at dt = {', '.join(dt)} s: {status}."
    fig.text(0.01, 0.01, textwrap.fill(caption, 160), fontsize=7, va="bottom")
    fig.tight_layout(rect=(0, _legend(fig, ax, 0.06), 1, 1))
    return _save(fig, path)


def _csv(summary: Summary, path: Path) -> Path:
    """Every trace on the CSV_DT grid; empty fields where a run has no data (diverged before)."""
    traces = _with_data(summary)
    t_end = summary.data["scenario"]["t_move_s"] + summary.data["scenario"]["t_rest_s"]
    n = int(math.floor(t_end / CSV_DT + 1e-9)) + 1
    t = np.arange(n) * CSV_DT
    ref = summary.reference
    x_ref = trajectory.line(t, ref["p_a"], ref["p_e"], ref["t_move"])[0]
    header = ["t_s", "reference:x_m", "reference:y_m"]
    cols: list[list[str]] = [[f"{v:.6f}" for v in t], [f"{v:.10g}" for v in x_ref[:, 0]],
                             [f"{v:.10g}" for v in x_ref[:, 1]]]
    blocks: list[tuple[str, np.ndarray, str]] = []
    interval, f_rigid = next(iter(ref["rigid_arm_forces"].values()))
    idx = np.arange(0, len(f_rigid), _whole(CSV_DT / interval) or 1)[:n]
    blocks += [("rigid_motion:F1_N", f_rigid[idx, 0], ".10g"), ("rigid_motion:F2_N", f_rigid[idx, 1], ".10g")]
    for tr in traces:
        assert tr.t is not None and tr.X is not None and tr.forces is not None and tr.closure is not None
        interval = tr.spec.dt * (_whole(RECORD_DT / tr.spec.dt) or 1)
        idx = np.arange(0, len(tr.t), _whole(CSV_DT / interval) or 1)[:n]
        k = tr.spec.key
        blocks += [(f"{k}:x_m", tr.X[idx, 0], ".10g"), (f"{k}:y_m", tr.X[idx, 1], ".10g"),
                   (f"{k}:F1_N", tr.forces[idx, 0], ".10g"), (f"{k}:F2_N", tr.forces[idx, 1], ".10g"),
                   (f"{k}:closure_m", tr.closure[idx], ".4e")]
    for name, v, fmt in blocks:
        header.append(name)
        cols.append([format(x, fmt) for x in v] + [""] * (n - len(v)))
    lines = [",".join(header)] + [",".join(row) for row in zip(*cols, strict=True)]
    path.write_text("\n".join(lines) + "\n")
    return path


def _num(v: Any, unit: str = "", scale: float = 1.0, fmt: str = ".4g") -> str:
    if v is None:
        return "-"
    if isinstance(v, list):
        return " / ".join(_num(x, "", scale, fmt) for x in v) + (f" {unit}" if unit else "")
    return f"{v * scale:{fmt}}" + (f" {unit}" if unit else "")


def _markdown(d: dict[str, Any]) -> str:
    sc, st = d["scenario"], d["start"]
    out = [f"# Verification: {d['recipe']} (the chapter's section 5.3)", "",
           "Generated by `dyncodegen.studies.verification` (`python -m dyncodegen.studies.verification --out "
           "docs/verification`); the numbers are in summary.json, the traces in traces.csv.", "",
           "## Scenario", "",
           f"- Straight end-effector line from p_A = {sc['p_a_m']} m to p_E = {sc['p_e_m']} m in {sc['t_move_s']} s "
           f"({sc['time_law']}), then {sc['t_rest_s']} s at rest.",
           f"- Torques: {sc['torques']}; rigid model `{d['rigid']['recipe']}` with "
           + ", ".join(f"{k} = {v:g}" for k, v in d["rigid"]["parameters"].items()) + " (the elastic model's values).",
           f"- Elastic model `{d['recipe']}`: " + ", ".join(f"{k} = {v:g}" for k, v in d["parameters"].items()) + ".",
           f"- Integrator {sc['integrator']}, steps {', '.join(f'{v:g}' for v in sc['dts_s'])} s; states recorded "
           f"every {sc['record_dt_s']:g} s, traces.csv every {sc['csv_dt_s']:g} s. End effector: {sc['end_effector']}. "
           f"Arm force: {sc['arm_force']}.",
           f"- Baumgarte runs: alpha = beta = {sc['baumgarte_gain']:g}/dt.", "",
           "## Start: at rest in static equilibrium under tau(0)", "",
           f"- tau(0) = {_num(st['tau0_Nm'], 'N m', fmt='.6g')}; rigid IK at p_A: q_ind = "
           f"{_num(st['q_ind_rigid_ik'], fmt='.9g')} ({', '.join(st['independent'])}).",
           f"- Equilibrium q_ind = {_num(st['q_ind'], fmt='.9g')}; deflections "
           f"{_num(st['deflections_m'], 'µm', 1e6, '.5g')}; arm forces c*q_e = "
           f"{_num(st['arm_forces_N'], 'N', fmt='.6g')} "
           f"(the rigid motion's at t = 0: {_num(st['rigid_arm_forces_N'], 'N', fmt='.6g')}).",
           f"- End effector {_num(st['end_effector_m'], 'm', fmt='.9g')}, {st['offset_from_p_a_m'] * 1e6:.3g} µm from "
           f"p_A; largest start acceleration |ddq| = {st['max_abs_ddq']:.2g} (rad/s^2 or m/s^2).",
           f"- Linearized about the start (damping left out): modes at "
           f"{_num(st['modes']['frequencies_hz'], 'Hz', fmt='.4g')}"
           + (f"; unstable (open loop under constant torques, gravity) with time constant "
              f"{_num(st['modes']['unstable_time_constants_s'], 's', fmt='.3g')}"
              if st["modes"]["unstable_time_constants_s"] else "") + ".", "",
           "## Runs", "",
           "| run | status | max distance from line (µm) | max tracking error: run / move / move vs reference delayed "
           "dt/2 (µm) | vibration amplitude arm 1 / 2 (N) | arm forces vs lda same dt (N) | vs lda finest dt (N) "
           "| closure error end / max (m) | wall time (s) |",
           "|---|---|---|---|---|---|---|---|---|"]
    timings = d.get("timings", {})
    for r in d["runs"]:
        status = r["status"] + (f" at t = {r['failed_time_s']:.6g} s" if r.get("failed_time_s") is not None else "")
        track = ([r.get(k) for k in ("max_tracking_error_m", "max_tracking_error_move_m",
                                     "max_tracking_error_move_vs_delayed_reference_m")]
                 if r.get("max_tracking_error_m") is not None else None)
        out.append(f"| {r['label']} | {status} | {_num(r.get('max_path_deviation_m'), scale=1e6)} | "
                   f"{_num(track, scale=1e6)} | "
                   f"{_num(r.get('vibration_amplitude_N'))} | "
                   f"{_num(r.get('arm_force_diff_vs_lda_N'), fmt='.3g')} | "
                   f"{_num(r.get('arm_force_diff_vs_finest_lda_N'), fmt='.3g')} | "
                   f"{_num(r.get('closure_error_end_m'), fmt='.2e')} / {_num(r.get('closure_error_max_m'), fmt='.2e')}"
                   f" | {_num(timings.get(r['key']), fmt='.2f')} |")
    notes = [r for r in d["runs"] if r["status"] != "ok"]
    if notes:
        out += ["", "## Runs that did not complete", ""]
        for r in notes:
            line = f"- {r['label']}: {r['status']}: {r['message'].rstrip('.')}."
            if r.get("t_end_s") is not None:
                c_at, f_at = r.get("closure_error_exceeds_1um_at_s"), r.get("arm_forces_leave_lda_by_1mN_at_s")
                line += (f" Recorded until t = {r['t_end_s']:.6g} s; closure error above 1 µm "
                         + (f"from t = {c_at:.4g} s" if c_at is not None else "never")
                         + "; arm forces within 1 mN of lda at the same dt "
                         + (f"until t = {f_at:.4g} s." if f_at is not None else "throughout."))
            out.append(line)
    out += ["", "## Reading the numbers", "",
            "- Distance from the line: perpendicular to the line through p_A and p_E (the path); tracking error: "
            "from the reference point at the same time. Both include the static deflection at the start and the "
            "open-loop drift (no controller; the unstable modes above) that grows at rest. Holding each step's "
            "torques over the step delays them by dt/2 on average, so the end effector lags by about v dt/2 "
            "(v up to 1.875 |p_E - p_A| / t_move): compare the tracking error against the reference delayed by dt/2.",
            "- Arm forces vs lda at the finest dt: lda at a coarser step also differs through its torque table "
            "(the hold) besides the integration error; methods are compared at the same dt.",
            "- Vibration amplitude: largest |c q_e - F_rigid|, F_rigid the arm force that carries the loads of the "
            "rigid motion (the elastic model's inverse dynamics with the deflections held at zero).",
            f"- Closure errors below {CLOSURE_FLOOR:g} m are drawn at {CLOSURE_FLOOR:g} m in fig4_closure.png.",
            "- Wall times: each simulate call (C, single thread), including the closure error of every recorded "
            "state; they vary from machine to machine and are not compared by the tests.", ""]
    return "\n".join(out)


# -- command line --------------------------------------------------------------------------------
def parser() -> argparse.ArgumentParser:
    """``dyncodegen verify [recipe] --out DIR [--dt DT ...] [--p-a X Y] [--p-e X Y] [--t-move T] [--t-rest T]``."""
    p = argparse.ArgumentParser(prog="dyncodegen verify", description="The chapter's verification experiment "
                                "(section 5.3): rigid-model torques applied to the elastic five-bar.")
    p.add_argument("recipe", nargs="?", default=RECIPE, help=f"elastic five-bar recipe (default {RECIPE})")
    p.add_argument("--out", required=True, type=Path, help="output directory (figures, traces.csv, summaries)")
    p.add_argument("--recipes", action="append", metavar="DIR", default=[], dest="recipe_dirs",
                   help="a folder of your own recipes, searched before the shipped ones (repeatable)")
    p.add_argument("--dt", action="append", type=float,
                   help=f"step size in s, repeatable (default {' '.join(map(str, DTS))})")
    p.add_argument("--p-a", nargs=2, type=float, default=P_A, metavar=("X", "Y"),
                   help=f"start point in m (default {P_A})")
    p.add_argument("--p-e", nargs=2, type=float, default=P_E, metavar=("X", "Y"),
                   help=f"end point in m (default {P_E})")
    p.add_argument("--t-move", type=float, default=T_MOVE, help=f"duration of the move in s (default {T_MOVE})")
    p.add_argument("--t-rest", type=float, default=T_REST, help=f"time at rest after the move in s (default {T_REST})")
    p.add_argument("--method", action="append", choices=METHODS, help="method, repeatable (default: all)")
    return p


def main(argv: Sequence[str] | None = None, debug: bool = False) -> int:
    """Run the experiment from the command line; 0 on success, 2 on a refused input (``debug``: raise it)."""
    a = parser().parse_args(argv)
    try:
        from ..extras import require
        from ..outputs import ensure_dir
        from ..recipe import add_search_dirs

        add_search_dirs(a.recipe_dirs)
        require("dyncodegen verify (its figures)", "matplotlib")  # before the 20 s of simulation
        ensure_dir(a.out, "--out")
        run(a.recipe, a.out, tuple(a.p_a), tuple(a.p_e), a.t_move, a.t_rest, tuple(a.dt) if a.dt else DTS,
            tuple(a.method) if a.method else METHODS)
    except (DyncodegenError, ValueError) as exc:
        if debug:
            raise
        print(f"dyncodegen verify: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
