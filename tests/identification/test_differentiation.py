"""The second seed's differentiation (identification/differentiation.py): its weights against their
derivation (scipy's Savitzky-Golay weights, eq. 11 applied twice), exactness on polynomials, and the
truncation error's order on a sine (halving dt divides it by 4)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import savgol_coeffs

from dyncodegen.identification.differentiation import CURVATURE_9, SLOPE_5, central, parabola, rates


def test_weights_are_the_seeds() -> None:
    # eq. (11) is the five-point least-squares parabola's slope (use='dot': weights in sample order)
    assert np.allclose(SLOPE_5, savgol_coeffs(5, 2, deriv=1, use="dot"), atol=1e-15)
    assert np.allclose(SLOPE_5 * 10, [-2, -1, 0, 1, 2])
    # eq. (12) as the seed prints it: (4, 4, 1, -4, -10, -4, 1, 4, 4) / 100
    assert np.allclose(CURVATURE_9 * 100, [4, 4, 1, -4, -10, -4, 1, 4, 4], atol=1e-13)


@pytest.mark.parametrize("scheme", ["central", "parabola"])
def test_exact_on_a_parabola(scheme: str) -> None:
    dt = 1e-3
    t = np.arange(40) * dt
    q = np.column_stack([3.0 - 2.0 * t + 5.0 * t**2, 0.5 * t**2])
    m = rates(q, dt, scheme)
    tk = t[m.keep]
    assert np.abs(m.q - q[m.keep]).max() == 0
    assert np.abs(m.dq - np.column_stack([-2.0 + 10.0 * tk, tk])).max() < 1e-9
    assert np.abs(m.ddq - np.array([10.0, 1.0])).max() < 1e-6
    assert m.keep == (slice(1, 39) if scheme == "central" else slice(4, 36))


@pytest.mark.parametrize("scheme, dq_coef, ddq_coef", [
    # the leading truncation terms: rate error c3 dt^2 q(3), acceleration error c4 dt^2 q(4), with
    # c3 = sum_i w_i i^3 / 6 and c4 = sum_m c_m m^4 / 24 over each stencil's weights
    ("central", 1 / 6, 1 / 12),
    ("parabola", 3.4 / 6, 27.2 / 24),
])
def test_second_order_on_a_sine(scheme: str, dq_coef: float, ddq_coef: float) -> None:
    """On q = sin 3t the errors are the leading truncation terms (2 %), so they fall as dt^2."""
    errs = []
    for dt in (2e-3, 1e-3):
        t = np.arange(0, 1, dt)
        m = rates(np.sin(3 * t), dt, scheme)
        tk = t[m.keep]
        errs.append((np.abs(m.dq[:, 0] - 3 * np.cos(3 * tk)).max(), np.abs(m.ddq[:, 0] + 9 * np.sin(3 * tk)).max()))
    for k in range(2):
        assert errs[0][k] / errs[1][k] == pytest.approx(4.0, rel=0.03)
    # max |q(3)| = 27 and max |q(4)| = 81 are reached inside the kept range
    assert errs[1][0] == pytest.approx(27 * 1e-6 * dq_coef, rel=0.02)
    assert errs[1][1] == pytest.approx(81 * 1e-6 * ddq_coef, rel=0.02)
    w, c = (SLOPE_5, CURVATURE_9) if scheme == "parabola" else (np.array([-0.5, 0, 0.5]), np.array([1.0, -2, 1]))
    i, m_ = np.arange(len(w)) - len(w) // 2, np.arange(len(c)) - len(c) // 2
    assert (w * i**3).sum() / 6 == pytest.approx(dq_coef) and (c * m_**4).sum() / 24 == pytest.approx(ddq_coef)


def test_bad_input() -> None:
    with pytest.raises(ValueError, match="needs at least 9"):
        parabola(np.zeros((8, 2)), 1e-3)
    with pytest.raises(ValueError, match="needs at least 3"):
        central(np.zeros(2), 1e-3)
    with pytest.raises(ValueError, match=r"q: expected shape"):
        central(np.zeros((4, 2, 2)), 1e-3)
    with pytest.raises(ValueError, match="dt"):
        central(np.zeros(5), 0.0)
    with pytest.raises(ValueError, match="NaN"):
        central(np.array([0.0, np.nan, 1.0]), 1e-3)
    with pytest.raises(ValueError, match="scheme"):
        rates(np.zeros(10), 1e-3, "spline")
