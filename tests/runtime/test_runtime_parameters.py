"""Runtime parameters (docs/parameters.md): a recipe with ``runtime_parameters`` computes what the same
recipe baked computes, at the recipe's values and at others (a baked recipe rebuilt with them, or the
hand-built HEXA reference); ``with_parameters`` binds new values without compiling, checks them, and
leaves the original alone; the C refuses unphysical values with ERR_PARAMETER."""

from __future__ import annotations

import threading

import numpy as np
import pytest

import dyncodegen as dc
from dyncodegen.errors import AssemblyError
from dyncodegen.mechanism.standard import standard_parameters
from dyncodegen.recipe import load_recipe, recipe_names
from helpers import states

RUNTIME = [n for n in recipe_names() if load_recipe(n).runtime]
_cache: dict[tuple[str, tuple], dc.runtime.Mechanism] = {}


def mech(name: str, **params: float) -> dc.runtime.Mechanism:
    key = (name, tuple(sorted(params.items())))
    if key not in _cache:
        _cache[key] = dc.load(name, params=params or None)
    return _cache[key]


def baked_name(name: str) -> str:
    return name.removesuffix("_runtime").removesuffix("_standard")


def _same(a: dc.runtime.Mechanism, b: dc.runtime.Mechanism, seed: int, tol: float = 1e-12) -> None:
    """Every function of a and b at random workspace states of b: forward (all methods, batch and single),
    inverse with the residual, assemble, mass matrix, energy, regressor."""
    Q, dQ, TAU, FE = states(b, 12, seed=seed)

    def close(x: np.ndarray, y: np.ndarray, what: str) -> None:
        assert x.shape == y.shape, what
        if y.size:  # a rigid model's residual is empty
            assert np.abs(x - y).max() <= tol * max(1.0, np.abs(y).max()), what

    assert a.direct_methods == b.direct_methods or a.direct_methods == ["lda"]  # hexa_elastic_runtime: lda only
    for meth in a.direct_methods:
        close(a.forward_batch(meth, Q, dQ, TAU, FE), b.forward_batch(meth, Q, dQ, TAU, FE), meth)
    for k in range(3):
        ddq = b.forward("lda", Q[k], dQ[k], TAU[k], FE[k])
        for meth in a.direct_methods:
            close(a.forward(meth, Q[k], dQ[k], TAU[k], FE[k]), b.forward(meth, Q[k], dQ[k], TAU[k], FE[k]),
                  f"{meth} single")
        for x, y in zip(a.inverse(Q[k], dQ[k], ddq, FE[k], return_residual=True),
                        b.inverse(Q[k], dQ[k], ddq, FE[k], return_residual=True), strict=True):
            close(x, y, "inverse")
        qi = Q[k][[b.coordinates.index(c) for c in b.independent]]
        for x, y in zip(a.assemble(qi, dQ[k][:b.ni] * 0.1), b.assemble(qi, dQ[k][:b.ni] * 0.1), strict=True):
            close(x, y, "assemble")
        close(a.mass_matrix(Q[k]), b.mass_matrix(Q[k]), "mass matrix")
        close(np.array(a.energy(Q[k], dQ[k])), np.array(b.energy(Q[k], dQ[k])), "energy")
        close(a.regressor(Q[k], dQ[k], ddq, FE[k])[0], b.regressor(Q[k], dQ[k], ddq, FE[k])[0], "regressor")
    close(a.standard_parameters()[1], b.standard_parameters()[1], "standard parameters")


def test_the_shipped_variants_are_there() -> None:
    assert {"fivebar_runtime", "fivebar_elastic_runtime", "hexa_elastic_runtime", "fivebar_standard"} <= set(RUNTIME)
    assert load_recipe("fivebar_runtime").runtime == ("m1", "m2", "me", "Jm", "mj")  # "inertial": kg and kg m^2
    assert load_recipe("fivebar_standard").runtime == "standard"


@pytest.mark.parametrize("name", RUNTIME)
def test_runtime_equals_baked_at_the_recipes_values(name: str) -> None:
    m = mech(name)
    assert m.runtime is not None and m.description["np"] == len(m.runtime["parameters"])
    _same(m, mech(baked_name(name)), seed=51)


