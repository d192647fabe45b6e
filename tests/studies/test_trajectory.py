"""Reference motions: the line's end-effector path, its inverse kinematics and velocities.

References: the line's closed form (a quintic in time along p_a -> p_e), the forward kinematics
of the joint motion (``end_effector``), and finite differences of the joint positions.
"""

from __future__ import annotations

import numpy as np
import pytest

import dyncodegen as dc
from dyncodegen.studies import trajectory
from dyncodegen.studies.scenario import P_A, P_E

pytestmark = [pytest.mark.study]


def test_line_out_and_back() -> None:
    """Starts at p_a, reaches p_e at t_move with zero velocity, and returns to p_a at 2 t_move."""
    t = np.array([0.0, 0.25, 0.5, 1.0])
    X, dX, ddX = trajectory.line(t, P_A, P_E, 0.5, back=True)
    assert np.allclose(X[[0, 2, 3]], [P_A, P_E, P_A], atol=1e-15)
    assert np.allclose(X[1], np.mean([P_A, P_E], axis=0), atol=1e-15)  # the quintic's midpoint
    assert np.allclose(dX[[0, 2, 3]], 0.0, atol=1e-15) and np.allclose(ddX[[0, 2, 3]], 0.0, atol=1e-12)


def test_line_motion_follows_the_line(fivebar: dc.runtime.Mechanism) -> None:
    """The joint motion's end effector is on the line to the IK tolerance, and its joint velocities
    are the time derivatives of its positions (central differences, error O(h^2))."""
    h = 1e-5
    t = np.linspace(0.05, 0.95, 7)
    m = trajectory.line_motion(fivebar, t, P_A, P_E, 0.5, back=True)
    X = trajectory.line(t, P_A, P_E, 0.5, back=True)[0]
    assert np.abs(trajectory.end_effector(fivebar, m.q) - X).max() < 1e-11
    lo = trajectory.line_motion(fivebar, t - h, P_A, P_E, 0.5, back=True)
    hi = trajectory.line_motion(fivebar, t + h, P_A, P_E, 0.5, back=True)
    assert np.abs((hi.q - lo.q) / (2 * h) - m.dq).max() < 1e-7
    assert trajectory.torques(fivebar, m).shape == (len(t), fivebar.nu)
