"""The builders' arithmetic on numbers or CasADi symbols alike, so that any numeric parameter (a length,
an angle) can be a runtime one (``runtime_parameters = "all"``).

Each function calls ``math`` on floats, as the builders always did (the baked recipes' parts, and so
their C, do not change), and CasADi on symbols. A builder's validity checks (a rod that cannot reach)
cannot branch on a symbol: ``numeric`` says when they can run; the values bound at run time are checked by
building the parts with them (``Mechanism.with_parameters``).
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca

__all__ = ["acos", "asin", "atan2", "clamp", "cos", "hypot", "numeric", "sin", "sqrt"]


def numeric(*xs: Any) -> bool:
    """True when none of xs is a CasADi expression."""
    return not any(isinstance(x, (ca.SX, ca.MX, ca.DM)) for x in xs)


def cos(x: Any) -> Any:
    return math.cos(x) if numeric(x) else ca.cos(x)


def sin(x: Any) -> Any:
    return math.sin(x) if numeric(x) else ca.sin(x)


def sqrt(x: Any) -> Any:
    return math.sqrt(x) if numeric(x) else ca.sqrt(x)


def asin(x: Any) -> Any:
    return math.asin(x) if numeric(x) else ca.asin(x)


def acos(x: Any) -> Any:
    return math.acos(x) if numeric(x) else ca.acos(x)


def atan2(y: Any, x: Any) -> Any:
    return math.atan2(y, x) if numeric(y, x) else ca.atan2(y, x)


def hypot(x: Any, y: Any) -> Any:
    return math.hypot(x, y) if numeric(x, y) else ca.sqrt(x * x + y * y)


def clamp(x: Any, lo: float, hi: float) -> Any:
    """x limited to [lo, hi]."""
    return max(lo, min(hi, x)) if numeric(x) else ca.fmin(ca.fmax(x, lo), hi)