@pytest.mark.parametrize("name", ["fivebar_runtime", "fivebar_elastic_runtime"])
def test_other_values_equal_a_rebuilt_baked_recipe(name: str) -> None:
    values = {"me": 1.3, "m2": 0.6, "Jm": 0.03, "mj": 0.1}
    m = mech(name).with_parameters(**values)
    assert m.parameters["me"].value == 1.3 and m.parameters["me"].runtime and not m.parameters["l1"].runtime
    baked = mech(baked_name(name), **values)
    _same(m, baked, seed=52)
    # the simulator in C takes them too: every method, both states
    for meth, state in (("lda", "independent"), ("scdd", "tree"), ("scdd_lagged", "independent")):
        a = m.simulate(meth, baked.home, np.zeros(m.ni), np.full(m.nu, 0.2), 2e-3, 1e-5, state=state)
        b = baked.simulate(meth, baked.home, np.zeros(m.ni), np.full(m.nu, 0.2), 2e-3, 1e-5, state=state)
        assert np.abs(a.q - b.q).max() <= 1e-12, meth
    # the original is unchanged
    assert mech(name).parameters["me"].value == load_recipe(name).parameters["me"]


def test_standard_variant_at_other_values() -> None:
    """The five-bar taking pi itself, bound to the standard parameters of a five-bar with other masses,
    computes what that five-bar baked computes."""
    values = {"m1": 2.0, "me": 0.8, "mj": 0.3}
    baked = mech("fivebar", **values)
    pi = np.array([float(v) for v in standard_parameters(load_recipe("fivebar", values).mechanism_parts())[1]])
    m = mech("fivebar_standard").with_parameters(standard=pi)
    assert np.array_equal(m.standard_parameters()[1], pi)
    _same(m, baked, seed=53)


@pytest.mark.slow
def test_hexa_runtime_at_other_values_against_the_reference() -> None:
    """hexa_elastic_runtime with other masses against the hand-built Pinocchio HEXA made with them."""
    from dyncodegen.peers.pinocchio_hexa import PinHexa

    values = {"mp": 2.5, "m1": 0.4, "m2": 0.15, "Jm": 0.002, "mj": 0.05}
    m = mech("hexa_elastic_runtime").with_parameters(**values)
    ref = PinHexa({**load_recipe("hexa_elastic").parameters, **values}, True)
    Q, dQ, TAU, FE = states(m, 8, seed=54)
    for k in range(8):
        want = ref.forward(Q[k], dQ[k], TAU[k], FE[k])[0]
        got = m.forward("lda", Q[k], dQ[k], TAU[k], FE[k])
        assert np.abs(got - want).max() <= 1e-9 * max(1.0, np.abs(want).max())


def test_with_parameters_refuses_bad_values(fivebar: dc.runtime.Mechanism) -> None:
    m = mech("fivebar_runtime")
    for kw, msg in ((dict(me=-1.0), "me: must be > 0"), (dict(m2=-0.1), "m2: must be >= 0"),
                    (dict(me=float("nan")), "me: must be finite"), (dict(l1=0.5), "l1: is baked into this build"),
                    (dict(zz=1.0), "zz: is not a parameter"), (dict(me="heavy"), "me: expected numbers")):
        with pytest.raises(ValueError, match=msg):
            m.with_parameters(**kw)
    with pytest.raises(ValueError, match="no runtime parameters"):
        fivebar.with_parameters(me=1.0)
    with pytest.raises(ValueError, match="not the standard vector"):
        m.with_parameters(standard=np.zeros(3))
    s = mech("fivebar_standard")
    with pytest.raises(ValueError, match="standard=pi"):
        s.with_parameters(me=1.0)
    names, pi = s.standard_parameters()
    with pytest.raises(ValueError, match="standard: expected a vector of length 47"):
        s.with_parameters(standard=pi[:5])
    bad = pi.copy()
    bad[names.index("qp_1.Iyy")] = 1.0  # far above Ixx + Izz (0 + 0.053): the triangle inequality fails
    with pytest.raises(ValueError, match="frame qp_1 .*not physically consistent"):
        s.with_parameters(standard=bad)
    bad = pi.copy()
    bad[names.index("platform.m")] = -0.5
    with pytest.raises(ValueError, match="platform.m: must be >= 0"):
        s.with_parameters(standard=bad)


