"""The build key, tested for real: a copy of the package in a temporary folder, edited as a
developer would, run in a fresh process. Nothing of the key's computation is replaced: editing a
template or a generator module, another CasADi version string or other compiler flags gives another
key, and a template edit is rebuilt into the library that loads (no stale cache hit)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow  # fresh processes and a cold build of its own: about 20 s

KEY = ("import json, sys, casadi; from dyncodegen.codegen import build as b; from dyncodegen.recipe import "
       "load_recipe; v = sys.argv[1]; casadi.__version__ = v if v else casadi.__version__; "
       "flags = tuple(sys.argv[2].split()) if sys.argv[2] else b.FLAGS; "
       "print(b.build_key(load_recipe('fivebar'), flags)[0])")


@pytest.fixture(scope="module")
def copy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """src/dyncodegen, gen/ and templates/ copied as a checkout is laid out."""
    root = tmp_path_factory.mktemp("checkout")
    shutil.copytree(REPO / "src" / "dyncodegen", root / "src" / "dyncodegen",
                    ignore=shutil.ignore_patterns("__pycache__"))
    for folder in ("gen", "templates"):
        shutil.copytree(REPO / folder, root / folder)
    return root


def _run(copy: Path, code: str, *args: str, cache: Path | None = None) -> str:
    env = {**os.environ, "PYTHONPATH": str(copy / "src")}
    if cache is not None:
        env["DYNCODEGEN_CACHE"] = str(cache)
    proc = subprocess.run([sys.executable, "-c", code, *args], env=env, capture_output=True, text=True,
                          timeout=300, cwd=copy)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.strip()


def _key(copy: Path, casadi_version: str = "", flags: str = "") -> str:
    return _run(copy, KEY, casadi_version, flags)


def _edited(path: Path, text: str) -> str:
    old = path.read_text()
    path.write_text(old + text)
    return old


def test_runs_from_the_copy(copy: Path) -> None:
    assert _run(copy, "import dyncodegen; print(dyncodegen.__file__)").startswith(str(copy))


def test_key_follows_what_makes_the_c(copy: Path) -> None:
    base = _key(copy)
    assert _key(copy) == base  # deterministic
    assert _key(copy, casadi_version="0.0.1") != base
    assert _key(copy, flags="-O2 -fPIC") != base
    for rel, text, changes in [("templates/kernel.c.j2", "\n", True), ("templates/header.h.j2", "{# x #}", True),
                               ("src/dyncodegen/methods/scdd.py", "\n# edited\n", True),
                               ("src/dyncodegen/symbolic/chain.py", "\n# edited\n", True),
                               ("src/dyncodegen/codegen/emit.py", "\n# edited\n", True),
                               ("src/dyncodegen/runtime/simulation.py", "\n# edited\n", False),
                               ("src/dyncodegen/cli.py", "\n# edited\n", False)]:
        p = copy / rel
        old = _edited(p, text)
        try:
            assert (_key(copy) != base) == changes, rel
        finally:
            p.write_text(old)
    assert _key(copy) == base


LOAD = ("import json, dyncodegen as dc; m = dc.load('fivebar'); "
        "print(json.dumps([str(m.build_info.directory), m.build_info.cache_hit, "
        "(m.build_info.sources / 'fivebar.h').read_text().endswith('/* edited */\\n')]))")


def test_template_edit_is_rebuilt_not_served_stale(copy: Path, tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    first = json.loads(_run(copy, LOAD, cache=cache))
    again = json.loads(_run(copy, LOAD, cache=cache))
    assert again == [first[0], True, False]  # a hit while nothing changed
    t = copy / "templates" / "header.h.j2"
    old = _edited(t, "/* edited */\n")
    try:
        edited = json.loads(_run(copy, LOAD, cache=cache))
    finally:
        t.write_text(old)
    assert edited[0] != first[0] and edited[1] is False and edited[2] is True
