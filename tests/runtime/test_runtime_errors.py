"""Bad input gets a clear error naming the argument; C never sees a wrong-sized buffer."""

from __future__ import annotations

import numpy as np
import pytest

import dyncodegen as dc
from dyncodegen.errors import AssemblyError


@pytest.fixture(scope="module")
def state(fivebar_elastic: dc.runtime.Mechanism) -> tuple[np.ndarray, np.ndarray]:
    return fivebar_elastic.assemble([2.0, 0.0, 1.1, 0.0], [0.1, 0.0, -0.1, 0.0])


def test_wrong_lengths(fivebar_elastic: dc.runtime.Mechanism, state: tuple) -> None:
    m, (q, dq) = fivebar_elastic, state
    with pytest.raises(ValueError, match=r"^q: expected a vector of length 6"):
        m.forward("lda", q[:5], dq, [0, 0])
    with pytest.raises(ValueError, match=r"^tau: expected a vector of length 2"):
        m.forward("lda", q, dq, [0, 0, 0])
    with pytest.raises(ValueError, match=r"^f_ext: expected"):
        m.forward("scdd", q, dq, [0, 0], f_ext=[1.0])
    with pytest.raises(ValueError, match=r"^q_ind: expected a vector of length 4"):
        m.assemble([2.0, 1.1], [0.0, 0.0])
    with pytest.raises(ValueError, match=r"^ddq: expected"):
        m.inverse(q, dq, np.zeros((2, 3)))


def test_non_finite_named(fivebar_elastic: dc.runtime.Mechanism, state: tuple) -> None:
    m, (q, dq) = fivebar_elastic, state
    bad = dq.copy()
    bad[2] = np.nan
    with pytest.raises(ValueError, match=r"forward_lda: dq contains NaN or inf"):
        m.forward("lda", q, bad, [0, 0])
    with pytest.raises(ValueError, match=r"f_ext contains NaN"):
        m.forward("scdd", q, dq, [0, 0], f_ext=[np.inf, 0.0])


def test_batch_shapes_and_failing_index(fivebar_elastic: dc.runtime.Mechanism, state: tuple) -> None:
    m, (q, dq) = fivebar_elastic, state
    Q = np.tile(q, (5, 1))
    dQ = np.tile(dq, (5, 1))
    with pytest.raises(ValueError, match=r"^TAU: expected an array of shape \(5, 2\)"):
        m.forward_batch("lda", Q, dQ, np.zeros((4, 2)))
    with pytest.raises(ValueError, match=r"^Q: expected an array of shape"):
        m.forward_batch("lda", q, dQ, np.zeros((5, 2)))
    dQ[3, 0] = np.nan
    with pytest.raises(ValueError, match=r"dQ contains NaN or inf \(state 3\)"):
        m.forward_batch("scdd", Q, dQ, np.zeros((5, 2)))


def test_unknown_method_and_backend(fivebar_elastic: dc.runtime.Mechanism, state: tuple) -> None:
    m, (q, dq) = fivebar_elastic, state
    with pytest.raises(ValueError, match=r"method: 'euler' is not generated"):
        m.forward("euler", q, dq, [0, 0])
    with pytest.raises(ValueError, match=r"backend: expected 'c' or 'casadi'"):
        m.forward("lda", q, dq, [0, 0], backend="fortran")


def test_cannot_assemble(fivebar: dc.runtime.Mechanism) -> None:
    """Drives pointing apart put the elbows more than 2*l2 apart: no closure."""
    with pytest.raises(AssemblyError, match="closure has no solution"):
        fivebar.assemble([np.pi, 0.0], [0.0, 0.0])


def test_inverse_refuses_inconsistent_accelerations(fivebar: dc.runtime.Mechanism) -> None:
    q, dq = fivebar.assemble([2.0, 1.1], [0.3, -0.2])
    ddq = fivebar.forward("lda", q, dq, [0.5, 0.5])
    ddq[1] += 1.0  # the passive acceleration no longer matches the drives
    with pytest.raises(ValueError, match="violate the closure"):
        fivebar.inverse(q, dq, ddq)
