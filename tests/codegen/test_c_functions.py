"""Every public C function of a model, called through cffi as a C caller would (``Mechanism.library``).

- The NULL and NaN matrix: each required pointer set to NULL gives ERR_NULL, a NaN in each input
  ERR_NONFINITE_INPUT; in both cases no output is written. Batches stop at the failing state,
  report it in ``*failed`` and write only the states before it.
- ERR_NONFINITE_OUTPUT, asserted specifically: finite inputs whose results overflow.
- The functions Python's API does not call directly, against independent references:
  ``forward_scdd_stab`` with zero gains against the exact SCDD (another formulation: agreement to
  rounding), ``spring_matrices`` against the recipe's stiffness and damping (a closed form: the
  springs sit on the deflection coordinates), and the batches of ``forward_scdd_stab``,
  ``forward_scdd_lagged`` and ``spring_matrices`` against their single calls.
"""

from __future__ import annotations

import numpy as np
import pytest

import dyncodegen as dc
from dyncodegen.errors import StatusError

pytestmark = pytest.mark.slow  # every function of three recipes, NULL and NaN matrices: about 40 s
RECIPES = ["fivebar", "fivebar_elastic", "rrr3_elastic"]
SENTINEL = 12345.678


@pytest.fixture(scope="module", params=RECIPES)
def model(request: pytest.FixtureRequest) -> dc.runtime.Mechanism:
    return dc.load(request.param)


def _inputs(m: dc.runtime.Mechanism, k: int = 0) -> dict[str, np.ndarray]:
    """Valid inputs for every port name, from an assembled state."""
    rng = np.random.default_rng(40 + k)
    lo, hi = m.workspace[:, 0], m.workspace[:, 1]
    qi = lo + (hi - lo) * rng.uniform(0.3, 0.7, m.ni)
    dqi = rng.normal(0.0, 0.2, m.ni) * np.array([0.05 if c in m.elastic else 1.0 for c in m.independent])
    q, dq = m.assemble(qi, dqi)
    tau, fe = rng.normal(0, 1, m.nu), rng.normal(0, 2, m.nf)
    ddq = m.forward("lda", q, dq, tau, fe)
    ind = [m.coordinates.index(c) for c in m.independent]
    return {"q": q, "dq": dq, "tau": tau, "f_ext": fe, "ddq": ddq, "q_ind": qi, "dq_ind": dqi,
            "baumgarte": np.array([30.0, 30.0]), "ddq_lagged": ddq[ind]}


def _call(m: dc.runtime.Mechanism, f: dict, values: dict[str, np.ndarray | None], batch: int | None = None,
          work: bool = True) -> tuple[int, dict[str, np.ndarray], int]:
    """Call ``f`` (or its batch over ``batch`` states) with ``values`` for the inputs (None: NULL) and
    fresh sentinel-filled outputs (a name in values mapped to None: NULL)."""
    lib = m.library
    args, outs = [], {}
    for a in f["args"]:
        n = a["size"] * (batch or 1)
        if a["input"]:
            v = values.get(a["name"])
            args.append(lib.ptr(None if v is None else np.ascontiguousarray(v, dtype=float)))
        elif a["name"] in values and values[a["name"]] is None:
            args.append(lib.ptr(None))
        else:
            outs[a["name"]] = np.full(n, SENTINEL)
            args.append(lib.ptr(outs[a["name"]]))
    w = np.zeros(m.description["work_size"]) if work else None
    args.append(lib.ptr(w))
    if batch is None:
        return lib.function(f["name"])(*args), outs, -1
    failed = lib.new("size_t *")
    failed[0] = 999
    status = lib.function(f["name"] + "_batch")(batch, *args, failed)
    return status, outs, int(failed[0])


def _functions(m: dc.runtime.Mechanism) -> list[dict]:
    return m.description["functions"]


def test_null_matrix(model: dc.runtime.Mechanism) -> None:
    m, base = model, _inputs(model)
    for f in _functions(m):
        for a in f["args"]:
            if a["optional"]:
                continue
            st, outs, _ = _call(m, f, {**base, a["name"]: None})
            assert st == m.status["ERR_NULL"], (f["name"], a["name"], st)
            assert all(np.all(o == SENTINEL) for o in outs.values()), (f["name"], a["name"])
            st, outs, failed = _call(m, f, {**base, a["name"]: None}, batch=1)
            assert (st, failed) == (m.status["ERR_NULL"], 0), (f["name"] + "_batch", a["name"], st, failed)
            assert all(np.all(o == SENTINEL) for o in outs.values()), (f["name"] + "_batch", a["name"])
        for batch in (None, 1):
            st, outs, _ = _call(m, f, base, batch=batch, work=False)
            assert st == m.status["ERR_NULL"] and all(np.all(o == SENTINEL) for o in outs.values()), f["name"]


def test_nan_matrix(model: dc.runtime.Mechanism) -> None:
    m, base = model, _inputs(model)
    for f in _functions(m):
        for a in (a for a in f["args"] if a["input"]):
            for k in {0, a["size"] - 1}:
                bad = np.array(base[a["name"]], dtype=float)
                bad[k] = np.nan if k == 0 else np.inf
                st, outs, _ = _call(m, f, {**base, a["name"]: bad})
                assert st == m.status["ERR_NONFINITE_INPUT"], (f["name"], a["name"], k, st)
                assert all(np.all(o == SENTINEL) for o in outs.values()), (f["name"], a["name"])


