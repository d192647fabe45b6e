"""Simulation runs whose size is checked before they start, that run in resumable pieces, and that
stop on Ctrl-C with what they recorded."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import dyncodegen.runtime.simulation as sim

Q0 = [2.0, 0.0, 1.1, 0.0]


def _hold(m, q_ind) -> np.ndarray:
    q, dq = m.assemble(q_ind, np.zeros(m.ni))
    return m.inverse(q, dq, np.zeros(m.nq))


def _fields(res) -> list[np.ndarray]:
    return [a for a in (res.t, res.q, res.dq, res.closure_error, res.f_cut, res.lag_passes, res.lag_change)
            if a is not None]


def _same(a, b) -> bool:
    return all(np.array_equal(x, y) for x, y in zip(_fields(a), _fields(b), strict=True))


@pytest.mark.parametrize("method", ["lda", "scdd", "scdd_lagged", "kkt"])
@pytest.mark.parametrize("every", [1, 7, 1000])
def test_pieces_equal_one_call(fivebar_elastic, monkeypatch: pytest.MonkeyPatch, method: str, every: int) -> None:
    """Cut into pieces of a few steps (at and between recorded steps), a run equals one C call byte for
    byte, cut forces and the lag record included, with a torque table that changes every step."""
    m = fivebar_elastic
    n = 120
    tau = _hold(m, Q0) + 0.05 * np.sin(np.arange(n)[:, None] * [0.3, 0.7])
    kw = {"record_every": every, "record_forces": True}
    monkeypatch.setattr(sim, "FIRST_PIECE", 10**9)
    one = m.simulate(method, Q0, np.zeros(4), tau, n * 1e-5, 1e-5, **kw)
    monkeypatch.setattr(sim, "FIRST_PIECE", 3)
    monkeypatch.setattr(sim, "PIECE_SECONDS", 1e-12)  # then pieces of one step
    pieces = m.simulate(method, Q0, np.zeros(4), tau, n * 1e-5, 1e-5, **kw)
    assert len(one.t) == n // every + 1
    assert _same(one, pieces)
    chunks = list(m.simulate_chunks(method, Q0, np.zeros(4), tau, n * 1e-5, 1e-5, chunk_steps=every * 5
                                    if every < n else 50, **kw))
    joined = [np.concatenate(v) for v in zip(*[_fields(c) for c in chunks], strict=True)]
    assert all(np.array_equal(x, y) for x, y in zip(_fields(one), joined, strict=True))


def test_chunks_arguments(fivebar) -> None:
    tau = _hold(fivebar, [2.0, 1.1])
    with pytest.raises(ValueError, match="chunk_steps: must be a multiple of record_every = 3"):
        fivebar.simulate_chunks("lda", [2.0, 1.1], [0, 0], tau, 0.01, 1e-4, chunk_steps=10, record_every=3)
    with pytest.raises(ValueError, match="chunk_steps: must be a whole number"):
        fivebar.simulate_chunks("lda", [2.0, 1.1], [0, 0], tau, 0.01, 1e-4, chunk_steps=0)
    chunks = list(fivebar.simulate_chunks("lda", [2.0, 1.1], [0, 0], tau, 0.01, 1e-4, chunk_steps=30))
    assert [len(c.t) for c in chunks] == [30, 30, 30, 11]
    assert chunks[1].t[0] == pytest.approx(30 * 1e-4) and chunks[-1].t[-1] == pytest.approx(0.01)


def test_output_size_is_checked_before_the_run(fivebar) -> None:
    """1e12 steps would need terabytes: refused at once, naming the size and the ways out."""
    tau = _hold(fivebar, [2.0, 1.1])
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=r"would take 72.8 TiB \(1,000,000,000,001 rows of 80 bytes\), more than "
                       r"max_bytes = [^;]*; record fewer rows .*simulate_chunks.*max_bytes"):
        fivebar.simulate("lda", [2.0, 1.1], [0, 0], tau, 1e8, 1e-4)
    with pytest.raises(ValueError, match=r"more than max_bytes = 1 KiB"):
        fivebar.simulate("lda", [2.0, 1.1], [0, 0], tau, 0.01, 1e-4, max_bytes=1024)
    with pytest.raises(ValueError, match="max_bytes: expected a positive number"):
        fivebar.simulate("lda", [2.0, 1.1], [0, 0], tau, 0.01, 1e-4, max_bytes=-1)
    assert time.perf_counter() - t0 < 5.0  # no allocation was attempted (a coarse bound, not a timing)
    assert sim.default_max_bytes() <= sim.MAX_BYTES
    # the same run recorded sparsely fits
    res = fivebar.simulate("lda", [2.0, 1.1], [0, 0], tau, 0.01, 1e-4, max_bytes=1024, record_every=100)
    assert len(res.t) == 2


def test_huge_record_every_records_the_start(fivebar) -> None:
    """record_every = 2**70 (more than a C size_t holds) records the start only, like any value > steps."""
    tau = _hold(fivebar, [2.0, 1.1])
    res = fivebar.simulate("lda", [2.0, 1.1], [0, 0], tau, 0.01, 1e-4, record_every=2**70)
    ref = fivebar.simulate("lda", [2.0, 1.1], [0, 0], tau, 0.01, 1e-4, record_every=101)
    assert len(res.t) == 1 and np.array_equal(res.q, ref.q)


@pytest.mark.parametrize("arg", ["tau", "f_ext"])
def test_nan_in_constant_inputs_is_named(fivebar, arg: str) -> None:
    tau = _hold(fivebar, [2.0, 1.1])
    kw = {"tau": tau, "f_ext": None}
    kw[arg] = np.array([0.0, np.nan])
    with pytest.raises(ValueError, match=f"^{arg}: .*NaN"):
        fivebar.simulate("lda", [2.0, 1.1], [0, 0], kw["tau"], 0.01, 1e-4, f_ext=kw["f_ext"])


def test_interrupt_between_pieces_keeps_the_rows(fivebar) -> None:
    """A KeyboardInterrupt between pieces (here from the progress callback) carries the rows so far."""
    tau = _hold(fivebar, [2.0, 1.1])
    ref = fivebar.simulate("lda", [2.0, 1.1], [0, 0], tau, 0.1, 1e-4, record_every=10)
    calls = []

    def stop(done: float, total: float) -> None:
        calls.append(done)
        if len(calls) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt) as exc:
        fivebar.simulate("lda", [2.0, 1.1], [0, 0], tau, 0.1, 1e-4, record_every=10, progress=stop)
    part = exc.value.partial
    rows = int(round(calls[-1] / 1e-3)) + 1
    assert len(part.t) == rows and np.array_equal(part.q, ref.q[:rows])


LONG_RUN = """
import signal, sys, time
import numpy as np
import dyncodegen as dc
# Python's own Ctrl-C handler, as in a terminal (a shell's background job starts with SIGINT ignored)
signal.signal(signal.SIGINT, signal.default_int_handler)
m = dc.load("fivebar")
q, dq = m.assemble([-2.0, -1.1], [0.0] * 2)
tau = m.inverse(q, dq, np.zeros(m.nq))  # a stable hanging pose: a swing that would go on for minutes
print("start", flush=True)
t0 = time.perf_counter()
try:
    m.simulate("lda", [-2.0, -1.1], [0.1, -0.1], tau, 1e4, 1e-4, record_every=1000)
