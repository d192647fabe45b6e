"""``dyncodegen seed2``: the second seed's experiments on one mechanism, written to a folder as CSV,
figures (PNG, with the [plot] extra) and a markdown summary (``summary.md``).

What runs (``experiments`` has the pieces):
1. data: ``samples`` random states with their exact torques (the seed's arm data, samples of eq. 17),
   and ``seconds`` of our C simulator at 1 kHz along a trajectory over the workspace;
2. differentiation: the errors of eqs. (7)-(8) and (11)-(12) against the simulator's rates, at each
   position-noise level;
3. the ANFIS route (``--method anfis`` or ``both``): one ANFIS per joint on the random states, RMSE,
   the extraction of A (the seed's Table 1 on the arm, A over the workspace on the leg), the symmetry
   check, H, the fallback (33), and how the query accelerations' size matters;
4. the regressor route (``regressor`` or ``both``): base parameters by least squares with the exact
   rates, then A and H rebuilt from them;
5. both routes on the time series with the seed's rates from noisy positions, at each noise level;
6. a computed-torque controller on the simulator with each model, and PD alone.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import experiments as E

SEED_LEG_RMSE = (0.5, 6.01)  # the seed's ANFIS RMSE on the AMRU5 leg, joints 1 and 2 (its units: N m, N)
METHODS = ("anfis", "regressor", "both")


@dataclass(frozen=True)
class Options:
    method: str = "both"
    noise: tuple[float, ...] = (0.0, 1e-5, 1e-4)
    samples: int = 4096
    epochs: int = 40
    seconds: float = 20.0
    control_seconds: float = 4.0
    grid: int = 13
    seed: int = 0
    figures: bool = True


def check_options(o: Options) -> None:
    if o.method not in METHODS:
        raise ValueError(f"--method: {o.method!r} is not one of {', '.join(METHODS)}")
    for x in o.noise:
        if not (math.isfinite(x) and x >= 0):
            raise ValueError(f"--noise: expected levels >= 0 (rad or m), got {x!r}")
    for name, v, low in (("--samples", o.samples, 64), ("--epochs", o.epochs, 1), ("--grid", o.grid, 2)):
        if v < low:
            raise ValueError(f"{name}: expected at least {low}, got {v}")
    for name, v in (("--seconds", o.seconds), ("--control-seconds", o.control_seconds)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{name}: expected a positive duration in s, got {v!r}")


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})


def _grid(m: Any, n: int) -> np.ndarray:
    """Positions for the A tables: the arm's Table 1 sweeps theta2 at theta1 = pi/2 (A depends on theta2
    only); otherwise a grid over the workspace box (n x n)."""
    lo, hi = m.workspace[:, 0], m.workspace[:, 1]
    if m.recipe.mechanism == "arm2":
        t2 = np.linspace(lo[1], hi[1], n)
        return np.column_stack([np.full(n, math.pi / 2), t2])
    a, b = np.meshgrid(np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n), indexing="ij")
    return np.column_stack([a.ravel(), b.ravel()])


def _a_rows(theta: np.ndarray, A: np.ndarray, A_model: np.ndarray, names: list[str], tag: str) -> list[dict]:
    rows = []
    n = A.shape[1]
    for k, th in enumerate(theta):
        r: dict[str, Any] = {c: float(v) for c, v in zip(names, th, strict=True)}
        r["route"] = tag
        for i in range(n):
            for j in range(n):
                key = f"A{i + 1}{j + 1}"
                r[key], r[f"{key}_model"] = float(A[k, i, j]), float(A_model[k, i, j])
                r[f"{key}_err"] = float(A[k, i, j] - A_model[k, i, j])
        rows.append(r)
    return rows


def _rel(A: np.ndarray, A_model: np.ndarray) -> float:
    """The largest error of A over the grid and its entries, each relative to sqrt(A_ii A_jj) of the model:
    dimensionless also where the entries' units differ (kg m^2, kg m, kg on the leg), and an off-diagonal
    entry's error is not hidden by a large diagonal."""
    d = np.sqrt(np.abs(np.einsum("nii->ni", A_model)))
    return float((np.abs(A - A_model) / (d[:, :, None] * d[:, None, :])).max())


