"""ANFIS: a first-order Sugeno fuzzy model trained by Jang's hybrid rule, as the second seed fits one per
joint, tau_j = f_j(theta, theta', theta'').

Written here rather than taken from a library: ``anfis-toolbox`` 0.2.2 (PyPI), the one that documents a
hybrid trainer, was checked and does not do what this needs: its triangular membership's derivative has
the wrong sign on one side, its hybrid trainer never resets the premises' gradients between epochs, its
least squares adds a ridge that biases exact fits, and it neither adapts the step size nor keeps a <= b <= c.

The model, for d inputs x (scaled to [0, 1] by the training data's range):
- each input has two triangular memberships ("low", "high"), mu(x; a, b, c) = max(0, min((x - a)/(b - a),
  (c - x)/(c - b))), starting as the hat functions that interpolate linearly between 0 and 1, so that at
  the start the model is a multilinear blend of linear models;
- every combination is a rule (2^d of them), firing with the product of its memberships, w_r;
- the output is sum_r wbar_r (p_r . x + q_r), wbar_r = w_r / sum w: the consequents p_r, q_r enter linearly.

Training, each epoch (Jang 1993, "ANFIS: adaptive-network-based fuzzy inference system"):
1. forward: with the premises (a, b, c) fixed, the consequents by least squares over all samples
   (minimum norm, the directions below RCOND of the largest singular value dropped: see RCOND);
2. backward: with the consequents fixed, one gradient step on the premises of the squared error, of length
   kappa in the scaled units; kappa grows by 10 % after four decreases of the error in a row and shrinks by
   10 % after two up-down alternations (Jang's heuristic rule). After the step each membership keeps
   a < b < c with a minimum width, and the two memberships of an input keep covering [0, 1].
The epoch with the smallest validation RMSE (training RMSE without validation data) is kept. Nothing is
random, so a fit is deterministic; ``seed`` is accepted for the interface but there is nothing to draw.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

MAX_INPUTS = 10           # 2^10 rules: beyond, the rule base explodes
MAX_DESIGN = 60_000_000   # entries of the least-squares matrix (samples x rules x (inputs + 1)), ~0.5 GB
MIN_WIDTH = 1e-3          # smallest b - a and c - b, in scaled units
GROW, SHRINK = 1.1, 0.9   # Jang's step-size factors
# The consequents' least squares keeps the directions whose singular value is at least RCOND of the
# largest. At the initial hats the rule base is exactly rank-deficient (on the arm's 6 inputs, 256 of the
# 448 columns are independent) and it stays nearly so as the premises move: the near-null directions fit
# the training samples' noise with huge, cancelling coefficients and wreck the validation error (on the
# arm's joint 2 after 8 epochs on 3072 samples, 4e8 N m without the cut, 42 with it, against 29 in training).
RCOND = 1e-6


def _bits(d: int) -> np.ndarray:
    """(2^d, d): which membership (0 low, 1 high) rule r takes for input i."""
    r = np.arange(2**d)
    return ((r[:, None] >> np.arange(d)[None, :]) & 1).astype(np.intp)


def _initial_premises(d: int) -> np.ndarray:
    """(d, 2, 3): the hats (-1, 0, 1) and (0, 1, 2) on every scaled input."""
    return np.tile(np.array([[-1.0, 0.0, 1.0], [0.0, 1.0, 2.0]]), (d, 1, 1))


def _membership(x: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """mu (N, d, 2) and its derivatives with respect to (a, b, c), (N, d, 2, 3), at scaled inputs x (N, d)."""
    a, b, c = p[..., 0][None], p[..., 1][None], p[..., 2][None]   # (1, d, 2)
    xs = x[:, :, None]
    up = (xs > a) & (xs <= b)
    down = (xs > b) & (xs < c)
    ba, cb = b - a, c - b
    mu = np.where(up, (xs - a) / ba, 0.0) + np.where(down, (c - xs) / cb, 0.0)
    dmu = np.zeros(mu.shape + (3,))
    dmu[..., 0] = np.where(up, (xs - b) / ba**2, 0.0)
    dmu[..., 1] = np.where(up, -(xs - a) / ba**2, 0.0) + np.where(down, (c - xs) / cb**2, 0.0)
    dmu[..., 2] = np.where(down, (xs - b) / cb**2, 0.0)
    return mu, dmu, up | down


def _project(p: np.ndarray) -> np.ndarray:
    """Keep a < b < c (widths >= MIN_WIDTH) and the two memberships covering [0, 1]."""
    p = np.sort(p, axis=-1)
    p[..., 1] = np.maximum(p[..., 1], p[..., 0] + MIN_WIDTH)
    p[..., 2] = np.maximum(p[..., 2], p[..., 1] + MIN_WIDTH)
    low, high = p[:, 0], p[:, 1]
    low[:, 0] = np.minimum(low[:, 0], -MIN_WIDTH)          # low is positive on [0, its c)
    high[:, 2] = np.maximum(high[:, 2], 1.0 + MIN_WIDTH)   # high is positive on (its a, 1]
    gap = high[:, 0] > low[:, 2] - MIN_WIDTH               # ... and the two overlap
    mid = 0.5 * (high[:, 0] + low[:, 2])
    high[gap, 0] = np.minimum(mid[gap] - MIN_WIDTH, high[gap, 1] - MIN_WIDTH)
    low[gap, 2] = np.maximum(mid[gap] + MIN_WIDTH, low[gap, 1] + MIN_WIDTH)
    return p


@dataclass
class Anfis:
    """A trained model: call it on rows of inputs (N, d) for the outputs (N,)."""

    lo: np.ndarray                 # (d,) the training inputs' minimum ...
    span: np.ndarray               # (d,) ... and range: x_scaled = (x - lo) / span
    premises: np.ndarray           # (d, 2, 3) a, b, c of each input's low and high membership (scaled)
    consequents: np.ndarray        # (2^d, d + 1): p_r (d) and q_r of each rule (scaled inputs)
    history: list[tuple[float, float]] = field(default_factory=list)  # per epoch: train, validation RMSE
    best_epoch: int = 0  # the kept epoch, counted from 0 (the progress callback counts from 1)

    @property
    def n_inputs(self) -> int:
        return len(self.lo)

    def scale(self, X: Any) -> np.ndarray:
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.n_inputs:
            raise ValueError(f"X: expected shape (N, {self.n_inputs}) (rows: samples), got {np.shape(X)}")
        if not np.isfinite(X).all():
            raise ValueError("X: NaN or inf among the inputs")
        return (X - self.lo) / self.span

    def __call__(self, X: Any, name: str = "X") -> np.ndarray:
        x = self.scale(X)
        wbar = _normalised(x, self.premises, _membership(x, self.premises)[0], name)
        return np.einsum("nr,nr->n", wbar, _affine(x) @ self.consequents.T)


def _affine(x: np.ndarray) -> np.ndarray:
    return np.hstack([x, np.ones((len(x), 1))])


def _firing(mu: np.ndarray) -> np.ndarray:
    """w (N, R): the product of each rule's memberships."""
    N, d, _ = mu.shape
    bits = _bits(d)
    w = np.ones((N, len(bits)))
    for i in range(d):
        w *= mu[:, i, bits[:, i]]
    return w


