"""Runtime parameters: which of a recipe's parameters stay symbols in the generated C, and the parts
built with them (docs/parameters.md, "Runtime parameters").

A recipe's ``runtime_parameters`` is a list of its parameter names, or one of

- ``"inertial"``: every mass and inertia it names (units kg and kg m^2: link, point and platform
  masses, rotor and platform inertias);
- ``"all"``: every numeric parameter (not the structural counts such as ``n_ek``);
- ``"standard"``: the standard parameters themselves (``mechanism.standard``), so the C takes pi.

Structural parameters never become runtime ones. The builders compute with ``mechanism.symmath``, so
lengths and angles can be symbols too; the home pose, the assembly's starting guess and the workspace
box stay the recipe's numbers. A builder that needs a parameter's value as a number (to pick a branch)
cannot take it as a symbol; that is found by building and reported by name.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import casadi as ca

from .params import ParamSpec
from .parts import MechanismDef
from .standard import standard_mechanism, standard_parameters

CHOICES = ("inertial", "all", "standard")
INERTIAL_UNITS = ("kg", "kg m^2")


@dataclass(frozen=True)
class Binding:
    """The runtime parameters of a build: the vector p the C takes, entry by entry.

    ``mode`` is ``"recipe"`` (p holds recipe parameters, ``names``) or ``"standard"`` (p is pi)."""

    mode: str
    names: tuple[str, ...]
    units: tuple[str, ...]
    docs: tuple[str, ...]
    defaults: tuple[float, ...]
    bounds: tuple[str, ...]

    @property
    def size(self) -> int:
        """Length of p."""
        return len(self.names)


def resolve(value: Any, specs: Sequence[ParamSpec]) -> tuple[str, ...] | str:
    """The recipe's ``runtime_parameters`` as recipe names (in the recipe's order), or ``"standard"``;
    ValueError naming what is wrong."""
    by_name = {s.name: s for s in specs}
    if isinstance(value, str):
        if value not in CHOICES:
            raise ValueError(f"must be a list of parameter names or one of {', '.join(map(repr, CHOICES))}, "
                             f"got {value!r}")
        if value == "standard":
            return "standard"
        if value == "inertial":
            return tuple(s.name for s in specs if s.unit in INERTIAL_UNITS)
        return tuple(s.name for s in specs if s.bound != "count")
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        raise ValueError(f"must be a non-empty list of parameter names or one of {', '.join(map(repr, CHOICES))}, "
                         f"got {value!r}")
    unknown = [v for v in value if v not in by_name]
    if unknown:
        what = "is not a parameter" if len(unknown) == 1 else "are not parameters"
        raise ValueError(f"{', '.join(map(repr, unknown))} {what} of this recipe (it has {', '.join(by_name)})")
    counts = [v for v in value if by_name[v].bound == "count"]
    if counts:
        raise ValueError(f"{', '.join(map(repr, counts))}: structural counts fix the model's size and cannot be "
                         "runtime parameters")
    twice = sorted({v for v in value if value.count(v) > 1})
    if twice:
        raise ValueError(f"{', '.join(map(repr, twice))} named more than once")
    return tuple(s.name for s in specs if s.name in value)


def bind(build: Callable[[Mapping[str, Any]], MechanismDef], params: Mapping[str, float],
         specs: Sequence[ParamSpec], runtime: tuple[str, ...] | str) -> tuple[MechanismDef, ca.SX, Binding]:
    """The parts with symbols for the runtime parameters: (mechanism, p, binding).

    ``build`` maps parameter values (numbers or symbols) to parts. In ``"standard"`` mode the numeric parts
    are rebuilt with a symbol per standard parameter."""
    if runtime == "standard":
        numeric = build(params)
        mech, pi, sspecs = standard_mechanism(numeric)
        _, values = standard_parameters(numeric)
        return mech, pi, Binding("standard", tuple(s.name for s in sspecs), tuple(s.unit for s in sspecs),
                                 tuple(s.doc for s in sspecs), tuple(float(v) for v in values),
                                 tuple("standard" for _ in sspecs))
    by_name = {s.name: s for s in specs}
    names = tuple(runtime)
    p = ca.SX.sym("p", len(names))
    values = dict(params)
    values.update({n: p[k] for k, n in enumerate(names)})
    try:
        mech = build(values)
    except Exception as exc:  # noqa: BLE001 - a builder that needs a number: find which parameter
        culprits = [n for n in names if not _builds(build, params, n)]
        raise ValueError(f"{', '.join(map(repr, culprits or names))} cannot be runtime parameters of this "
                         f"mechanism: its builder needs {'its' if len(culprits) == 1 else 'their'} value as a number "
                         f"({type(exc).__name__}: {str(exc).splitlines()[0][:120] if str(exc) else ''})") from None
    # The home pose, the assembly's starting guess and the workspace box stay the recipe's numbers (from the
    # geometry at its values): the C starts Newton there, and Python rebuilds them for values bound later.
    numeric = build(params)
    mech = replace(mech, home=numeric.home, home_guess=numeric.home_guess, workspace=numeric.workspace)
    return mech, p, Binding("recipe", names, tuple(by_name[n].unit for n in names),
                            tuple(by_name[n].doc for n in names), tuple(float(params[n]) for n in names),
                            tuple(by_name[n].bound for n in names))


def _builds(build: Callable[[Mapping[str, Any]], MechanismDef], params: Mapping[str, float], name: str) -> bool:
    try:
        build({**params, name: ca.SX.sym(name)})
    except Exception:  # noqa: BLE001
        return False
    return True