def run(m: Any, out: Path, opts: Options, log: Callable[[str], None] = print,
        progress: Any = None) -> dict[str, Any]:
    """Every experiment of the module docstring on ``m``, files into ``out``; returns the figures."""
    check_options(opts)
    spec = E.spec_for(m)
    out.mkdir(parents=True, exist_ok=True)
    res: dict[str, Any] = {"recipe": m.name, "options": opts}
    t0 = time.perf_counter()
    data = E.state_samples(m, spec, opts.samples, opts.seed)
    series = E.time_series(m, spec, opts.seconds, opts.seed)
    log(f"seed2 {m.name}: {opts.samples} random states, {len(series['q'])} samples of simulation "
        f"({time.perf_counter() - t0:.1f} s)")
    diff = [r for s in opts.noise for r in E.differentiation_errors(series, s, opts.seed)]
    _write_csv(out / "differentiation.csv", diff)
    res["differentiation"] = diff
    grid = _grid(m, opts.grid)
    zero = np.zeros_like(grid)
    A_model, H_model = E.model_A_H(m, grid, zero)
    names = list(m.independent)
    a_rows: list[dict] = []
    routes: list[dict[str, Any]] = []
    want_anfis = opts.method in ("anfis", "both")
    want_reg = opts.method in ("regressor", "both")

    def train(d: dict[str, np.ndarray], label: str) -> E.AnfisFit:
        def cb(joint: int, epoch: int, epochs: int, tr: float, va: float) -> None:
            if progress is not None:
                progress(f"ANFIS {label} joint {joint}: epoch {epoch}/{epochs}, RMSE {tr:.3g} / {va:.3g}")
        return E.fit_anfis(d, opts.epochs, progress=cb)

    if want_anfis:
        fit = train(data, "random states")
        res["anfis"] = fit
        rows = [{"joint": j + 1, "train_rmse": fit.train_rmse[j], "validation_rmse": fit.val_rmse[j],
                 "torque_rms": float(np.sqrt(np.mean(data["tau"][:, j] ** 2))), "epochs": opts.epochs,
                 "best_epoch": fit.models[j].best_epoch, "seconds": fit.seconds[j]}
                for j in range(m.ni)]
        if m.recipe.mechanism == "pantograph":
            for r, seed_rmse in zip(rows, SEED_LEG_RMSE, strict=True):
                r["seed_rmse_amru5"] = seed_rmse
        _write_csv(out / "anfis.csv", rows)
        log("  ANFIS: RMSE " + ", ".join(f"joint {r['joint']} {r['train_rmse']:.3g} / {r['validation_rmse']:.3g}"
                                         f" ({r['seconds']:.1f} s)" for r in rows))
        # the fallback trusts the joint with the smaller validation RMSE relative to its torques' RMS (the
        # joints' torques may be in different units: N m and N on the leg)
        scores = [r["validation_rmse"] / r["torque_rms"] for r in rows]
        res["fallback_scores"] = scores
        tab = E.extraction_table(m, fit.torques, grid, zero, E.queries(spec), rmse=scores)
        res["table"] = tab
        a_rows += _a_rows(grid, tab["A"], A_model, names, "anfis")
        a_rows += _a_rows(grid, tab["A_fallback"], A_model, names, "anfis fallback (33)")
        res["anfis_A_rel"] = _rel(tab["A"], A_model)
        res["anfis_fallback_rel"] = _rel(tab["A_fallback"], A_model)
        res["anfis_asymmetry"] = float(np.abs(tab["A"][:, 0, 1] - tab["A"][:, 1, 0]).max())
        res["anfis_H_rel"] = float(np.abs(tab["H"] - tab["H_model"]).max() / np.abs(tab["H_model"]).max())
        # H from each query with the fallback's A, eqs. (34)-(35) for j = a, b, c: how far they spread
        spread = E.extraction.H_spread(tab["extraction"].H_of(tab["A_fallback"]))
        res["anfis_H_spread"] = float(spread.max() / np.abs(tab["H_model"]).max())
        steps = []
        for scale in (0.1, 0.3, 1.0, 2.0):
            t = E.extraction_table(m, fit.torques, grid, zero, E.queries(spec, scale))
            steps.append({"step_scale": scale, **{f"step_{n}": float(s * scale) for n, s in zip(names, spec.step,
                                                                                                 strict=True)},
                          "A_rel_err": _rel(t["A"], A_model),
                          "asymmetry": float(np.abs(t["A"][:, 0, 1] - t["A"][:, 1, 0]).max())})
        _write_csv(out / "query_steps.csv", steps)
        res["query_steps"] = steps
    if want_reg:
        t1 = time.perf_counter()
        ident = E.regressor_route(m, data)
        res["regressor_seconds"] = time.perf_counter() - t1
        A_reg, H_reg = E.identified_A_H(m, ident, grid, zero)
        res["regressor"] = ident
        res["regressor_A_rel"] = _rel(A_reg, A_model)
        res["regressor_H_rel"] = float(np.abs(H_reg - H_model).max() / np.abs(H_model).max())
        a_rows += _a_rows(grid, A_reg, A_model, names, "regressor")
        big = E.state_samples(m, spec, 10_000, opts.seed + 3)
        t1 = time.perf_counter()
        E.regressor_route(m, big)
        res["regressor_10k_seconds"] = time.perf_counter() - t1
        log(f"  regressor, exact rates: A off by {res['regressor_A_rel']:.2e} (entrywise, relative) "
            f"({len(ident.base)} base parameters, {res['regressor_seconds']:.2f} s; 10,000 samples in "
            f"{res['regressor_10k_seconds']:.2f} s)")
    if a_rows:
        _write_csv(out / "A.csv", a_rows)
    # the time series covers less than the random states: A is compared where its samples are (positions
    # clipped to their range, query accelerations within theirs), for both routes alike
    lo, hi = series["q"].min(axis=0), series["q"].max(axis=0)
    inner = np.unique(np.clip(grid, lo, hi), axis=0)
    A_inner = E.model_A_H(m, inner, np.zeros_like(inner))[0]
    step = np.minimum(np.asarray(spec.step), 0.8 * np.abs(series["ddq"]).max(axis=0))
    q_inner = np.vstack([np.zeros(m.ni), np.diag(step)])
    res["routes_grid"] = {"low": lo, "high": hi, "step": step, "points": len(inner)}
    for sigma in opts.noise:
        d = E.subsample(E.from_series(series, sigma, "parabola", opts.seed), opts.samples, opts.seed)
        row: dict[str, Any] = {"noise": sigma, "samples": len(d["q"])}
        if want_reg:
            ident = E.regressor_route(m, d)
            row["regressor_A_rel_err"] = _rel(E.identified_A_H(m, ident, inner, np.zeros_like(inner))[0], A_inner)
            # beyond the seed: identify's own Savitzky-Golay rates (degree 4 over 0.2 s) from the same positions
            sg = E.regressor_sg(m, series, sigma, opts.seed)
            row["regressor_sg_A_rel_err"] = _rel(E.identified_A_H(m, sg, inner, np.zeros_like(inner))[0], A_inner)
        if want_anfis:
            f = train(d, f"noise {sigma:g}")
            A_f = E.extraction.extract(f.torques, inner, np.zeros_like(inner), q_inner).A
            row["anfis_A_rel_err"] = _rel(A_f, A_inner)
            row.update({f"anfis_val_rmse_{j + 1}": v for j, v in enumerate(f.val_rmse)})
        routes.append(row)
        log("  noise " + f"{sigma:g}: " + ", ".join(f"{k} {v:.3g}" for k, v in row.items() if k.endswith("err")))
    _write_csv(out / "routes.csv", routes)
    res["routes"] = routes
    res["control"] = _control(m, spec, opts, res, out, log)
    if m.recipe.mechanism == "pantograph" and want_reg:
        res["unidentifiable"] = _unidentifiable(m)
    res["seconds"] = time.perf_counter() - t0
    (out / "summary.md").write_text(summary(m, res, opts))
    (out / "results.json").write_text(json.dumps(results(m, res, opts), indent=1, sort_keys=True) + "\n")
    if opts.figures:
        from . import figures

        figures.write_all(m, res, out, grid, A_model)
    log(f"seed2 {m.name}: wrote {out} ({res['seconds']:.0f} s)")
    return res


