"""Every number the compiled code computes, on fixed states, for a before/after bit-identity check.

A refactoring that must not change any number (issue 11: templates, layout, one home per value)
runs ``tests/runtime/test_numbers_frozen.py``, which recomputes these and compares them bit for bit
with ``tests/data/numbers.json``. That file was written by the code *before* the refactoring
(``python tests/frozen.py --write``, at bc18ae4), so the comparison is between two versions of
the code, not between the code and itself. A change that is meant to move numbers (a new
formulation, a new CSE) rewrites the file in its own commit and says why.

Covered per recipe: assemble, forward of every method with the cut forces (single call and the
batch, whose pair kernel is separate code), inverse with its residual, closure_error, mass_matrix,
energy, lag_matrix (scdd_lagged), and short C simulations of every method, state and integrator.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from dyncodegen.errors import SimulationError

DATA = Path(__file__).resolve().parent / "data" / "numbers.json"
N_STATES = 3
SEED = 2026


def _hex(a: Any) -> list[str]:
    """Floats as exact hexadecimal strings (bit for bit, readable in a diff)."""
    return [float(v).hex() for v in np.ravel(np.asarray(a, dtype=float))]


def _states(m: Any) -> tuple[np.ndarray, ...]:
    """Fixed assembled states inside the workspace, its middle third, with moderate rates."""
    rng = np.random.default_rng(SEED)
    lo, hi = m.workspace[:, 0], m.workspace[:, 1]
    Q, dQ = np.empty((N_STATES, m.nq)), np.empty((N_STATES, m.nq))
    for k in range(N_STATES):
        qi = lo + (hi - lo) * rng.uniform(1 / 3, 2 / 3, m.ni)
        dqi = rng.normal(0.0, 0.2, m.ni) * np.array([0.05 if c in m.elastic else 1.0 for c in m.independent])
        Q[k], dQ[k] = m.assemble(qi, dqi)
    return Q, dQ, rng.normal(0.0, 1.0, (N_STATES, m.nu)), rng.normal(0.0, 2.0, (N_STATES, m.nf))


def _simulations(m: Any, q0: np.ndarray, dq0: np.ndarray, out: dict[str, list[str]]) -> None:
    """A few steps of every simulation the recipe generates from (q0, dq0) (the last recorded row of each)."""
    tau = np.full(m.nu, 0.1)
    dt = 1e-5 if m.elastic else 1e-4
    runs = [("lda", {})]
    if m.elastic:
        runs.append(("lda", {"integrator": "imex_euler"}))
    if "scdd" in m.methods:
        runs += [("scdd", {}), ("scdd", {"state": "independent"}), ("scdd", {"faithful": True})]
    if "scdd_lagged" in m.methods:
        runs += [("scdd_lagged", {}), ("scdd_lagged", {"faithful": True}),
                 ("scdd_lagged", {"lag": "fixed_point", "state": "independent"})]
    for meth, kw in runs:
        key = "simulate " + meth + "".join(f" {k}={v}" for k, v in sorted(kw.items()))
        try:
            r = m.simulate(meth, q0, dq0, tau, 20 * dt, dt, record_forces=True, **kw)
        except SimulationError as e:  # a failure is a result too: its status, step and partial rows
            out[key] = [f"SimulationError status {e.status} step {e.step}"]
            if e.partial is not None and len(e.partial.t):
                out[key] += _hex(e.partial.q[-1]) + _hex(e.partial.dq[-1]) + _hex(e.partial.closure_error)
            continue
        out[key] = _hex(r.q[-1]) + _hex(r.dq[-1]) + _hex(r.f_cut[-1]) + _hex(r.closure_error)
        if r.lag_passes is not None:
            out[key] += _hex(r.lag_passes) + _hex(r.lag_change)


def compute(m: Any) -> dict[str, list[str]]:
    """All the numbers of one compiled recipe, by name."""
    Q, dQ, TAU, FE = _states(m)
    ind = [m.coordinates.index(c) for c in m.independent]
    out: dict[str, list[str]] = {"states": _hex(Q) + _hex(dQ)}
    ref = m.forward_batch(m.methods[0], Q, dQ, TAU, FE)
    for meth in m.methods:
        kw = {"DDQ_LAGGED": ref[:, ind]} if meth == "scdd_lagged" else {}
        ddq, fc = m.forward_batch(meth, Q, dQ, TAU, FE, return_forces=True, **kw)
        out[f"forward_batch {meth}"] = _hex(ddq) + _hex(fc)
        single = []
        for k in range(N_STATES):
            kw1 = {"ddq_lagged": ref[k, ind]} if meth == "scdd_lagged" else {}
            a, f = m.forward(meth, Q[k], dQ[k], TAU[k], FE[k], return_forces=True, **kw1)
            single += _hex(a) + _hex(f)
        out[f"forward {meth}"] = single
    for k in range(N_STATES):
        tau, res = m.inverse(Q[k], dQ[k], ref[k], FE[k], return_residual=True)
        out[f"inverse {k}"] = _hex(tau) + _hex(res)
        out[f"mass_matrix {k}"] = _hex(m.mass_matrix(Q[k]))
        out[f"energy {k}"] = _hex(m.energy(Q[k], dQ[k]))
        out[f"closure_error {k}"] = _hex([m.closure_error(Q[k])])
        if "scdd_lagged" in m.methods:
            out[f"lag_matrix {k}"] = _hex(m.lag_matrix(Q[k], dQ[k], TAU[k], FE[k]))
    _simulations(m, Q[0, ind], dQ[0, ind], out)
    return out


def recipes() -> list[str]:
    """The shipped recipes, by name."""
    from dyncodegen.recipe import find_recipes

    return sorted(r.name for r in find_recipes())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help=f"write {DATA.relative_to(DATA.parents[2])}")
    ap.add_argument("names", nargs="*", help="recipes (default: all shipped)")
    a = ap.parse_args(argv)
    import dyncodegen as dc

    data = json.loads(DATA.read_text()) if DATA.exists() else {}
    for name in a.names or recipes():
        print(f"numbers: {name}", file=sys.stderr)
        data[name] = compute(dc.load(name))
    if a.write:
        DATA.parent.mkdir(exist_ok=True)
        DATA.write_text(json.dumps(data, indent=0, sort_keys=True) + "\n")
        print(f"wrote {DATA}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
