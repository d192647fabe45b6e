"""The committed C in generated/ is what the generator makes now, byte for byte, and it
compiles cleanly under strict C99 warnings."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from dyncodegen.codegen.render import generate
from dyncodegen.recipe import load_recipe, recipe_names

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("name", recipe_names())
def test_generated_is_up_to_date(name: str) -> None:
    """Regenerating a recipe gives exactly the committed files (run `make generate` if not)."""
    gen = generate(load_recipe(name))
    folder = REPO / "generated" / name
    committed = {p.name: p.read_text() for p in folder.iterdir()} if folder.is_dir() else {}
    assert sorted(committed) == sorted(gen.files), f"generated/{name} has other files; run `make generate`"
    stale = [f for f, text in gen.files.items() if committed[f] != text]
    assert not stale, f"generated/{name}: {stale} are stale; run `make generate`"


def test_generation_is_deterministic() -> None:
    """Two generations in one process are identical (no ordering or naming by chance)."""
    a = generate(load_recipe("fivebar_elastic")).files
    b = generate(load_recipe("fivebar_elastic")).files
    assert a == b


@pytest.mark.parametrize("name", recipe_names())
def test_strict_c99(name: str, tmp_path: Path) -> None:
    """gcc -std=c99 -Wall -Wextra -Werror -pedantic compiles every generated file; no M_PI."""
    folder = REPO / "generated" / name
    for src in sorted(folder.glob("*.c")):
        assert "M_PI" not in src.read_text()
        cmd = ["cc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O1", "-c", str(src),
               "-o", str(tmp_path / (src.stem + ".o"))]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr


@pytest.mark.parametrize("name", recipe_names())
def test_every_symbol_is_prefixed(name: str, tmp_path: Path) -> None:
    """Every exported symbol of the objects starts with the variant's name."""
    folder = REPO / "generated" / name
    for src in sorted(folder.glob("*.c")):
        obj = tmp_path / (src.stem + ".o")
        subprocess.run(["cc", "-std=c99", "-O1", "-c", str(src), "-o", str(obj)], check=True)
        out = subprocess.run(["nm", "--defined-only", "-g", str(obj)], capture_output=True, text=True,
                             check=True).stdout
        for line in out.splitlines():
            sym = line.split()[-1]
            assert sym.startswith(f"{name}_"), f"{src.name}: exported symbol {sym} lacks the prefix"
    header = (folder / f"{name}.h").read_text()
    for line in header.splitlines():
        if line.startswith("#define "):
            assert line.split()[1].startswith(name.upper() + "_"), line
