"""Random states inside a mechanism's workspace, and the error measure of the issues: the tests' names
for ``dyncodegen.studies.sampling``, which the benchmarks use as well."""

from __future__ import annotations

from dyncodegen.studies.sampling import independent_states, rate_scale, rel_err, states

__all__ = ["independent_states", "rate_scale", "rel_err", "states"]
