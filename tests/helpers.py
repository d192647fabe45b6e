"""Random states inside a mechanism's workspace, and the error measure of the issues: the tests' names
for ``dyncodegen.studies.sampling``, which the benchmarks use as well. ``BAKED``: the recipes whose
parameters are baked into the C, the subject of the checks run on every recipe; ``CLOSED``: those of them
with a closure (a serial arm has nothing to close); ``SCDD``: those that build scdd and scdd_lagged (a serial
arm has no closure to solve simultaneously, the pantograph's loops close inside its one chain).

A recipe with ``runtime_parameters`` has the same parts as its baked twin, and
``tests/runtime/test_runtime_parameters.py`` holds every one of its functions equal to the twin's to 1e-12
(at the recipe's values and at others). A check of the dynamics passed by the twin therefore passes for
the variant, and repeating it there (a HEXA among them) would only cost time. The checks that are about
the variant's own C run on every recipe: the regressor's exactness, the generated code's staleness.
"""

from __future__ import annotations

from dyncodegen.recipe import load_recipe, recipe_names
from dyncodegen.studies.sampling import independent_states, rate_scale, rel_err, states

BAKED = [n for n in recipe_names() if not load_recipe(n).runtime]
# the baked recipes with a closure (the methods and checks of closed loops apply); the others are serial
CLOSED = [n for n in BAKED if not load_recipe(n).mechanism_parts().serial]
SCDD = [n for n in BAKED if "scdd" in load_recipe(n).methods]

__all__ = ["BAKED", "CLOSED", "SCDD", "independent_states", "rate_scale", "rel_err", "states"]
