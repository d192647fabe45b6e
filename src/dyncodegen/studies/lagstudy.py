"""How the chapter's lagged SCDD behaves in a simulation: a measurement, not an assumption.

For the rigid and the elastic FIVE-BAR, on the verification motion (the straight line p_A -> p_E,
quintic in t_move, then at rest; torques from the rigid model's inverse dynamics, open loop, from
rest in static equilibrium), each way of closing the lagged loop is run on the tree state with RK4
at two steps, without stabilisation or projection (so only the loop closing differs):

- ``previous``: the previous evaluation's independent accelerations (the chapter's loop);
- ``fixed_point``: iterate x <- g(x) to a relative change of 1e-12 (at most MAX_PASSES passes);
- ``relaxed``: x <- x + 0.5 (g(x) - x), same stop;
- ``newton``: g is affine, so NI + 1 passes give its matrix and one solve its fixed point.

Measured per run: whether and when it stopped (divergence, or the iteration limit), the closure
error, the trajectory error against ``lda`` (independent coordinates, closure exact) at the same
step, passes per evaluation and wall time per step. Along the ``lda`` run, the spectral radius of
the lag map (``Mechanism.lag_matrix``) says which closings can converge: a plain fixed point
needs it below 1, relaxation with w needs |1 - w + w lambda| < 1 for every eigenvalue.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..codegen.simulator import LAG_MODES
from ..errors import SimulationError
from ..runtime import statics
from . import trajectory
from .scenario import P_A, P_E, RECIPE, RIGID_RECIPE, T_MOVE, T_REST, locked_rigid_params

LAGS = LAG_MODES  # every way the simulator closes the lagged loop
CASES = {"rigid": (RIGID_RECIPE, (1e-4, 5e-5)), "elastic": (RECIPE, (1e-5, 5e-6))}  # recipe, steps (s)
RECORD_DT = 1e-3  # s between recorded states
MAX_PASSES = 500  # per evaluation: a contraction of 0.95 reaches 1e-12 in about 540 passes


def _setup(mech: Any, rigid: Any, dt: float) -> tuple[np.ndarray, np.ndarray, int]:
    """Start state (static equilibrium under the first torques) and the torque table."""
    n = int(round((T_MOVE + T_REST) / dt))
    t = np.arange(n) * dt
    motion = trajectory.line_motion(rigid, t, P_A, P_E, T_MOVE)
    tau = trajectory.torques(rigid, motion)
    guess = np.zeros(mech.ni)
    kin = [k for k, c in enumerate(mech.independent) if c not in mech.elastic]
    guess[kin] = motion.q_ind[0]
    return statics.equilibrium(mech, tau[0], guess), tau, n


def _spectral(mech: Any, ref: Any, tau: np.ndarray, every: int) -> np.ndarray:
    """Spectral radius of the lag map at the reference run's recorded states."""
    rows = np.arange(len(ref.t))
    steps = np.minimum(rows * every, len(tau) - 1)
    return np.array([max(abs(np.linalg.eigvals(mech.lag_matrix(ref.q[k], ref.dq[k], tau[s]))))
                     for k, s in zip(rows, steps, strict=True)])


def measure(case: str, log: Callable[[str], None] = print) -> dict[str, Any]:
    """Every lag closing at both steps for one case ('rigid' or 'elastic')."""
    from ..runtime.mechanism import load

    name, dts = CASES[case]
    locked = locked_rigid_params()  # the rigid five-bar is the elastic one with its deflections locked
    params = locked if case == "rigid" else None
    mech = load(name, params)
    rigid = load(RIGID_RECIPE, locked)
    ind = [mech.coordinates.index(c) for c in mech.independent]
    out: dict[str, Any] = {"case": case, "recipe": name, "params": params or {}, "runs": []}
    for dt in dts:
        q0, tau, n = _setup(mech, rigid, dt)
        every = int(round(RECORD_DT / dt))
        t0 = time.perf_counter()
        ref = mech.simulate("lda", q0, np.zeros(mech.ni), tau, n * dt, dt, record_every=every)
        lda_s = time.perf_counter() - t0
        rho = _spectral(mech, ref, tau, every)
        out.setdefault("spectral_radius", {})[f"{dt:g}"] = {
            "min": float(rho.min()), "median": float(np.median(rho)), "max": float(rho.max()),
            "fraction_above_1": float(np.mean(rho > 1.0)), "t": ref.t.tolist(), "rho": rho.tolist()}
        out["runs"].append({"lag": "lda (reference)", "dt": dt, "stopped": None, "ran_to": ref.t[-1],
                            "closure_max": float(ref.closure_error.max()), "traj_err": 0.0,
                            "passes": 1.0, "us_per_step": lda_s / n * 1e6})
        for lag in LAGS:
            t0 = time.perf_counter()
            stopped, res = None, None
            try:
                res = mech.simulate("scdd_lagged", q0, np.zeros(mech.ni), tau, n * dt, dt, record_every=every,
                                    lag=lag, project=False, closure_limit=None, lag_max_iter=MAX_PASSES, lag_tol=1e-12,
                                    lag_relax=0.5)
            except SimulationError as exc:
                reason = str(exc).split("): ", 1)[-1].split(" in step ")[0]
                stopped, res = {"t": exc.time, "step": exc.step, "reason": reason}, exc.partial
            wall = time.perf_counter() - t0
            k = len(res.t) if res is not None else 0
            run = {"lag": lag, "dt": dt, "stopped": stopped, "ran_to": float(res.t[-1]) if k else 0.0,
                   "closure_max": float(res.closure_error.max()) if k else None,
                   "traj_err": float(np.abs(res.q[:, ind] - ref.q[:k, ind]).max()) if k else None,
                   "passes": float(res.lag_passes.mean()) if k else None,
                   "us_per_step": wall / max(1, stopped["step"] if stopped else n) * 1e6}
            out["runs"].append(run)
            log(f"  {case} dt={dt:g} {lag}: " + (f"stopped at t = {stopped['t']:.4g} s" if stopped else "ran")
                + (f", closure max {run['closure_max']:.2e} m, error vs lda {run['traj_err']:.2e}" if k else ""))
    return out