def _control(m: Any, spec: E.Spec, opts: Options, res: dict[str, Any], out: Path, log: Callable[[str], None]
             ) -> list[dict[str, Any]]:
    """Computed torque + PD with each model, and PD alone, tracking a trajectory of the workspace."""
    gains = E.Gains()
    traj = E.trajectory(m, spec, opts.seed + 7)
    q0 = traj.evaluate(np.zeros(1))[0][0]
    A0 = E.model_A_H(m, q0[None], np.zeros((1, m.ni)))[0][0]
    runs: list[tuple[str, Any]] = [("true model", E.true_model(m))]
    if "regressor" in res:
        runs.append(("regressor-identified", E.identified_model(m, res["regressor"])))
    if "anfis" in res:
        runs.append(("ANFIS A and H", E.anfis_model(res["anfis"], spec)))
    runs.append(("PD alone", None))
    rows = []
    for label, model in runs:
        r = E.track(m, traj, model, gains, opts.control_seconds, A_pd=A0)
        e = r["error"]
        rows.append({"controller": label, "rms_error_" + m.independent[0]: float(np.sqrt(np.mean(e[:, 0] ** 2))),
                     "rms_error_" + m.independent[1]: float(np.sqrt(np.mean(e[:, 1] ** 2))),
                     "max_error_" + m.independent[0]: float(np.abs(e[:, 0]).max()),
                     "max_error_" + m.independent[1]: float(np.abs(e[:, 1]).max())})
        res.setdefault("control_runs", {})[label] = r
    _write_csv(out / "control.csv", rows)
    log("  control, RMS tracking error: " + ", ".join(
        f"{r['controller']} {list(r.values())[1]:.2e}/{list(r.values())[2]:.2e}" for r in rows))
    return rows


