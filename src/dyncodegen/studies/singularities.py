"""The three methods' condition estimates along a free swing through singular poses (docs/singularities.md).

The rigid five-bar is released from rest at qa = (2.0, 1.1) with no drive torque and swings for 1 s under
gravity: both chains fold, and the elbows pass close to each other (the parallel singularity). kkt on the
tree state integrates it; at every recorded state ``Mechanism.conditioning`` gives what each method would
invert there. lda and scdd are run on the same motion to show where they stop.

    python -m dyncodegen.studies.singularities --out docs/figures/swing_conditioning.png
    python -m dyncodegen.studies.singularities --bench [--repeats 7]   # kkt's speed, measured side by side

``--bench`` prints (1) kkt's ns per state (forward_batch over 2000 random workspace states) against the faster
of lda and scdd, every recipe with kkt, the methods timed in turn within each repeat; (2) the swing at
dt = 1e-4: our kkt RK4 in C against MuJoCo's RK4 (``peers/mujoco_fivebar.py``, ``mujoco.rollout``) on the
same release, timed in turn, with each one's closure error and its distance from a DOP853 reference.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SimulationError

SWING = {"recipe": "fivebar", "q0": (2.0, 1.1), "t_end": 1.0, "dt": 1e-4, "every": 5}
FIGURE = "swing_conditioning.png"  # the committed one: docs/figures/swing_conditioning.png


def swing(m: Any, q0: Any = SWING["q0"], t_end: float = SWING["t_end"], dt: float = SWING["dt"],
          every: int = SWING["every"]) -> dict[str, Any]:
    """kkt's run with every method's estimates along it (the largest per method at each row), and where lda
    and scdd stop on the same motion (None: they pass)."""
    tau = np.zeros(m.nu)
    res = m.simulate("kkt", q0, np.zeros(m.ni), tau, t_end, dt, record_every=every)
    est = {k: v.max(axis=1) for k, v in m.conditioning_batch(res.q).items()}
    stops: dict[str, float | None] = {}
    for meth in ("lda", "scdd"):
        try:
            m.simulate(meth, q0, np.zeros(m.ni), tau, t_end, dt, record_every=every)
            stops[meth] = None
        except SimulationError as exc:
            stops[meth] = exc.time
    return {"t": res.t, "estimates": est, "stops": stops, "closure_error": res.closure_error}


def figure(data: dict[str, Any], path: str) -> None:
    """The estimates against time on a log scale, with COND_MAX and where lda and scdd stop."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8.5, 4.2))
    labels = {"lda": "lda: dependent block of C", "scdd": "scdd: chains' J M^-1 J' (largest)",
              "kkt": "kkt: C M^-1 C'"}
    colors = {"lda": "tab:blue", "scdd": "tab:orange", "kkt": "tab:green"}
    for key, v in data["estimates"].items():
        ax.semilogy(data["t"], v, color=colors[key], label=labels[key], lw=1.2)
    for meth, t in data["stops"].items():
        if t is not None:
            ax.axvline(t, color=colors[meth], ls="--", lw=1)
            ax.text(t, 3e9, f" {meth} stops", color=colors[meth], fontsize=8, rotation=90, va="bottom")
    ax.axhline(1e9, color="k", lw=0.8, ls=":")
    ax.text(0.002, 1.3e9, "COND_MAX", fontsize=8)
    ax.axhline(1e6, color="0.5", lw=0.8, ls=":")
    ax.set_ylim(1.0, 1e12)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("condition estimate")
    ax.set_title("Rigid five-bar released from rest: each method's estimate along kkt's run (a row every 0.5 ms)")
    ax.legend(loc="upper left", fontsize=8)
    ax.grid(True, which="major", alpha=0.3)
    fig.tight_layout()
    from ..outputs import write_with

    write_with(Path(path), lambda fh: fig.savefig(fh, format="png", dpi=110), "--out")
    plt.close(fig)


def per_state(names: list[str], repeats: int = 7, n_batch: int = 2000) -> list[dict[str, Any]]:
    """Per recipe: median ns per state of each method's forward_batch, the methods timed in turn within each
    of ``repeats`` rounds (so machine load hits them alike), and kkt over the faster of lda and scdd."""
    import time

    from ..runtime.mechanism import load
    from .sampling import states

    rows = []
    for name in names:
        m = load(name)
        meths = [x for x in ("lda", "scdd", "kkt") if x in m.methods]
        if "kkt" not in meths:
            continue
        Q, dQ, TAU, FE = states(m, n_batch, seed=7)
        runs: dict[str, list[float]] = {x: [] for x in meths}
        for x in meths:  # warm-up
            m.forward_batch(x, Q, dQ, TAU, FE)
        for _ in range(repeats):
            for x in meths:
                t0 = time.perf_counter_ns()
                m.forward_batch(x, Q, dQ, TAU, FE)
                runs[x].append((time.perf_counter_ns() - t0) / n_batch)
        ns = {x: float(np.median(v)) for x, v in runs.items()}
        best = min((v for x, v in ns.items() if x != "kkt"), default=float("nan"))
        rows.append({"recipe": name, "ns": ns, "kkt_over_best": ns["kkt"] / best})
    return rows


