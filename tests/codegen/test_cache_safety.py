"""The build cache: it removes only what it made, detects a broken entry and rebuilds it, cleans up
after killed builds, and says clearly when it cannot be used."""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import dyncodegen as dc
from dyncodegen.codegen import build as b
from dyncodegen.errors import CacheError
from dyncodegen.recipe import load_recipe


@pytest.fixture()
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, fivebar) -> Path:
    """A cache of its own holding a copy of the session's five-bar entry. A rebuild copies that entry's
    files again instead of compiling (compiling is tested elsewhere; here, what is detected and replaced)."""
    root = tmp_path / "cache"
    root.mkdir()
    src = fivebar.build_info.directory
    shutil.copytree(src, root / src.name)
    (root / f"{src.name}.lock").touch()
    monkeypatch.setenv("DYNCODEGEN_CACHE", str(root))

    def rebuild(recipe, tmp, mod, flags, facts, say):
        assert mod == fivebar.build_info.module_name
        for p in src.iterdir():
            (shutil.copytree if p.is_dir() else shutil.copy2)(p, tmp / p.name)
        return 0.0, 0.0

    monkeypatch.setattr(b, "_build_into", rebuild)
    return root


def _entry(root: Path) -> Path:
    return next(p for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))


def _library(entry: Path) -> Path:
    return next(p for p in entry.iterdir() if p.name.startswith("_dcg_") and p.suffix == ".so")


def _forward(m: dc.runtime.Mechanism) -> np.ndarray:
    q, dq = m.assemble([2.0, 1.1], [0.1, -0.2])
    return m.forward("lda", q, dq, [1.0, -0.5])


def test_clear_refuses_a_folder_with_foreign_entries(cache: Path) -> None:
    """Pointed at a home folder, `cache clear` must not delete .ssh or notes: it refuses, naming them."""
    (cache / ".ssh").mkdir()
    (cache / ".ssh" / "id_ed25519").write_text("secret")
    (cache / "notes.txt").write_text("mine")
    (cache / "fivebar-0123456789abcdef0123").mkdir()  # our name pattern, but no marker: not ours
    with pytest.raises(CacheError, match=r"refusing to clear .*3 entries .*\.ssh.*notes\.txt"):
        b.clear_cache()
    assert (cache / ".ssh" / "id_ed25519").read_text() == "secret" and (cache / "notes.txt").exists()
    assert _entry(cache).is_dir()


def test_clear_removes_its_own_and_keeps_busy_entries(cache: Path) -> None:
    entry = _entry(cache)
    busy = cache / "other-0123456789abcdef0123"
    busy.mkdir()
    (busy / b.ENTRY_MARK).touch()
    stale_tmp = cache / ".fivebar-0123456789abcdef0124.tmp-0badf00d"
    stale_tmp.mkdir()
    (stale_tmp / b.ENTRY_MARK).touch()
    with open(cache / f"{busy.name}.lock", "w") as held:
        fcntl.flock(held, fcntl.LOCK_EX)  # a build of that key is running
        assert b.clear_cache() == (1, 1)
    assert not entry.exists() and busy.is_dir() and not stale_tmp.exists()
    assert sorted(p.name for p in cache.iterdir()) == sorted([busy.name, f"{busy.name}.lock"])


def test_killed_build_folders_are_removed_when_free(cache: Path) -> None:
    """A build's temporary folder left by a killed process goes at the next build, unless its lock is held."""
    dead = cache / ".fivebar-00000000000000000001.tmp-deadbeef"
    alive = cache / ".fivebar-00000000000000000002.tmp-0000beef"
    for p in (dead, alive):
        p.mkdir()
        (p / b.ENTRY_MARK).touch()
    with open(cache / "fivebar-00000000000000000002.lock", "w") as held:
        fcntl.flock(held, fcntl.LOCK_EX)
        b._remove_stale_tmp(cache)
    assert not dead.exists() and alive.exists()


LOAD_IN_A_NEW_PROCESS = """
import json, os, shutil, warnings
from pathlib import Path
import dyncodegen as dc
from dyncodegen.codegen import build as b

pristine = Path(os.environ["PRISTINE"])

def rebuild(recipe, tmp, mod, flags, facts, say):  # a rebuild copies the pristine entry (no compiling)
    for p in pristine.iterdir():
        (shutil.copytree if p.is_dir() else shutil.copy2)(p, tmp / p.name)
    return 0.0, 0.0

b._build_into = rebuild
with warnings.catch_warnings(record=True) as seen:
    warnings.simplefilter("always")
    m = dc.load("fivebar")
q, dq = m.assemble([2.0, 1.1], [0.1, -0.2])
print(json.dumps({"warnings": [str(w.message) for w in seen], "ddq": m.forward("lda", q, dq, [1.0, -0.5]).tolist()}))
"""