def _normalised(x: np.ndarray, premises: np.ndarray, mu: np.ndarray, name: str = "X") -> np.ndarray:
    w = _firing(mu)
    S = w.sum(axis=1)
    if not (S > 0).all():
        k = int(np.argmax(~(S > 0)))
        raise ValueError(f"{name}: row {k} lies outside every rule's support (scaled inputs {np.round(x[k], 3)}; "
                         "the training data spanned 0..1)")
    return w / S[:, None]


def _design(x: np.ndarray, wbar: np.ndarray) -> np.ndarray:
    """The least-squares matrix (N, R (d + 1)): wbar_r times [x, 1], rule by rule."""
    xa = _affine(x)
    return (wbar[:, :, None] * xa[:, None, :]).reshape(len(x), -1)


def _consequents(x: np.ndarray, wbar: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Least squares: the best single linear model first, then the rules' departures from it, of minimum
    norm over the directions whose singular value is at least RCOND of the largest (through the normal
    matrix's eigen-decomposition, whose eigenvalues are their squares). A map the single model holds is
    so fitted exactly; the cut only keeps the rules from departing along near-null directions."""
    xa = _affine(x)
    base = np.linalg.lstsq(xa, y, rcond=None)[0]   # one linear model for all rules (sum wbar = 1) ...
    Phi = _design(x, wbar)
    lam, V = np.linalg.eigh(Phi.T @ Phi)
    keep = lam > lam[-1] * RCOND**2
    Vk = V[:, keep]
    r = y - xa @ base
    coef = Vk @ ((Vk.T @ (Phi.T @ r)) / lam[keep])  # ... and each rule's departure from it
    return coef.reshape(wbar.shape[1], x.shape[1] + 1) + base


def _gradient(x: np.ndarray, y: np.ndarray, premises: np.ndarray, cons: np.ndarray) -> tuple[float, np.ndarray]:
    """E = sum of squared errors / 2 and dE/d(premises) (d, 2, 3), the consequents held."""
    mu, dmu, _ = _membership(x, premises)
    N, d, _ = mu.shape
    bits = _bits(d)
    w = _firing(mu)
    S = w.sum(axis=1)
    f = _affine(x) @ cons.T                       # (N, R) each rule's output
    out = (w * f).sum(axis=1) / S
    e = out - y
    gw = e[:, None] * (f - out[:, None]) / S[:, None]  # dE/dw_r
    g = np.zeros_like(premises)
    for i in range(d):
        others = np.ones_like(w)
        for j in range(d):
            if j != i:
                others *= mu[:, j, bits[:, j]]
        for m in (0, 1):
            dE_dmu = (gw * others)[:, bits[:, i] == m].sum(axis=1)       # (N,)
            g[i, m] = dE_dmu @ dmu[:, i, m, :]
    return 0.5 * float(e @ e), g


def _rmse(model_out: np.ndarray, y: np.ndarray) -> float:
    return float(np.sqrt(np.mean((model_out - y) ** 2)))


def _check_data(X: Any, y: Any, name: str) -> tuple[np.ndarray, np.ndarray]:
    X = np.asarray(X, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] < 1:
        raise ValueError(f"{name}: expected inputs of shape (N, d) (rows: samples), got {X.shape}")
    if y.shape != (len(X),):
        raise ValueError(f"{name}: expected {len(X)} outputs (one per input row), got shape {y.shape}")
    if not (np.isfinite(X).all() and np.isfinite(y).all()):
        raise ValueError(f"{name}: NaN or inf in the data")
    return X, y


def fit(X: Any, y: Any, epochs: int = 50, X_val: Any = None, y_val: Any = None, step: float = 0.01,
        seed: int = 0, progress: Callable[[int, float, float], None] | None = None) -> Anfis:
    """Train an ANFIS on inputs X (N, d) and outputs y (N,) by the hybrid rule for ``epochs`` epochs.

    ``step``: the initial premise step kappa (scaled units). ``progress(epoch, train_rmse, val_rmse)`` is
    called after every epoch. Raises ValueError on data of the wrong shape, too few samples for the
    consequents, or a rule base too large to solve (inputs > MAX_INPUTS, or the design matrix > MAX_DESIGN).
    """
    del seed  # deterministic: nothing is drawn
    X, y = _check_data(X, y, "X, y")
    N, d = X.shape
    if d > MAX_INPUTS:
        raise ValueError(f"X: {d} inputs make 2^{d} rules; at most {MAX_INPUTS} inputs")
    R, P = 2**d, 2**d * (d + 1)
    if N * P > MAX_DESIGN:
        raise ValueError(f"X: {N} samples x {P} consequent parameters = {N * P:,} entries in the least squares, "
                         f"above {MAX_DESIGN:,}; use fewer samples or inputs")
    if N < P:
        raise ValueError(f"X: {N} samples for {P} consequent parameters ({R} rules x {d + 1}); need at least {P}")
    if isinstance(epochs, bool) or not isinstance(epochs, (int, np.integer)) or epochs < 1:
        raise ValueError(f"epochs: expected an integer >= 1, got {epochs!r}")
    if not (np.isfinite(step) and step > 0):
        raise ValueError(f"step: expected a positive step (scaled units), got {step!r}")
    lo = X.min(axis=0)
    span = X.max(axis=0) - lo
    span[span == 0] = 1.0
    model = Anfis(lo, span, _initial_premises(d), np.zeros((R, d + 1)))
    x = model.scale(X)
    val = None
    if X_val is not None or y_val is not None:
        Xv, yv = _check_data(X_val, y_val, "X_val, y_val")
        if Xv.shape[1] != d:
            raise ValueError(f"X_val: {Xv.shape[1]} inputs, the training data has {d}")
        val = (Xv, yv)
    best: tuple[float, np.ndarray, np.ndarray, int] | None = None
    kappa, errors, since = float(step), [], 0
    premises = model.premises
    for epoch in range(epochs):
        wbar = _normalised(x, premises, _membership(x, premises)[0])
        cons = _consequents(x, wbar, y)
        E, g = _gradient(x, y, premises, cons)
        train = float(np.sqrt(2 * E / N))
        model.premises, model.consequents = premises, cons
        v = _rmse(model(val[0], "X_val"), val[1]) if val is not None else float("nan")
        model.history.append((train, v))
        score = v if val is not None else train
        if best is None or score < best[0]:
            best = (score, premises.copy(), cons.copy(), epoch)
        if progress is not None:
            progress(epoch + 1, train, v)
        errors.append(train)
        kappa, since = _adapt(kappa, errors, since)
        norm = float(np.sqrt((g**2).sum()))
        if norm == 0 or epoch == epochs - 1:
            continue
        premises = _project(premises - kappa * g / norm)
    assert best is not None
    model.premises, model.consequents, model.best_epoch = best[1], best[2], best[3]
    return model


def _adapt(kappa: float, errors: list[float], since: int) -> tuple[float, int]:
    """Jang's rule on the errors since the last change of kappa: x1.1 after four decreases in a row,
    x0.9 after two up-down alternations; returns kappa and the epoch from which to count again."""
    e = errors[since:]
    if len(e) < 5:
        return kappa, since
    s = np.sign(np.diff(e[-5:]))
    if (s < 0).all():
        return kappa * GROW, len(errors) - 1
    if s[0] * s[1] < 0 and s[1] * s[2] < 0 and s[2] * s[3] < 0:
        return kappa * SHRINK, len(errors) - 1
    return kappa, since
