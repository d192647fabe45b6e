"""Recipes: one TOML file per mechanism variant, parsed and checked key by key.

A recipe names the mechanism kind, whether it is elastic, the methods to emit and every
physical parameter. Nothing is defaulted: a missing, unknown, non-numeric or non-physical
value is refused with the file, the key and the reason.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import RecipeError
from .mechanism import BUILDERS
from .mechanism.params import ParamSpec
from .mechanism.parts import Mechanism
from .methods import METHODS

REPO = Path(__file__).resolve().parents[2]
C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if inline int "
    "long register restrict return short signed sizeof static struct switch typedef union unsigned void "
    "volatile while _Bool _Complex _Imaginary bool true false".split())
KEYS_REQUIRED = ("name", "mechanism", "elastic", "methods", "parameters")
KEYS_OPTIONAL = ("description",)
IDENT = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
NAME_MAX = 64  # characters of a recipe name: it prefixes every C symbol and names cache folders


def recipe_dir() -> Path:
    """The folder of the shipped recipes (gen/ in the repository)."""
    return REPO / "gen"


def recipe_names() -> list[str]:
    """Names of the recipes in gen/, sorted."""
    return sorted(p.stem for p in recipe_dir().glob("*.toml"))


@dataclass
class Recipe:
    """A validated recipe."""

    name: str
    mechanism: str
    elastic: bool
    methods: list[str]
    parameters: dict[str, float]
    description: str
    path: Path | None
    specs: tuple[ParamSpec, ...] = field(default=())

    @property
    def display_path(self) -> str:
        """The recipe's path relative to the repository when inside it (stable across clones)."""
        if self.path is None:
            return "<memory>"
        try:
            return str(self.path.resolve().relative_to(REPO))
        except ValueError:
            return str(self.path)

    def mechanism_parts(self) -> Mechanism:
        """The mechanism description built from the parameters; RecipeError when the values overflow."""
        try:
            return BUILDERS[self.mechanism].build(self.parameters, self.elastic, self.name)
        except (OverflowError, ZeroDivisionError) as exc:
            where = self.path if self.path is not None else "<recipe>"
            raise RecipeError(where, "parameters", f"the {self.mechanism} cannot be built from these values "
                              f"({exc}); give physical values in SI units") from None

    def canonical(self) -> dict[str, Any]:
        """Everything that determines the generated code, as plain data."""
        return {"name": self.name, "mechanism": self.mechanism, "elastic": self.elastic,
                "methods": self.methods, "description": self.description,
                "parameters": {k: repr(float(v)) for k, v in sorted(self.parameters.items())},
                "recipe_file": self.display_path}

    def digest(self) -> str:
        """SHA-256 of ``canonical()``."""
        return hashlib.sha256(json.dumps(self.canonical(), sort_keys=True).encode()).hexdigest()


def resolve(name_or_path: str | Path) -> Path:
    """A recipe's path from its name in gen/ or a path to a TOML file."""
    p = Path(name_or_path)
    try:
        if p.suffix == ".toml" or p.exists():
            if not p.is_file():
                raise RecipeError(p, None, "no such recipe file")
            return p
        cand = recipe_dir() / f"{name_or_path}.toml"
        found = cand.is_file()
    except OSError as exc:  # e.g. a name too long for the file system
        raise RecipeError(_short(name_or_path), None, f"not a usable recipe name or path: {exc.strerror}") from None
    if not found:
        known = ", ".join(recipe_names()) or "none"
        raise RecipeError(_short(name_or_path), None, f"no recipe of that name in {recipe_dir()} (known: {known})")
    return cand


def _short(text: object, limit: int = 80) -> str:
    """User text shortened for an error message."""
    s = str(text)
    return s if len(s) <= limit else f"{s[:limit - 20]}...({len(s)} characters)"


