"""The op-count report: the chapter's Tables 1 and 2 reproduced and extended, measured from the
CasADi functions that are emitted (opcount.count), never from the C text.

Counts are deterministic and go to docs/opcount.md (a test checks it is current); timings are
not and go to docs/opcount_timings.md.
"""

from __future__ import annotations

import csv
import io
import json
import time
from dataclasses import replace
from typing import Any

import casadi as ca

from ..methods import METHODS
from ..recipe import load_recipe, recipe_names
from ..symbolic import linalg
from ..symbolic.closure import build_tree
from ..symbolic.opcount import KINDS, count

# Chapter, Table 1 (complexity of the matrix inversion, one elastic DOF per chain).
PAPER_TABLE1 = {"fivebar": ("FIVE-BAR", 2, 1, 1, 54, 64), "hexa": ("HEXA", 6, 2, 1, 384, 1728),
                "triglide": ("TRIGLIDE", 3, 2, 1, 162, 729)}
# Chapter, Table 2 (rigid FIVE-BAR, all operations of the direct dynamics): op -> (SCDD, L-D'A).
PAPER_TABLE2 = {"+": (192, 670), "-": (80, 302), "*": (432, 2482), "/": (38, 36)}
ARITH = ("+", "-", "*", "/")


def table1() -> list[dict[str, Any]]:
    """Table 1: the chapter's formulas and figures, and our linear-algebra op counts."""
    rows = []
    for kind, (robot, n_a, n_pk, n_ek, p_scdd, p_lda) in PAPER_TABLE1.items():
        f_scdd = n_a * (1 + n_pk + n_ek) ** 3
        f_lda = (n_a + n_a * n_ek) ** 3
        la = _linalg_counts(n_a, n_pk, n_ek, kind)
        rows.append({"robot": robot, "n_a": n_a, "n_pk": n_pk, "n_ek": n_ek, "scdd_formula": f_scdd,
                     "lda_formula": f_lda, "paper_scdd": p_scdd, "paper_lda": p_lda,
                     "matches_paper": f_scdd == p_scdd and f_lda == p_lda, **la})
    return rows


def _solve_ops(kind: str, n: int, rhs: int) -> int:
    """Operations of one of our solvers on a dense symbolic n x n matrix with rhs columns."""
    A = ca.SX.sym("A", n, n)
    B = ca.SX.sym("B", n, rhs)
    if kind == "ldl":
        X, c = linalg.ldl_solve(A + A.T, B)
    else:
        inv, c = linalg.small_inverse(A)
        X = ca.mtimes(inv, B)
    return count(ca.Function("s", [A, B], [X]))["total"]


def _linalg_counts(n_a: int, n_pk: int, n_ek: int, kind: str) -> dict[str, int]:
    """The factorisations and solves each method performs, counted on dense symbolic matrices of
    the sizes it uses (an upper bound of what the emitted code does with structural zeros)."""
    n_i = 1 + n_pk + n_ek
    m = 1 + n_pk
    n_x = {"fivebar": 2, "hexa": 6, "triglide": 3}[kind]
    n_c = n_a + n_a * n_ek
    lda = _solve_ops("ldl", n_c, 1)
    chains = n_a * (_solve_ops("ldl", n_i, 1 + m) + _solve_ops("inv", m, 1))
    platform = _solve_ops("ldl", n_x, 1)
    return {"lda_linalg_ops": lda, "scdd_linalg_ops": chains + platform, "scdd_platform_solve_ops": platform}