def dop853_reference(m: Any, q0: np.ndarray, dq0: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Tree coordinates at times t (from 0) by scipy's DOP853 at rtol = atol = 1e-12 over Pinocchio's
    constraint dynamics on the exported tree (``Mechanism.to_pinocchio``), no drive torques: a reference that
    shares none of our C."""
    from scipy.integrate import solve_ivp

    ref = m.to_pinocchio()
    nq, tau = m.nq, np.zeros(m.nu)

    def rate(_t: float, y: np.ndarray) -> np.ndarray:
        return np.concatenate([y[nq:], ref.forward(y[:nq], y[nq:], tau)])

    sol = solve_ivp(rate, (0.0, t[-1]), np.concatenate([q0, dq0]), method="DOP853", rtol=1e-12, atol=1e-12, t_eval=t)
    if sol.status != 0:
        raise RuntimeError(f"the DOP853 reference failed: {sol.message}")
    return sol.y[:nq].T


def swing_against_mujoco(repeats: int = 7, every: int = 100) -> dict[str, Any]:
    """The five-bar's swing (SWING) at dt = 1e-4 by our kkt RK4 and by MuJoCo's RK4, timed in turn: median
    wall times, their ratio, each one's largest closure error (every step, untimed runs) and largest
    coordinate distance from DOP853 over Pinocchio (rtol = atol = 1e-12) at the recorded rows."""
    import time

    from ..peers.mujoco_fivebar import MujocoFivebar
    from ..runtime.mechanism import load

    m = load(SWING["recipe"])
    dt, t_end, x0 = SWING["dt"], SWING["t_end"], SWING["q0"]
    n = int(round(t_end / dt))
    tau = np.zeros((n, m.nu))
    q0, dq0 = m.assemble(x0, np.zeros(m.ni))
    mj = MujocoFivebar.from_mechanism(m, dt)

    def ours(rec: int) -> Any:
        return m.simulate("kkt", x0, np.zeros(m.ni), tau, t_end, dt, record_every=rec)

    def theirs(rec: int) -> Any:
        mj.reset(q0, dq0)
        return mj.run(tau, rec, "rollout")

    times: dict[str, list[float]] = {"ours": [], "mujoco": []}
    for _ in range(repeats):
        for key, fn in (("ours", ours), ("mujoco", theirs)):
            t0 = time.perf_counter()
            fn(every)
            times[key].append(time.perf_counter() - t0)
    med = {k: float(np.median(v)) for k, v in times.items()}
    want = dop853_reference(m, q0, dq0, np.arange(0, n + 1, every) * dt)
    out: dict[str, Any] = {"time": med, "ratio": med["mujoco"] / med["ours"], "repeats": repeats}
    for key, fn in (("ours", ours), ("mujoco", theirs)):
        full = fn(1)
        out[f"{key}_closure"] = float(np.max(full.closure_error))
        out[f"{key}_error"] = float(np.abs(np.asarray(full.q)[::every] - want).max())
    return out


def _bench(repeats: int) -> None:
    from ..recipe import recipe_names

    print(f"kkt per state against the faster of lda and scdd (forward_batch, 2000 states, median of {repeats} "
          "rounds, methods in turn):")
    print(f"  {'recipe':24s} {'lda ns':>8s} {'scdd ns':>8s} {'kkt ns':>8s} {'kkt/best':>9s}")
    for r in per_state(recipe_names(), repeats):
        ns, nan = r["ns"], float("nan")
        print(f"  {r['recipe']:24s} {ns.get('lda', nan):8.0f} {ns.get('scdd', nan):8.0f} {ns['kkt']:8.0f} "
              f"{r['kkt_over_best']:9.2f}")
    s = swing_against_mujoco(repeats)
    print(f"\nthe five-bar's 1 s swing at dt = 1e-4 (median of {repeats}, in turn): ours kkt "
          f"{s['time']['ours'] * 1e3:.2f} ms, MuJoCo RK4 {s['time']['mujoco'] * 1e3:.2f} ms: MuJoCo / ours = "
          f"{s['ratio']:.1f}x; closure error ours {s['ours_closure']:.2e} m, MuJoCo {s['mujoco_closure']:.2e} m; "
          f"largest distance from DOP853 ours {s['ours_error']:.2e} rad, MuJoCo {s['mujoco_error']:.2e} rad")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=FIGURE, help=f"the PNG to write (default {FIGURE})")
    ap.add_argument("--bench", action="store_true", help="measure kkt's speed instead of drawing the figure")
    ap.add_argument("--repeats", type=int, default=7, help="rounds of the timings (default 7)")
    args = ap.parse_args(argv)
    if args.bench:
        _bench(args.repeats)
        return 0
    from ..runtime.mechanism import load

    m = load(SWING["recipe"])
    data = swing(m)
    figure(data, args.out)
    for key, v in data["estimates"].items():
        print(f"{key}: largest estimate {v.max():.3g} at t = {data['t'][int(np.argmax(v))]:.4g} s")
    for meth, t in data["stops"].items():
        print(f"{meth}: {'passes' if t is None else f'stops at t = {t:.4g} s'}")
    print(f"kkt: largest closure error {data['closure_error'].max():.2e} m; wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
