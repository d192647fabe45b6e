"""The example controller of ``examples/c`` (docs/embedding.md): built with its own Makefile outside
the source tree, run, and checked against a controller and robot recomputed here.

The program runs computed-torque control of the rigid five-bar (reference acceleration plus PD, the
torques from ``fivebar_inverse``) against a robot simulated by ``fivebar_simulate`` (RK4, one step
per cycle, torques held). The test repeats the controller's law in Python by another route (the
torques as ``M_c (a - a0)`` from the mass matrix and the drives-off exact SCDD, not the
inverse) and the robot with another method and integrator (exact SCDD under scipy's DOP853 at tight
tolerance), then compares what the program printed: the largest tracking error, the last cycle's
measured state and its torques. With the exact model in the loop the tracking error is the zero-order
hold's (the torques are held for a cycle while the state moves on), first order in the period: the
recomputed loop at twice the rate halves it.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import dyncodegen.runtime

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "examples" / "c"
# controller.c's constants, repeated: the law is recomputed here, so a change there must come here too.
RATE, CYCLES, OMEGA = 1000.0, 500, 40.0
REF_C, REF_A, REF_W = np.array([2.0, 1.1]), np.array([0.2, -0.15]), np.array([2 * np.pi, 4 * np.pi])
NUMBER = r"[-+]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|nan|inf)"

Mechanism = dyncodegen.runtime.Mechanism


def _tools() -> str | None:
    """Why the example cannot be built here, or None."""
    if shutil.which("make") is None:
        return "make is not on PATH: the example is built with its Makefile"
    cc = os.environ.get("CC", "cc").split()[0]
    if shutil.which(cc) is None:
        return f"no C compiler: {cc!r} (make's CC) is not on PATH"
    return None


def _make(build: Path, *args: str) -> subprocess.CompletedProcess[str]:
    """make in examples/c with BUILD=build and the Makefile's own flags (none from the environment)."""
    env = {k: v for k, v in os.environ.items() if k not in ("CFLAGS", "LDFLAGS", "LDLIBS", "MAKEFLAGS", "GENERATED")}
    return subprocess.run(["make", "-C", str(EXAMPLE), f"BUILD={build}", *args], capture_output=True, text=True,
                          env=env, timeout=600)


def _values(out: str, label: str) -> np.ndarray:
    """The numbers after ``label`` on its line of the program's output."""
    line = re.search(rf"^\s*{re.escape(label)}(.*)$", out, re.MULTILINE)
    assert line is not None, f"no line {label!r} in the output:\n{out}"
    return np.array([float(x) for x in re.findall(NUMBER, line.group(1))])