def test_the_c_refuses_unphysical_parameters() -> None:
    """Through the raw C functions, bypassing Python's checks: ERR_PARAMETER, outputs untouched."""
    for name, bad_index in (("fivebar_runtime", 2), ("fivebar_standard", None)):
        m = mech(name)
        lib, ffi = m.library, m.library.ffi
        p = np.array([x["default"] for x in m.runtime["parameters"]])
        assert lib.function("check_parameters")(lib.ptr(p)) == m.status["OK"]
        out = np.zeros(len(p))
        assert lib.function("default_parameters")(lib.ptr(out)) == m.status["OK"] and np.array_equal(out, p)
        if bad_index is None:  # a frame whose inertia about its origin is negative
            bad_index = [x["name"] for x in m.runtime["parameters"]].index("qa_1.Izz")
            assert lib.function("check_parameters")(lib.ptr(p)) == m.status["OK"]
        p[bad_index] = -1.0
        assert lib.function("check_parameters")(lib.ptr(p)) == m.status["ERR_PARAMETER"]
        q, dq = m.assemble(m.home, np.zeros(m.ni))
        ddq = np.full(m.nq, 7.0)
        work = np.zeros(m.description["work_size"])
        st = lib.function("forward_lda")(lib.ptr(q), lib.ptr(dq), lib.ptr(np.zeros(m.nu)), ffi.NULL, lib.ptr(p),
                                         lib.ptr(ddq), ffi.NULL, lib.ptr(work))
        assert st == m.status["ERR_PARAMETER"] and np.all(ddq == 7.0)
        # a batch (its pair loop once ran without the physical check) refuses before any state
        Q, dQ = np.tile(q, (5, 1)), np.tile(dq, (5, 1))
        out, failed = np.full((5, m.nq), 7.0), ffi.new("size_t *", 99)
        for meth in m.direct_methods:
            st = lib.function(f"forward_{meth}_batch")(5, lib.ptr(Q), lib.ptr(dQ), lib.ptr(np.zeros((5, m.nu))),
                                                       ffi.NULL, lib.ptr(p), lib.ptr(out), ffi.NULL, lib.ptr(work),
                                                       failed)
            assert st == m.status["ERR_PARAMETER"] and failed[0] == 0 and np.all(out == 7.0), meth
        assert lib.function("check_parameters")(ffi.NULL) == m.status["ERR_NULL"]
        p[bad_index] = np.nan
        assert lib.function("check_parameters")(lib.ptr(p)) == m.status["ERR_NONFINITE_INPUT"]
        st = lib.function("forward_lda_batch")(5, lib.ptr(Q), lib.ptr(dQ), lib.ptr(np.zeros((5, m.nu))), ffi.NULL,
                                               lib.ptr(p), lib.ptr(out), ffi.NULL, lib.ptr(work), failed)
        assert st == m.status["ERR_NONFINITE_INPUT"] and failed[0] == 0 and np.all(out == 7.0)


def test_c_and_python_agree_on_the_boundary_of_consistency() -> None:
    """Frames on the boundary (a singular pseudo-inertia, as a slender rod's, here also a rod plus point
    masses: sums of rank-one terms, with their rounding) pass in C and in Python; pushed past it by a
    negative eigenvalue of 1e-9 of the trace, both refuse. (The C's minors once took the tolerance to the
    square and the cube, and refused such sums that Python passed.)"""
    from dyncodegen.identification.consistent import frame_of, pseudo_inertia

    s = mech("fivebar_standard")
    names, pi = s.standard_parameters()
    k = names.index("qp_1.m")
    rng = np.random.default_rng(5)
    lib = s.library
    for _ in range(20):
        J = pseudo_inertia(pi[k:k + 10]) * rng.uniform(0.5, 2.0)
        for _ in range(2):  # rank 3 at most: singular
            c = np.r_[rng.uniform(-0.2, 0.2, 3), 1.0]
            J = J + rng.uniform(0.1, 1.0) * np.outer(c, c)
        w, V = np.linalg.eigh(J)
        for low, ok in ((0.0, True), (-1e-9 * np.trace(J), False)):
            w2 = w.copy()
            w2[0] = low
            p = pi.copy()
            p[k:k + 10] = frame_of((V * w2) @ V.T)
            c_ok = lib.function("check_parameters")(lib.ptr(p)) == s.status["OK"]
            try:
                s.with_parameters(standard=p)
                py_ok = True
            except ValueError:
                py_ok = False
            assert c_ok == py_ok == ok, (low, c_ok, py_ok)


def test_bound_mechanisms_from_threads_equal_serial() -> None:
    """Two bindings of one library used from four threads at once give their own serial results."""
    base = mech("fivebar_runtime")
    ms = [base.with_parameters(me=0.2 + 0.3 * k) for k in range(2)]
    Q, dQ, TAU, FE = states(base, 50, seed=55)
    serial = [m.forward_batch("lda", Q, dQ, TAU, FE) for m in ms]
    got: dict[int, list[np.ndarray]] = {}

    def work(k: int) -> None:
        got[k] = [np.array([ms[k % 2].forward("lda", Q[i], dQ[i], TAU[i], FE[i]) for i in range(50)])
                  for _ in range(5)]

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for k in range(4):
        for run in got[k]:
            assert np.array_equal(run, serial[k % 2])
    assert not np.array_equal(serial[0], serial[1])


