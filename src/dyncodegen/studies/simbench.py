"""Simulation benchmark on the rigid FIVE-BAR: our generated C RK4 against MuJoCo and against a
Python RK4 loop around Pinocchio's constraint dynamics, on one scenario.

Scenario: 1 s in steps of dt = 1e-4 (RK4), from rest at the verification's p_A (``studies.scenario``),
driven open loop by the model's own inverse-dynamics torques along its straight line to p_E in
T_EACH_WAY = 0.5 s and back as fast (quintic); the torque table is sampled at the step start times k dt and held over
each step. ``run()`` times the three side by side (medians; the table and model construction are
not timed) and compares their states and closure errors; ``format_markdown`` tabulates the result.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

from ..runtime.mechanism import SimulationResult
from . import trajectory
from .scenario import P_A, P_E

__all__ = ["scenario", "pinocchio_rk4", "run", "format_markdown"]

T_EACH_WAY = 0.5  # s out to p_E and as long back (not the verification's T_MOVE, which is one way)
DT = 1e-4  # s
N_STEPS = 10_000  # 1 s
RECORD_EVERY = 100  # timed runs record every 10 ms
COMPARE_AT = (0.3, 1.0)  # s
# The speed targets: (peer, ratio key, how many times slower the peer should be).
TARGETS = (("MuJoCo", "mujoco_vs_scdd", 20.0), ("the Pinocchio loop", "pinocchio_vs_scdd", 50.0))


def scenario(mech: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, int]:
    """(q0_ind, dq0_ind, tau_table, dt, n_steps): the start state at rest at p_A and the torque
    table (one row per step, sampled at t_k = k dt, k = 0..n_steps-1)."""
    t = np.arange(N_STEPS) * DT
    motion = trajectory.line_motion(mech, t, P_A, P_E, T_EACH_WAY, back=True)
    return motion.q_ind[0].copy(), motion.dq_ind[0].copy(), trajectory.torques(mech, motion), DT, N_STEPS


def pinocchio_rk4(mech: Any, q0_tree: Any, dq0_tree: Any, tau_table: Any, dt: float, n_steps: int,
                  record_every: int = 1, export: Any = None) -> SimulationResult:
    """Classic RK4 in Python over the TREE state (q, dq), accelerations by ``pin.constraintDynamics``
    (zero Baumgarte gains, so the closure drifts freely at the integrator's error level).

    The loop calls Pinocchio directly on the export's preallocated model, data and constraint
    containers, in Pinocchio's order (all joints are 1-dof, so q and v share one order and
    ``q + h v`` is the configuration update); torques are scattered to v-space before the loop and
    states permuted to our order after it. ``export``: a prebuilt ``mech.to_pinocchio()`` (else one
    is built here). The closure error of each recorded state comes from Pinocchio's kinematics.
    Rigid mechanisms only (no spring or damper forces are added)."""
    if mech.elastic:
        raise ValueError(f"{mech.name}: the Pinocchio RK4 loop adds no spring forces; rigid mechanisms only")
    if not (isinstance(record_every, int) and record_every >= 1):
        raise ValueError(f"record_every: must be a whole number >= 1, got {record_every!r}")
    e = mech.to_pinocchio() if export is None else export
    model, data, cms, cds, prox = e.model, e.data, e.constraint_models, e.constraint_datas, e.prox
    tau = np.asarray(tau_table, dtype=float)
    if tau.shape != (n_steps, mech.nu):
        raise ValueError(f"tau_table: expected shape ({n_steps}, {mech.nu}), got {tau.shape}")
    TAU = np.zeros((n_steps, model.nv))
    TAU[:, e.v_index[[mech.coordinates.index(n) for n in mech.actuated]]] = tau
    q, v = e.to_pin(q0_tree, dq0_tree)
    n_rec = n_steps // record_every + 1
    Q, V = np.empty((n_rec, model.nq)), np.empty((n_rec, model.nv))
    Q[0], V[0] = q, v
    f, h, h2, h6, r = pin.constraintDynamics, float(dt), 0.5 * dt, dt / 6.0, 1
    for k in range(n_steps):
        u = TAU[k]
        a1 = f(model, data, q, v, u, cms, cds, prox)
        v2 = v + h2 * a1
        a2 = f(model, data, q + h2 * v, v2, u, cms, cds, prox)
        v3 = v + h2 * a2
        a3 = f(model, data, q + h2 * v2, v3, u, cms, cds, prox)
        v4 = v + h * a3
        a4 = f(model, data, q + h * v3, v4, u, cms, cds, prox)
        q = q + h6 * (v + 2.0 * (v2 + v3) + v4)
        v = v + h6 * (a1 + 2.0 * (a2 + a3) + a4)
        if (k + 1) % record_every == 0:
            Q[r], V[r] = q, v
            r += 1
    Q, V = Q[:, e.q_index], V[:, e.v_index]
    err = np.array([e.closure_error(x) for x in Q])
    return SimulationResult("pinocchio_rk4", float(dt), np.arange(n_rec) * record_every * dt, Q, V, err)


def _timed(fn: Callable[[], Any], times: list[float]) -> Any:
    t0 = time.perf_counter()
    out = fn()
    times.append(time.perf_counter() - t0)
    return out


def _diffs(t: np.ndarray, q: np.ndarray, dq: np.ndarray, ref: Any, dt: float) -> dict[float, dict[str, float]]:
    """Max abs state difference from ``ref`` (q and dq tree) at each time of COMPARE_AT."""
    out = {}
    for tc in COMPARE_AT:
        i, j = int(np.argmin(np.abs(t - tc))), int(np.argmin(np.abs(ref.t - tc)))
        if abs(t[i] - tc) > 0.5 * dt or abs(ref.t[j] - tc) > 0.5 * dt:
            raise ValueError(f"t = {tc} s is not a recorded time")
        out[tc] = {"q": float(np.abs(q[i] - ref.q[j]).max()), "dq": float(np.abs(dq[i] - ref.dq[j]).max())}
    return out


def _simulators(log: Callable[[str], None]) -> tuple[dict[str, Callable[..., Any]], float, int]:
    """The scenario's start and torque table on the rigid five-bar, and one call per simulator (each
    takes ``record_every``): ours lda and scdd (tree state, default Baumgarte), MuJoCo by rollout and
    by a Python loop of mj_step, and the Pinocchio RK4 loop. Returns them, dt and the number of steps."""
    from ..peers.mujoco_fivebar import MujocoFivebar
    from ..runtime.mechanism import load

    mech = load("fivebar")
    log("simbench: rigid five-bar, building the torque table (inverse dynamics along the line) ...")
    t0 = time.perf_counter()
    q0i, dq0i, tau, dt, n = scenario(mech)
    log(f"simbench: {n} steps of {dt} s, table ready in {time.perf_counter() - t0:.2f} s")
    q0, dq0 = mech.assemble(q0i, dq0i)
    t_end = n * dt
    mj = MujocoFivebar.from_mechanism(mech, dt)
    export = mech.to_pinocchio()

    def mujoco_run(how: str, rec: int) -> Any:
        mj.reset(q0, dq0)
        return mj.run(tau, rec, how)

    return {
        "ours": lambda rec=RECORD_EVERY: mech.simulate("lda", q0i, dq0i, tau, t_end, dt, record_every=rec),
        "ours_scdd": lambda rec=RECORD_EVERY: mech.simulate("scdd", q0i, dq0i, tau, t_end, dt, record_every=rec),
        "mujoco": lambda rec=RECORD_EVERY: mujoco_run("rollout", rec),
        "mujoco_loop": lambda rec=RECORD_EVERY: mujoco_run("loop", rec),
        "pinocchio": lambda rec=RECORD_EVERY: pinocchio_rk4(mech, q0, dq0, tau, dt, n, rec, export=export),
    }, dt, n


def _rounds(sims: dict[str, Callable[..., Any]], repeats: int, pinocchio_repeats: int,
            log: Callable[[str], None]) -> tuple[dict[str, list[float]], dict[str, Any]]:
    """The timed calls, round-robin: every simulator once per round (Pinocchio in the first
    ``pinocchio_repeats`` rounds); the wall times and each simulator's last result."""
    times: dict[str, list[float]] = {key: [] for key in sims}
    res: dict[str, Any] = {}
    for k in range(repeats):
        for key, sim in sims.items():
            if key != "pinocchio" or k < pinocchio_repeats:
                res[key] = _timed(sim, times[key])
        log(f"simbench: repeat {k + 1}/{repeats}: " + ", ".join(f"{key} {v[-1] * 1e3:.1f} ms"
                                                               for key, v in times.items() if len(v) > k))
    return times, res


