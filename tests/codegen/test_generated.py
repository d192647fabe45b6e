"""The committed C in generated/ is what the generator makes now, byte for byte, and it
compiles cleanly under strict C99 warnings."""

from __future__ import annotations

import os
import subprocess
from concurrent.futures import ThreadPoolExecutor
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


STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]
# -O1 runs the flow analyses some warnings need (maybe-uninitialized); on the kernels CasADi emits, one
# straight-line body without branches, it finds nothing more and costs ten times -O0 (13 s against 1.4 s
# for a HEXA elastic kernel), so files above KERNEL_BYTES compile at -O0: the C99 and pedantic checks
# are the front end's. The templates' own files (API, simulator, ...) stay well below.
KERNEL_BYTES = 100_000
_objects: dict[str, dict[Path, subprocess.CompletedProcess]] = {}


def strict_objects(name: str, where: Path) -> dict[Path, subprocess.CompletedProcess]:
    """Every generated/<name> C file compiled once under STRICT (two at a time), with its result: both
    tests below read the same objects, so a HEXA's C is compiled once, not twice."""
    if name not in _objects:
        def one(src: Path) -> tuple[Path, subprocess.CompletedProcess]:
            obj = where / (src.stem + ".o")
            level = "-O0" if src.stat().st_size > KERNEL_BYTES else "-O1"
            return obj, subprocess.run(["cc", *STRICT, level, "-c", str(src), "-o", str(obj)], capture_output=True,
                                       text=True)

        with ThreadPoolExecutor(max_workers=max(1, min(4, os.cpu_count() or 1))) as pool:
            _objects[name] = dict(pool.map(one, sorted((REPO / "generated" / name).glob("*.c"))))
    return _objects[name]


@pytest.mark.parametrize("name", recipe_names())
def test_strict_c99(name: str, tmp_path_factory: pytest.TempPathFactory) -> None:
    """gcc -std=c99 -Wall -Wextra -Werror -pedantic compiles every generated file; no M_PI."""
    for src in sorted((REPO / "generated" / name).glob("*.c")):
        assert "M_PI" not in src.read_text()
    objects = strict_objects(name, tmp_path_factory.mktemp(name))
    assert objects
    for obj, proc in objects.items():
        assert proc.returncode == 0, f"{obj.stem}.c: {proc.stderr}"


@pytest.mark.parametrize("name", recipe_names())
def test_every_symbol_is_prefixed(name: str, tmp_path_factory: pytest.TempPathFactory) -> None:
    """Every exported symbol of the objects starts with the variant's name."""
    folder = REPO / "generated" / name
    for obj, proc in strict_objects(name, tmp_path_factory.mktemp(name)).items():
        assert proc.returncode == 0, f"{obj.stem}.c does not compile: {proc.stderr}"
        out = subprocess.run(["nm", "--defined-only", "-g", str(obj)], capture_output=True, text=True,
                             check=True).stdout
        for line in out.splitlines():
            sym = line.split()[-1]
            assert sym.startswith(f"{name}_"), f"{obj.stem}.c: exported symbol {sym} lacks the prefix"
    header = (folder / f"{name}.h").read_text()
    for line in header.splitlines():
        if line.startswith("#define "):
            assert line.split()[1].startswith(name.upper() + "_"), line