def _fmt(v: float | None, f: str = ".2e") -> str:
    return "-" if v is None else format(v, f)


def markdown(results: list[dict[str, Any]]) -> str:
    """The study as a markdown page."""
    lines = ["# The lagged SCDD in simulation", "",
             "Generated by `dyncodegen lag-study --out docs/lagged.md` (see "
             "`src/dyncodegen/studies/lagstudy.py` for the",
             "set-up). The verification motion (p_A -> p_E in 0.5 s, 0.2 s at rest, rigid-model torques, open",
             "loop, from static equilibrium), RK4 on the tree state, no stabilisation or projection. Wall times",
             "come from one run on a shared 2-core machine.", ""]
    for r in results:
        lines += [f"## {r['case']} five-bar (`{r['recipe']}`{', ' + json.dumps(r['params']) if r['params'] else ''})",
                  "", "Spectral radius of the lag map along the lda run (sampled every 1 ms):", "",
                  "| dt | min | median | max | share of time > 1 |", "|---|---|---|---|---|"]
        for dt, s in r["spectral_radius"].items():
            lines.append(f"| {dt} | {s['min']:.3f} | {s['median']:.3f} | {s['max']:.3f} | "
                         f"{100 * s['fraction_above_1']:.0f} % |")
        lines += ["", "| closing | dt s | outcome | closure max m | max error vs lda (ind. coords) | passes/eval "
                  "| us/step |", "|---|---|---|---|---|---|---|"]
        for run in r["runs"]:
            st = run["stopped"]
            outcome = f"stopped at t = {st['t']:.4g} s ({st['reason']})" if st else f"ran to {run['ran_to']:.3g} s"
            lines.append(f"| {run['lag']} | {run['dt']:g} | {outcome} | {_fmt(run['closure_max'])} | "
                         f"{_fmt(run['traj_err'])} | {_fmt(run['passes'], '.2f')} | {run['us_per_step']:.2f} |")
        lines += ["", _findings(r), ""]
    lines += ["## Reading", "",
              "- `previous` is the chapter's loop: one pass per evaluation, so it is the cheapest, but its error is "
              "the lag itself (first order in dt) and it grows where the lag map's spectral radius exceeds 1.",
              "- `fixed_point` converges only where the spectral radius stays below 1, and slowly near 1; it stops "
              "with ERR_NO_CONVERGENCE when a pass limit is reached.",
              "- `relaxed` (w = 0.5) converges wherever every eigenvalue lambda of the map has |0.5 + 0.5 lambda| < 1, "
              "which holds here even where the spectral radius exceeds 1.",
              "- `newton` is exact for the affine map in NI + 2 passes and gives the exact SCDD trajectory; it is the "
              "simulator's default for scdd_lagged.", ""]
    return "\n".join(lines) + "\n"


def _findings(r: dict[str, Any]) -> str:
    """One sentence per closing, from the numbers."""
    parts = []
    for lag in LAGS:
        runs = [x for x in r["runs"] if x["lag"] == lag]
        if all(x["stopped"] is None for x in runs):
            worst = max(x["traj_err"] for x in runs)
            parts.append(f"`{lag}` completed at both steps (largest error against lda {worst:.1e})")
        else:
            when = ", ".join((f"at {x['stopped']['t']:.3g} s" if x["stopped"] else "completed")
                             + f" at dt = {x['dt']:g} s" for x in runs)
            parts.append(f"`{lag}` stopped ({when})")
    return "Findings: " + "; ".join(parts) + "."


def main(argv: Sequence[str] | None = None) -> int:
    """``dyncodegen lag-study``: run both cases, write markdown (and the numbers as JSON)."""
    p = argparse.ArgumentParser(prog="dyncodegen lag-study", description=__doc__.splitlines()[0])
    p.add_argument("--out", help="markdown file (a .json with the numbers is written next to it)")
    p.add_argument("--case", choices=sorted(CASES), action="append", help="default: both")
    args = p.parse_args(argv)
    out = None
    if args.out:  # checked before the long part
        from ..outputs import out_file, write_text

        out = out_file(args.out, "--out")
    results = [measure(c) for c in (args.case or ["rigid", "elastic"])]
    text = markdown(results)
    if out is not None:
        write_text(out, text, "--out")
        slim = [{k: v for k, v in r.items()} for r in results]
        for r in slim:
            r["spectral_radius"] = {dt: {k: v for k, v in s.items() if k not in ("t", "rho")}
                                    for dt, s in r["spectral_radius"].items()}
        write_text(out.with_suffix(".json"), json.dumps(slim, indent=1) + "\n", "--out")
        print(f"wrote {out}")
    else:
        print(text)
    return 0
