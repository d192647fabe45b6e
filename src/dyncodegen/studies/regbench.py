"""``dyncodegen bench regressor``: the closed-loop regressor's cost against Pinocchio's, and the time to
identify from 10,000 samples. Printed, never asserted.

Rows per recipe, on one set of random assembled states:

* ours, batch: one ``regressor_batch`` call, ns per state; ours, single: ``Mechanism.regressor`` from
  Python, ns per call. Ours is the closed mechanism's regressor (the tree's, projected through the
  closure: ``docs/parameters.md``), with NU + NE rows;
* Pinocchio: the bare ``pin.computeJointTorqueRegressor`` call on the exported open tree, arguments
  prepared beforehand: the tree's regressor only, NQ rows, no projection. The ratio says what the
  closure costs on top of what Pinocchio computes.

Then, on the rigid five-bar: ``identify`` on 10,000 samples of an excitation trajectory with given
rates and with rates by differentiation, and the consistent fit. Medians over ``repeats`` runs.

Last, what noise on the positions does through the differentiation (``identification.data``: the
default 0.1 s window at 1 kHz): Gaussian noise on the angles and on the translations at the stated
levels, the rates and accelerations from the Savitzky-Golay fit, and the relative error of the base
parameters against the recipe's (the excitation's torques are the recipe's own inverse dynamics), with
the largest error in reported standard errors (which do not account for noise in the regressor).
"""

from __future__ import annotations

import time

import numpy as np

from .bench import _cycled, _per_call, _time_runs
from .sampling import states

RECIPES = ("fivebar", "fivebar_elastic", "triglide", "rrr3")
N_IDENTIFY = 10_000


def _regressor_rows(name: str, n: int, repeats: int) -> tuple[float, float, float, int, int]:
    import pinocchio as pin

    from ..runtime.mechanism import load

    m = load(name)
    Q, dQ, TAU, FE = states(m, n, seed=1)
    ddQ = m.forward_batch(m.direct_methods[0], Q, dQ, TAU, FE)
    batch = _time_runs(lambda: m.regressor_batch(Q, dQ, ddQ, FE), repeats, n)[0]
    rows = [(Q[k], dQ[k], ddQ[k], FE[k]) for k in range(8)]
    single = _per_call(m.regressor, _cycled(rows), repeats)[0]
    ex = m.to_pinocchio()
    args = []
    for k in range(8):
        q, v = ex.to_pin(Q[k], dQ[k])
        args.append((ex.model, ex.data, q, v, ex.to_pin(Q[k], ddQ[k])[1]))
    peer = _per_call(pin.computeJointTorqueRegressor, _cycled(args), repeats)[0]
    return batch, single, peer, m.nu + m.ne, m.npi


def _identify_times(repeats: int) -> list[tuple[str, float]]:
    from ..identification import excitation
    from ..identification.estimate import identify
    from ..runtime.mechanism import load

    m = load("fivebar")
    exc = excitation.optimise(m, iterations=150)
    dt = exc.trajectory.period / N_IDENTIFY
    s = excitation.torques(m, exc.trajectory, dt)
    rng = np.random.default_rng(0)
    noisy = s["tau"] + rng.normal(0.0, 0.01, s["tau"].shape)
    m.base_parameters()  # the structural base is computed once per Mechanism
    out = []
    for label, kw in (("given rates", {"dq_ind": s["dq_ind"], "ddq_ind": s["ddq_ind"]}), ("rates by Savitzky-Golay",
                                                                                         {"dt": dt})):
        identify(m, s["q_ind"], noisy, **kw)  # warm-up (the first use imports scipy.signal: about 2 s)
        runs = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            res = identify(m, s["q_ind"], noisy, **kw)
            runs.append(time.perf_counter() - t0)
        out.append((f"identify, {N_IDENTIFY} samples, {label}", float(np.median(runs))))
    t0 = time.perf_counter()
    res.consistent()
    out.append(("consistent fit (least_squares)", time.perf_counter() - t0))
    return out


NOISE = (("fivebar", 1e-5, 0.0), ("fivebar", 1e-4, 0.0), ("rrr3", 1e-5, 1e-6), ("rrr3", 1e-4, 1e-6))


def _noise_rows() -> list[tuple[str, float, float, float, float]]:
    from ..identification import data, excitation
    from ..identification.estimate import identify
    from ..runtime.mechanism import load

    out, trajectories = [], {}
    for name, angle, translation in NOISE:
        m = load(name)
        if name not in trajectories:
            exc = excitation.optimise(m, iterations=150)
            trajectories[name] = excitation.torques(m, exc.trajectory, 1e-3)
        s = trajectories[name]
        sd = np.where(data.prismatic(m), translation, angle)
        q = s["q_ind"] + np.random.default_rng(1).normal(size=s["q_ind"].shape) * sd
        res = identify(m, q, s["tau"], dt=1e-3)
        truth = res.basis.values(m.standard_parameters()[1])
        err = float(np.linalg.norm(res.base - truth) / np.linalg.norm(truth))
        out.append((name, angle, translation, err, float(np.max(np.abs(res.base - truth) / res.std))))
    return out


def run(recipes: tuple[str, ...] | list[str] = RECIPES, n: int = 2000, repeats: int = 5) -> int:
    """Print the tables (module docstring)."""
    from ..extras import require

    require("bench regressor", "pinocchio")
    print(f"{'recipe':<18} {'rows x cols':>11} {'ours batch ns':>14} {'ours single ns':>15} {'pin tree ns':>12} "
          f"{'pin / ours batch':>17}")
    for name in recipes:
        batch, single, peer, nr, npi = _regressor_rows(name, n, repeats)
        print(f"{name:<18} {f'{nr} x {npi}':>11} {batch:>14.0f} {single:>15.0f} {peer:>12.0f} {peer / batch:>17.2f}")
    print()
    for label, seconds in _identify_times(max(1, repeats // 2)):
        print(f"{label:<52} {seconds:>8.3f} s")
    print()
    print(f"{'noise on positions':<18} {'angles rad':>10} {'transl. m':>10} {'base rel. error':>16} "
          f"{'max err / std':>14}")
    for name, angle, translation, err, z in _noise_rows():
        print(f"{name:<18} {angle:>10.0e} {translation or float('nan'):>10.0e} {err:>16.3g} {z:>14.3g}")
    return 0