def reference(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q_ref = C + A (1 - cos(W t)) and its first two derivatives, as controller.c has them."""
    return (REF_C + REF_A * (1 - np.cos(REF_W * t)), REF_A * REF_W * np.sin(REF_W * t),
            REF_A * REF_W**2 * np.cos(REF_W * t))


def control(m: Mechanism, t: float, q_ind: np.ndarray, dq_ind: np.ndarray) -> tuple[np.ndarray, float]:
    """The controller's law by another route: tau = M_c (a - a0), with a the reference's acceleration
    plus PD and a0 the drives-off accelerations (the five-bar's drives are its independent coordinates,
    so the projected dynamics read M_c a = tau + M_c a0). Returns tau and the largest error."""
    r, dr, ddr = reference(t)
    e = r - q_ind
    a = ddr + 2 * OMEGA * (dr - dq_ind) + OMEGA**2 * e
    q, dq = m.assemble(q_ind, dq_ind)
    ind = [m.coordinates.index(n) for n in m.independent]
    a0 = m.forward("scdd", q, dq, np.zeros(m.nu))[ind]
    return m.mass_matrix(q) @ (a - a0), float(np.abs(e).max())


class Loop(NamedTuple):
    """The recomputed loop's largest tracking error, and its last cycle's measurement and torques."""

    largest: float
    q_ind: np.ndarray
    dq_ind: np.ndarray
    tau: np.ndarray


def closed_loop(m: Mechanism, rate: float, cycles: int) -> Loop:
    """The example's loop with the robot integrated by DOP853 over exact SCDD, torques held."""
    q_ind, dq_ind, largest = REF_C.copy(), np.zeros(m.ni), 0.0
    for k in range(cycles):
        meas_q, meas_dq = q_ind, dq_ind
        tau, err = control(m, k / rate, meas_q, meas_dq)
        largest = max(largest, err)
        run = solve_ivp(m.ode("scdd", tau), (0.0, 1.0 / rate), np.concatenate([q_ind, dq_ind]), method="DOP853",
                        rtol=1e-13, atol=1e-13)
        assert run.success, run.message
        q_ind, dq_ind = run.y[: m.ni, -1], run.y[m.ni:, -1]
    return Loop(largest, meas_q, meas_dq, tau)


@dataclass
class Example:
    """One build of the example: make's result, the program's, and what make clean left."""

    make: subprocess.CompletedProcess[str]
    touched: list[str]  # names in examples/c that the build added or removed
    run: subprocess.CompletedProcess[str]
    left: list[str]  # the build folder after make clean


@pytest.fixture(scope="module")
def example(tmp_path_factory: pytest.TempPathFactory) -> Example:
    """Build into a temporary folder (which holds two files of someone else's), run, make clean."""
    why = _tools()
    if why is not None:
        pytest.skip(why)
    build = tmp_path_factory.mktemp("example_c")
    (build / "mine.txt").write_text("not the Makefile's\n")
    (build / "mine.o").write_text("not the Makefile's either\n")
    before = {p.name for p in EXAMPLE.iterdir()}
    made = _make(build)
    touched = sorted(before ^ {p.name for p in EXAMPLE.iterdir()})
    if made.returncode != 0:
        return Example(made, touched, made, [])
    run = subprocess.run([str(build / "controller")], capture_output=True, text=True, timeout=60)
    cleaned = _make(build, "clean")
    assert cleaned.returncode == 0, f"make clean failed:\n{cleaned.stdout}{cleaned.stderr}"
    return Example(made, touched, run, sorted(p.name for p in build.iterdir()))


@pytest.fixture(scope="module")
def output(example: Example) -> str:
    """What the program printed, once it built without a warning and exited with 0."""
    assert example.make.returncode == 0, f"make failed:\n{example.make.stdout}{example.make.stderr}"
    assert example.run.returncode == 0, \
        f"controller exited with {example.run.returncode}:\n{example.run.stdout}{example.run.stderr}"
    assert example.run.stderr == "", example.run.stderr
    return example.run.stdout


def test_builds_cleanly_outside_the_tree(example: Example) -> None:
    """-std=c99 -O2 -Wall -Wextra -Werror, no warning; nothing added to or removed from examples/c."""
    assert example.make.returncode == 0, f"make failed:\n{example.make.stdout}{example.make.stderr}"
    assert "warning" not in example.make.stderr.lower(), example.make.stderr
    assert "-std=c99 -O2 -Wall -Wextra -Werror" in example.make.stdout and "-lm" in example.make.stdout
    assert example.touched == [], f"make BUILD=... changed examples/c: {example.touched}"


def test_clean_removes_only_what_it_built(example: Example) -> None:
    assert example.left == ["mine.o", "mine.txt"]


@pytest.fixture(scope="module")
def loop(fivebar: Mechanism) -> Loop:
    """The recomputed loop at the example's rate."""
    return closed_loop(fivebar, RATE, CYCLES)


def test_tracks_like_the_recomputed_loop(output: str, loop: Loop) -> None:
    """Cycle count, largest error, last state and torques agree with the loop recomputed here; the
    error is small (the hold's, about 1e-4 rad at 1 kHz) but far above the agreement, so a wrong
    gain, sign, index or reference in controller.c shows."""
    assert _values(output, "cycles:")[0] == CYCLES
    largest = _values(output, "largest tracking error:")[0]
    assert 1e-5 < largest < 2e-4, output
    assert abs(largest - loop.largest) < 1e-10, (largest, loop.largest)
    assert _values(output, "last cycle: t =")[0] == pytest.approx((CYCLES - 1) / RATE, rel=1e-15)
    np.testing.assert_allclose(_values(output, "q_ind  ="), loop.q_ind, rtol=0, atol=1e-10)
    np.testing.assert_allclose(_values(output, "dq_ind ="), loop.dq_ind, rtol=0, atol=1e-10)
    np.testing.assert_allclose(_values(output, "tau    ="), loop.tau, rtol=1e-9)


def test_last_torques_are_the_law_at_the_printed_state(output: str, fivebar: Mechanism) -> None:
    """At the state the program printed, its torques are the law's (recomputed via the mass matrix),
    and the forward dynamics (exact SCDD) turn them into the law's drive accelerations."""
    q_ind, dq_ind, tau = (_values(output, s) for s in ("q_ind  =", "dq_ind =", "tau    ="))
    t = _values(output, "last cycle: t =")[0]
    want, _ = control(fivebar, t, q_ind, dq_ind)
    np.testing.assert_allclose(tau, want, rtol=1e-11, atol=1e-12)
    r, dr, ddr = reference(t)
    a = ddr + 2 * OMEGA * (dr - dq_ind) + OMEGA**2 * (r - q_ind)
    q, dq = fivebar.assemble(q_ind, dq_ind)
    ind = [fivebar.coordinates.index(n) for n in fivebar.independent]
    np.testing.assert_allclose(fivebar.forward("scdd", q, dq, tau)[ind], a, rtol=1e-11, atol=1e-11)


def test_the_error_is_the_hold_first_order_in_the_period(loop: Loop, fivebar: Mechanism) -> None:
    """Twice the rate, half the error: what limits the tracking is the zero-order hold, not the model."""
    at_1k = loop.largest
    at_2k = closed_loop(fivebar, 2 * RATE, 2 * CYCLES).largest
    assert 1.9 < at_1k / at_2k < 2.1, (at_1k, at_2k)