except KeyboardInterrupt as exc:
    print(f"interrupted after {time.perf_counter() - t0:.2f} s with {len(exc.partial.t)} rows", flush=True)
    sys.exit(3)
print("finished")
"""


def test_ctrl_c_stops_a_long_run() -> None:
    """SIGINT during a run of 1e8 steps (minutes of C) stops it within about a second."""
    proc = subprocess.Popen([sys.executable, "-c", LONG_RUN], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=os.environ.copy())
    assert proc.stdout is not None
    assert proc.stdout.readline().strip() == "start"
    time.sleep(1.0)
    sent = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    waited = time.perf_counter() - sent
    assert proc.returncode == 3, err
    assert "interrupted after" in out and " rows" in out and not out.endswith(" 0 rows\n")
    assert waited < 10.0, f"the run took {waited:.1f} s to stop"  # generous: a loaded CI machine


@pytest.mark.parametrize("every", [1, 3])
def test_a_failing_run_in_pieces_fails_like_one_call(fivebar_elastic, monkeypatch: pytest.MonkeyPatch,
                                                     every: int) -> None:
    """A run flung out of its workspace part way stops at the same step with the same partial rows,
    in one C call or in pieces of one step."""
    from dyncodegen.errors import SimulationError

    m = fivebar_elastic
    n = 150
    tau = np.tile(_hold(m, Q0), (n, 1))
    tau[100:] = 1e8
    kw = {"record_every": every, "record_forces": True}

    def stop() -> SimulationError:
        with pytest.raises(SimulationError) as exc:
            m.simulate("lda", Q0, np.zeros(4), tau, n * 2e-5, 2e-5, **kw)
        return exc.value

    monkeypatch.setattr(sim, "FIRST_PIECE", 10**9)
    one = stop()
    monkeypatch.setattr(sim, "FIRST_PIECE", 1)
    monkeypatch.setattr(sim, "PIECE_SECONDS", 1e-12)
    pieces = stop()
    assert one.step == pieces.step and 100 <= one.step < n and one.status == pieces.status
    assert len(one.partial.t) > 0 and _same(one.partial, pieces.partial)
