"""Threads: calls on one shared Mechanism from several threads give bit for bit the serial results,
and builds from several threads of one process neither fail nor disturb the process.

cffi releases the GIL during a C call, so these calls really run at once; with one work array per
Mechanism (the old design) four threads of forward_batch got hundreds of wrong rows per run.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from collections.abc import Callable
from pathlib import Path

import numpy as np

from helpers import states

THREADS = 4
ROUNDS = 40  # calls of each public method per thread
BATCH = 512  # states per forward_batch call


def _calls(m, seed: int = 0) -> list[tuple[str, Callable[[], object]]]:
    """Every public method of the Python API, each on its own inputs (deterministic)."""
    Q, dQ, TAU, FE = states(m, 16, seed)
    q, dq, tau, fe = Q[0], dQ[0], TAU[0], FE[0]
    ind = [m.coordinates.index(n) for n in m.independent]
    ddq = m.forward("lda", q, dq, tau, fe)
    # batches long enough that the C calls of different threads overlap (cffi releases the GIL)
    QB, dQB, TAUB, FEB = (np.tile(a, (BATCH // len(a), 1)) for a in (Q, dQ, TAU, FE))
    ddQB = m.forward_batch("lda", QB, dQB, TAUB, FEB)
    calls: list[tuple[str, Callable[[], object]]] = [
        ("assemble", lambda: m.assemble(Q[3][ind], dQ[3][ind])),
        ("assemble_batch", lambda: m.assemble_batch(QB[:, ind], dQB[:, ind])),
        ("regressor", lambda: m.regressor(q, dq, ddq, fe)),
        ("regressor_batch", lambda: m.regressor_batch(QB, dQB, ddQB, FEB)),
        ("inverse", lambda: m.inverse(q, dq, ddq, fe, return_residual=True)),
        ("closure_error", lambda: m.closure_error(Q[5])),
        ("mass_matrix", lambda: m.mass_matrix(Q[6])),
        ("conditioning", lambda: list(m.conditioning(Q[8]).values())),
        ("conditioning_batch", lambda: list(m.conditioning_batch(QB).values())),
        ("simulate_kkt", lambda: m.simulate("kkt", m.home, np.zeros(m.ni), tau, 2e-4, 1e-5,
                                            record_conditioning=True).conditioning),
        ("energy", lambda: m.energy(Q[7], dQ[7])),
        ("lag_matrix", lambda: m.lag_matrix(q, dq, tau, fe)),
        ("simulate", lambda: m.simulate("lda", m.home, np.zeros(m.ni), tau, 2e-4, 1e-5, record_every=5).q),
        ("simulate_tree", lambda: m.simulate("scdd", m.home, np.zeros(m.ni), tau, 2e-4, 1e-5).dq),
        ("simulate_chunks", lambda: [c.q for c in m.simulate_chunks("lda", m.home, np.zeros(m.ni), tau, 2e-4, 1e-5,
                                                                    chunk_steps=6)]),
        ("equilibrium", lambda: m.equilibrium(tau, m.home)),
        ("ode", lambda: m.ode("lda", tau, fe)(0.0, np.concatenate([Q[4][ind], dQ[4][ind]]))),
        ("forward casadi", lambda: m.forward("scdd", Q[2], dQ[2], TAU[2], FE[2], backend="casadi")),
    ]
    for meth in m.methods:
        extra = {"ddq_lagged": ddq[ind]} if meth == "scdd_lagged" else {}
        xtra_b = {"DDQ_LAGGED": np.tile(ddq[ind], (BATCH, 1))} if meth == "scdd_lagged" else {}
        calls.append((f"forward {meth}", lambda meth=meth, extra=extra: m.forward(meth, Q[1], dQ[1], TAU[1], FE[1],
                                                                                 return_forces=True, **extra)))
        calls.append((f"forward_batch {meth}", lambda meth=meth, xtra_b=xtra_b: m.forward_batch(
            meth, QB, dQB, TAUB, FEB, return_forces=True, **xtra_b)))
    return calls


def _flat(x: object) -> np.ndarray:
    if isinstance(x, list):
        return np.concatenate([np.ravel(v) for v in x])
    if isinstance(x, tuple):
        return np.concatenate([np.atleast_1d(np.asarray(v, dtype=float)).ravel() for v in x])
    return np.atleast_1d(np.asarray(x, dtype=float)).ravel()


def test_shared_mechanism_under_threads(fivebar_elastic) -> None:
    """THREADS threads x ROUNDS rounds of every public method, interleaved, against serial results."""
    m = fivebar_elastic
    calls = _calls(m)
    serial = {name: _flat(fn()) for name, fn in calls}
    barrier = threading.Barrier(THREADS)
    wrong: list[str] = []
    errors: list[BaseException] = []

    def worker(k: int) -> None:
        order = np.random.default_rng(k).permutation(len(calls))
        barrier.wait()
        try:
            for r in range(ROUNDS):
                for i in order:
                    name, fn = calls[i]
                    if name.startswith(("simulate", "lag_matrix", "equilibrium", "forward casadi")) and r % 10:
                        continue  # the slow ones less often
                    if not np.array_equal(_flat(fn()), serial[name]):
                        wrong.append(f"thread {k}, round {r}: {name}")
        except BaseException as exc:  # an exception in a thread must fail the test, not vanish
            errors.append(exc)

    threads = [threading.Thread(target=worker, args=(k,)) for k in range(THREADS)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, f"{len(errors)} calls raised, the first: {errors[0]!r}"
    assert not wrong, f"{len(wrong)} results differ from the serial ones, e.g. {wrong[:5]}"


def test_each_thread_has_its_own_work_array(fivebar) -> None:
    """The mechanism's work array is per thread (what the C's reentrancy promise needs)."""
    seen = []

    def grab() -> None:
        seen.append(fivebar._pw)

    threads = [threading.Thread(target=grab) for _ in range(3)]
    for t in threads:
        t.start()
        t.join()
    grab()
    addresses = {int(fivebar._ffi.cast("uintptr_t", p)) for p in seen}
    assert len(addresses) == 4


BUILD_IN_THREADS = """
import sys, threading
import dyncodegen as dc
out = {}
def load(me):
    try:
        m = dc.load("fivebar", params={"me": me})
        q, dq = m.assemble([2.0, 1.1], [0.0, 0.0])
        out[me] = m.forward("lda", q, dq, [0.0, 0.0])
    except BaseException as exc:
        out[me] = exc