def run(log: Callable[[str], None] = print, repeats: int = 7, pinocchio_repeats: int | None = None) -> dict[str, Any]:
    """Time and compare the three simulators on the scenario; returns a dict of the figures.

    Timed calls, run round-robin ``repeats`` times (Pinocchio ``pinocchio_repeats`` times, by
    default as often: its median decides the headline ratio, and single runs vary by 1.5x), each from
    its start state to states and closure errors at every ``RECORD_EVERY``-th step: ours
    ``mech.simulate("lda", ...)`` and ``mech.simulate("scdd", ...)`` (tree state; one C call
    each); MuJoCo ``reset`` + ``run`` by ``mujoco.rollout`` and by a Python loop of ``mj_step``;
    ``pinocchio_rk4``. Closure maxima are taken over every step
    from one untimed run each with ``record_every=1``."""
    pinocchio_repeats = repeats if pinocchio_repeats is None else pinocchio_repeats
    for name, value in (("repeats", repeats), ("pinocchio_repeats", pinocchio_repeats)):
        if not (isinstance(value, int) and value >= 1):
            raise ValueError(f"{name}: must be a whole number >= 1, got {value!r}")
    sims, dt, n = _simulators(log)
    times, res = _rounds(sims, repeats, pinocchio_repeats, log)
    med = {key: float(np.median(v)) for key, v in times.items()}
    log("simbench: closure errors over every step (untimed runs) ...")
    closure = {key: float(sims[key](1).closure_error.max()) for key in ("ours", "ours_scdd", "mujoco", "pinocchio")}
    ref = res["ours"]
    out = {
        "n_steps": n, "dt": dt, "repeats": repeats, "pinocchio_repeats": pinocchio_repeats,
        "time": med, "times": times,
        "ratio": {"mujoco": med["mujoco"] / med["ours"], "mujoco_loop": med["mujoco_loop"] / med["ours"],
                  "pinocchio": med["pinocchio"] / med["ours"],
                  "mujoco_vs_scdd": med["mujoco"] / med["ours_scdd"],
                  "pinocchio_vs_scdd": med["pinocchio"] / med["ours_scdd"]},
        "closure_error": closure,
        "diff_pinocchio": _diffs(res["pinocchio"].t, res["pinocchio"].q, res["pinocchio"].dq, ref, dt),
        "diff_mujoco": _diffs(res["mujoco"].t, res["mujoco"].q, res["mujoco"].dq, ref, dt),
        "diff_scdd": _diffs(res["ours_scdd"].t, res["ours_scdd"].q, res["ours_scdd"].dq, ref, dt),
    }
    log(format_markdown(out))
    return out


