"""The package's import graph flows one way along the data path: the library never imports the studies
or the peers (only the CLI may), the methods know no robot, and the symbolic layer knows neither the
methods nor code generation. Read from the sources (ast), so a lazy import inside a function counts."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "dyncodegen"
BUILDERS = ("fivebar", "hexa", "rrr3", "triglide")


def _module(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> set[str]:
    """Every dyncodegen module ``path`` imports (``from x import y`` counts x and x.y)."""
    here = _module(path)
    package = here if path.name == "__init__.py" else here.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("dyncodegen")}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.startswith("dyncodegen"):
                out.add(mod)
                out |= {f"{mod}.{a.name}" for a in node.names}
    return out


MODULES = {_module(p): _imports(p) for p in sorted(PACKAGE.rglob("*.py"))}


def _under(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def test_the_modules_were_found() -> None:
    assert "dyncodegen.runtime.mechanism" in MODULES and "dyncodegen.symbolic.closure" in MODULES


@pytest.mark.parametrize("module", sorted(MODULES))
def test_import_direction(module: str) -> None:
    imports = MODULES[module]
    library = not any(_under(module, f"dyncodegen.{x}") for x in ("studies", "peers", "cli", "__main__"))
    if library:
        bad = [i for i in imports if _under(i, "dyncodegen.studies") or _under(i, "dyncodegen.peers")]
        assert not bad, f"{module} (library) imports {bad}"
    if _under(module, "dyncodegen.methods"):
        bad = [i for i in imports if i == "dyncodegen.mechanism"
               or any(_under(i, f"dyncodegen.mechanism.{b}") for b in BUILDERS)]
        assert not bad, f"{module} (a method) imports a robot builder: {bad}"
    if _under(module, "dyncodegen.symbolic"):
        bad = [i for i in imports if _under(i, "dyncodegen.methods") or _under(i, "dyncodegen.codegen")]
        assert not bad, f"{module} (symbolic) imports {bad}"


def test_pyproject_lists_every_subpackage() -> None:
    """The wheel's package list (explicit, for the gen/ and templates/ mapping) misses no subpackage."""
    import tomllib

    cfg = tomllib.loads((PACKAGE.parents[1] / "pyproject.toml").read_text())["tool"]["setuptools"]
    have = {_module(p) for p in PACKAGE.rglob("__init__.py")}
    assert set(cfg["packages"]) == have | {"dyncodegen.gen", "dyncodegen.templates"}
    assert cfg["package-dir"] == {"": "src", "dyncodegen.gen": "gen", "dyncodegen.templates": "templates"}