def _all_variant(name: str, folder) -> object:
    """The shipped recipe ``name`` with ``runtime_parameters = "all"``, as a file in ``folder``."""
    from dyncodegen.recipe import recipe_dir

    text = (recipe_dir() / f"{name}.toml").read_text()
    path = folder / f"{name}_all.toml"
    path.write_text(text.replace(f'name = "{name}"', f'name = "{name}_all"\nruntime_parameters = "all"', 1))
    return load_recipe(path)


GEOMETRY = {"rrr3": {"Rb": 0.41, "Rp": 0.13, "l1": 0.27, "l2": 0.24, "m1": 0.7, "Ip": 0.02},
            "rrr3_elastic": {"Rb": 0.41, "l1": 0.27, "c": 2.0e4, "d": 3.0},
            "triglide": {"Rb": 0.33, "Rp": 0.09, "L": 0.43, "m_rod": 0.2}}


@pytest.mark.parametrize("name", list(GEOMETRY))
def test_all_on_a_platform_robot_equals_a_rebuilt_baked_one(name: str, tmp_path) -> None:
    """``"all"`` makes the platform robots' lengths runtime inputs too (their builders compute through
    ``mechanism.symmath``): the CasADi model with the geometry bound to other values equals the baked
    recipe rebuilt with them, function by function, at states around the new home pose."""
    from dyncodegen.codegen.model import recipe_model

    recipe = _all_variant(name, tmp_path)
    base = load_recipe(name)
    assert set(GEOMETRY[name]) <= set(recipe.runtime) and "n_ek" not in recipe.runtime
    values = {**base.parameters, **GEOMETRY[name]}
    for k, v in GEOMETRY[name].items():  # the values are new ones, not the recipe's
        assert v != base.parameters[k], k
    p = [values[n] for n in recipe.runtime]
    fa, fb = recipe_model(recipe).functions, recipe_model(load_recipe(name, GEOMETRY[name])).functions
    parts = base.build_parts(values)
    home, box = np.array(parts.home), np.array(parts.workspace)
    rng = np.random.default_rng(55)
    for _ in range(4):
        qi = home + 0.2 * (box[:, 1] - box[:, 0]) * rng.uniform(-1, 1, len(home))
        dqi = rng.normal(0.0, 0.3, len(home))
        qa, dqa = fa["assemble"].function(qi, dqi, p)[:2]
        qb, dqb = fb["assemble"].function(qi, dqi)[:2]
        assert np.abs(np.array(qa - qb)).max() < 1e-12 and np.abs(np.array(dqa - dqb)).max() < 1e-12
        fwd = fa["forward_lda"].function
        tau, fe = rng.normal(size=fwd.size1_in(2)), rng.normal(size=fwd.size1_in(3))
        for fn in ("forward_lda", "forward_scdd"):
            a = np.array(fa[fn].function(qa, dqa, tau, fe, p)[0])
            b = np.array(fb[fn].function(qb, dqb, tau, fe)[0])
            assert np.abs(a - b).max() <= 1e-10 * max(1.0, np.abs(b).max()), fn
        ya = np.array(fa["regressor"].function(qa, dqa, a, fe, p)[0])
        yb = np.array(fb["regressor"].function(qb, dqb, b, fe)[0])
        assert np.abs(ya - yb).max() <= 1e-10 * max(1.0, np.abs(yb).max())


def test_all_binds_geometry_and_moves_the_home_pose(tmp_path) -> None:
    """Compiled: the 3-RRR with every parameter at run time, bound to other lengths, has the home pose and
    workspace of that geometry and assembles there; arms too short to reach get the C's status."""
    from dyncodegen.runtime.mechanism import load_recipe_object

    m = load_recipe_object(_all_variant("rrr3", tmp_path))
    other = m.with_parameters(Rb=0.41, l1=0.27)
    parts = load_recipe("rrr3", {"Rb": 0.41, "l1": 0.27}).mechanism_parts()
    assert np.array_equal(other.home, parts.home) and np.array_equal(other.workspace, np.array(parts.workspace))
    q, _ = other.assemble(other.home, np.zeros(other.ni))
    assert other.closure_error(q) < 1e-12
    assert m.params["l1"] == load_recipe("rrr3").parameters["l1"]  # the original untouched
    short = m.with_parameters(l1=0.05, l2=0.05)  # arms that cannot reach the platform: the C says so
    with pytest.raises(AssemblyError, match="the closure has no solution"):
        short.assemble(short.home, np.zeros(short.ni))
