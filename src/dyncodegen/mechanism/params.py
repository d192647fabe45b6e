"""Parameter specifications: name, unit, the physical bound it must satisfy, meaning."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Bound = Literal["positive", "nonnegative", "any", "count"]
# The largest count a recipe may ask for: the model grows as count^3 (n_ek = 4 already takes gcc
# minutes per HEXA kernel), so a larger one is refused before any work starts.
COUNT_MAX = 8


@dataclass(frozen=True)
class ParamSpec:
    """One physical parameter a builder needs."""

    name: str
    unit: str
    bound: Bound
    doc: str
    default: float | None = None  # only the optional parameters have one (friction: none by default)

    def violation(self, value: float) -> str | None:
        """Why ``value`` is not physical for this parameter, or None if it is."""
        if self.bound == "positive" and not value > 0:
            return f"must be > 0 ({self.doc}, {self.unit}), got {value!r}"
        if self.bound == "count" and not (1 <= value <= COUNT_MAX and float(value).is_integer()):
            return f"must be a whole number from 1 to {COUNT_MAX} ({self.doc}), got {value!r}"
        if self.bound == "nonnegative" and not value >= 0:
            return f"must be >= 0 ({self.doc}, {self.unit}), got {value!r}"
        return None


# Friction on every drive, optional in every recipe: a viscous coefficient and a Coulomb force, smoothed
# as fc tanh(dq / FRICTION_EPS) (docs/parameters.md). None by default.
FRICTION = (
    ParamSpec("fv", "N m s/rad", "nonnegative", "viscous friction on each drive (N s/m on a linear drive)", 0.0),
    ParamSpec("fc", "N m", "nonnegative", "Coulomb friction on each drive (N on a linear drive)", 0.0),
)