def _broken_load(cache: Path, fivebar, spoil) -> None:
    """Spoil the cached entry, then load it in a new process (so the library really is opened, as a
    user's next program would): rebuilt with a warning that says so, computing what the pristine did;
    a spoiled library handed to dlopen would crash that process instead."""
    entry = _entry(cache)
    pristine = cache.parent / "pristine"
    shutil.copytree(entry, pristine)
    want = _forward(fivebar).tolist()
    spoil(entry)
    env = {**os.environ, "DYNCODEGEN_CACHE": str(cache), "PRISTINE": str(pristine)}
    proc = subprocess.run([sys.executable, "-c", LOAD_IN_A_NEW_PROCESS], env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, f"exit {proc.returncode}: {proc.stderr[-3000:]}"
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert any("broken" in w and "rebuil" in w for w in out["warnings"]), out["warnings"]
    assert b.entry_problem(entry, "fivebar", fivebar.build_info.module_name) is None
    assert out["ddq"] == want


def test_truncated_library_is_rebuilt(cache: Path, fivebar) -> None:
    def spoil(entry: Path) -> None:
        lib = _library(entry)
        lib.write_bytes(lib.read_bytes()[: lib.stat().st_size // 2])  # dlopen would SIGBUS or fail

    _broken_load(cache, fivebar, spoil)


def test_garbage_library_is_rebuilt(cache: Path, fivebar) -> None:
    def spoil(entry: Path) -> None:
        lib = _library(entry)
        lib.write_bytes(os.urandom(lib.stat().st_size))  # the same size: only the hash tells

    _broken_load(cache, fivebar, spoil)


def test_empty_build_record_is_rebuilt(cache: Path, fivebar) -> None:
    _broken_load(cache, fivebar, lambda entry: (entry / "build.json").write_text(""))


def test_edited_sizes_are_caught_by_the_library(cache: Path, fivebar) -> None:
    """A description whose work size was edited, with its recorded hash edited to match, still cannot size
    a buffer: the library's <name>_dimensions() disagrees, and the entry is rebuilt."""
    def spoil(entry: Path) -> None:
        desc = entry / "src" / "fivebar.json"
        d = json.loads(desc.read_text())
        d["work_size"] = 3
        desc.write_text(json.dumps(d))
        info = json.loads((entry / "build.json").read_text())
        info["files"]["src/fivebar.json"] = {"size": desc.stat().st_size, "sha256": b.sha256_file(desc)}
        (entry / "build.json").write_text(json.dumps(info))

    _broken_load(cache, fivebar, spoil)


def test_dimensions_export_matches_the_header(fivebar_elastic) -> None:
    """<name>_dimensions() gives the header's macros (read here from the header text, not the JSON)."""
    m = fivebar_elastic
    header = (m.build_info.sources / f"{m.name}.h").read_text()
    macros = {ln.split()[1]: ln.split()[2] for ln in header.splitlines() if ln.startswith("#define FIVEBAR_ELASTIC_N")
              or ln.startswith("#define FIVEBAR_ELASTIC_WORK_SIZE")}
    dims = m.library.new("dims *")
    assert m.library.function("dimensions")(dims) == 0
    for field in ("nq", "ni", "nu", "nf", "ne", "ncut", "work_size"):
        assert getattr(dims, field) == int(macros[f"FIVEBAR_ELASTIC_{field.upper()}"]), field
    assert dims.simulate_work_size == m.library.function("simulate_work_size")()
    assert m.library.function("dimensions")(m.library.ffi.NULL) == m.status["ERR_NULL"]


def test_unusable_cache_folder_is_named(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A cache path through a regular file (CI runs as root, so chmod would not stop it)."""
    (tmp_path / "file").write_text("")
    monkeypatch.setenv("DYNCODEGEN_CACHE", str(tmp_path / "file" / "cache"))
    with pytest.raises(CacheError, match=r"build cache .*file/cache cannot be used: .*DYNCODEGEN_CACHE"):
        b.build(load_recipe("fivebar"))


def test_new_cache_folder_is_tagged(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A folder the cache creates carries CACHEDIR.TAG (backup tools skip it); a folder that already
    holds something is not tagged (it may be the user's home)."""
    monkeypatch.setenv("DYNCODEGEN_CACHE", str(tmp_path / "new"))
    b.prepare_root()
    assert (tmp_path / "new" / "CACHEDIR.TAG").read_text().startswith("Signature: 8a477f597d28d172789f06886806bc55")
    home = tmp_path / "home"
    home.mkdir()
    (home / "notes.txt").write_text("")
    monkeypatch.setenv("DYNCODEGEN_CACHE", str(home))
    b.prepare_root()
    assert not (home / "CACHEDIR.TAG").exists()
