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
from functools import partial
from typing import Any

import numpy as np

from .sampling import rel_err as _rel_err
from .sampling import states as _random_states

SEED = 20240607
N_CALLS = 2000  # Python calls in one timed loop of the per-call rows
N_CYCLE = 8  # distinct states the per-call loops cycle through
AGREE_TOL = 1e-8  # max relative error accepted between ours and Pinocchio
TARGET_BATCH = 20.0  # Pinocchio call / ours batch per state, rigid five-bar (FIVE-BAR issue)
TARGET_BATCH_ANY = 5.0  # the same, every recipe (HEXA/TRIGLIDE issue)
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
    from ..codegen.build import FLAGS, compiler
    from ..errors import DyncodegenError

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


class _ExportPeer:
    """The exported Pinocchio model (Mechanism.to_pinocchio) with the peer interface below."""

    def __init__(self, m: Any) -> None:
        self.ex = m.to_pinocchio()
        self.model, self.data, self.prox = self.ex.model, self.ex.data, self.ex.prox
        self.constraint_models, self.constraint_datas = self.ex.constraint_models, self.ex.constraint_datas
        self.idx = self.ex.v_index
        self.names = self.ex.coordinates
        self._act = self.ex.v_index[[self.names.index(n) for n in m.actuated]]

    def forward(self, q: Any, dq: Any, tau: Any, f_ext: Any = None) -> np.ndarray:
        return self.ex.forward(q, dq, tau, f_ext)

    def to_pin(self, q: Any, dq: Any) -> tuple[np.ndarray, np.ndarray]:
        return self.ex.to_pin(q, dq)

    def generalized_forces(self, q: Any, dq: Any, tau: Any, f_ext: Any) -> np.ndarray:
        """Pinocchio's tau for our drive torques, springs, dampers and load."""
        out = self.ex.passive_forces(q, dq) + self.ex.external_forces(q, f_ext)
        out[self._act] += tau
        return out


def _peer(m: Any) -> tuple[Any, Any, str]:
    """The Pinocchio peer: the hand-built five-bar for the five-bar recipes (independent of our
    exporter), the exported model for the others; (None, None, why) without Pinocchio."""
    try:
        from ..peers import pinocchio_fivebar as pf
    except ImportError as exc:
        return None, None, f"Pinocchio is not installed ({exc}; pip install 'dyncodegen[peers]'): timing ours only"
    if m.recipe.mechanism != "fivebar":
        return None, _ExportPeer(m), ""
    fb = pf.PinFivebar(m.params, elastic=bool(m.elastic))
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


@dataclass
class _Ours:
    """Our timings of one recipe: the table rows, and per method the batch accelerations and the median
    ns of the batch (per state), the single call and the CasADi Function (per call)."""

    rows: list[Timing]
    ddq: dict[str, np.ndarray]
    batch: dict[str, float]
    single: dict[str, float]
    casadi: dict[str, float]


@dataclass
class _Pinocchio:
    """The Pinocchio side: bare-call median (None: no peer), its gap to the peer's wrapper, and ours
    against the peer per method."""

    bare: float | None = None
    bare_err: float = 0.0
    err: dict[str, float] | None = None
    agree: bool = True


def _states(m: Any, pf: Any, fb: Any, why: str, n_batch: int) -> tuple[np.ndarray, ...]:
    """The batch states: the hand-built peer's own for the five-bars, else ours in the workspace."""
    if pf is not None:
        Q, dQ, TAU, FE = pf.random_states(n_batch, np.random.default_rng(SEED), bool(m.elastic), m.params)
        source = "peer random_states"
    else:
        if why:
            print(f"  note       {why}")
        Q, dQ, TAU, FE = _random_states(m, n_batch, SEED)
        source = "Mechanism.assemble in the recipe's workspace"
    if fb is not None:
        print(f"  peer       {'hand-built Pinocchio five-bar' if pf is not None else 'Mechanism.to_pinocchio()'}")
    print(f"  states     {n_batch} assembled random states ({source}), with f_ext; "
          f"max closure error {max(m.closure_error(q) for q in Q[:200]):.1e} (first 200)")
    return Q, dQ, TAU, FE


