"""A C-only consumer of the committed generated code, the way a controller uses it.

``tests/c/main.c`` includes both generated headers, links both models' committed ``.c``
files into one program (so the prefixes must keep every symbol apart), calls every public
function with caller-owned work arrays, compares against values the Python API computed
(written here into ``expected.h``) and checks the error paths. It also runs the simulator
(``<p>_simulate``) the way a controller would, with options from ``<p>_sim_options_default`` and
its own work array: the recorded rows against ``Mechanism.simulate`` with the same arguments (the
same C through cffi, so this checks the stand-alone API, strides and layout), the tree-state SCDD
with Baumgarte against the L-D'A run (another method), resuming, bad arguments, and a run that
stops part way. It is built twice: with ``-Werror -pedantic`` at ``-O2``, and with
AddressSanitizer + UndefinedBehaviorSanitizer.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import warnings
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np
import pytest

import dyncodegen.errors
import dyncodegen.runtime
import dyncodegen.runtime.simulation

pytestmark = [pytest.mark.slow]

REPO = Path(__file__).resolve().parents[2]
MAIN_C = REPO / "tests" / "c" / "main.c"
MODELS = ("fivebar", "fivebar_elastic")
BASE_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2")
SAN_FLAGS = ("-fsanitize=address,undefined", "-fno-omit-frame-pointer", "-g")
TAU = np.array([1.0, -0.5])
F_EXT = np.array([0.3, -0.2])
# Simulation runs main.c repeats: SIM_STEPS steps of SIM_DT from state A at rest, a row every SIM_EVERY.
SIM_DT = {"fivebar": 1e-4, "fivebar_elastic": 2e-5}
SIM_STEPS, SIM_EVERY = 200, 50
# A run that stops: TAU until step SIM_FAIL_FROM, then SIM_FLING N m on both drives, which throws the
# arms out of the workspace within a few steps (rigid: a non-finite acceleration; elastic: no assembly).
SIM_FAIL_FROM, SIM_FLING, SIM_FAIL_EVERY = 120, 1e8, 10
SIM_NOCONV_PASSES = 5  # too few for the lagged loop's plain fixed point at state A (it stops)

Mechanism = dyncodegen.runtime.Mechanism
Expected = dict[str, np.ndarray | float | int | list[str]]


def _gcc() -> str:
    """Plain gcc, as a controller build would use it."""
    gcc = shutil.which("gcc")
    assert gcc is not None, "gcc is not on PATH: the C consumer test needs it"
    return gcc


def _states(m: Mechanism) -> tuple[list[float], list[float], list[float], list[float]]:
    """Independent coordinates and rates of the two test states A and B of a model."""
    if m.ne:
        return ([2.0, 1e-5, 1.1, -2e-5], [0.3, 1e-3, -0.2, -2e-3],
                [2.2, -3e-5, 0.9, 1e-5], [-0.4, 2e-3, 0.5, 1e-3])
    return [2.0, 1.1], [0.3, -0.2], [2.2, 0.9], [-0.4, 0.5]


def _singular_q(m: Mechanism) -> np.ndarray:
    """A closed configuration in a type-II singularity: both elbows at (0, l1 sin qa1), both
    lower arms pointing straight up along the same line, so the two closure rows coincide."""
    p = m.params
    qa1 = math.acos(p["a"] / p["l1"])  # -a + l1 cos qa1 = 0 = a + l1 cos qa2
    qa2 = math.pi - qa1
    up = math.pi / 2.0
    q = dict(qa_1=qa1, qp_1=up - qa1, qa_2=qa2, qp_2=up - qa2, qe_1=0.0, qe_2=0.0)
    return np.array([q[c] for c in m.coordinates])


def _no_assembly_q_ind(m: Mechanism) -> list[float]:
    """Independent coordinates whose elbows are farther than 2*l2 apart (no closure).

    With the baked parameters 2a + 2l1 == 2l2, so the rigid arms reach exactly 2*l2 when
    stretched out (qa = pi, 0): margin 0, which is not > 0. The elastic model adds a 1 mm
    lateral deflection at each elbow, which pulls them beyond 2*l2.
    """
    if m.ne:
        return [math.pi, 1e-3, 0.0, 1e-3]
    return [math.pi, 0.0]


def expected_values(m: Mechanism) -> Expected:
    """Everything main.c compares against, computed with the Python API (state A and B)."""
    qi_a, dqi_a, qi_b, dqi_b = _states(m)
    q, dq = m.assemble(qi_a, dqi_a)
    q_b, dq_b = m.assemble(qi_b, dqi_b)
    tau_b, f_b = np.array([-0.7, 0.4]), np.array([-0.1, 0.5])
    out: Expected = {"Q_IND": np.array(qi_a), "DQ_IND": np.array(dqi_a),
                     "Q_IND_B": np.array(qi_b), "DQ_IND_B": np.array(dqi_b),
                     "TAU": TAU, "F_EXT": F_EXT, "TAU_B": tau_b, "F_EXT_B": f_b,
                     "Q": q, "DQ": dq, "Q_B": q_b, "DQ_B": dq_b}
    Q, dQ = np.vstack([q, q_b]), np.vstack([dq, dq_b])
    TAUS, FS = np.vstack([TAU, tau_b]), np.vstack([F_EXT, f_b])
    for meth in ("lda", "scdd"):
        M = meth.upper()
        ddq, fc = m.forward(meth, q, dq, TAU, F_EXT, return_forces=True)
        out[f"DDQ_{M}"], out[f"FCUT_{M}"] = ddq, fc
        out[f"DDQ_{M}_NOF"] = m.forward(meth, q, dq, TAU)
        bddq, bfc = m.forward_batch(meth, Q, dQ, TAUS, FS, return_forces=True)
        out[f"BATCH_DDQ_{M}"], out[f"BATCH_FCUT_{M}"] = bddq.ravel(), bfc.ravel()
    ddq_a = np.asarray(out["DDQ_LDA"])
    ddq_b = np.asarray(out["BATCH_DDQ_LDA"])[m.nq:]
    tau_inv, res = m.inverse(q, dq, ddq_a, F_EXT, return_residual=True)
    tau_inv_b, res_b = m.inverse(q_b, dq_b, ddq_b, f_b, return_residual=True)
    out["TAU_INV"], out["TAU_INV_B"] = tau_inv, tau_inv_b
    if m.ne:
        out["RESIDUAL"], out["RESIDUAL_B"] = res, res_b
        # The residual is round-off around zero: compare it on the scale of the elastic
        # rows' generalized forces (stiffness times the largest deflection).
        out["RESIDUAL_SCALE"] = np.array([m.params["c"] * max(abs(qi_a[1]), abs(qi_a[3]))])
    bad = ddq_a.copy()
    bad[m.coordinates.index("qp_1")] += 1.0
    out["DDQ_BAD"] = bad
    out["CLOSURE_ERR"] = np.array([m.closure_error(q)])
    out["CLOSURE_ERR_B"] = np.array([m.closure_error(q_b)])
    out["LENGTH_SCALE"] = np.array([m.params["l1"]])  # closure errors are round-off too
    out["MC"] = m.mass_matrix(q).ravel(order="F")
    out["MC_B"] = m.mass_matrix(q_b).ravel(order="F")
    out["ENERGY"] = np.array(m.energy(q, dq))
    out["ENERGY_B"] = np.array(m.energy(q_b, dq_b))
    out["NO_ASSEMBLY_Q_IND"] = np.array(_no_assembly_q_ind(m))
    sq = _singular_q(m)
    out["SINGULAR_Q"] = sq
    out["SINGULAR_Q_IND"] = np.array([sq[m.coordinates.index(c)] for c in m.independent])
    committed = json.loads((REPO / "generated" / m.name / f"{m.name}.json").read_text())
    out["WORK_SIZE"] = int(committed["work_size"])  # the committed description of the committed C
    out["PY_WORK_SIZE"] = int(m.description["work_size"])  # today's generator (informational)
    out["STATUS_DOC"] = [s["doc"] for s in sorted(m.description["statuses"], key=lambda s: s["code"])]
    out.update(simulation_values(m, qi_a))
    return out


def _scales(rows: np.ndarray) -> np.ndarray:
    """Per coordinate, the largest magnitude a recorded column reaches (1 where it stays zero):
    recorded states are compared relative to it, so a coordinate passing through zero, or a
    deflection of 1e-5 m next to angles of 2 rad, is held to the same relative accuracy."""
    s = np.abs(rows).max(axis=0)
    return np.where(s > 0.0, s, 1.0)


def _rows(res: dyncodegen.runtime.simulation.SimulationResult, key: str, forces: bool = False) -> Expected:
    """Recorded rows of a run (row-major, as the C writes them) and their column scales."""
    out: Expected = {f"{key}_Q": res.q.ravel(), f"{key}_DQ": res.dq.ravel(),
                     f"{key}_Q_SCALE": _scales(res.q), f"{key}_DQ_SCALE": _scales(res.dq)}
    if forces:
        assert res.f_cut is not None
        out[f"{key}_F"], out[f"{key}_F_SCALE"] = res.f_cut.ravel(), _scales(res.f_cut)
    return out


def simulation_values(m: Mechanism, q_ind: list[float]) -> Expected:
    """The runs main.c repeats through <p>_simulate, computed by Mechanism.simulate (the same C,
    called through cffi): from state A's independent coordinates at rest under constant TAU, and
    two torque tables (a smooth one with F_EXT; one that flings the arms from step SIM_FAIL_FROM on
    so the run stops), all with the arguments main.c passes."""
    dt, n, every = SIM_DT[m.name], SIM_STEPS, SIM_EVERY
    t_end, zero = n * dt, np.zeros(m.ni)
    gains = (dyncodegen.runtime.simulation.BAUMGARTE_RATE / dt,) * 2  # the Python default, passed explicitly
    out: Expected = {"SIM_DT": np.array([dt]), "SIM_STEPS": n, "SIM_EVERY": every, "SIM_ROWS": n // every + 1,
                     "SIM_BAUMGARTE": np.array(gains)}
    run = m.simulate
    out.update(_rows(run("lda", q_ind, zero, TAU, t_end, dt, record_every=every, record_forces=True), "SIM_LDA",
                     forces=True))
    out.update(_rows(run("scdd", q_ind, zero, TAU, t_end, dt, record_every=every, state="tree",
                         baumgarte=gains), "SIM_SCDD"))
    lagged = run("scdd_lagged", q_ind, zero, TAU, t_end, dt, record_every=every, state="tree", project=True,
                 lag="newton")
    out.update(_rows(lagged, "SIM_LAGGED"))
    assert lagged.lag_passes is not None
    out["SIM_LAGGED_PASSES"] = lagged.lag_passes
    out.update(_rows(run("lda", q_ind, zero, TAU, t_end, dt, record_every=every, integrator="imex_euler"),
                     "SIM_IMEX"))
    k = np.arange(n)[:, None]
    table = TAU + np.hstack([0.3 * np.sin(0.05 * k), 0.2 * np.cos(0.03 * k)])  # every row differs
    out["SIM_TABLE"] = table.ravel()
    out.update(_rows(run("lda", q_ind, zero, table, t_end, dt, record_every=every, f_ext=F_EXT, record_forces=True),
                     "SIM_TABLE", forces=True))
    fling = np.tile(TAU, (n, 1))
    fling[SIM_FAIL_FROM:] = SIM_FLING
    with pytest.raises(dyncodegen.errors.SimulationError) as stop:
        run("lda", q_ind, zero, fling, t_end, dt, record_every=SIM_FAIL_EVERY, record_forces=True)
    err = stop.value
    assert SIM_FAIL_FROM <= err.step < n and err.partial is not None
    out["SIM_FAIL_TABLE"], out["SIM_FAIL_FROM"] = fling.ravel(), SIM_FAIL_FROM
    out["SIM_FAIL_EVERY"], out["SIM_FAIL_STATUS"], out["SIM_FAIL_STEP"] = SIM_FAIL_EVERY, err.status, err.step
    out["SIM_FAIL_ROWS"] = len(err.partial.t)  # rows recorded at steps before the failing one
    out.update(_rows(err.partial, "SIM_FAIL", forces=True))
    with pytest.raises(dyncodegen.errors.SimulationError) as stop:  # the plain fixed point needs more passes
        run("scdd_lagged", q_ind, zero, TAU, t_end, dt, record_every=every, state="tree", project=False,
            lag="fixed_point", lag_max_iter=SIM_NOCONV_PASSES)
    out["SIM_NOCONV_PASSES"], out["SIM_NOCONV_STATUS"] = SIM_NOCONV_PASSES, stop.value.status
    out["SIM_NOCONV_STEP"] = stop.value.step
    return out


def _c_double(x: float) -> str:
    """A double literal with 17 significant digits (round-trips exactly)."""
    assert math.isfinite(x), f"non-finite expected value {x}"
    return f"{x:.17g}"


def _c_string(s: str) -> str:
    """A C string literal."""
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def render_expected(values: Mapping[str, Expected]) -> str:
    """The text of expected.h: one ``static const double`` array per value and model."""
    lines = ["/* expected.h -- written by tests/codegen/test_c_consumer.py from the Python API. */",
             "#ifndef EXPECTED_H", "#define EXPECTED_H", ""]
    for model, vals in values.items():
        pre = {"fivebar": "FB", "fivebar_elastic": "FE"}[model]
        lines.append(f"/* {model} */")
        for key, v in vals.items():
            if isinstance(v, int):
                lines.append(f"#define {pre}_{key} {v}")
            elif isinstance(v, list):
                body = ", ".join(_c_string(s) for s in v)
                lines.append(f"static const char *const {pre}_{key}[{len(v)}] = {{{body}}};")
            else:
                a = np.atleast_1d(np.asarray(v, dtype=float)).ravel()
                body = ", ".join(_c_double(float(x)) for x in a)
                lines.append(f"static const double {pre}_{key}[{a.size}] = {{{body}}};")
        lines.append("")
    lines += ["#endif /* EXPECTED_H */", ""]
    return "\n".join(lines)


@pytest.fixture(scope="module")
def expected(fivebar: Mechanism, fivebar_elastic: Mechanism) -> dict[str, Expected]:
    """Expected values of both models, computed once for both builds."""
    return {"fivebar": expected_values(fivebar), "fivebar_elastic": expected_values(fivebar_elastic)}


def _sources() -> list[str]:
    """The committed generated C of both models."""
    files: list[str] = []
    for name in MODELS:
        found = sorted((REPO / "generated" / name).glob("*.c"))
        assert found, f"no committed C in generated/{name}/"
        files += [str(p) for p in found]
    return files


def _run(cmd: Iterable[str], env: Mapping[str, str] | None = None,
         timeout: float = 900) -> subprocess.CompletedProcess[str]:
    """Run a command, capturing its output as text."""
    return subprocess.run(list(cmd), capture_output=True, text=True, env=None if env is None else dict(env),
                          timeout=timeout)


def build_and_run(tmp: Path, expected: Mapping[str, Expected], extra: tuple[str, ...] = (),
                  env: Mapping[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    """Write expected.h into tmp, compile main.c with both models into one program, run it."""
    (tmp / "expected.h").write_text(render_expected(expected))
    exe = tmp / "c_consumer"
    inc = [f"-I{tmp}"] + [f"-I{REPO / 'generated' / n}" for n in MODELS]
    cmd = [_gcc(), *BASE_FLAGS, *extra, *inc, str(MAIN_C), *_sources(), "-o", str(exe), "-lm"]
    comp = _run(cmd)
    assert comp.returncode == 0, f"compiling failed:\n$ {' '.join(cmd)}\n{comp.stdout}{comp.stderr}"
    return _run([str(exe)], env=env)


def _assert_passed(proc: subprocess.CompletedProcess[str]) -> None:
    out = f"--- stdout ---\n{proc.stdout}\n--- stderr ---\n{proc.stderr}"
    assert proc.returncode == 0, f"c_consumer exited with {proc.returncode}\n{out}"
    assert not [ln for ln in proc.stdout.splitlines() if ln.startswith("FAIL")], out
    assert "runtime error" not in proc.stderr, out  # UBSan reports
    assert "ALL CHECKS PASSED" in proc.stdout, out
    notes = [ln for ln in proc.stdout.splitlines() if ln.startswith("INFO")]
    if notes:  # stale-output hints: visible, not failures
        warnings.warn("c_consumer:\n" + "\n".join(notes), stacklevel=2)


def test_c_consumer(tmp_path: Path, expected: dict[str, Expected]) -> None:
    """Strict build (-Werror -pedantic -O2): every check of main.c passes."""
    _assert_passed(build_and_run(tmp_path, expected))


def test_c_consumer_with_the_cffi_builds_flags(tmp_path: Path, expected: dict[str, Expected]) -> None:
    """Built with the flags of the cffi build the expected values came from (-O3 -march=native
    -ffp-contract=fast ...), the same C gives the same numbers: every comparison with Python is exact
    (RTOL = 0), so no tolerance can hide a difference."""
    from dyncodegen.codegen.build import FLAGS

    _assert_passed(build_and_run(tmp_path, expected, (*FLAGS, "-DRTOL=0.0")))


def _sanitizer_missing(tmp: Path) -> str | None:
    """Why the sanitizer runtime cannot be used here, or None when it can."""
    src = tmp / "trivial.c"
    src.write_text("#include <stdio.h>\nint main(void) { puts(\"ok\"); return 0; }\n")
    exe = tmp / "trivial"
    comp = _run([_gcc(), *SAN_FLAGS, str(src), "-o", str(exe)])
    if comp.returncode != 0:
        return f"gcc cannot build with {' '.join(SAN_FLAGS)}: {comp.stderr.strip()}"
    run = _run([str(exe)])
    if run.returncode != 0:
        return f"the sanitizer runtime does not run here: {run.stderr.strip()}"
    return None


def test_c_consumer_sanitized(tmp_path: Path, expected: dict[str, Expected]) -> None:
    """Same program under ASan + UBSan: no out-of-bounds access of the work arrays, no UB."""
    why = _sanitizer_missing(tmp_path)
    if why is not None:
        pytest.skip(why)
    env = {**os.environ,
           "ASAN_OPTIONS": "detect_stack_use_after_return=1:strict_string_checks=1:abort_on_error=0",
           "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1"}
    _assert_passed(build_and_run(tmp_path, expected, SAN_FLAGS, env))
