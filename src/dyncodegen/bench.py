"""``dyncodegen bench``: time forward dynamics against Pinocchio and CasADi, and print the figures.

Everything is printed, nothing about time is asserted. All timings share one set of random,
assembled states, and every call gets the external force ``f_ext``, so each row computes the
same thing. Rows:

* ours, batch: one ``forward_batch`` call over ``n_batch`` states, reported as ns per state;
* ours, single: ``Mechanism.forward`` called from Python, ns per call;
* Pinocchio (five-bar only): the bare ``pin.constraintDynamics`` call on arrays prepared
  beforehand (used for the ratios), and the peer's whole ``PinFivebar.forward`` wrapper;
* CasADi: the method's ``casadi.Function`` called from Python with numeric inputs.

Each figure is the median over ``repeats`` runs, after a warm-up. The garbage collector is
off while timing. Ours and Pinocchio are compared on every batch state, as a max relative
error ``max|a - b| / max(1, max|b|)``. If they disagree (above ``AGREE_TOL``) the run returns 1,
because then the figures do not describe the same computation.
"""

from __future__ import annotations

import gc
import os
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

SEED = 20240607
N_CALLS = 2000  # Python calls in one timed loop of the per-call rows
N_CYCLE = 8  # distinct states the per-call loops cycle through
AGREE_TOL = 1e-8  # max relative error accepted between ours and Pinocchio
TARGET_BATCH = 20.0  # Pinocchio call / ours batch per state, rigid five-bar
TARGET_SINGLE = 2.0  # ours single call / Pinocchio call


@dataclass
class Timing:
    """One row of the table: median, min and max of the per-item times, in ns."""

    label: str
    method: str
    median: float
    low: float
    high: float
    unit: str


def _cpu_model() -> str:
    """The CPU model name from /proc/cpuinfo (or what platform knows)."""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.lower().startswith(("model name", "hardware", "cpu model")):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def _version(mod: str) -> str:
    """A module's version, or 'missing'."""
    try:
        return str(__import__(mod).__version__)
    except ImportError:
        return "missing"


def _header(n_batch: int, repeats: int) -> None:
    """Print the machine facts."""
    from .build import FLAGS, compiler
    from .errors import DyncodegenError

    try:
        cc = compiler()[1]
    except DyncodegenError as exc:
        cc = f"none ({exc})"
    try:
        usable = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        usable = os.cpu_count() or 0
    print("dyncodegen bench")
    print(f"  cpu        {_cpu_model()}")
    print(f"  cores      {os.cpu_count()} logical, {usable} usable by this process")
    print(f"  python     {platform.python_version()} ({platform.python_implementation()}), "
          f"numpy {_version('numpy')}")
    print(f"  compiler   {cc}  [{' '.join(FLAGS)}]")
    print(f"  casadi     {_version('casadi')}")
    print(f"  pinocchio  {_version('pinocchio')}")
    print(f"  settings   n_batch={n_batch}, repeats={repeats} (medians), per-call loops of {N_CALLS} calls "
          f"over {N_CYCLE} states, seed {SEED}")


def _time_runs(fn: Callable[[], Any], repeats: int, per: int) -> tuple[float, float, float]:
    """Median, min and max of ns per item over ``repeats`` runs of ``fn`` (``per`` items a run)."""
    fn()  # warm-up
    runs = []
    enabled = gc.isenabled()
    gc.disable()
    try:
        for _ in range(repeats):
            t0 = time.perf_counter_ns()
            fn()
            runs.append((time.perf_counter_ns() - t0) / per)
    finally:
        if enabled:
            gc.enable()
    return float(np.median(runs)), float(min(runs)), float(max(runs))


def _per_call(call: Callable[..., Any], args: list[tuple[Any, ...]], repeats: int) -> tuple[float, float, float]:
    """Time ``call(*a)`` for each ``a`` in ``args`` (one timed loop), ns per call."""

    def loop() -> None:
        for a in args:
            call(*a)

    return _time_runs(loop, repeats, len(args))


def _cycled(rows: list[tuple[Any, ...]]) -> list[tuple[Any, ...]]:
    """``N_CALLS`` argument tuples cycling through ``rows``."""
    return [rows[k % len(rows)] for k in range(N_CALLS)]


def _rel_err(a: np.ndarray, b: np.ndarray) -> float:
    """max|a - b| / max(1, max|b|)."""
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


