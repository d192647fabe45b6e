"""Property-based fuzzing of the Python API (hypothesis), run by tests/runtime/test_fuzz_api.py in a subprocess
so that a crash (a segfault through cffi, an abort) is seen as one; ``make fuzz`` runs it long.

Properties, for every public method of a compiled Mechanism with random good and bad arguments:
- it returns outputs of the documented shapes, all finite, or raises one of the library's clear errors
  (DyncodegenError, ValueError, TypeError) with a message; nothing else (no IndexError, OverflowError,
  KeyError, AttributeError...) and never a crash;
- calls from several threads at once give bit for bit the serial results.

Usage: python tests/runtime/fuzz_api.py SECONDS  (prints the examples run per property and the time taken)
"""

from __future__ import annotations

import math
import sys
import threading
import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import dyncodegen as dc
from dyncodegen.errors import DyncodegenError
from dyncodegen.recipe import load_recipe

ALLOWED = (DyncodegenError, ValueError, TypeError)
MODELS = {name: dc.load(name) for name in ("fivebar", "fivebar_elastic")}
SPECIAL = [0.0, -0.0, 1.0, -1.0, 1e-300, 1e300, -1e300, math.inf, -math.inf, math.nan, 2.0, 1.1, 0.5, 5e-324]
counts: dict[str, int] = {}

floats = st.one_of(st.sampled_from(SPECIAL), st.floats(allow_nan=True, allow_infinity=True),
                   st.floats(-4.0, 4.0))


def vectors(n: int) -> st.SearchStrategy[Any]:
    """Bad vectors: special values, the wrong length, shape or type."""
    return st.one_of(st.lists(floats, min_size=n, max_size=n), st.lists(floats, max_size=n + 2), st.none(),
                     st.text(max_size=3), st.just([[1.0] * n]), st.just({"a": 1}), st.integers(-3, 3),
                     st.just([object()] * n), st.just(np.zeros((n, 1))), st.just(np.zeros(n, dtype=complex)))


def good_vectors(n: int, scale: float = 1.0) -> st.SearchStrategy[Any]:
    return st.lists(st.floats(-scale, scale), min_size=n, max_size=n).map(np.array)


def matrices(rows: int, n: int) -> st.SearchStrategy[Any]:
    return st.one_of(st.lists(st.lists(floats, min_size=n, max_size=n), min_size=0, max_size=rows + 1), vectors(n),
                     st.just(np.zeros((rows, n + 1))), st.just(np.zeros((rows, n), dtype=np.float32)))


methods = st.one_of(st.sampled_from(["", "LDA", "kkt", "forward"]), st.none(), st.integers(), st.just(["lda"]))


def check(name: str, call: Callable[[], Any], shapes: Callable[[Any], bool] | None = None) -> None:
    """Run one call: a clear error, or outputs that are finite and shaped as documented."""
    counts[name] = counts.get(name, 0) + 1
    try:
        out = call()
    except ALLOWED as exc:
        assert str(exc), f"{name}: {type(exc).__name__} without a message"
        return
    arrays = out if isinstance(out, tuple) else (out,)
    for a in arrays:
        if isinstance(a, np.ndarray):
            assert np.all(np.isfinite(a)), f"{name}: a non-finite output was returned"
        elif isinstance(a, float):
            assert math.isfinite(a), f"{name}: a non-finite output was returned"
    if shapes is not None:
        assert shapes(out), f"{name}: outputs of the wrong shape"


def spoil(data: st.DataObject, good: dict[str, Any], bad: dict[str, st.SearchStrategy[Any]]) -> dict[str, Any]:
    """The good arguments with none or one of them replaced by a bad one (so deep paths are reached too)."""
    which = data.draw(st.sampled_from([None, None, *sorted(bad)]))
    return good if which is None else {**good, which: data.draw(bad[which])}


SETTINGS = settings(max_examples=60, deadline=None, database=None, derandomize=False,
                    suppress_health_check=list(HealthCheck))