def _time_ours(m: Any, methods: list[str], states: tuple[np.ndarray, ...], few: list[tuple[Any, ...]],
               repeats: int) -> _Ours:
    """Per method: the batch call, the single call from Python and the CasADi Function."""
    Q, dQ, TAU, FE = states
    n_batch = len(Q)
    sym = m.symbolic()
    ours = _Ours([], {}, {}, {}, {})
    for meth in methods:
        ours.ddq[meth] = m.forward_batch(meth, Q, dQ, TAU, FE)
        t = _time_runs(lambda meth=meth: m.forward_batch(meth, Q, dQ, TAU, FE), repeats, n_batch)
        ours.rows.append(Timing("ours forward_batch (C, one call)", meth, *t, "state"))
        ours.batch[meth] = t[0]
        t = _per_call(lambda q, dq, tau, fe, meth=meth: m.forward(meth, q, dq, tau, fe), _cycled(few), repeats)
        ours.rows.append(Timing("ours forward (Python -> C)", meth, *t, "call"))
        ours.single[meth] = t[0]
        fn = sym.functions[f"forward_{meth}"].function
        t = _per_call(fn, _cycled(few), repeats)
        ours.rows.append(Timing("CasADi Function (Python)", meth, *t, "call"))
        ours.casadi[meth] = t[0]
    return ours


def _self_agreement(m: Any, methods: list[str], few: list[tuple[Any, ...]], ours: _Ours) -> dict[str, float]:
    """Consistency of our own paths: single call and CasADi against the batch, on the cycled states."""
    sym = m.symbolic()
    return {meth: max(max(_rel_err(m.forward(meth, *a), ours.ddq[meth][k]),
                          _rel_err(np.array(sym.functions[f"forward_{meth}"].function(*a)[0]).ravel(),
                                   ours.ddq[meth][k]))
                      for k, a in enumerate(few)) for meth in methods}


def _time_pinocchio(fb: Any, methods: list[str], states: tuple[np.ndarray, ...], few: list[tuple[Any, ...]],
                    ours: _Ours, repeats: int) -> _Pinocchio:
    """Ours against the peer on every batch state; the bare constraintDynamics call on prepared arrays
    and the peer's wrapper timed (their rows appended to ``ours.rows``)."""
    import pinocchio as pin

    ref = np.array([fb.forward(*a) for a in zip(*states, strict=True)])
    err = {meth: _rel_err(ours.ddq[meth], ref) for meth in methods}
    prepared = []
    for q, dq, tau, fe in few:
        qp, vp = fb.to_pin(q, dq)
        prepared.append((fb.model, fb.data, qp, vp, fb.generalized_forces(q, dq, tau, fe),
                         fb.constraint_models, fb.constraint_datas, fb.prox))
    # the bare call on prepared arrays gives the same accelerations as the wrapper
    bare_err = max(_rel_err(np.array(pin.constraintDynamics(*p))[fb.idx], fb.forward(*a))
                   for p, a in zip(prepared, few, strict=True))
    t = _per_call(pin.constraintDynamics, _cycled(prepared), repeats)
    ours.rows.append(Timing("Pinocchio constraintDynamics (bare)", "-", *t, "call"))
    bare = t[0]
    t = _per_call(fb.forward, _cycled(few), repeats)
    ours.rows.append(Timing("Pinocchio peer forward (wrapper)", "-", *t, "call"))
    return _Pinocchio(bare, bare_err, err, all(e <= AGREE_TOL for e in err.values()))


def _print_agreement(methods: list[str], self_err: dict[str, float], pin: _Pinocchio, n_batch: int) -> None:
    print("\n  agreement (max|a-b| / max(1, max|b|))")
    for meth in methods:
        print(f"    ours {meth:4s} single call & CasADi vs ours batch   {self_err[meth]:9.2e}  ({N_CYCLE} states)")
    if pin.err is not None:
        print(f"    Pinocchio bare call vs peer forward             {pin.bare_err:9.2e}  ({N_CYCLE} states)")
        for meth in methods:
            print(f"    ours {meth:4s} batch vs Pinocchio                  {pin.err[meth]:9.2e}  ({n_batch} states)")
        print(f"    ours and Pinocchio agree (tol {AGREE_TOL:.0e}): {'yes' if pin.agree else 'NO'}")


def _print_ratios(m: Any, methods: list[str], ours: _Ours, pin_bare: float | None) -> None:
    print("\n  ratios" + (" (peer: the bare Pinocchio call)" if pin_bare is not None else ""))
    fivebar_rigid = m.recipe.mechanism == "fivebar" and not m.elastic
    goal_batch = TARGET_BATCH if fivebar_rigid else TARGET_BATCH_ANY
    for meth in methods:
        if pin_bare is not None:
            r = pin_bare / ours.batch[meth]
            _ratio(meth, "Pinocchio call / ours batch per state", r,
                   f"target >= {goal_batch:.0f}x: {'met' if r >= goal_batch else 'not met'}")
            r = ours.single[meth] / pin_bare
            note = f"target <= {TARGET_SINGLE:.0f}x: {'met' if r <= TARGET_SINGLE else 'not met'}"
            _ratio(meth, "ours single call / Pinocchio call", r, note if m.recipe.mechanism == "fivebar" else "")
        _ratio(meth, "CasADi call / ours single call", ours.casadi[meth] / ours.single[meth])
        _ratio(meth, "ours single call / ours batch per state", ours.single[meth] / ours.batch[meth])