def _unidentifiable(m: Any) -> dict[str, list[str]]:
    """From drive encoders and torques alone (the passive joints reconstructed by assembly, which is what
    ``identify`` does): the standard parameters that enter no base parameter (``none``), and those that
    enter only in combination with others (``grouped``)."""
    basis = m.base_parameters()
    K = basis.K
    none = [n for j, n in enumerate(basis.standard) if not np.any(np.abs(K[:, j]) > 0)]
    alone = {basis.columns[k] for k in range(basis.rank) if np.count_nonzero(K[k]) == 1}
    grouped = [n for j, n in enumerate(basis.standard) if np.any(np.abs(K[:, j]) > 0) and j not in alone]
    return {"none": none, "grouped": grouped, "rank": [str(basis.rank)], "standard": [str(len(basis.standard))],
            "base": basis.names}


def results(m: Any, res: dict[str, Any], o: Options) -> dict[str, Any]:
    """The run's figures as plain data (no timings): what tests/studies/test_seed2.py compares."""
    out: dict[str, Any] = {"recipe": m.name, "options": {k: (list(v) if isinstance(v, tuple) else v)
                                                         for k, v in dataclasses.asdict(o).items()},
                           "differentiation": res["differentiation"], "routes": res["routes"],
                           "control": res["control"]}
    if "anfis" in res:
        fit = res["anfis"]
        out["anfis"] = {"train_rmse": fit.train_rmse, "val_rmse": fit.val_rmse,
                        "best_epoch": [mm.best_epoch for mm in fit.models]}
        for k in ("anfis_A_rel", "anfis_fallback_rel", "anfis_asymmetry", "anfis_H_rel", "anfis_H_spread",
                  "query_steps"):
            out[k] = res[k]
    if "regressor" in res:
        out["regressor_A_rel"], out["regressor_H_rel"] = res["regressor_A_rel"], res["regressor_H_rel"]
        out["regressor_base"] = [float(x) for x in res["regressor"].base]
    if "unidentifiable" in res:
        out["unidentifiable"] = res["unidentifiable"]
    return out


def summary(m: Any, res: dict[str, Any], o: Options) -> str:
    from .summary import write

    return write(m, res, o)
