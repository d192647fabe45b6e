"""The verification scenario, in one place: the chapter's section 5.3 set-up that the verification
experiment, the lagged-loop study and the simulation benchmark share.

- the recipes: the elastic five-bar (``RECIPE``) and its rigid counterpart (``RIGID_RECIPE``), made
  the elastic one with its deflections locked by ``locked_rigid_params`` (read from the recipes, not
  written down twice);
- the line: the end effector from ``P_A`` to ``P_E`` (quintic time law, ``trajectory.line``);
- the timing: ``T_MOVE`` along the line, then ``T_REST`` at rest;
- the steps: ``DTS``, the verification's step sizes.
"""

from __future__ import annotations

from pathlib import Path

RECIPE = "fivebar_elastic"
RIGID_RECIPE = "fivebar"
P_A, P_E = (-0.15, 0.45), (0.15, 0.45)  # m
T_MOVE, T_REST = 0.5, 0.2  # s
DTS = (1e-4, 1e-5, 5e-6)  # s: 1e-4 shows RK4's truncation in the closure drift, the finer ones rounding


def locked_rigid_params(elastic: str | Path = RECIPE, rigid: str | Path = RIGID_RECIPE) -> dict[str, float]:
    """The overrides that make ``rigid`` the ``elastic`` recipe with its deflections locked: every
    parameter the two share, at the elastic recipe's value, where the rigid recipe's differs. For the
    shipped five-bars that is the elbow masses, ``{"mj": 0.2}`` (the rigid recipe has none)."""
    from ..recipe import load_recipe

    e, r = load_recipe(elastic).parameters, load_recipe(rigid).parameters
    return {k: e[k] for k, v in r.items() if k in e and e[k] != v}
