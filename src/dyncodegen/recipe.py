"""Recipes: one TOML file per mechanism variant (a "recipe", the one word for it), parsed and checked.

A recipe names the mechanism kind, whether it is elastic, the methods to emit and every
physical parameter. Nothing is defaulted but the drives' friction (``fv``, ``fc``: none unless given): a
missing, unknown, non-numeric or non-physical value is refused with the file, the key and the reason.
"""

from __future__ import annotations

import math
import os
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import RecipeError
from .mechanism import BUILDERS
from .mechanism.binding import Binding, bind
from .mechanism.binding import resolve as resolve_runtime
from .mechanism.params import FRICTION, ParamSpec
from .mechanism.parts import MechanismDef, with_friction
from .methods import METHODS, refusal
from .resources import shipped

RECIPES_ENV = "DYNCODEGEN_RECIPES"  # colon-separated folders of the user's own recipes, searched first
C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if inline int "
    "long register restrict return short signed sizeof static struct switch typedef union unsigned void "
    "volatile while _Bool _Complex _Imaginary bool true false".split())
KEYS_REQUIRED = ("name", "mechanism", "elastic", "methods", "parameters")
KEYS_OPTIONAL = ("description", "runtime_parameters")
IDENT = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
NAME_MAX = 64  # characters of a recipe name: it prefixes every C symbol and names cache folders


def recipe_dir() -> Path:
    """The folder of the shipped recipes (``gen/``)."""
    return shipped("gen")


def search_path() -> list[tuple[Path, str]]:
    """The folders recipes are looked up in, first match first: those of $DYNCODEGEN_RECIPES (the CLI's
    ``--recipes DIR`` adds to it), then the shipped ``gen/``. Each with its origin: 'user' or 'shipped'."""
    dirs = [(Path(d).expanduser(), "user") for d in os.environ.get(RECIPES_ENV, "").split(os.pathsep) if d]
    return [*dirs, (recipe_dir(), "shipped")]


def add_search_dirs(dirs: list[str] | tuple[str, ...]) -> None:
    """Put ``dirs`` first on the search path (the CLI's ``--recipes DIR``), for this process and its children."""
    if dirs:
        rest = os.environ.get(RECIPES_ENV, "")
        os.environ[RECIPES_ENV] = os.pathsep.join([*(str(Path(d).expanduser().absolute()) for d in dirs),
                                                   *([rest] if rest else [])])


@dataclass(frozen=True)
class Found:
    """A recipe file on the search path."""

    name: str
    path: Path
    origin: str  # 'user' or 'shipped'
    shadows: tuple[Path, ...] = ()  # later files of the same name it hides (a shipped one among them)


def find_recipes() -> list[Found]:
    """Every recipe on the search path, by name; a name found twice is the first one, shadowing the rest."""
    seen: dict[str, Found] = {}
    for folder, origin in search_path():
        try:
            files = sorted(folder.glob("*.toml")) if folder.is_dir() else []
        except OSError:
            files = []
        for p in files:
            if p.stem in seen:
                f = seen[p.stem]
                seen[p.stem] = Found(f.name, f.path, f.origin, (*f.shadows, p))
            else:
                seen[p.stem] = Found(p.stem, p, origin)
    return [seen[n] for n in sorted(seen)]