def recipe_counts(name: str) -> dict[str, dict[str, dict[str, int]]]:
    """Per method, for the accelerations only (no cut forces, no condition estimates):
    'cse' (what the C computes), 'tree' (expanded, no sharing) and 'no_cse' (the SX graph as
    built, before casadi.cse)."""
    recipe = load_recipe(name)
    out: dict[str, dict[str, dict[str, int]]] = {}
    for meth in recipe.methods:
        tree, par = _tree(recipe)
        res = METHODS[meth](tree)
        inputs = [tree.q, tree.dq, tree.tau, tree.f_ext, *[sym for _, sym, _ in res.get("extra_inputs", [])], *par]
        f = ca.Function(meth, inputs, [ca.cse(res["ddq"])])
        raw = ca.Function(meth + "_raw", inputs, [res["ddq"]])
        simp = ca.simplify(res["ddq"])
        out[meth] = {"cse": count(f), "tree": count(f, tree=True), "no_cse": count(raw),
                     "simplify": count(ca.Function(meth + "_s", inputs, [simp])),
                     "simplify_cse": count(ca.Function(meth + "_sc", inputs, [ca.cse(simp)])),
                     "function_cse": count(ca.Function(meth + "_fc", inputs, [res["ddq"]], {"cse": True}))}
    return out


def _tree(recipe: Any) -> tuple[Any, list[ca.SX]]:
    """The recipe's tree, and its runtime parameters' symbols as a list (empty for a baked recipe)."""
    bound = recipe.bound_parts()
    if bound is None:
        return build_tree(recipe.mechanism_parts()), []
    return build_tree(bound[0]), [bound[1]]


def baked_twin(recipe: Any) -> Any:
    """The same recipe with every parameter baked in (no ``runtime_parameters``)."""
    return replace(recipe, runtime=())


def runtime_counts(names: list[str]) -> dict[str, dict[str, dict[str, int]]]:
    """For each recipe with runtime parameters: per method, the CSE total of its accelerations and of its
    baked twin's."""
    out = {}
    for name in names:
        recipe = load_recipe(name)
        if not recipe.runtime:
            continue
        twin = baked_twin(recipe)
        out[name] = {meth: {"runtime": _counts_of(recipe, meth)["total"], "baked": _counts_of(twin, meth)["total"]}
                     for meth in recipe.methods if meth != "scdd_lagged"}
    return out


SWEEP = {"fivebar": ("fivebar_elastic", 2, 1), "hexa": ("hexa_elastic", 6, 2)}  # recipe, n_a, n_pk
SWEEP_N_EK = (1, 2, 3, 4)
SWEEP_METHODS = ("lda", "scdd", "kkt")


def _counts_of(recipe: Any, meth: str) -> dict[str, int]:
    tree, par = _tree(recipe)
    res = METHODS[meth](tree)
    return count(ca.Function(meth, [tree.q, tree.dq, tree.tau, tree.f_ext, *par], [ca.cse(res["ddq"])]))


def sweep(robot: str, measure: bool = False) -> list[dict[str, Any]]:
    """lda, scdd and kkt against the number of elastic coordinates per chain (cantilever arms):
    CSE counts of the accelerations, the chapter's formulas, and (measure) ns per state."""
    name, n_a, n_pk = SWEEP[robot]
    rows = []
    for n_ek in SWEEP_N_EK:
        recipe = load_recipe(name, {"n_ek": n_ek})
        row: dict[str, Any] = {"n_ek": n_ek, "lda_formula": (n_a + n_a * n_ek) ** 3,
                               "scdd_formula": n_a * (1 + n_pk + n_ek) ** 3}
        for meth in SWEEP_METHODS:
            row[meth], row[f"{meth}_ns"] = _counts_of(recipe, meth), None
        if measure:
            ns = _ns_per_state(recipe, SWEEP_METHODS)
            for meth in SWEEP_METHODS:
                row[f"{meth}_ns"] = ns[meth]
        rows.append(row)
    return rows


def _ns_per_state(recipe: Any, methods: tuple[str, ...], n_batch: int = 2000) -> dict[str, float]:
    """Median ns per state of forward_batch over random workspace states (builds if needed)."""
    import numpy as np

    from ..codegen.build import build
    from ..runtime.mechanism import Mechanism

    m = Mechanism(recipe, build(recipe))
    rng = np.random.default_rng(7)
    lo, hi = m.workspace[:, 0], m.workspace[:, 1]
    Q, dQ = np.empty((n_batch, m.nq)), np.empty((n_batch, m.nq))
    for k in range(n_batch):
        Q[k], dQ[k] = m.assemble(rng.uniform(lo, hi), rng.normal(0, 0.1, m.ni))
    TAU = rng.normal(0, 1, (n_batch, m.nu))
    ind = [m.coordinates.index(c) for c in m.independent]
    ref = m.forward_batch("lda", Q, dQ, TAU)
    out = {}
    for meth in methods:
        kw = {"DDQ_LAGGED": ref[:, ind]} if meth == "scdd_lagged" else {}
        runs = []
        for _ in range(5):
            t0 = time.perf_counter()
            m.forward_batch(meth, Q, dQ, TAU, **kw)
            runs.append((time.perf_counter() - t0) / n_batch * 1e9)
        out[meth] = sorted(runs)[2]
    return out


