"""Static equilibrium: the pose at which a mechanism rests under constant drive torques.

Why: a simulation that starts at rest anywhere else starts with a jolt (the elastic coordinates
spring to their loaded deflections), which hides the vibration a run is meant to show. The
equilibrium is found from the inverse dynamics at rest, so it holds for every method that agrees
with it: at ``q_ind`` the drive torques needed at rest are ``tau`` and the elastic coordinates need
no extra generalized force.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..errors import AssemblyError

# Central-difference steps. Kinematic coordinates are angles (~1 rad) or lengths (~0.1 m): 1e-6
# balances truncation (~h^2) against rounding (~eps/h). Elastic deflections are ~1e-6 m under
# stiffnesses ~1e6 N/m and enter the residual almost linearly (K q_e), so a step well below the
# deflection is accurate: 1e-4 of it, at least 1e-10 m.
KINEMATIC_STEP = 1e-6
ELASTIC_STEP_REL = 1e-4
ELASTIC_STEP_MIN = 1e-10  # m
BACKTRACK = 8  # step halvings tried when a Newton step does not reduce the residual


def _vector(x: Any, n: int, name: str) -> np.ndarray:
    a = np.array(x, dtype=np.float64)
    if a.shape != (n,):
        raise ValueError(f"{name}: expected a vector of length {n}, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: contains NaN or inf")
    return a


def residual(mech: Any, q_ind: Any, tau: Any, f_ext: Any = None) -> np.ndarray:
    """``[tau_needed - tau, elastic residual]`` at rest at ``q_ind``; zero exactly at an equilibrium.

    Rows: the drives (``mech.actuated``), then the elastic coordinates (``mech.elastic``)."""
    q, _ = mech.assemble(q_ind, np.zeros(mech.ni))
    zero = np.zeros(mech.nq)
    need, res_e = mech.inverse(q, zero, zero, f_ext, return_residual=True)
    return np.concatenate([need - np.asarray(tau, dtype=float), res_e])


def _steps(mech: Any, q_ind: np.ndarray) -> np.ndarray:
    elastic = np.array([n in mech.elastic for n in mech.independent])
    return np.where(elastic, np.maximum(ELASTIC_STEP_MIN, ELASTIC_STEP_REL * np.abs(q_ind)), KINEMATIC_STEP)


def _jacobian(mech: Any, q_ind: np.ndarray, tau: np.ndarray, f_ext: np.ndarray | None, h: np.ndarray,
              what: str) -> np.ndarray:
    """d residual / d q_ind by central differences (rows as in ``residual``)."""
    J = np.empty((mech.ni, mech.ni))
    for j in range(mech.ni):
        e = np.zeros(mech.ni)
        e[j] = h[j]
        hi, lo = _checked(mech, q_ind + e, tau, f_ext, what), _checked(mech, q_ind - e, tau, f_ext, what)
        J[:, j] = (hi - lo) / (2 * h[j])
    return J


def _checked(mech: Any, q_ind: np.ndarray, tau: np.ndarray, f_ext: np.ndarray | None, what: str) -> np.ndarray:
    try:
        return residual(mech, q_ind, tau, f_ext)
    except AssemblyError as exc:
        raise AssemblyError(f"equilibrium: {what} q_ind = {q_ind.tolist()} does not assemble ({exc})") from exc


def tangent_stiffness(mech: Any, q_ind: Any, tau: Any, f_ext: Any = None) -> np.ndarray:
    """K_t with ``M_c dq'' + K_t dq = 0`` the motion linearized about a rest pose (rows and columns
    in ``mech.independent`` order): with the mass matrix it gives the modes of a started run."""
    q = _vector(q_ind, mech.ni, "q_ind")
    tau = _vector(tau, mech.nu, "tau")
    fe = None if f_ext is None else _vector(f_ext, mech.nf, "f_ext")
    J = _jacobian(mech, q, tau, fe, _steps(mech, q), "a difference step at")
    order = [mech.independent.index(n) for n in [*mech.actuated, *mech.elastic]]
    K = np.empty_like(J)
    K[order] = J
    return K


def nearest_turn(mech: Any, q_ind: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """``q_ind`` with each angle (a kinematic revolute coordinate, ``angles`` of the description) shifted
    by a whole number of turns to lie within pi of ``ref``: the same pose, told as the caller expects."""
    angles = set(mech.description.get("angles", ()))
    out = np.array(q_ind, dtype=float)
    for k, name in enumerate(mech.independent):
        if name in angles:
            out[k] -= 2.0 * math.pi * round((out[k] - ref[k]) / (2.0 * math.pi))
    return out


def equilibrium(mech: Any, tau: Any, q_guess: Any, f_ext: Any = None, tol: float = 1e-10,
                max_iter: int = 30) -> np.ndarray:
    """Independent coordinates at which ``mech`` is at rest under the constant drive torques
    ``tau`` (and the external load ``f_ext`` on the end effector), by Newton from ``q_guess``.

    Converged when every residual row is below ``tol`` times its scale: ``max(1, max|tau|)`` for
    the drive rows, ``max(1, spring force)`` for the elastic rows (the spring force estimated as
    the elastic block of the Jacobian times the deflections). Newton may land on the same pose a whole
    number of turns away: the angles returned are shifted by multiples of 2 pi to lie nearest the guess
    (within pi of it; ``nearest_turn``). Raises ValueError naming the rows that did not converge and
    what is left; AssemblyError if an iterate does not assemble."""
    ni, nu = mech.ni, mech.nu
    tau = _vector(tau, nu, "tau")
    q = _vector(q_guess, ni, "q_guess")
    fe = None if f_ext is None else _vector(f_ext, mech.nf, "f_ext")
    if not (isinstance(tol, (int, float)) and math.isfinite(tol) and tol > 0):
        raise ValueError(f"tol: must be a positive number, got {tol!r}")
    if not (isinstance(max_iter, int) and max_iter >= 1):
        raise ValueError(f"max_iter: must be a whole number >= 1, got {max_iter!r}")
    if nu + mech.ne != ni:
        raise ValueError(f"{mech.name}: {nu} drives + {mech.ne} elastic coordinates != {ni} independent ones; "
                         "the equilibrium needs one equation per independent coordinate")
    elastic = np.array([n in mech.elastic for n in mech.independent])
    rows = [*mech.actuated, *mech.elastic]
    r = _checked(mech, q, tau, fe, "the guess")
    for it in range(max_iter + 1):
        h = _steps(mech, q)
        J = _jacobian(mech, q, tau, fe, h, f"a difference step (iteration {it}) at")
        spring = np.abs(J[nu:][:, elastic] @ q[elastic])
        scale = np.concatenate([np.full(nu, max(1.0, float(np.abs(tau).max(initial=0.0)))), np.maximum(1.0, spring)])
        left = np.abs(r) / scale
        if left.max(initial=0.0) <= tol:
            return nearest_turn(mech, q, np.asarray(q_guess, dtype=float))
        if it == max_iter:
            break
        # Newton with rows and columns scaled: deflections and angles differ by ~1e6 in size
        step = h * np.linalg.solve(J / scale[:, None] * h[None, :], -r / scale)
        norm0 = float(np.linalg.norm(r / scale))
        for _ in range(BACKTRACK):
            trial = q + step
            r_trial = _checked(mech, trial, tau, fe, f"the iterate (iteration {it + 1})")
            if np.linalg.norm(r_trial / scale) < norm0:
                break
            step = step / 2
        q, r = trial, r_trial
    bad = ", ".join(f"{rows[k]}: {abs(r[k]):.3g} ({left[k]:.2g} of its scale)" for k in np.flatnonzero(left > tol))
    raise ValueError(f"equilibrium: no convergence in {max_iter} Newton steps from q_guess = "
                     f"{np.asarray(q_guess, dtype=float).tolist()}; residual left in {bad} (tol {tol})")
