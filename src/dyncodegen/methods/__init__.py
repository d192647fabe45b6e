"""Direct-dynamics methods. Each maps a ``Tree`` to the same outputs:
``ddq`` (tree accelerations), ``f_cut`` (force each chain exerts on the platform, stacked)
and ``cond`` (condition estimates of every matrix it inverts); a method that needs more
inputs than (q, dq, tau, f_ext) lists them as ``extra_inputs`` (name, symbol, doc). Methods
never name a robot.
"""

from __future__ import annotations

from collections.abc import Callable

from ..mechanism.parts import MechanismDef
from ..symbolic.closure import Tree
from . import kkt, lda, scdd, scdd_lagged

Outputs = dict[str, object]
METHODS: dict[str, Callable[[Tree], Outputs]] = {"lda": lda.forward, "scdd": scdd.forward,
                                                 "scdd_lagged": scdd_lagged.forward, "kkt": kkt.forward}
# Methods with a Baumgarte-stabilised variant, forward(tree, baumgarte), for the tree-state simulator.
STABILISED: dict[str, Callable[..., Outputs]] = {"scdd": scdd.forward, "kkt": kkt.forward}
# Methods that need a closure: a serial mechanism (one chain, a point at its tip) has none, and its forward
# dynamics is lda's, M ddq = tau - h with W = 1 (docs/mechanisms.md).
NEEDS_CLOSURE = ("scdd", "scdd_lagged")


def refusal(method: str, mech: MechanismDef) -> str | None:
    """Why ``method`` does not apply to ``mech``, or None when it does (checked before any code is made)."""
    if method in NEEDS_CLOSURE and mech.serial:
        return (f"{method} does not apply to the serial {mech.name}: with no closure there is nothing to solve "
                f"simultaneously, and lda is its forward dynamics (W = 1, M ddq = tau - h)")
    if method in NEEDS_CLOSURE and mech.loops:
        return (f"{method} does not apply to {mech.name}: it solves chain by chain and meets at the platform, "
                f"but {mech.name}'s loops close inside a chain ({', '.join(lp.name for lp in mech.loops)}); "
                "lda projects onto the independent coordinates whatever closes where")
    return None


DOCS: dict[str, str] = {
    "lda": "Lagrange-D'Alembert: projection onto the independent coordinates, one solve of size n_c",
    "scdd": "exact SCDD: chain-wise solves, one solve on the platform, no lag",
    "scdd_lagged": "the chapter's SCDD (steps 1-5), closed through lagged independent accelerations",
    "kkt": "constraint space: the chains' mass matrices factorised one by one, one solve in the closure forces "
           "with C M^-1 C' (regular at serial and parallel singularities)",
}