def load_recipe(name_or_path: str | Path, overrides: Mapping[str, Any] | None = None) -> Recipe:
    """Parse and validate a recipe; ``overrides`` replaces parameter values (checked alike)."""
    path = resolve(name_or_path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise RecipeError(path, None, f"not valid TOML: {exc}") from None
    except RecursionError:
        raise RecipeError(path, None, "not a usable recipe: its TOML is nested too deeply") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise RecipeError(path, None, f"cannot be read: {getattr(exc, 'strerror', None) or exc}") from None
    return parse(data, path, overrides)


def parse(data: Mapping[str, Any], path: Path | None, overrides: Mapping[str, Any] | None = None) -> Recipe:
    """Validate a recipe's data (already read from TOML)."""
    where = path if path is not None else "<recipe>"
    for key in data:
        if key not in KEYS_REQUIRED + KEYS_OPTIONAL:
            raise RecipeError(where, key, f"unknown key (allowed: {', '.join(KEYS_REQUIRED + KEYS_OPTIONAL)})")
    for key in KEYS_REQUIRED:
        if key not in data:
            raise RecipeError(where, key, "missing")
    name = data["name"]
    if not isinstance(name, str) or not IDENT.fullmatch(name) or name in C_KEYWORDS:
        raise RecipeError(where, "name", f"{_short(repr(name))} is not a valid C identifier (letters, digits, _; "
                                         "starts with a letter; not a C keyword)")
    if len(name) > NAME_MAX:
        raise RecipeError(where, "name", f"has {len(name)} characters; at most {NAME_MAX} (it prefixes every C "
                                         "symbol and names the cache folders)")
    kind = data["mechanism"]
    if not isinstance(kind, str) or kind not in BUILDERS:
        raise RecipeError(where, "mechanism", f"unknown mechanism {_short(repr(kind))} "
                                              f"(known: {', '.join(sorted(BUILDERS))})")
    elastic = data["elastic"]
    if not isinstance(elastic, bool):
        raise RecipeError(where, "elastic", f"must be true or false, got {elastic!r}")
    methods = _methods(where, data["methods"])
    desc = data.get("description", "")
    if not isinstance(desc, str):
        raise RecipeError(where, "description", "must be a string")
    specs = BUILDERS[kind].parameters(elastic)
    params = _parameters(where, data["parameters"], specs, "parameters")
    if overrides:
        params.update(_parameters("params argument", dict(overrides), specs, "params", partial=True))
    return Recipe(name, kind, elastic, methods, params, desc, path, specs)


def _methods(where: object, value: Any) -> list[str]:
    if not isinstance(value, list) or not value:
        raise RecipeError(where, "methods", f"must be a non-empty list of method names ({', '.join(METHODS)})")
    for m in value:
        if not isinstance(m, str) or m not in METHODS:
            raise RecipeError(where, "methods", f"unknown method {m!r} (known: {', '.join(METHODS)})")
    if len(set(value)) != len(value):
        raise RecipeError(where, "methods", "a method is listed twice")
    return list(value)


def _parameters(where: object, table: Any, specs: tuple[ParamSpec, ...], prefix: str,
                partial: bool = False) -> dict[str, float]:
    if not isinstance(table, Mapping):
        raise RecipeError(where, prefix, "must be a table of name = number")
    by_name = {s.name: s for s in specs}
    out: dict[str, float] = {}
    for key, value in table.items():
        k = f"{prefix}.{key}"
        if key not in by_name:
            raise RecipeError(where, k, f"unknown parameter (expected: {', '.join(by_name)})")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise RecipeError(where, k, f"must be a number, got {_short(repr(value))}")
        try:
            finite = math.isfinite(value)
        except OverflowError:  # an integer beyond any float
            finite = False
        if not finite:
            raise RecipeError(where, k, f"must be finite, got {_short(repr(value))}")
        why = by_name[key].violation(float(value))
        if why:
            raise RecipeError(where, k, why)
        out[key] = float(value)
    if not partial:
        missing = [s.name for s in specs if s.name not in out]
        if missing:
            raise RecipeError(where, f"{prefix}.{missing[0]}", f"missing (every parameter must be given: "
                                                               f"{', '.join(missing)} are not)")
    return out