def format_markdown(result: dict[str, Any]) -> str:
    """A short markdown table of a ``run()`` result."""
    med, ratio, clos = result["time"], result["ratio"], result["closure_error"]
    dp, dm = result["diff_pinocchio"], result["diff_mujoco"]
    t1, t2 = COMPARE_AT

    def d(x: dict[float, dict[str, float]] | None, tc: float) -> str:
        return "-" if x is None else f"{x[tc]['q']:.1e} / {x[tc]['dq']:.1e}"

    rows = [("ours: lda, independent state (C RK4, `simulate`)", med["ours"], 1.0, clos["ours"], None),
            ("ours: scdd, tree state, Baumgarte", med["ours_scdd"], med["ours_scdd"] / med["ours"], clos["ours_scdd"],
             result["diff_scdd"]),
            ("MuJoCo (`rollout`)", med["mujoco"], ratio["mujoco"], clos["mujoco"], dm),
            ("MuJoCo (Python loop of `mj_step`)", med["mujoco_loop"], ratio["mujoco_loop"], clos["mujoco"], dm),
            ("Pinocchio (Python RK4 loop)", med["pinocchio"], ratio["pinocchio"], clos["pinocchio"], dp)]
    lines = [f"Rigid five-bar, {result['n_steps']} RK4 steps of {result['dt']:g} s (median of "
             f"{result['repeats']} runs, Pinocchio {result['pinocchio_repeats']}).", "",
             f"| simulator | wall time (ms) | / ours | max closure error (m) | max abs q / dq vs ours at {t1:g} s "
             f"| at {t2:g} s |", "|---|---:|---:|---:|---:|---:|"]
    for name, t, rt, ce, x in rows:
        lines.append(f"| {name} | {t * 1e3:.1f} | {rt:.2f} | {ce:.1e} | {d(x, t1)} | {d(x, t2)} |")
    lines += ["", f"Against ours by scdd: MuJoCo {ratio['mujoco_vs_scdd']:.1f}x, "
              f"the Pinocchio loop {ratio['pinocchio_vs_scdd']:.1f}x slower."]
    met = [f"{who} >= {want:g}x: {'met' if ratio[key] >= want else 'NOT met'} ({ratio[key]:.1f}x)"
           for who, key, want in TARGETS]
    lines.append("Targets (ours by scdd, closure error no larger than MuJoCo's: "
                 f"{'yes' if clos['ours_scdd'] <= clos['mujoco'] else 'NO'}): " + "; ".join(met) + ".")
    return "\n".join(lines)