def run(recipe: str, n_batch: int = 10000, repeats: int = 7) -> int:
    """Benchmark ``recipe`` and print the figures; 1 if ours and Pinocchio disagree, else 0."""
    from ..runtime.mechanism import load

    if n_batch < 1 or repeats < 1:
        raise ValueError(f"bench: n_batch and repeats must be >= 1, got {n_batch} and {repeats}")
    _header(n_batch, repeats)
    t_start = time.perf_counter()
    m = load(recipe)
    print(f"  model      {m!r}, built in {m.build_info.directory} "
          f"({'cache hit' if m.build_info.cache_hit else 'fresh build'})")
    pf, fb, why = _peer(m)
    states = _states(m, pf, fb, why, n_batch)
    few = list(zip(*(a[:N_CYCLE] for a in states), strict=True))
    methods = list(m.direct_methods)  # the methods needing only the state and load
    ours = _time_ours(m, methods, states, few, repeats)
    self_err = _self_agreement(m, methods, few, ours)
    pin = _time_pinocchio(fb, methods, states, few, ours, repeats) if fb is not None else _Pinocchio()
    _table(ours.rows)
    _print_agreement(methods, self_err, pin, n_batch)
    _print_ratios(m, methods, ours, pin.bare)
    print(f"\n  total {time.perf_counter() - t_start:.1f} s")
    return 0 if pin.agree else 1


def summary(names: list[str], n_batch: int = 2000, repeats: int = 5) -> int:
    """One line per recipe: ns per state of each method (batch) and of a bare Pinocchio call on
    the same states, and their ratios; 1 if any recipe disagrees with Pinocchio."""
    import pinocchio as pin

    from ..progress import Progress
    from ..runtime.mechanism import load

    _header(n_batch, repeats)
    print(f"\n  {'recipe':18s} {'lda ns':>9s} {'scdd ns':>9s} {'pin ns':>9s} {'pin/lda':>8s} {'pin/scdd':>9s} "
          f"{'scdd/lda':>9s} {'max err':>9s}")
    bad = 0
    bar = Progress("bench all", total=len(names))
    for k, name in enumerate(names):
        bar.update(k, f"{name}: loading")
        bar.clear()  # a build prints its own lines
        m = load(name)
        bar.update(k, f"{name}: timing, comparing with Pinocchio")
        _, peer, _ = _peer(m)
        Q, dQ, TAU, FE = _random_states(m, n_batch, SEED)
        t = {meth: _time_runs(partial(m.forward_batch, meth, Q, dQ, TAU, FE), repeats, n_batch)[0]
             for meth in ("lda", "scdd")}
        few = list(zip(Q[:N_CYCLE], dQ[:N_CYCLE], TAU[:N_CYCLE], FE[:N_CYCLE], strict=True))
        prepared = [(peer.model, peer.data, *peer.to_pin(q, dq), peer.generalized_forces(q, dq, tau, fe),
                     peer.constraint_models, peer.constraint_datas, peer.prox) for q, dq, tau, fe in few]
        t_pin = _per_call(pin.constraintDynamics, _cycled(prepared), repeats)[0]
        err = max(_rel_err(m.forward_batch(meth, Q[:200], dQ[:200], TAU[:200], FE[:200]),
                           np.array([peer.forward(*a) for a in zip(Q[:200], dQ[:200], TAU[:200], FE[:200],
                                                                   strict=True)])) for meth in ("lda", "scdd"))
        bad |= err > AGREE_TOL
        bar.clear()
        print(f"  {name:18s} {t['lda']:9.1f} {t['scdd']:9.1f} {t_pin:9.1f} {t_pin / t['lda']:8.1f} "
              f"{t_pin / t['scdd']:9.1f} {t['scdd'] / t['lda']:9.2f} {err:9.1e}")
    print(f"\n  target (HEXA/TRIGLIDE issue): both methods >= {TARGET_BATCH_ANY:.0f}x faster per state than a "
          "Pinocchio call on every recipe")
    return int(bad)
