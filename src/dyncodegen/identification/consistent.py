"""A physically consistent estimate of the standard parameters: the least-squares fit of the base
parameters, over standard parameters that a body can have, with a small prior towards the recipe's.

Each frame's ten standard parameters (m, m c, I about the origin) are written through its pseudo-inertia
J = [S, h; h', m], S = tr(I)/2 - I the second moment of the mass: a body of non-negative density has
J >= 0, and every J >= 0 is one. J = U U' with U upper triangular (ten entries) keeps it so. The log-
Cholesky form (exp on U's diagonal) would keep J strictly positive, but the recipes' slender rods and
planar links have a singular J (no extent across the rod), so the plain Cholesky factor is used: it
reaches the boundary. Rotor inertias, point masses and friction coefficients are bounded below by zero;
stiffness and damping entries are free.

The problem solved (``scipy.optimize.least_squares``, trust-region reflective):

    min  || R (K pi(theta)) - z ||^2 + PRIOR_WEIGHT^2 || (pi(theta) - pi_0) / s ||^2

(PRIOR_WEIGHT = 1e-3 on the prior's residuals: 1e-6 on its squares, against whitened data of unit
variance per row)

with R, z the whitened base regression reduced by QR (the same fit as the weighted least squares), pi_0
the recipe's values and s their scale (each parameter's size, at least 1e-3 of the largest of its kind,
or one SI unit where the kind is all zero). The prior only decides what the data cannot: the directions
K leaves out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.optimize

PRIOR_WEIGHT = 1e-3
SCALE_FLOOR = 1e-3
TOL = 1e-10  # least_squares' ftol, xtol and gtol
MAX_EVALUATIONS = 300  # enough where the data decide; the prior's flat directions may crawl on (success False)
SPREAD = 1e-6  # relative isotropic spread added to a prior frame whose pseudo-inertia is singular
_TRI = [(i, j) for i in range(4) for j in range(i, 4)]  # U's entries


def structure(names: list[str]) -> tuple[list[int], list[int]]:
    """Where each frame's ten parameters start, and the parameters that must be >= 0 (rotor inertias,
    point masses, friction), from the standard parameters' names (mechanism/standard.py's order)."""
    frames, nonneg = [], []
    for k, n in enumerate(names):
        if n.endswith(".m"):
            (frames if k + 1 < len(names) and names[k + 1] == n[:-2] + ".mx" else nonneg).append(k)
        elif n.endswith((".Ia", ".fv", ".fc")):
            nonneg.append(k)
    return frames, nonneg


def pseudo_inertia(f: np.ndarray) -> np.ndarray:
    """J = [S, h; h', m] of one frame's (m, mx, my, mz, Ixx, Ixy, Ixz, Iyy, Iyz, Izz)."""
    i_o = np.array([[f[4], f[5], f[6]], [f[5], f[7], f[8]], [f[6], f[8], f[9]]])
    J = np.zeros((4, 4), dtype=f.dtype)
    J[:3, :3] = np.trace(i_o) / 2 * np.eye(3) - i_o
    J[:3, 3] = J[3, :3] = f[1:4]
    J[3, 3] = f[0]
    return J


def frame_of(J: np.ndarray) -> np.ndarray:
    """The ten standard parameters of a pseudo-inertia (the inverse of ``pseudo_inertia``)."""
    S = J[:3, :3]
    i_o = np.trace(S) * np.eye(3) - S
    return np.array([J[3, 3], J[0, 3], J[1, 3], J[2, 3], i_o[0, 0], i_o[0, 1], i_o[0, 2], i_o[1, 1], i_o[1, 2],
                     i_o[2, 2]])


def _upper_cholesky(J: np.ndarray) -> np.ndarray:
    """U upper triangular with U U' = J (J positive definite)."""
    P = np.eye(4)[::-1]
    return P @ np.linalg.cholesky(P @ J @ P) @ P


@dataclass(frozen=True)
class Consistent:
    """The consistent estimate and how it holds."""

    values: np.ndarray
    min_eigenvalue: np.ndarray  # per frame: the smallest eigenvalue of its pseudo-inertia (>= 0: a body)
    trace: np.ndarray  # per frame: its pseudo-inertia's trace, the scale of the eigenvalues
    nonnegative_ok: bool
    cost: float  # the data term ||R K pi - z||^2 at the solution
    success: bool
    message: str

    @property
    def holds(self) -> bool:
        """Every frame a body (its pseudo-inertia's eigenvalues >= -1e-12 of its trace), every bounded
        parameter >= 0. The stiffness and damping entries are not constrained, and not judged here."""
        return bool(self.nonnegative_ok and np.all(self.min_eigenvalue >= -1e-12 * self.trace))


_I, _J = np.array([i for i, _ in _TRI]), np.array([j for _, j in _TRI])
# frame_of as a matrix on J's 16 entries (row-major): the ten standard parameters are linear in J
_FRAME = np.array([frame_of(np.eye(16)[k].reshape(4, 4)) for k in range(16)]).T  # (10, 16)


class _Map:
    """theta -> pi and its Jacobian: frames through U (J = U U'), the rest as themselves."""

    def __init__(self, npi: int, frames: list[int]) -> None:
        self.npi, self.frames = npi, np.array(frames, dtype=int)
        covered = {k + i for k in frames for i in range(10)}
        self.rest = [k for k in range(npi) if k not in covered]
        self.nf = len(frames)
        self.n = 10 * self.nf + len(self.rest)
        self.rows = (self.frames[:, None] + np.arange(10)[None, :]).ravel()  # pi's entries of the frames

    def theta0(self, pi0: np.ndarray) -> np.ndarray:
        out = []
        for k in self.frames:
            J = pseudo_inertia(pi0[k:k + 10])
            w, V = np.linalg.eigh(J)
            floor = SPREAD * max(float(np.trace(J)), 1e-300)
            U = _upper_cholesky((V * np.maximum(w, floor)) @ V.T + floor * np.eye(4))
            out += [U[i, j] for i, j in _TRI]
        return np.concatenate([np.array(out), pi0[self.rest]])

    def _U(self, theta: np.ndarray) -> np.ndarray:
        U = np.zeros((self.nf, 4, 4))
        U[:, _I, _J] = theta[: 10 * self.nf].reshape(self.nf, 10)
        return U

    def pi(self, theta: np.ndarray) -> np.ndarray:
        out = np.zeros(self.npi)
        U = self._U(theta)
        J = np.einsum("fab,fcb->fac", U, U).reshape(self.nf, 16)
        out[self.rows] = (J @ _FRAME.T).ravel()
        out[self.rest] = theta[10 * self.nf:]
        return out

    def jac(self, theta: np.ndarray) -> np.ndarray:
        D = np.zeros((self.npi, self.n))
        U = self._U(theta)
        dJ = np.zeros((self.nf, 4, 4, 10))  # dJ_ab / dU_ij = delta_ai U_bj + U_aj delta_bi
        for c, (i, j) in enumerate(_TRI):
            dJ[:, i, :, c] += U[:, :, j]
            dJ[:, :, i, c] += U[:, :, j]
        blocks = np.einsum("pk,fkc->fpc", _FRAME, dJ.reshape(self.nf, 16, 10))  # (nf, 10, 10)
        for f, k in enumerate(self.frames):
            D[k:k + 10, 10 * f:10 * f + 10] = blocks[f]
        D[self.rest, 10 * self.nf + np.arange(len(self.rest))] = 1.0
        return D


def prior_scale(names: list[str], pi0: np.ndarray) -> np.ndarray:
    """Each parameter's scale for the prior: its size, at least SCALE_FLOOR of the largest of its kind
    (the name's last part: m, mx, Ixx, Ia, fv, K, ...), or 1 where the kind is all zero."""
    kinds = [n.rsplit(".", 1)[-1] if "." in n else n.split("[", 1)[0] for n in names]
    out = np.empty(len(names))
    for k, kind in enumerate(kinds):
        peers = np.abs(pi0[[j for j, x in enumerate(kinds) if x == kind]])
        big = peers.max()
        out[k] = max(abs(pi0[k]), SCALE_FLOOR * big) if big > 0 else 1.0
    return out


def consistent_fit(names: list[str], K: np.ndarray, R: np.ndarray, z: np.ndarray, pi0: np.ndarray) -> Consistent:
    """Solve the problem of the module docstring; R K is the whitened data's map from pi."""
    frames, nonneg = structure(names)
    mp = _Map(len(names), frames)
    s = prior_scale(names, pi0)
    A = R @ K
    lam = PRIOR_WEIGHT

    def fun(theta: np.ndarray) -> np.ndarray:
        p = mp.pi(theta)
        return np.concatenate([A @ p - z, lam * (p - pi0) / s])

    def jac(theta: np.ndarray) -> np.ndarray:
        D = mp.jac(theta)
        return np.vstack([A @ D, lam * D / s[:, None]])

    lo = np.full(mp.n, -np.inf)
    rest = {k: 10 * len(frames) + c for c, k in enumerate(mp.rest)}
    for k in nonneg:
        lo[rest[k]] = 0.0
    theta0 = np.maximum(mp.theta0(pi0), np.where(np.isfinite(lo), lo, -np.inf))
    sol = scipy.optimize.least_squares(fun, theta0, jac=jac, bounds=(lo, np.inf), method="trf", x_scale="jac",
                                       ftol=TOL, xtol=TOL, gtol=TOL, max_nfev=MAX_EVALUATIONS)
    p = mp.pi(sol.x)
    Js = [pseudo_inertia(p[k:k + 10]) for k in frames]
    eig = np.array([np.linalg.eigvalsh(J).min() for J in Js])
    data = float(np.sum((A @ p - z) ** 2))
    return Consistent(p, eig, np.array([np.trace(J) for J in Js]), bool(np.all(p[nonneg] >= 0)), data,
                      bool(sol.success), str(sol.message))