def _state(m: Any, data: st.DataObject) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An assembled state (q, dq) in the workspace and its independent coordinates."""
    lo, hi = m.workspace[:, 0], m.workspace[:, 1]
    u = data.draw(st.lists(st.floats(0.0, 1.0), min_size=m.ni, max_size=m.ni))
    qi = lo + (hi - lo) * np.array(u)
    q, dq = m.assemble(qi, data.draw(good_vectors(m.ni, 0.5)))
    return q, dq, qi


@SETTINGS
@given(st.sampled_from(sorted(MODELS)), st.data())
def prop_single_calls(model: str, data: st.DataObject) -> None:
    m = MODELS[model]
    nq, ni, nu, nf = m.nq, m.ni, m.nu, m.nf
    q, dq, qi = _state(m, data)
    meth = data.draw(st.sampled_from(m.methods))
    ind = [m.coordinates.index(n) for n in m.independent]
    a = spoil(data, {"q_ind": qi, "dq_ind": dq[ind]}, {"q_ind": vectors(ni), "dq_ind": vectors(ni)})
    check("assemble", lambda: m.assemble(a["q_ind"], a["dq_ind"]), lambda o: o[0].shape == (nq,))
    good = {"method": meth, "q": q, "dq": dq, "tau": data.draw(good_vectors(nu, 3.0)), "f_ext": None,
            "return_forces": data.draw(st.booleans()), "backend": "c",
            "ddq_lagged": np.zeros(ni) if meth == "scdd_lagged" else None}
    a = spoil(data, good, {"method": methods, "q": vectors(nq), "dq": vectors(nq), "tau": vectors(nu),
                           "f_ext": vectors(nf), "backend": st.sampled_from(["C", "fortran", None]),
                           "ddq_lagged": vectors(ni)})
    check("forward", lambda: m.forward(**a))
    rows = data.draw(st.integers(0, 4))
    good = {"method": meth, "Q": np.tile(q, (rows, 1)), "dQ": np.tile(dq, (rows, 1)), "TAU": np.zeros((rows, nu)),
            "F_EXT": None, "return_forces": good["return_forces"],
            "DDQ_LAGGED": np.zeros((rows, ni)) if meth == "scdd_lagged" else None}
    a = spoil(data, good, {"Q": matrices(rows, nq), "dQ": matrices(rows, nq), "TAU": matrices(rows, nu),
                           "F_EXT": matrices(rows, nf), "DDQ_LAGGED": matrices(rows, ni), "method": methods})
    check("forward_batch", lambda: m.forward_batch(**a), lambda o: (o[0] if isinstance(o, tuple) else o).shape[1] == nq)
    ddq = m.forward("lda", q, dq, good["TAU"][0] if rows else np.zeros(nu))
    a = spoil(data, {"q": q, "dq": dq, "ddq": ddq, "f_ext": None},
              {"q": vectors(nq), "dq": vectors(nq), "ddq": vectors(nq), "f_ext": vectors(nf)})
    check("inverse", lambda: m.inverse(**a, return_residual=data.draw(st.booleans())))
    qq = data.draw(st.one_of(st.just(q), vectors(nq)))
    check("closure_error", lambda: m.closure_error(qq))
    check("mass_matrix", lambda: m.mass_matrix(qq), lambda o: o.shape == (ni, ni))
    check("energy", lambda: m.energy(qq, data.draw(st.one_of(st.just(dq), vectors(nq)))))
    check("lag_matrix", lambda: m.lag_matrix(qq, dq, np.zeros(nu)), lambda o: o.shape == (ni, ni))


record_every = st.one_of(st.integers(1, 60), st.just(2**70), st.integers(10**6, 10**9))
bad_counts = st.one_of(st.integers(-2, 0), st.floats(0.5, 3.0), st.none(), st.text(max_size=2), st.booleans())


@SETTINGS
@given(st.sampled_from(sorted(MODELS)), st.data())
def prop_simulate(model: str, data: st.DataObject) -> None:
    m = MODELS[model]
    draw = data.draw
    method = draw(st.sampled_from(m.description["simulate"]))
    dt = draw(st.sampled_from([1e-5, 2e-5, 1e-4]))
    k = draw(st.integers(1, 150))
    q0 = np.array(m.home)
    q, dq = m.assemble(q0, np.zeros(m.ni))
    hold = m.inverse(q, dq, np.zeros(m.nq))
    good = {"method": method, "q0": q0, "dq0": np.zeros(m.ni), "tau": hold, "t_end": k * dt, "dt": dt,
            "record_every": draw(record_every), "record_forces": draw(st.booleans()), "f_ext": None,
            "faithful": draw(st.booleans()), "max_bytes": None}
    bad = {"method": methods, "q0": vectors(m.ni), "dq0": vectors(m.ni), "tau": st.one_of(vectors(m.nu),
           st.just(np.zeros((k + 1, m.nu))), st.just(np.full((k, m.nu), np.nan))), "t_end": floats,
           "dt": st.one_of(floats, st.just(0.0), st.just(-1e-4)), "record_every": bad_counts, "f_ext": vectors(m.nf),
           "max_bytes": st.one_of(st.sampled_from([1, -5, "x", 0, math.nan]), st.integers(1, 2000)),
           "state": st.sampled_from(["tree", "independent", "x", 3]),
           "integrator": st.sampled_from(["imex_euler", "euler", None]),
           "baumgarte": st.one_of(st.just((1.0, 1.0)), st.just((math.nan, 1.0)), st.just("on"), st.just((1.0,))),
           "lag": st.sampled_from(["previous", "fixed_point", "relaxed", "newton", "x"]),
           "project": st.sampled_from([True, False, "yes"]), "closure_limit": st.sampled_from([None, 1e-30, -1.0, "x"])}
    a = spoil(data, good, bad)
    if isinstance(a["t_end"], float) and math.isfinite(a["t_end"]) and isinstance(a["dt"], float) \
            and math.isfinite(a["dt"]) and a["dt"] > 0 and a["t_end"] / a["dt"] > 2000:
        a["t_end"] = 2000 * a["dt"]  # keep the runs short; the size checks have their own tests
    check("simulate", lambda: m.simulate(**a).q)
    chunk = draw(st.one_of(st.integers(1, 200), bad_counts))
    check("simulate_chunks", lambda: [c.q for c in m.simulate_chunks(**a, chunk_steps=chunk)])


@SETTINGS
@given(st.sampled_from(sorted(MODELS)), st.data())
def prop_statics_and_recipes(model: str, data: st.DataObject) -> None:
    m = MODELS[model]
    draw = data.draw
    q, dq = m.assemble(m.home, np.zeros(m.ni))
    good = {"tau": m.inverse(q, dq, np.zeros(m.nq)) + draw(good_vectors(m.nu, 0.5)),
            "q_guess": np.array(m.home) + draw(good_vectors(m.ni, 0.01)), "tol": 1e-10}
    a = spoil(data, good, {"tau": vectors(m.nu), "q_guess": vectors(m.ni),
                           "tol": st.sampled_from([0.0, -1.0, math.nan, "x", math.inf])})
    check("equilibrium", lambda: m.equilibrium(**a))
    params = draw(st.dictionaries(st.sampled_from(["m1", "l1", "me", "c", "n_ek", "zz", "g", 3]),
                                  st.one_of(floats, st.text(max_size=2), st.booleans(), st.integers(-2, 20),
                                            st.just(2**70), st.just([1.0])),
                                  max_size=3))
    check("load_recipe", lambda: load_recipe(model, params).mechanism_parts())


@settings(max_examples=8, deadline=None, database=None, suppress_health_check=list(HealthCheck))
@given(st.sampled_from(sorted(MODELS)), st.integers(0, 2**31 - 1))
def prop_threads(model: str, seed: int) -> None:
    """A random mix of calls from 3 threads at once equals the serial results bit for bit."""
    m = MODELS[model]
    rng = np.random.default_rng(seed)
    lo, hi = m.workspace[:, 0], m.workspace[:, 1]
    Q, dQ = [], []
    for _ in range(64):
        q, dq = m.assemble(rng.uniform(lo, hi), rng.normal(0, 0.3, m.ni))
        Q.append(q)
        dQ.append(dq)
    Q, dQ = np.tile(np.array(Q), (8, 1)), np.tile(np.array(dQ), (8, 1))
    TAU, FE = rng.normal(0, 2, (len(Q), m.nu)), rng.normal(0, 5, (len(Q), m.nf))
    calls = [lambda: m.forward_batch("lda", Q, dQ, TAU, FE), lambda: m.forward_batch("scdd", Q, dQ, TAU),
             lambda: m.forward("scdd", Q[3], dQ[3], TAU[3], FE[3], return_forces=True),
             lambda: m.inverse(Q[5], np.zeros(m.nq), np.zeros(m.nq)), lambda: m.mass_matrix(Q[7]),
             lambda: m.assemble(Q[9][[m.coordinates.index(n) for n in m.independent]], np.zeros(m.ni))]
    order = rng.integers(0, len(calls), 30)

    def flat(out: Any) -> np.ndarray:
        return np.concatenate([np.ravel(x) for x in out]) if isinstance(out, tuple) else np.ravel(out)

    serial = [flat(calls[i]()) for i in order]
    results: list[list[np.ndarray]] = [[], [], []]

    def work(t: int) -> None:
        for i in order:
            results[t].append(flat(calls[i]()))

    threads = [threading.Thread(target=work, args=(t,)) for t in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for got in results:
        assert len(got) == len(serial) and all(np.array_equal(a, b) for a, b in zip(got, serial, strict=True))


def main(seconds: float) -> int:
    # complex input is cast to real with numpy's own ComplexWarning (checking for it would cost the hot path)
    warnings.simplefilter("ignore", np.exceptions.ComplexWarning)
    start = time.perf_counter()
    props = [prop_single_calls, prop_simulate, prop_statics_and_recipes, prop_threads]
    rounds = 0
    while True:
        for prop in props:
            prop()
        rounds += 1
        if time.perf_counter() - start > seconds:
            break
    took = time.perf_counter() - start
    print(f"fuzz_api: {rounds} rounds in {took:.1f} s; calls per method: "
          + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    return 0


if __name__ == "__main__":
    sys.exit(main(float(sys.argv[1]) if len(sys.argv) > 1 else 20.0))