def runtime_against_baked(recipe: Any, methods: tuple[str, ...] = ("lda", "scdd"), n_batch: int = 2000,
                          repeats: int = 15) -> dict[str, tuple[float, float, float]]:
    """(baked ns, runtime ns, median ratio) per method: the two builds timed alternately, ``repeats``
    pairs of forward_batch calls on the same states, so that the machine's drift cancels in each ratio
    (a shared machine moves single figures by 2x); the ns are each side's fastest run."""
    import numpy as np

    from ..codegen.build import build
    from ..runtime.mechanism import Mechanism

    twin = baked_twin(recipe)
    a, b = Mechanism(twin, build(twin)), Mechanism(recipe, build(recipe))
    rng = np.random.default_rng(7)
    lo, hi = b.workspace[:, 0], b.workspace[:, 1]
    Q, dQ = b.assemble_batch(rng.uniform(lo, hi, (n_batch, b.ni)), rng.normal(0, 0.1, (n_batch, b.ni)))
    TAU = rng.normal(0, 1, (n_batch, b.nu))
    out = {}
    for meth in methods:
        runs: list[list[float]] = [[], []]
        for _ in range(repeats):
            for side, m in enumerate((a, b)):
                t0 = time.perf_counter()
                m.forward_batch(meth, Q, dQ, TAU)
                runs[side].append((time.perf_counter() - t0) / n_batch * 1e9)
        ratio = float(np.median(np.array(runs[1]) / np.array(runs[0])))
        out[meth] = (min(runs[0]), min(runs[1]), ratio)
    return out


def collect(names: list[str] | None = None, measure: bool = False) -> dict[str, Any]:
    """Everything the report shows; timings (ns) only with ``measure``. The scaling study runs
    for the robots (fivebar, hexa) whose elastic recipe is in the selection."""
    names = names or recipe_names()
    robots = [r for r, (rec, _, _) in SWEEP.items() if rec in names or r in names]
    return {"table1": table1(), "recipes": {n: recipe_counts(n) for n in names}, "runtime": runtime_counts(names),
            "sweep": {r: sweep(r, measure) for r in robots},
            "lag_spectral_radius": {n: lag_spectral_radius(n) for n in names
                                    if "scdd_lagged" in load_recipe(n).methods}}


