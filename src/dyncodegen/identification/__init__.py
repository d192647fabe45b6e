"""Identification of a mechanism's parameters from motion and torques, on the regressor of its closed
loop (docs/parameters.md): the identifiable combinations of the standard parameters (``base``)."""

from .base import RANK_TOL, BaseParameters, base_from_stack, base_parameters

__all__ = ["RANK_TOL", "BaseParameters", "base_from_stack", "base_parameters"]
