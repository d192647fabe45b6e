"""The build cache: keyed by everything that went in, safe under parallel builds, loud on
compiler trouble."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from dyncodegen.codegen import build as b
from dyncodegen.codegen import render as codegen
from dyncodegen.errors import BuildError
from dyncodegen.recipe import load_recipe


@pytest.fixture()
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    root = tmp_path / "cache"
    monkeypatch.setenv("DYNCODEGEN_CACHE", str(root))
    return root


def test_cache_hit_needs_no_generation(cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    r = load_recipe("fivebar")
    first = b.build(r)
    assert not first.cache_hit and (first.directory / "build.json").is_file()

    def boom(_recipe: object) -> None:
        raise AssertionError("a cache hit must not regenerate")

    monkeypatch.setattr(codegen, "generate", boom)
    second = b.build(r)
    assert second.cache_hit and second.key == first.key


def test_key_covers_inputs(cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    r = load_recipe("fivebar")
    k0, _ = b.build_key(r)
    assert b.build_key(load_recipe("fivebar", {"me": 0.6}))[0] != k0
    assert b.build_key(r, flags=("-O2", "-std=c99", "-fPIC"))[0] != k0
    monkeypatch.setattr(b, "compiler", lambda: ("/usr/bin/cc", "cc 99.0"))
    assert b.build_key(r)[0] != k0
    monkeypatch.setattr(b, "generator_digest", lambda: "changed")
    assert b.build_key(r)[0] != k0
    assert b.module_name(r, k0).endswith(k0[:20])


def test_parallel_builds_do_not_corrupt(cache: Path) -> None:
    """Two processes build the same variant at once into an empty cache: both succeed, one
    entry results, and it loads."""
    code = ("import dyncodegen as dc; m = dc.load('fivebar'); "
            "q, dq = m.assemble([2.0, 1.1], [0.0, 0.0]); print(m.forward('lda', q, dq, [0.0, 0.0])[0])")
    env = {**os.environ, "DYNCODEGEN_CACHE": str(cache)}
    procs = [subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    for p, (_out, err) in zip(procs, outs, strict=True):
        assert p.returncode == 0, err
    assert outs[0][0] == outs[1][0]
    entries = [p for p in cache.iterdir() if p.is_dir()]
    assert len(entries) == 1 and not entries[0].name.startswith(".")


def test_missing_compiler(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CC", "no-such-cc-anywhere")
    with pytest.raises(BuildError, match="no C compiler found"):
        b.compiler()


def test_compile_error_shows_compiler_output(tmp_path: Path) -> None:
    src = tmp_path / "broken.c"
    src.write_text("int f(void) { return undefined_thing; }\n")
    with pytest.raises(BuildError) as exc:
        b.compile_sources([src], tmp_path / "obj", b.FLAGS)
    assert "broken.c" in str(exc.value) and "undefined_thing" in str(exc.value) and "error" in str(exc.value)


def test_large_sources_get_lighter_flags_and_objects_keep_their_order(tmp_path: Path) -> None:
    """Above LARGE_SOURCE bytes a file off the hot path compiles at -O2 without the pre-RA scheduling (the
    rest of FLAGS kept); the largest is compiled first, and the objects come back in the order given."""
    small, big = tmp_path / "a_small.c", tmp_path / "b_big.c"
    small.write_text("int f(void) { return 1; }\n")
    big.write_text("/*" + " " * b.LARGE_SOURCE + "*/\nint g(void) { return 2; }\n")
    assert b.flags_for(small, b.FLAGS) == b.FLAGS
    light = b.flags_for(big, b.FLAGS)
    assert "-O2" in light and "-O3" not in light and not set(b.LARGE_DROP) & set(light)
    assert set(b.FLAGS) - set(light) == {"-O3", *b.LARGE_DROP}
    hot = tmp_path / "m_forward_lda.c"  # a forward kernel keeps every flag at any size
    hot.write_text(big.read_text())
    assert b.flags_for(hot, b.FLAGS) == b.FLAGS
    objs = b.compile_sources([small, big], tmp_path / "obj", b.FLAGS)
    assert [o.name for o in objs] == ["a_small.o", "b_big.o"] and all(o.is_file() for o in objs)


def test_cache_clear(cache: Path) -> None:
    b.build(load_recipe("fivebar"))
    assert b.clear_cache() == (1, 0)
    assert not [p for p in cache.iterdir() if p.is_dir()]


def test_generator_identity_is_the_generating_folders(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The build key's generator digest follows every file of mechanism/, symbolic/, methods/, codegen/,
    recipe.py and the templates, and nothing of the runtime, the CLI or the studies."""
    import shutil

    src = Path(b.__file__).resolve().parents[1]
    pkg, templates = tmp_path / "dyncodegen", tmp_path / "templates"
    shutil.copytree(src, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(codegen.template_dir(), templates)
    monkeypatch.setattr(b, "PACKAGE", pkg)
    monkeypatch.setattr(codegen, "template_dir", lambda: templates)
    base = b.generator_digest()
    for rel, changes in [("symbolic/linalg.py", True), ("methods/lda.py", True), ("mechanism/hexa.py", True),
                         ("codegen/render.py", True), ("recipe.py", True), ("runtime/mechanism.py", False),
                         ("studies/bench.py", False), ("cli.py", False), ("peers/mujoco_fivebar.py", False)]:
        p = pkg / rel
        old = p.read_text()
        p.write_text(old + "\n# edited\n")
        assert (b.generator_digest() != base) == changes, rel
        p.write_text(old)
    t = templates / "api.c.j2"
    t.write_text(t.read_text() + "\n")
    assert b.generator_digest() != base, "templates"