def _generic_states(m: Any, n: int, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """Assembled random states near ``m.home`` (independent coordinates) through ``m.assemble``."""
    from .errors import AssemblyError

    small = np.array([c in m.elastic for c in m.independent])
    q_span = np.where(small, 5e-5, 0.15)
    dq_sd = np.where(small, 0.01, 2.0)
    home = np.asarray(m.home, dtype=float)
    Q, dQ = np.empty((n, m.nq)), np.empty((n, m.nq))
    k = tries = 0
    while k < n:
        tries += 1
        if tries > 20 * n + 100:
            raise AssemblyError(f"bench: could not assemble {n} random states near home")
        qi = home + rng.uniform(-1.0, 1.0, m.ni) * q_span
        try:
            Q[k], dQ[k] = m.assemble(qi, rng.normal(0.0, 1.0, m.ni) * dq_sd)
        except (AssemblyError, ValueError):
            continue
        k += 1
    return Q, dQ, rng.normal(0.0, 2.0, (n, m.nu)), rng.normal(0.0, 5.0, (n, m.nf))


def _peer(m: Any) -> tuple[Any, Any, str]:
    """(peer module, PinFivebar, '') for a five-bar with Pinocchio installed, else (None, None, why)."""
    if m.recipe.mechanism != "fivebar":
        return None, None, f"no peer for {m.name!r}: only five-bar peers (Pinocchio) exist yet"
    try:
        from .peers import pinocchio_fivebar as pf
    except ImportError as exc:
        return None, None, f"Pinocchio is not installed ({exc}; pip install 'dyncodegen[pin]'): timing ours only"
    try:
        fb = pf.PinFivebar(m.params, elastic=bool(m.elastic))
    except ValueError as exc:
        return None, None, f"no peer for {m.name!r}: {exc}"
    if fb.names != m.coordinates:
        return None, None, f"no peer for {m.name!r}: coordinates {fb.names} != {m.coordinates}"
    return pf, fb, ""


def _table(rows: list[Timing]) -> None:
    """Print the timings as an aligned table."""
    w = max(len(r.label) for r in rows)
    print(f"\n  {'what':{w}s}  {'method':6s}  {'median':>10s}  {'min':>10s}  {'max':>10s}")
    for r in rows:
        print(f"  {r.label:{w}s}  {r.method:6s}  {r.median:10.1f}  {r.low:10.1f}  {r.high:10.1f}  ns/{r.unit}")


def _ratio(method: str, label: str, value: float, note: str = "") -> None:
    """Print one ratio line."""
    print(f"    {method:5s} {label:40s} {value:9.2f}x  {note}".rstrip())


def run(variant: str, n_batch: int = 10000, repeats: int = 7) -> int:
    """Benchmark ``variant`` and print the figures; 1 if ours and Pinocchio disagree, else 0."""
    from .runtime import load

    if n_batch < 1 or repeats < 1:
        raise ValueError(f"bench: n_batch and repeats must be >= 1, got {n_batch} and {repeats}")
    _header(n_batch, repeats)
    t_start = time.perf_counter()
    m = load(variant)
    print(f"  model      {m!r}, built in {m.build_info.directory} "
          f"({'cache hit' if m.build_info.cache_hit else 'fresh build'})")

    pf, fb, why = _peer(m)
    rng = np.random.default_rng(SEED)
    if fb is not None:
        Q, dQ, TAU, FE = pf.random_states(n_batch, rng, bool(m.elastic), m.params)
        source = "peer random_states"
    else:
        print(f"  note       {why}")
        Q, dQ, TAU, FE = _generic_states(m, n_batch, rng)
        source = "Mechanism.assemble near home"
    print(f"  states     {n_batch} assembled random states ({source}), with f_ext; "
          f"max closure error {max(m.closure_error(q) for q in Q[:200]):.1e} (first 200)")

    rows: list[Timing] = []
    single: dict[str, float] = {}
    batch: dict[str, float] = {}
    casadi: dict[str, float] = {}
    ours_ddq: dict[str, np.ndarray] = {}
    few = list(zip(Q[:N_CYCLE], dQ[:N_CYCLE], TAU[:N_CYCLE], FE[:N_CYCLE], strict=True))
    sym = m.symbolic()
    for meth in m.methods:
        ours_ddq[meth] = m.forward_batch(meth, Q, dQ, TAU, FE)
        t = _time_runs(lambda meth=meth: m.forward_batch(meth, Q, dQ, TAU, FE), repeats, n_batch)
        rows.append(Timing("ours forward_batch (C, one call)", meth, *t, "state"))
        batch[meth] = t[0]
        t = _per_call(lambda q, dq, tau, fe, meth=meth: m.forward(meth, q, dq, tau, fe), _cycled(few), repeats)
        rows.append(Timing("ours forward (Python -> C)", meth, *t, "call"))
        single[meth] = t[0]
        fn = sym.functions[f"forward_{meth}"].function
        t = _per_call(fn, _cycled(few), repeats)
        rows.append(Timing("CasADi Function (Python)", meth, *t, "call"))
        casadi[meth] = t[0]

    # Consistency of our own paths: single call and CasADi against the batch, on the cycled states.
    self_err = {meth: max(max(_rel_err(m.forward(meth, *a), ours_ddq[meth][k]),
                              _rel_err(np.array(sym.functions[f"forward_{meth}"].function(*a)[0]).ravel(),
                                       ours_ddq[meth][k]))
                          for k, a in enumerate(few)) for meth in m.methods}

    pin_bare: float | None = None
    bare_err = 0.0
    agree_ok = True
    pin_err: dict[str, float] = {}
    if fb is not None:
        import pinocchio as pin

        ref = np.array([fb.forward(*a) for a in zip(Q, dQ, TAU, FE, strict=True)])
        pin_err = {meth: _rel_err(ours_ddq[meth], ref) for meth in m.methods}
        agree_ok = all(e <= AGREE_TOL for e in pin_err.values())

        prepared = []
        for q, dq, tau, fe in few:
            qp, vp = fb.to_pin(q, dq)
            prepared.append((fb.model, fb.data, qp, vp, fb.generalized_forces(q, dq, tau, fe),
                             fb.constraint_models, fb.constraint_datas, fb.prox))
        # the bare call on prepared arrays gives the same accelerations as the wrapper
        bare_err = max(_rel_err(np.array(pin.constraintDynamics(*p))[fb.idx], fb.forward(*a))
                       for p, a in zip(prepared, few, strict=True))
        t = _per_call(pin.constraintDynamics, _cycled(prepared), repeats)
        rows.append(Timing("Pinocchio constraintDynamics (bare)", "-", *t, "call"))
        pin_bare = t[0]
        t = _per_call(fb.forward, _cycled(few), repeats)
        rows.append(Timing("Pinocchio PinFivebar.forward (wrapper)", "-", *t, "call"))

    _table(rows)

    print("\n  agreement (max|a-b| / max(1, max|b|))")
    for meth in m.methods:
        print(f"    ours {meth:4s} single call & CasADi vs ours batch   {self_err[meth]:9.2e}  ({N_CYCLE} states)")
    if fb is not None:
        print(f"    Pinocchio bare call vs PinFivebar.forward       {bare_err:9.2e}  ({N_CYCLE} states)")
        for meth in m.methods:
            print(f"    ours {meth:4s} batch vs Pinocchio                  {pin_err[meth]:9.2e}  ({n_batch} states)")
        print(f"    ours and Pinocchio agree (tol {AGREE_TOL:.0e}): {'yes' if agree_ok else 'NO'}")

    print("\n  ratios" + (" (peer: the bare Pinocchio call)" if pin_bare is not None else ""))
    rigid = not m.elastic
    for meth in m.methods:
        if pin_bare is not None:
            r = pin_bare / batch[meth]
            if rigid:
                goal = f"target >= {TARGET_BATCH:.0f}x: {'met' if r >= TARGET_BATCH else 'not met'}"
            else:
                goal = f"(the >= {TARGET_BATCH:.0f}x target is set for the rigid five-bar)"
            _ratio(meth, "Pinocchio call / ours batch per state", r, goal)
            r = single[meth] / pin_bare
            _ratio(meth, "ours single call / Pinocchio call", r,
                   f"target <= {TARGET_SINGLE:.0f}x: {'met' if r <= TARGET_SINGLE else 'not met'}")
        _ratio(meth, "CasADi call / ours single call", casadi[meth] / single[meth])
        _ratio(meth, "ours single call / ours batch per state", single[meth] / batch[meth])
    print(f"\n  total {time.perf_counter() - t_start:.1f} s")
    return 0 if agree_ok else 1
