"""Checks shared by the hand-built references of the 3-RRR and the TRIGLIDE (tests/peers/test_*_reference.py):
the compiled C against a reference at random assembled states, and the reference against itself (energy
over an integration, statics by virtual work).

A reference (``dyncodegen.peers.pinocchio_rrr3.PinRrr3``, ``...pinocchio_triglide.PinTriglide``) offers, in
our tree coordinates: ``names``, ``independent``, ``actuated``, ``elastic_names``, ``index``, ``closure``,
``assemble`` (closed form), ``projection`` (W), ``forward`` (accelerations and cut forces, world axes),
``mass_matrix``, ``reduced_mass_matrix``, ``inverse`` and ``energy``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from helpers import rel_err, states


def wrapped(a: np.ndarray, b: np.ndarray, angles: list[int]) -> np.ndarray:
    """a with its angle entries moved by whole turns to lie within pi of b's."""
    a = np.array(a, dtype=float)
    a[angles] = b[angles] + (a[angles] - b[angles] + np.pi) % (2 * np.pi) - np.pi
    return a


def against_c(m: Any, ref: Any, n: int, seed: int, angles: list[str]) -> dict[str, float]:
    """Largest rel err (max|a - b| / max(1, max|b|)) of the compiled model ``m`` against ``ref`` over ``n``
    random assembled states of ``sampling.states`` (with drive torques and f_ext), per check:

    - ``closure``: the reference's closure residual (m) at the C's assembled states;
    - ``assemble``: the reference's closed-form assembly from the same independent coordinates and rates;
    - ``forward <method>``: tree accelerations of every method (scdd_lagged fed the reference's exact
      independent accelerations);
    - ``f_cut <method>``: the cut forces against the reference's constraint multipliers (world axes);
    - ``mass_matrix``: W' M W on the independent coordinates;
    - ``energy``: kinetic and potential energy (gravity with the same datum, springs);
    - ``inverse``: m.inverse of the reference's accelerations gives back the torques; ``inverse, off the
      forward``: accelerations moved along the closure's tangent space (so tau and, elastic, the residual
      r_e are not the forward's) against the reference's inverse, residual included.
    """
    assert ref.names == m.coordinates and ref.independent == m.independent
    Q, dQ, TAU, FE = states(m, n, seed=seed)
    rng = np.random.default_rng(seed + 1)
    ind = ref.index(ref.independent)
    ang = ref.index(angles)
    worst: dict[str, float] = {}

    def keep(key: str, err: float) -> None:
        worst[key] = max(worst.get(key, 0.0), err)

    for q, dq, tau, fe in zip(Q, dQ, TAU, FE, strict=True):
        keep("closure", float(np.max(np.abs(ref.closure(q)))))
        q_ref, dq_ref = ref.assemble(q[ind], dq[ind])
        keep("assemble", max(rel_err(wrapped(q_ref, q, ang), q), rel_err(dq_ref, dq)))
        ddq, f_cut = ref.forward(q, dq, tau, fe)
        for meth in m.methods:
            kw = {"ddq_lagged": ddq[ind]} if meth == "scdd_lagged" else {}
            got, got_f = m.forward(meth, q, dq, tau, fe, return_forces=True, **kw)
            keep(f"forward {meth}", rel_err(got, ddq))
            keep(f"f_cut {meth}", rel_err(got_f, f_cut))
        keep("mass_matrix", rel_err(m.mass_matrix(q), ref.reduced_mass_matrix(q)))
        keep("energy", rel_err(np.array(m.energy(q, dq)), np.array(ref.energy(q, dq))))
        keep("inverse", rel_err(m.inverse(q, dq, ddq, fe), tau))
        ddq2 = ddq + ref.projection(q) @ rng.normal(0.0, 1.0, ref.ni) * np.max(np.abs(ddq[ind]))
        tau2, res2 = ref.inverse(q, dq, ddq2, fe)
        got_tau, got_res = m.inverse(q, dq, ddq2, fe, return_residual=True)
        keep("inverse, off the forward", rel_err(np.concatenate([got_tau, got_res]), np.concatenate([tau2, res2])))
    return worst


def rk4_energy_drift(ref: Any, q_ind: np.ndarray, dq_ind: np.ndarray, dt: float, steps: int) -> tuple[float, float]:
    """(largest |E(t) - E(0)|, kinetic energy at the start) along an RK4 run of the reference with no drive,
    no load (its damping must be 0), in the independent coordinates, each state assembled in closed form."""
    ni = ref.ni
    ind = ref.index(ref.independent)

    def rhs(y: np.ndarray) -> np.ndarray:
        q, dq = ref.assemble(y[:ni], y[ni:])
        return np.concatenate([y[ni:], ref.forward(q, dq, np.zeros(len(ref.actuated)))[0][ind]])

    def total(y: np.ndarray) -> float:
        return sum(ref.energy(*ref.assemble(y[:ni], y[ni:])))

    y = np.concatenate([q_ind, dq_ind])
    e0, kin0 = total(y), ref.energy(*ref.assemble(q_ind, dq_ind))[0]
    drift = 0.0
    for _ in range(steps):
        k1 = rhs(y)
        k2 = rhs(y + 0.5 * dt * k1)
        k3 = rhs(y + 0.5 * dt * k2)
        k4 = rhs(y + dt * k3)
        y = y + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        drift = max(drift, abs(total(y) - e0))
    return drift, kin0


def virtual_work_statics(ref: Any, potential: Callable[[np.ndarray], float], q_ind: np.ndarray,
                         f_ext: np.ndarray, h: float = 1e-5) -> tuple[np.ndarray, np.ndarray]:
    """Static drive forces and elastic residual from virtual work, by 4th-order central differences of the
    closed-form assembly: with V(q_ind) the potential (gravity and springs) of the assembled mechanism minus
    the work of ``f_ext`` (acting on the platform coordinates, the first three independent ones),
    dV/dq_ind = (d qa / d q_ind)' tau + (d qe / d q_ind)' r_e. Returns (tau, r_e), to compare with
    ``ref.inverse(q, 0, 0, f_ext)``."""
    ni = ref.ni
    cols = ref.index(ref.actuated + ref.elastic_names)

    def total(x: np.ndarray) -> float:
        return potential(ref.assemble(x, np.zeros(ni))[0]) - float(f_ext @ x[:3])

    grad = np.zeros(ni)
    dcols = np.zeros((len(cols), ni))
    for k in range(ni):
        step = np.zeros(ni)
        step[k] = h
        pts = [q_ind + j * step for j in (-2, -1, 1, 2)]
        w = np.array([1.0, -8.0, 8.0, -1.0]) / (12.0 * h)
        grad[k] = sum(wj * total(x) for wj, x in zip(w, pts, strict=True))
        dcols[:, k] = sum(wj * ref.assemble(x, np.zeros(ni))[0][cols] for wj, x in zip(w, pts, strict=True))
    sol = np.linalg.solve(dcols.T, grad)
    n_a = len(ref.actuated)
    return sol[:n_a], sol[n_a:]


def complex_jacobian(f: Callable[[np.ndarray], np.ndarray], q: np.ndarray, h: float = 1e-30) -> np.ndarray:
    """df/dq by complex steps (exact to rounding for analytic f)."""
    cols = []
    for k in range(len(q)):
        qc = q.astype(complex)
        qc[k] += 1j * h
        cols.append(np.imag(np.asarray(f(qc))) / h)
    return np.stack(cols, axis=-1)
