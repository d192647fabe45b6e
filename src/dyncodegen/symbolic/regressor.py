"""The tree's inverse dynamics as linear in the standard parameters (method.md section 9).

``standard_tree`` builds the tree of ``mechanism.standard.standard_mechanism``: every frame's
inertia, the point masses and the springs are symbols ``pi``, and ``chain.py`` writes the dynamics
in them, so M_t ddq + h_t (gravity and springs included) is linear in pi by construction and its
Jacobian, the tree regressor Y_t, holds no pi. The closed mechanism's regressor projects it as
``inverse`` does (``codegen.model``).
"""

from __future__ import annotations

import casadi as ca

from ..mechanism.parts import MechanismDef
from ..mechanism.standard import StandardParameter, standard_mechanism
from .closure import Tree, build_tree


def standard_tree(mech: MechanismDef) -> tuple[Tree, ca.SX, list[StandardParameter]]:
    """The tree of ``mech`` with a symbol per standard parameter: (tree, pi, pi's specs)."""
    sm, pi, specs = standard_mechanism(mech)
    return build_tree(sm), pi, specs


def tree_regressor(t: Tree, pi: ca.SX, ddq: ca.SX) -> ca.SX:
    """Y_t (nq x npi) with M_t ddq + h_t = Y_t pi: the generalized forces, springs and gravity included,
    that the open tree needs for the accelerations ddq."""
    Mt, ht = t.tree_mass_bias()
    Yt = ca.jacobian(ca.mtimes(Mt, ddq) + ht, pi)
    if ca.depends_on(Yt, pi):
        raise AssertionError(f"{t.mech.name}: the tree dynamics is not linear in the standard parameters")
    return Yt