def lag_spectral_radius(name: str, n_states: int = 20, seed: int = 3) -> dict[str, float]:
    """Spectral radius of scdd_lagged's affine map (lagged -> new independent accelerations) at
    random workspace states: min, median, max. Above 1, the plain lagged loop diverges there."""
    import numpy as np

    from ..codegen.model import build_model

    recipe = load_recipe(name)
    sm = build_model(recipe.mechanism_parts(), ["scdd_lagged"])
    f = sm.functions["forward_scdd_lagged"].function
    t = sm.tree
    ind = t.ind
    ins = f.mx_in()
    jac = ca.Function("A", ins, [ca.jacobian(f(*ins)[0][ind], ins[4])])
    rng = np.random.default_rng(seed)
    lo, hi = np.array(sm.mech.workspace).T
    radii = []
    for _ in range(n_states):
        qi, dqi = rng.uniform(lo, hi), rng.normal(0, 0.3, len(lo))
        q, dq, _, _ = sm.functions["assemble"].function(qi, dqi)
        tau, fe = rng.normal(0, 1, t.tau.numel()), rng.normal(0, 1, t.f_ext.numel())
        A = np.array(jac(q, dq, tau, fe, np.zeros(len(ind))))
        radii.append(float(np.max(np.abs(np.linalg.eigvals(A)))))
    radii.sort()
    return {"min": radii[0], "median": radii[len(radii) // 2], "max": radii[-1]}


def _red(ours: float, theirs: float) -> str:
    return f"{100 * (1 - ours / theirs):.0f} %" if theirs else "-"


def markdown(data: dict[str, Any]) -> str:
    """The report as markdown."""
    rec = data["recipes"]
    lines = _md_intro() + _md_table1(data["table1"])
    if "fivebar" in rec:
        lines += _md_table2(rec["fivebar"])
    lines += _md_options(rec) + _md_recipes(rec) + _md_kkt(rec) + _md_runtime(data.get("runtime", {}))
    for robot, rows in data.get("sweep", {}).items():
        lines += _md_sweep(robot, rows)
    if data.get("lag_spectral_radius"):
        lines += _md_lag(data["lag_spectral_radius"])
    lines += ["", "## Targets", ""] + [f"- {t}" for t in targets(data)] + [""]
    return "\n".join(lines)


def _md_intro() -> list[str]:
    return ["# Operation counts: the chapter's Tables 1 and 2, measured", "",
            "Generated by `dyncodegen opcount` (`make report`); counts are exact and deterministic "
            "(tests/studies/test_report.py checks this file is current). Timings: "
            "[opcount_timings.md](opcount_timings.md).", "",
            "Counts are taken from the CasADi instruction lists that the C is emitted from "
            "(`dyncodegen.symbolic.opcount.count`): negation counts as '-', square as '*', twice as '+'. "
            "*CSE* is what the emitted code computes for the accelerations (without the cut forces and "
            "condition estimates the C adds); *tree* is the same expressions expanded without any sharing, "
            "the closer analogue of a computer-algebra system's output. The chapter's Mathematica figures "
            "were also simplified, so the analogy with *tree* is loose.", ""]


def _md_table1(table1: list[dict[str, Any]]) -> list[str]:
    lines = ["## Table 1: complexity of the matrix inversion", "",
             "The chapter's formulas are cubes of matrix sizes, not operation counts: SCDD "
             "`n_a (1 + n_pk + n_ek)^3`, L-D'A `(n_a + n_a n_ek)^3`. Beside them, the operations our solvers "
             "spend on dense matrices of those sizes (LDL^T for the mass matrices, adjugate inverses for the "
             "m x m blocks); exact SCDD needs one more solve on the platform, shown separately.", "",
             "| robot | n_a | n_pk | n_ek | SCDD formula | L-D'A formula | chapter SCDD | chapter L-D'A | "
             "matches | our SCDD linalg ops | of which platform | our L-D'A linalg ops |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in table1:
        lines.append(f"| {r['robot']} | {r['n_a']} | {r['n_pk']} | {r['n_ek']} | {r['scdd_formula']} | "
                     f"{r['lda_formula']} | {r['paper_scdd']} | {r['paper_lda']} | "
                     f"{'yes' if r['matches_paper'] else '**no**'} | {r['scdd_linalg_ops']} | "
                     f"{r['scdd_platform_solve_ops']} | {r['lda_linalg_ops']} |")
    for r in (r for r in table1 if not r["matches_paper"]):
        lines += ["", f"**{r['robot']} disagrees with the chapter**: the formulas give {r['scdd_formula']} and "
                  f"{r['lda_formula']} (a {_red(r['scdd_formula'], r['lda_formula'])} reduction), the chapter "
                  f"prints {r['paper_scdd']} and {r['paper_lda']}, exactly the HEXA row scaled by (3/4)^3 "
                  "(384 * 27/64 = 162, 1728 * 27/64 = 729), as if the HEXA's n_a = 6 had been replaced by "
                  "n_a * 3/4 in every factor."]
    return lines


def _md_table2(fb: dict[str, Any]) -> list[str]:
    lines = ["", "## Table 2: rigid FIVE-BAR, all operations of the direct dynamics", "",
             "The chapter counts its SCDD, the lagged one of steps 1-5 (`scdd_lagged` here).", "",
             "| op | chapter SCDD | chapter L-D'A | reduction | ours scdd_lagged CSE | ours scdd CSE | "
             "ours lda CSE | reduction (lagged vs lda) | ours scdd_lagged tree | ours lda tree |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for op in ARITH:
        ps, pl = PAPER_TABLE2[op]
        lag, ex, lda = fb["scdd_lagged"]["cse"][op], fb["scdd"]["cse"][op], fb["lda"]["cse"][op]
        lines.append(f"| {op} | {ps} | {pl} | {_red(ps, pl)} | {lag} | {ex} | {lda} | {_red(lag, lda)} | "
                     f"{fb['scdd_lagged']['tree'][op]} | {fb['lda']['tree'][op]} |")
    tot = {m: sum(fb[m]["cse"][op] for op in ARITH) for m in fb}
    lines.append(f"| total | 742 | 3490 | 79 % | {tot['scdd_lagged']} | {tot['scdd']} | {tot['lda']} | "
                 f"{_red(tot['scdd_lagged'], tot['lda'])} | "
                 f"{sum(fb['scdd_lagged']['tree'][op] for op in ARITH)} | "
                 f"{sum(fb['lda']['tree'][op] for op in ARITH)} |")
    return lines


def _md_options(rec: dict[str, Any]) -> list[str]:
    lines = ["", "## CasADi's CSE and simplification options", "",
             "Total operations for the accelerations: as built (the SX graph shares only nodes that are the same "
             "object), after `casadi.cse` (what we emit), after `casadi.simplify`, after both, and with the "
             "Function option `cse=True`. Our construction already shares almost everything (recursive "
             "Newton-Euler chains, Jacobians reused, symmetric products once, one division per pivot), so the "
             "options change little.", "",
             "| recipe | method | as built | casadi.cse | casadi.simplify | simplify + cse | Function(cse=True) |",
             "|---|---|---|---|---|---|---|"]
    for name, methods in rec.items():
        for meth, c in methods.items():
            lines.append(f"| {name} | {meth} | {c['no_cse']['total']} | {c['cse']['total']} | "
                         f"{c['simplify']['total']} | {c['simplify_cse']['total']} | {c['function_cse']['total']} |")
    return lines


def _md_recipes(rec: dict[str, Any]) -> list[str]:
    lines = ["", "## Every recipe (the chapter has only the rigid FIVE-BAR)", "",
             "Arithmetic operations after CSE (+, -, *, /), then the total of all kinds (incl. sin, cos, sqrt, "
             "...), the expanded-tree total, and the total before `casadi.cse` (CasADi's SX graph shares only "
             "nodes that are the same object).", "",
             "| recipe | method | + | - | * | / | sin | cos | sqrt | other | total CSE | total tree | "
             "total without casadi.cse |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, methods in rec.items():
        for meth, c in methods.items():
            k = c["cse"]
            lines.append(f"| {name} | {meth} | {k['+']} | {k['-']} | {k['*']} | {k['/']} | {k['sin']} | {k['cos']} | "
                         f"{k['sqrt']} | {k['other'] + k['atan2']} | {k['total']} | {c['tree']['total']:.3g} | "
                         f"{c['no_cse']['total']} |")
    return lines


def _md_runtime(rt: dict[str, Any]) -> list[str]:
    if not rt:
        return []
    lines = ["", "## Runtime parameters against baked ones", "",
             "Total operations (CSE) of the accelerations of each recipe with `runtime_parameters`, against the "
             "same recipe with every parameter baked in (docs/parameters.md). ns per state: "
             "[opcount_timings.md](opcount_timings.md).", "",
             "| recipe | method | baked | runtime | runtime / baked |", "|---|---|---|---|---|"]
    for name, methods in rt.items():
        for meth, c in methods.items():
            lines.append(f"| {name} | {meth} | {c['baked']} | {c['runtime']} | {c['runtime'] / c['baked']:.2f} |")
    return lines


def _md_sweep(robot: str, rows: list[dict[str, Any]]) -> list[str]:
    lines = ["", f"## Where SCDD pays off: {robot.upper()} against the number of elastic coordinates per chain",
             "", "Each upper arm is a cantilever discretised at n_ek equally spaced points (absolute lateral "
             "deflections; stiffness the inverse flexibility matrix with the tip stiffness c; point masses "
             "mj/n_ek; damping d/c times the stiffness); n_ek = 1 is the recipe. Counts: multiplications and "
             "all operations after CSE for the accelerations. The formula columns are the chapter's cubes of "
             "matrix sizes (not operation counts), shown for the trend. ns per state: "
             "[opcount_timings.md](opcount_timings.md) and the plot there.", "",
             "| n_ek | lda * | scdd * | kkt * | scdd/lda * | kkt/lda * | lda total | scdd total | kkt total | "
             "scdd/lda total | kkt/lda total | L-D'A formula | SCDD formula | formula ratio |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lm, sm, km = r["lda"], r["scdd"], r["kkt"]
        lines.append(f"| {r['n_ek']} | {lm['*']} | {sm['*']} | {km['*']} | {sm['*'] / lm['*']:.2f} | "
                     f"{km['*'] / lm['*']:.2f} | {lm['total']} | {sm['total']} | {km['total']} | "
                     f"{sm['total'] / lm['total']:.2f} | {km['total'] / lm['total']:.2f} | {r['lda_formula']} | "
                     f"{r['scdd_formula']} | {r['scdd_formula'] / r['lda_formula']:.2f} |")
    return lines


def _md_kkt(rec: dict[str, Any]) -> list[str]:
    """kkt, the third point of the comparison: its CSE total against lda's and scdd's, recipe by recipe."""
    lines = ["", "## Constraint space (`kkt`) next to L-D'A and SCDD", "",
             "`kkt` factorises each chain's mass matrix and solves one system of the closure's size in the "
             "closure forces, with C M^-1 C' (docs/method.md section 5): no inverse that a folded chain or a "
             "parallel singularity makes singular. Totals after CSE for the accelerations; the ratio is "
             "against the cheaper of lda and scdd.", "",
             "Where it is dearer and where cheaper: its dense system has the closure's size (2 rows on the "
             "five-bar, 6 on the 3-RRR, 9 on the TRIGLIDE, 18 on the HEXA), and the elastic coordinates do not "
             "enter it, since they only grow the chains' own blocks. lda's system has the independent coordinates' "
             "size, which grows with every elastic coordinate; scdd's has the platform's (none, 3, 3, 6). So kkt "
             "costs about what the others do on the five-bar, 10-25 % more on the 3-RRR and the TRIGLIDE, and the most "
             "on the rigid HEXA (18 rows against scdd's 6); and in the sweeps below it stays parallel to scdd while "
             "lda climbs, overtaking lda on the HEXA from n_ek = 3.", "",
             "| recipe | lda | scdd | kkt | kkt / cheaper |", "|---|---|---|---|---|"]
    for name, methods in rec.items():
        if "kkt" not in methods:
            continue
        tot = {m: methods[m]["cse"]["total"] for m in ("lda", "scdd", "kkt") if m in methods}
        best = min((v for m, v in tot.items() if m != "kkt"), default=None)
        lines.append(f"| {name} | {tot.get('lda', '-')} | {tot.get('scdd', '-')} | {tot['kkt']} | "
                     + (f"{tot['kkt'] / best:.2f} |" if best else "- |"))
    return lines


def _md_lag(radii: dict[str, Any]) -> list[str]:
    lines = ["", "## The lagged SCDD's loop", "",
             "`scdd_lagged` maps lagged independent accelerations affinely to new ones (fed the exact ones it "
             "returns them). The spectral radius of that map, at 20 random workspace states per recipe "
             "(seeded): above 1, iterating the plain lagged loop diverges at that state.", "",
             "| recipe | min | median | max |", "|---|---|---|---|"]
    for name, r in radii.items():
        lines.append(f"| {name} | {r['min']:.2f} | {r['median']:.2f} | {r['max']:.2f} |")
    lines += ["", "Where the independent coordinates are the platform's (HEXA, TRIGLIDE, 3-RRR), the new platform "
              "accelerations come from the platform's own equation with the fused chain forces, "
              "X''_new = X''_lag + M_X^-1 sum G_i' f_hat_i, and the map has an eigenvalue of exactly 1 at every "
              "state tested: along that direction the plain loop neither converges nor diverges. Taking X'' "
              "from the chains' accelerations instead is the other possible reading; the simulation issue "
              "measures how the loop behaves in a run."]
    return lines


def targets(data: dict[str, Any]) -> list[str]:
    """The op-count issue's targets, each with whether it is met and by how much."""
    rec = data["recipes"]
    out = []
    if "fivebar" in rec:
        tot = {m: rec["fivebar"][m]["cse"]["total"] for m in rec["fivebar"]}
        worst = max(tot.values())
        out.append(f"rigid FIVE-BAR, every method below the chapter's SCDD total of 742 operations: "
                   f"{'met' if worst < 742 else 'NOT met'} (largest: {worst}; "
                   + ", ".join(f"{m} {v}" for m, v in tot.items()) + ")")
        why = ("; exact SCDD solves each chain's 2x2 mass matrix for 3 right-hand sides and inverts each "
               "A_i = J M^-1 J' and the 2x2 end-effector matrix, the lagged one builds the projection W, the force "
               "split and each chain's J_ap inverse (8 divisions each), where L-D'A has one 2x2 projection and "
               "one 2x2 solve (3 divisions); with no elastic coordinates the chains' own dynamics, which all "
               "methods share, dominate")
        out.append(f"... and under 300: {'met' if worst < 300 else 'not met'} "
                   + ("" if worst < 300 else f"(by {worst - 300} operations for the largest"
                      + (", lda at " + str(tot["lda"]) if "lda" in tot else "") + why + ")"))
    if "hexa_elastic" in rec:
        s, lm = rec["hexa_elastic"]["scdd"]["cse"]["*"], rec["hexa_elastic"]["lda"]["cse"]["*"]
        out.append(f"HEXA elastic: scdd needs fewer multiplications than lda after CSE: "
                   f"{'met' if s < lm else 'NOT met'} ({s} vs {lm}, {100 * s / lm:.0f} %)")
    for r in data.get("sweep", {}).get("hexa", []):
        if r["n_ek"] == 4:
            share = r["scdd"]["*"] / r["lda"]["*"]
            out.append(f"HEXA with n_ek = 4: scdd needs at most 65 % of lda's multiplications: "
                       f"{'met' if share <= 0.65 else 'NOT met'} ({100 * share:.0f} %); whether it is also faster: "
                       "see opcount_timings.md")
    return out


def csv_text(data: dict[str, Any]) -> str:
    """One row per recipe, method and counting mode."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["recipe", "method", "mode", *KINDS, "total"])
    for name, methods in data["recipes"].items():
        for meth, modes in methods.items():
            for mode, c in modes.items():
                w.writerow([name, meth, mode, *[c[k] for k in KINDS], c["total"]])
    return buf.getvalue()


def timings(names: list[str] | None = None, plot: str | None = None) -> str:
    """C file size, generation and compile time, ns per state, per recipe and method; then the
    scaling study's ns per state (and its plot, when ``plot`` names a PNG file)."""
    from ..codegen.build import FLAGS, build
    from ..codegen.render import generate
    from ..progress import Progress

    names = names or recipe_names()
    lines = ["# Operation counts next to time", "", "Measured by `dyncodegen opcount --timings` (`make report`) on "
             "this machine (2 cores, shared: medians of 5 runs); not reproducible to the digit, so kept out of "
             "opcount.md. ns per state: forward_batch over 2000 random workspace states; compile: all the "
             f"recipe's C files, two at a time, {' '.join(f for f in FLAGS if f != '-fPIC')}.", "",
             "| recipe | method | ops (CSE, as emitted) | C file KiB | generate s | compile s (all files) | "
             "ns per state |", "|---|---|---|---|---|---|---|"]
    bar = Progress("opcount --timings", total=len(names) + len(SWEEP))
    twin_ns: dict[str, dict[str, tuple[float, float, float]]] = {}
    for k, name in enumerate(names):
        bar.update(k, f"{name}: generating")
        recipe = load_recipe(name)
        gen = generate(recipe)
        bar.clear()  # a build prints its own lines
        res = build(recipe)
        bar.update(k, f"{name}: timing")
        from ..codegen.model import recipe_model

        sm = recipe_model(recipe)
        ns = _ns_per_state(recipe, tuple(recipe.methods))
        if recipe.runtime:
            twin_ns[name] = runtime_against_baked(recipe)
        for meth in recipe.methods:
            spec = sm.functions[f"forward_{meth}"]
            ops = count(spec.lean if spec.lean is not None else spec.function)["total"]
            size = len(gen.files[f"{name}_forward_{meth}.c"]) / 1024
            lines.append(f"| {name} | {meth} | {ops} | {size:.0f} | {gen.seconds:.2f} | "
                         f"{res.compile_seconds:.1f} | {ns[meth]:.0f} |")
    studies = {}
    for k, (r, (rec, _, _)) in enumerate(SWEEP.items()):
        bar.update(len(names) + k, f"the {r} scaling study")
        if rec in names:
            bar.clear()  # its builds print their own lines
            studies[r] = sweep(r, measure=True)
    bar.close()
    if twin_ns:
        lines += ["", "## Runtime parameters against baked ones", "",
                  "ns per state of each recipe with `runtime_parameters` and of the same recipe with every parameter "
                  "baked in: the two timed alternately (15 pairs of batch calls on the same states); ns are each "
                  "side's fastest run, the ratio the median of the pairs' ratios.", "",
                  "| recipe | method | baked ns | runtime ns | runtime / baked |", "|---|---|---|---|---|"]
        for name, per in twin_ns.items():
            for meth, (baked, rt, ratio) in per.items():
                lines.append(f"| {name} | {meth} | {baked:.0f} | {rt:.0f} | {ratio:.2f} |")
    for robot, rows in studies.items():
        lines += ["", f"## {robot.upper()}: ns per state against n_ek", "",
                  "| n_ek | lda ns | scdd ns | kkt ns | scdd/lda | kkt/lda |", "|---|---|---|---|---|---|"]
        for r in rows:
            lines.append(f"| {r['n_ek']} | {r['lda_ns']:.0f} | {r['scdd_ns']:.0f} | {r['kkt_ns']:.0f} | "
                         f"{r['scdd_ns'] / r['lda_ns']:.2f} | {r['kkt_ns'] / r['lda_ns']:.2f} |")
    if plot and studies:
        _plot(studies, plot)
        lines += ["", f"![scaling study]({plot.split('/')[-1]})"]
    return "\n".join(lines) + "\n"


def _plot(studies: dict[str, list[dict[str, Any]]], path: str) -> None:
    """Multiplications, ns per state and the chapter's formula against n_ek, one panel each."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    for robot, rows in studies.items():
        n = [r["n_ek"] for r in rows]
        for meth, style in (("lda", "o-"), ("scdd", "s--"), ("kkt", "^:")):
            axes[0].plot(n, [r[meth]["*"] for r in rows], style, label=f"{robot} {meth}")
            axes[1].plot(n, [r[f"{meth}_ns"] for r in rows], style, label=f"{robot} {meth}")
            if f"{meth}_formula" in rows[0]:
                axes[2].plot(n, [r[f"{meth}_formula"] for r in rows], style, label=f"{robot} {meth}")
    titles = ("multiplications after CSE", "ns per state (forward_batch)",
              "chapter's formula (cube of matrix sizes, not ops)")
    for ax, title in zip(axes, titles, strict=True):
        ax.set_title(title)
        ax.set_xlabel("elastic coordinates per chain, n_ek")
        ax.set_yscale("log")
        ax.set_xticks(list(SWEEP_N_EK))
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_ylabel("count")
    axes[1].set_ylabel("ns")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def render(data: dict[str, Any], fmt: str) -> str:
    """The report in one format: markdown, csv or json."""
    if fmt == "markdown":
        return markdown(data)
    if fmt == "csv":
        return csv_text(data)
    if fmt == "json":
        return json.dumps(data, indent=1, sort_keys=True) + "\n"
    raise ValueError(f"--format: expected markdown, csv or json, got {fmt!r}")
