"""The markdown summary of ``dyncodegen seed2``: what ran, the figures, and what they say."""

from __future__ import annotations

from typing import Any


def _table(rows: list[dict[str, Any]], keys: list[str] | None = None) -> str:
    keys = keys or list(rows[0])
    fmt = lambda v: f"{v:.3g}" if isinstance(v, float) else str(v)  # noqa: E731
    out = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    out += ["| " + " | ".join(fmt(r.get(k, "")) for k in keys) + " |" for r in rows]
    return "\n".join(out)


def write(m: Any, res: dict[str, Any], o: Any) -> str:
    names = list(m.independent)
    lines = [f"# The second seed's experiments on `{m.name}`", "",
             f"Written by `dyncodegen seed2 {m.name} --method {o.method} --noise "
             f"{','.join(f'{x:g}' for x in o.noise)} --samples {o.samples} --epochs {o.epochs} --seconds {o.seconds:g} "
             f"--seed {o.seed}` in {res['seconds']:.0f} s. Our C is the simulator and the ground truth: torques from "
             "`inverse`, A(theta) from `mass_matrix`. Files: `differentiation.csv`, `anfis.csv`, `A.csv`, "
             "`query_steps.csv`, `routes.csv`, `control.csv` and the PNG figures beside this file.", ""]
    lines += ["## Rates and accelerations from positions", "",
              f"{len(res['differentiation']) // max(1, 2 * len(names))} noise levels, the simulator's 1 kHz "
              "samples; RMS errors "
              "against its exact rates (`dq_rms`, `ddq_rms`) beside the signals' RMS (`*_scale`). Central differences "
              "(7)-(8) and the five-point parabolas (11)-(12):", "",
              _table(res["differentiation"]), "",
              "Without noise both are exact up to their truncation and to the torque held over each 0.1 ms RK4 "
              "step (the simulator's acceleration steps there, which no stencil sees; central and parabola "
              "accelerations share that floor). White noise sigma on the "
              "positions leaves sigma/(sqrt(2) dt) in the central rates and sqrt(6) sigma/dt^2 in the central "
              "accelerations; sigma/(sqrt(10) dt) and sqrt(198)/100 sigma/dt^2 = 0.14 sigma/dt^2 in the parabolas' "
              "(the weights' norms): at 1 kHz and sigma = 1e-5, the parabolas leave 1.4 rad/s^2 (m/s^2 on a slider) "
              "of noise "
              "in the accelerations, more than their signals here.", ""]
    if "anfis" in res:
        fit = res["anfis"]
        rows = [{"joint": j + 1, "train RMSE": fit.train_rmse[j], "validation RMSE": fit.val_rmse[j],
                 "training s": fit.seconds[j]} for j in range(len(names))]
        lines += ["## The ANFIS route", "",
                  f"One first-order Sugeno ANFIS per joint on the {o.samples} random states (a quarter held out for "
                  "validation), inputs (theta, theta', theta''), two triangular memberships each, "
                  f"{2 ** (3 * len(names))} "
                  f"rules, hybrid learning for {o.epochs} epochs (`identification/anfis.py`):", "", _table(rows), ""]
        if m.recipe.mechanism == "pantograph":
            lines += ["The seed's AMRU5 leg reached an RMSE of about 0.5 (joint 1) and 6.01 (joint 2); its units "
                      "and data are not ours (a real leg, torques of its own drives), so the comparison is of "
                      "orders only.", ""]
        lines += [f"A by acceleration differences (eqs. 13-16, 26-32) at theta' = 0, queries a_0 = 0, "
                  f"a_i = step_i e_i (step {dict(zip(names, E_step(m), strict=True))}): the largest error over the "
                  f"grid is {res['anfis_A_rel']:.3g} (the largest |A_ij - A_ij,model| / sqrt(A_ii A_jj) of the model, "
                  "over the grid and the entries: dimensionless where the entries' units differ); A12 from joint 1 "
                  "and from joint 2 "
                  f"differ by up to {res['anfis_asymmetry']:.3g} (the symmetry check); the fallback (33) from the "
                  "better-fitting joint (validation RMSE relative to its torques' RMS) "
                  f"gives {res['anfis_fallback_rel']:.3g}; H from (34)-(35) is off by {res['anfis_H_rel']:.3g} of its "
                  f"largest value, and with the fallback's A its values from the n + 1 queries spread by up to "
                  f"{res['anfis_H_spread']:.3g} of it (with the full solve's A they agree by construction). "
                  "The seed's own Table 1 values were lost in the text extraction, so A is compared "
                  "with our model only (`A.csv`, `A.png`).", "",
                  "How the query accelerations matter (`query_steps.csv`; scale 1 is half the trained accelerations' "
                  "range): on an exact model any regular set gives A exactly "
                  "(tests/identification/test_extraction.py). A learned map is affine in theta'' only "
                  "approximately, and the differences see its curvature between the queries; small steps amplify "
                  "nothing, since the map is evaluated without noise, so the error is the fit's own as long as the "
                  "queries stay in the trained range, and it grows once they leave it:", "",
                  _table(res["query_steps"]), "",
                  f"Here A's error runs from {min(r['A_rel_err'] for r in res['query_steps']):.3g} to "
                  f"{max(r['A_rel_err'] for r in res['query_steps']):.3g} over the steps tried; at scale 2 the "
                  "queries reach the edge of the trained accelerations, where the fit is worst.", ""]
    if "regressor" in res:
        ident = res["regressor"]
        lines += ["## The regressor route", "",
                  f"Least squares on the closed loop's regressor (`identify`, issue 13) from the same random states "
                  f"with their exact rates: {len(ident.base)} base parameters in {res['regressor_seconds']:.2f} s; A "
                  f"rebuilt from them is off by {res['regressor_A_rel']:.2e} (the same measure), H by "
                  f"{res['regressor_H_rel']:.2e}. On 10,000 samples `identify` takes "
                  f"{res['regressor_10k_seconds']:.2f} s (assembly, the regressor in C, the least squares).", ""]
    lines += ["## Both routes with the seed's rates from noisy positions", "",
              "The time series of the simulator, positions with white noise, rates and accelerations by the "
              "parabolas (11)-(12), subsampled to the same number of samples; A's error (the same measure) over "
              "the grid's points within the positions the series covers ("
              + ", ".join(f"{n} {a:.3g}..{b:.3g}" for n, a, b in zip(names, res["routes_grid"]["low"],
                                                                      res["routes_grid"]["high"], strict=True))
              + "; ANFIS queried with steps " + ", ".join(f"{x:.3g}" for x in res["routes_grid"]["step"])
              + ", within its accelerations):", "", _table(res["routes"]), "",
              "`regressor_sg` is the regressor route as `identify` runs it on positions alone (beyond the seed): "
              "its own Savitzky-Golay fit, degree 4 over 0.2 s, on the whole series. The regressor route fits the "
              "physics itself, linear in the parameters, so only the data's errors limit it (noisy accelerations "
              "bias least squares towards zero, an errors-in-variables effect); the ANFIS route is limited first by "
              "what two triangular memberships per input can fit. On a time series it is limited by the data too: "
              "along one trajectory each position comes with one rate and one acceleration, so the map may fit "
              "the samples closely (its held-out samples lie a millisecond from training ones) and still never have "
              "seen two accelerations at one "
              "state, which is what the differences (13)-(16) ask of it. The seed moved its leg at random to "
              "collect data; the random states above are that case.", ""]
    lines += ["## Computed torque on the simulator", "",
              "Tracking a trajectory over the workspace for "
              f"{o.control_seconds:g} s: tau = A(q) (ddq_d + Kd e' + Kp e) + H(q, q'), Kp = w^2, Kd = 2 w, "
              "w = 20 rad/s "
              "(critical damping), the controller stepping every 1 ms from Python (zero-order hold: the C simulator "
              "runs each millisecond at constant torque and resumes from its end state). Stepping from Python, "
              "not inside the C loop, because the models under test are Python objects (an ANFIS, an identified "
              "model) and a digital controller holds its output over its period anyway. PD alone is "
              "tau = A(q_0) (Kp e + Kd e'): the same bandwidth at the start pose, no model.", "",
              _table(res["control"]), ""]
    if "unidentifiable" in res:
        u = res["unidentifiable"]
        lines += ["## From actuator data only", "",
                  f"`identify` uses the drive encoders alone: the passive joints are reconstructed by assembly. Of "
                  f"the {u['standard'][0]} standard parameters, {u['rank'][0]} combinations are identifiable. "
                  "These enter "
                  "no combination at all, because no motion of the leg excites them: "
                  + ", ".join(f"`{n}`" for n in u["none"]) + ". The hip yoke turns only about z, so only its Izz "
                  "acts; the carriage translates along x and turns with the hip, so its mass, x and y moments and "
                  "Izz act (its mz and its other inertias do not). Every other bar's parameters enter only in "
                  "combinations (listed as `base` in `results.json`): the bars move in one plane that turns about z, "
                  "so each is seen only through sums of its mass, first moments and inertias, and the loops tie bars "
                  "together (a mass at the pin M "
                  "cannot be told apart between the two bars that meet there). Measuring the passive joints as well "
                  "would not change this: the regressor's rank is a property of the mechanism's motion, not of the "
                  "sensors, as long as the drives' data determine the motion.", ""]
    return "\n".join(lines) + "\n"


def E_step(m: Any) -> tuple[float, ...]:
    from .experiments import spec_for

    return spec_for(m).step
