"""Direct-dynamics methods. Each maps a ``Tree`` to the same outputs:
``ddq`` (tree accelerations), ``f_cut`` (force each chain exerts on the platform, stacked)
and ``cond`` (condition estimates of every matrix it inverts); a method that needs more
inputs than (q, dq, tau, f_ext) lists them as ``extra_inputs`` (name, symbol, doc). Methods
never name a robot.
"""

from __future__ import annotations

from collections.abc import Callable

from ..symbolic.closure import Tree
from . import lda, scdd, scdd_lagged

Outputs = dict[str, object]
METHODS: dict[str, Callable[[Tree], Outputs]] = {"lda": lda.forward, "scdd": scdd.forward,
                                                 "scdd_lagged": scdd_lagged.forward}
DOCS: dict[str, str] = {
    "lda": "Lagrange-D'Alembert: projection onto the independent coordinates, one solve of size n_c",
    "scdd": "exact SCDD: chain-wise solves, one solve on the platform, no lag",
    "scdd_lagged": "the chapter's SCDD (steps 1-5), closed through lagged independent accelerations",
}
