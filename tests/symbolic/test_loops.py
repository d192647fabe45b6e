"""Loops inside a chain (``parts.Loop``, ``closure._loop``): their C and C' dq against CasADi's own
differentiation of c, at random configurations on and off the closed pose, written in a joint's axes
(the pantograph's frame 0) and in world axes (frame -1, which no shipped recipe uses)."""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from dyncodegen.recipe import load_recipe
from dyncodegen.symbolic.closure import build_tree


@pytest.mark.parametrize("frame,axes", [(0, None), (-1, None), (0, (0, 1, 2)), (3, (0, 1, 2))])
def test_loop_jacobians_are_the_derivatives_of_c(frame: int, axes: tuple[int, ...] | None) -> None:
    """``axes=(0, 1, 2)`` keeps the leg frame's normal row too, which the recipe leaves out: c is zero along it
    for every pose of this planar leg, but C's row is not, and it holds the term of the frame's rotation
    (d x w, normal to the leg's plane) that the in-plane rows never see. ``frame=3`` (the knee joint q_vk,
    pitch under the yaw) writes them in a frame with an angular acceleration of its own (the yaw rate times
    the pitch rate), whose term al x d is normal to the plane too."""
    mech = load_recipe("pantograph").mechanism_parts()
    mech = replace(mech, loops=tuple(replace(lp, frame=frame, axes=axes or lp.axes) for lp in mech.loops))
    t = build_tree(mech)
    assert t.groups == [len(axes or (0, 2))] * 2
    f = ca.Function("f", [t.q, t.dq], [t.C, ca.jacobian(t.c, t.q), t.Cdot_dq,
                                       ca.mtimes(ca.jacobian(ca.mtimes(t.C, t.dq), t.q), t.dq)])
    rng = np.random.default_rng(5 - frame)
    q0, _ = mech.assemble_closed_form([0.3, 0.02])
    for k in range(6):
        q = np.array(q0, dtype=float) + (0.0 if k == 0 else 0.05) * rng.normal(size=t.nq)  # k > 0: off the pose
        dq = rng.normal(size=t.nq)
        C, Cj, vp, vpj = (np.array(x) for x in f(q, dq))
        assert np.abs(C - Cj).max() <= 1e-13 * max(1.0, np.abs(Cj).max())
        assert np.abs(vp - vpj).max() <= 1e-12 * max(1.0, np.abs(vpj).max())
        assert np.abs(C).max() > 1e-2 and np.abs(vp).max() > 1e-3  # the checks can fail