threads = [threading.Thread(target=load, args=(me,)) for me in (0.61, 0.62)]
for t in threads: t.start()
for t in threads: t.join()
for me, r in sorted(out.items()):
    assert not isinstance(r, BaseException), f"me={me}: {r!r}"
print("after the builds:", sorted(out))
print("stderr still works", file=sys.stderr)
"""


def test_builds_from_two_threads(tmp_path: Path) -> None:
    """Two threads each build an uncached model at once: both succeed and the process's standard output
    and error still reach their files afterwards (cffi's compile step used to chdir and redirect fds)."""
    env = {**os.environ, "DYNCODEGEN_CACHE": str(tmp_path / "cache")}
    proc = subprocess.run([sys.executable, "-c", BUILD_IN_THREADS], env=env, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "after the builds: [0.61, 0.62]" in proc.stdout
    assert "stderr still works" in proc.stderr


def test_first_call_from_a_new_thread(fivebar) -> None:
    """forward() from a thread that never called before works (its work array is made on first use)."""
    q, dq = fivebar.assemble([2.0, 1.1], [0.1, -0.2])
    want = fivebar.forward("lda", q, dq, [1.0, -0.5])
    got: list[np.ndarray] = []
    t = threading.Thread(target=lambda: got.append(fivebar.forward("lda", q, dq, [1.0, -0.5])))
    t.start()
    t.join()
    assert np.array_equal(got[0], want)