def recipe_names() -> list[str]:
    """Names of the recipes on the search path (the shipped ones and the user's), sorted."""
    return [f.name for f in find_recipes()]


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
    runtime: tuple[str, ...] | str = ()  # runtime parameters: recipe names, or "standard" (mechanism.binding)

    @property
    def display_path(self) -> str:
        """``gen/<name>.toml`` for a shipped recipe, wherever the package is installed (the same header
        and build key for an editable and a wheel install); else the file's absolute path."""
        if self.path is None:
            return "<memory>"
        path = self.path.resolve()
        if path.parent == recipe_dir().resolve():
            return f"gen/{path.name}"
        return str(path)

    def build_parts(self, values: Mapping[str, Any]) -> MechanismDef:
        """The parts for parameter values (numbers or symbols): the builder's, with the drives' friction."""
        mech = BUILDERS[self.mechanism].build(values, self.elastic, self.name)
        return with_friction(mech, values["fv"], values["fc"])

    def mechanism_parts(self) -> MechanismDef:
        """The mechanism description built from the parameters; RecipeError when the values overflow."""
        try:
            return self.build_parts(self.parameters)
        except (OverflowError, ZeroDivisionError) as exc:
            where = self.path if self.path is not None else "<recipe>"
            raise RecipeError(where, "parameters", f"the {self.mechanism} cannot be built from these values "
                              f"({exc}); give physical values in SI units") from None

    def bound_parts(self) -> tuple[MechanismDef, Any, Binding] | None:
        """The parts with symbols for the runtime parameters, the vector p of them and its binding; None
        for a recipe without ``runtime_parameters``."""
        if not self.runtime:
            return None
        self.mechanism_parts()  # a RecipeError here for values the builder cannot take
        try:
            return bind(self.build_parts, self.parameters, self.specs, self.runtime)
        except ValueError as exc:
            raise RecipeError(self.path if self.path is not None else "<recipe>", "runtime_parameters",
                              str(exc)) from None

    def canonical(self) -> dict[str, Any]:
        """Everything that determines the generated code, as plain data (optional parameters at their
        defaults left out, so adding one does not change existing recipes' keys)."""
        defaults = {s.name: s.default for s in self.specs if s.default is not None}
        out = {"name": self.name, "mechanism": self.mechanism, "elastic": self.elastic,
               "methods": self.methods, "description": self.description,
               "parameters": {k: repr(float(v)) for k, v in sorted(self.parameters.items())
                              if not (k in defaults and v == defaults[k])},
               "recipe_file": self.display_path}
        if self.runtime:
            out["runtime_parameters"] = self.runtime if isinstance(self.runtime, str) else list(self.runtime)
        return out


def resolve(name_or_path: str | Path) -> Path:
    """A recipe's path from a path to a TOML file, or a name on the search path (``search_path``)."""
    p = Path(name_or_path)
    try:
        if p.suffix == ".toml" or p.exists():
            if not p.is_file():
                raise RecipeError(p, None, "no such recipe file")
            return p
        for folder, _origin in search_path():
            cand = folder / f"{name_or_path}.toml"
            if cand.is_file():
                return cand
    except OSError as exc:  # e.g. a name too long for the file system
        raise RecipeError(_short(name_or_path), None, f"not a usable recipe name or path: {exc.strerror}") from None
    known = ", ".join(recipe_names()) or "none"
    where = ", ".join(str(d) for d, _ in search_path())
    raise RecipeError(_short(name_or_path), None, f"no recipe of that name in {where} (known: {known}; "
                                                  f"${RECIPES_ENV} or --recipes DIR adds folders)")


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
    if elastic and not BUILDERS[kind].elastic:
        raise RecipeError(where, "elastic", f"the {kind} has no elastic variant: set elastic = false")
    methods = _methods(where, data["methods"])
    desc = data.get("description", "")
    if not isinstance(desc, str):
        raise RecipeError(where, "description", "must be a string")
    specs = BUILDERS[kind].parameters(elastic) + FRICTION
    params = _parameters(where, data["parameters"], specs, "parameters")
    if overrides:
        params.update(_parameters("params argument", dict(overrides), specs, "params", partial=True))
    runtime: tuple[str, ...] | str = ()
    if "runtime_parameters" in data:
        try:
            runtime = resolve_runtime(data["runtime_parameters"], specs)
        except ValueError as exc:
            raise RecipeError(where, "runtime_parameters", str(exc)) from None
    recipe = Recipe(name, kind, elastic, methods, params, desc, path, specs, runtime)
    _check_methods_apply(recipe)
    return recipe


def _check_methods_apply(recipe: Recipe) -> None:
    """Refuse, before any code is made, a method the mechanism cannot use (``methods.refusal``)."""
    mech = recipe.mechanism_parts()
    for m in recipe.methods:
        why = refusal(m, mech)
        if why is not None:
            raise RecipeError(recipe.path if recipe.path is not None else "<recipe>", "methods", why)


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
        out.update({s.name: s.default for s in specs if s.name not in out and s.default is not None})
        missing = [s.name for s in specs if s.name not in out]
        if missing:
            raise RecipeError(where, f"{prefix}.{missing[0]}", f"missing (every parameter must be given: "
                                                               f"{', '.join(missing)} are not)")
    return out