def test_batch_stops_at_the_failing_state(model: dc.runtime.Mechanism) -> None:
    """Three states, the second with a NaN in one input: ERR_NONFINITE_INPUT, *failed = 1, state 0
    written exactly as a single call writes it, states 1 and 2 untouched."""
    m = model
    states = [_inputs(m, k) for k in range(3)]
    for f in _functions(m):
        single = [_call(m, f, s) for s in states]
        assert all(st == 0 for st, _, _ in single), f["name"]
        for a in (a for a in f["args"] if a["input"]):
            stacked = {k: np.concatenate([np.atleast_1d(s[k]) for s in states]) for k in states[0]}
            stacked[a["name"]] = stacked[a["name"]].copy()
            stacked[a["name"]][a["size"]] = np.nan  # state 1, entry 0
            st, outs, failed = _call(m, f, stacked, batch=3)
            assert (st, failed) == (m.status["ERR_NONFINITE_INPUT"], 1), (f["name"], a["name"], st, failed)
            for name, o in outs.items():
                size = len(o) // 3
                np.testing.assert_array_equal(o[:size], single[0][1][name], err_msg=f"{f['name']} {name}")
                assert np.all(o[size:] == SENTINEL), (f["name"], name)


def test_batches_equal_single_calls(model: dc.runtime.Mechanism) -> None:
    """Every batch, over 5 states (the pair kernels take two at a time, the last alone), gives what
    the single calls give: bit for bit where the same kernel runs, to rounding for the pair kernel."""
    m = model
    states = [_inputs(m, k) for k in range(5)]
    for f in _functions(m):
        single = [_call(m, f, s)[1] for s in states]
        stacked = {k: np.concatenate([np.atleast_1d(s[k]) for s in states]) for k in states[0]}
        st, outs, _ = _call(m, f, stacked, batch=5)
        assert st == 0, f["name"]
        for name, o in outs.items():
            want = np.concatenate([s[name] for s in single])
            np.testing.assert_allclose(o, want, rtol=1e-13, atol=1e-13 * max(1.0, float(np.max(np.abs(want)))),
                                       err_msg=f"{f['name']} {name}")


def test_stabilised_scdd_without_gains_is_scdd(model: dc.runtime.Mechanism) -> None:
    m = model
    f = next((f for f in _functions(m) if f["role"] == "stabilised"), None)
    if f is None:
        pytest.skip(f"{m.name} has no stabilised SCDD")
    for k in range(4):
        s = _inputs(m, k)
        st, outs, _ = _call(m, f, {**s, "baumgarte": np.zeros(2)})
        assert st == 0
        ddq, fc = m.forward("scdd", s["q"], s["dq"], s["tau"], s["f_ext"], return_forces=True)
        scale = max(1.0, float(np.max(np.abs(ddq))))
        assert np.max(np.abs(outs["ddq"] - ddq)) < 1e-10 * scale
        assert np.max(np.abs(outs["f_cut"] - fc)) < 1e-9 * max(1.0, float(np.max(np.abs(fc))))


def test_spring_matrices_are_the_recipes(model: dc.runtime.Mechanism) -> None:
    """K and D on the independent coordinates: the recipe's c and d on each deflection (n_ek = 1), zero
    on the platform or drive coordinates, at any pose."""
    m = model
    f = next(f for f in _functions(m) if f["name"] == "spring_matrices")
    want_k, want_d = np.zeros((m.ni, m.ni)), np.zeros((m.ni, m.ni))
    for i, c in enumerate(m.independent):
        if c in m.elastic:
            want_k[i, i], want_d[i, i] = m.params["c"], m.params["d"]
    for k in range(3):
        st, outs, _ = _call(m, f, _inputs(m, k))
        assert st == 0
        np.testing.assert_allclose(outs["K"].reshape(m.ni, m.ni, order="F"), want_k, rtol=1e-14, atol=0)
        np.testing.assert_allclose(outs["D"].reshape(m.ni, m.ni, order="F"), want_d, rtol=1e-14, atol=0)


def test_overflowing_results_give_nonfinite_output(model: dc.runtime.Mechanism) -> None:
    """Finite inputs whose results overflow (rates of 1e160: products of 1e320) give
    ERR_NONFINITE_OUTPUT specifically, in C and through Python, and write nothing."""
    m = model
    s = _inputs(m)
    huge = {**s, "dq": s["dq"] * 0 + 1e160}
    for name in ("forward_lda", "energy"):
        f = next(f for f in _functions(m) if f["name"] == name)
        st, outs, _ = _call(m, f, huge)
        assert st == m.status["ERR_NONFINITE_OUTPUT"], (name, st)
        assert all(np.all(o == SENTINEL) for o in outs.values())
    with pytest.raises(StatusError) as e:
        m.forward("lda", s["q"], huge["dq"], s["tau"])
    assert e.value.status == m.status["ERR_NONFINITE_OUTPUT"] and "NaN or infinite" in str(e.value)
    with pytest.raises(StatusError) as e:
        m.energy(s["q"], huge["dq"])
    assert e.value.status == m.status["ERR_NONFINITE_OUTPUT"]
