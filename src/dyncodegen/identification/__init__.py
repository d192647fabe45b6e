"""Identification of a mechanism's parameters from motion and torques, on the regressor of its closed
loop (docs/parameters.md, docs/identification.md): the identifiable combinations of the standard
parameters (``base``), the data in (``data``: differentiation, tree states), weighted least squares
(``estimate``), the physically consistent estimate (``consistent``), excitation trajectories
(``excitation``) and the sample files of the command line (``files``). The second seed's method has its
own three: its differentiation (``differentiation``, eqs. 7-12), its learned maps (``anfis``) and the
extraction of A and H from a torque map by acceleration differences (``extraction``, eqs. 13-16, 26-35)."""

from .base import RANK_TOL, BaseParameters, base_from_stack, base_parameters
from .estimate import Identification, identify, standard_variant

__all__ = ["RANK_TOL", "BaseParameters", "Identification", "base_from_stack", "base_parameters", "identify",
           "standard_variant"]
