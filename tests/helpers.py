"""Random states inside a mechanism's workspace, and the error measure of the issues: the tests' names
for ``dyncodegen.studies.sampling``, which the benchmarks use as well. ``BAKED``: the recipes whose
parameters are baked into the C, the subject of the checks run on every recipe.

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

__all__ = ["BAKED", "independent_states", "rate_scale", "rel_err", "states"]
