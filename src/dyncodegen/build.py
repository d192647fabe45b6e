"""Compile generated C into a cffi extension, cached under a key of everything that went in.

The key hashes the recipe (after overrides), the generator's own sources and templates,
the CasADi, Python and dyncodegen versions, the compiler's version and the flags. The
key is part of the extension's module name, so a stale library is never loaded. Builds of
one key are serialised by a file lock and published by an atomic rename, so parallel
builds cannot corrupt the cache. A cache hit regenerates nothing.
"""

from __future__ import annotations

import fcntl
import hashlib
import importlib.util
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

from . import __version__
from .errors import BuildError
from .recipe import Recipe

# -std=c99 alone turns floating-point contraction off (ISO C); -ffp-contract=fast lets the compiler
# fuse a * b + c into one rounding (FMA), measured 6 % faster on the five-bar's simulation. Results
# change at the rounding level only; the generated C itself is the same for every flag set.
# -fschedule-insns -fsched-pressure: scheduling before register allocation, aware of register
# pressure, suits the kernels' long straight-line bodies (4-5 % on the simulation; the largest
# HEXA file compiles in 4.9 s instead of 3.2 s).
FLAGS = ("-O3", "-march=native", "-fno-math-errno", "-ffp-contract=fast", "-fschedule-insns", "-fsched-pressure",
         "-std=c99", "-fPIC")
PACKAGE = Path(__file__).resolve().parent
_loaded: dict[str, ModuleType] = {}


def cache_root() -> Path:
    """Where builds are cached: $DYNCODEGEN_CACHE, else $XDG_CACHE_HOME/dyncodegen, else ~/.cache/dyncodegen."""
    env = os.environ.get("DYNCODEGEN_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "dyncodegen"


def compiler() -> tuple[str, str]:
    """The C compiler ($CC or cc) and its version line; a clear error when there is none."""
    cc = os.environ.get("CC", "cc")
    path = shutil.which(cc)
    if path is None:
        raise BuildError(f"no C compiler found: '{cc}' is not on PATH (install gcc, or set CC)")
    try:
        out = subprocess.run([path, "--version"], capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError) as exc:
        raise BuildError(f"C compiler '{cc}' does not run: {exc}") from None
    return path, out.splitlines()[0] if out else cc


# Modules that do not take part in generating or compiling the C (the Python runtime, the CLI,
# reports, peers): editing them must not invalidate every cached build.
NOT_GENERATOR = {"__init__.py", "__main__.py", "cli.py", "runtime.py", "bench.py", "report.py", "opcount.py",
                 "pinocchio_export.py", "errors.py", "simulation.py", "trajectory.py", "statics.py", "verify.py",
                 "lagstudy.py", "simbench.py"}


def generator_digest() -> str:
    """Hash of the sources that produce the C (package modules and templates): the generator's
    identity. The package version is hashed separately (it is printed in the generated files)."""
    from .codegen import template_dir

    h = hashlib.sha256()
    for root in (PACKAGE, template_dir()):
        for p in sorted(root.rglob("*")):
            rel = p.relative_to(root)
            if root == PACKAGE and (str(rel) in NOT_GENERATOR or rel.parts[0] == "peers"):
                continue
            if p.is_file() and p.suffix in (".py", ".j2") and "__pycache__" not in p.parts:
                h.update(str(p.relative_to(root)).encode())
                h.update(p.read_bytes())
    return h.hexdigest()


def build_key(recipe: Recipe, flags: tuple[str, ...] = FLAGS) -> tuple[str, dict[str, Any]]:
    """The cache key and the facts it hashes."""
    import casadi

    _, cc_version = compiler()
    facts = {"recipe": recipe.canonical(), "generator": generator_digest(), "casadi": casadi.__version__,
             "dyncodegen": __version__, "compiler": cc_version, "flags": list(flags),
             "python": sys.version, "platform": platform.platform()}
    return hashlib.sha256(json.dumps(facts, sort_keys=True).encode()).hexdigest(), facts


@dataclass
class BuildResult:
    """Where a built model lives and how it came to be."""

    name: str
    key: str
    directory: Path
    module_name: str
    cache_hit: bool
    generate_seconds: float
    compile_seconds: float

    @property
    def sources(self) -> Path:
        """The folder holding the generated C for this build."""
        return self.directory / "src"


def module_name(recipe: Recipe, key: str) -> str:
    """The extension's module name, carrying the key (an extension cannot be reloaded)."""
    return f"_dcg_{recipe.name}_{key[:20]}"


def build(recipe: Recipe, flags: tuple[str, ...] = FLAGS, log: Callable[[str], None] | None = None) -> BuildResult:
    """Build (or reuse) the compiled extension of a recipe."""
    say = log or (lambda _msg: None)
    key, facts = build_key(recipe, flags)
    root = cache_root()
    root.mkdir(parents=True, exist_ok=True)
    final = root / f"{recipe.name}-{key[:20]}"
    mod = module_name(recipe, key)
    if (final / "build.json").is_file():
        return _result(recipe, key, final, mod, True)
    with open(root / f"{recipe.name}-{key[:20]}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if (final / "build.json").is_file():  # another process finished it meanwhile
            return _result(recipe, key, final, mod, True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{recipe.name}-", dir=root))
        try:
            gen_s, comp_s = _build_into(recipe, tmp, mod, flags, facts, say)
            if final.exists():
                shutil.rmtree(final)
            os.rename(tmp, final)
        finally:
            if tmp.exists():
                shutil.rmtree(tmp, ignore_errors=True)
    res = _result(recipe, key, final, mod, False)
    res.generate_seconds, res.compile_seconds = gen_s, comp_s
    return res


def _result(recipe: Recipe, key: str, final: Path, mod: str, hit: bool) -> BuildResult:
    info = json.loads((final / "build.json").read_text())
    return BuildResult(recipe.name, key, final, mod, hit, info["generate_seconds"], info["compile_seconds"])


def _build_into(recipe: Recipe, tmp: Path, mod: str, flags: tuple[str, ...], facts: dict[str, Any],
                say: Callable[[str], None]) -> tuple[float, float]:
    from .codegen import generate

    say(f"generating C for {recipe.name} ...")
    gen = generate(recipe)
    src = tmp / "src"
    gen.write(src)
    say(f"  {len(gen.files)} files, {sum(len(t) for t in gen.files.values()) / 1024:.0f} KiB "
        f"in {gen.seconds:.2f} s; compiling ...")
    t0 = time.perf_counter()
    objects = compile_sources(sorted(src.glob("*.c")), tmp / "obj", flags)
    _cffi_compile(gen.description, src, objects, tmp, mod, flags)
    comp = time.perf_counter() - t0
    say(f"  compiled in {comp:.2f} s")
    (tmp / "build.json").write_text(json.dumps({**facts, "generate_seconds": gen.seconds,
                                                "compile_seconds": comp, "module": mod}, indent=1))
    return gen.seconds, comp


def compile_sources(sources: list[Path], out: Path, flags: tuple[str, ...]) -> list[Path]:
    """Compile each C file to an object, two at a time; compiler errors are shown verbatim."""
    cc, _ = compiler()
    out.mkdir(parents=True, exist_ok=True)

    def one(src: Path) -> Path:
        obj = out / (src.stem + ".o")
        cmd = [cc, *flags, "-Wall", "-Wextra", "-c", str(src), "-o", str(obj)]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise BuildError(f"compiling {src.name} failed:\n$ {' '.join(cmd)}\n{proc.stderr.strip()}")
        return obj

    with ThreadPoolExecutor(max_workers=max(1, min(len(sources), os.cpu_count() or 1))) as pool:
        return list(pool.map(one, sources))


def _cffi_compile(desc: dict[str, Any], src: Path, objects: list[Path], tmp: Path, mod: str,
                  flags: tuple[str, ...]) -> None:
    import cffi

    from .codegen import cdef

    ffi = cffi.FFI()
    ffi.cdef(cdef(desc))
    ffi.set_source(mod, f'#include "{desc["name"]}.h"', include_dirs=[str(src)],
                   extra_objects=[str(o) for o in objects], extra_compile_args=list(flags), libraries=["m"])
    log = tmp / "cffi.log"
    try:
        with open(log, "w") as fh:
            fd_out, fd_err = os.dup(1), os.dup(2)
            os.dup2(fh.fileno(), 1)
            os.dup2(fh.fileno(), 2)
            try:
                built = ffi.compile(tmpdir=str(tmp / "cffi"), verbose=False)
            finally:
                os.dup2(fd_out, 1)
                os.dup2(fd_err, 2)
                os.close(fd_out)
                os.close(fd_err)
    except Exception as exc:  # cffi wraps compiler failures in several exception types
        raise BuildError(f"building the cffi extension {mod} failed: {exc}\n{log.read_text().strip()}") from None
    shutil.move(built, tmp / Path(built).name)


def load_module(res: BuildResult) -> ModuleType:
    """Import the built extension (once per process)."""
    if res.module_name in _loaded:
        return _loaded[res.module_name]
    so = [p for p in res.directory.iterdir() if p.name.startswith(res.module_name) and p.suffix in (".so", ".pyd")]
    if not so:
        raise BuildError(f"cache entry {res.directory} has no compiled extension; run `dyncodegen cache clear`")
    spec = importlib.util.spec_from_file_location(res.module_name, so[0])
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    _loaded[res.module_name] = module
    return module


def clear_cache() -> int:
    """Remove every cached build; returns how many entries were removed."""
    root = cache_root()
    if not root.is_dir():
        return 0
    n = 0
    for p in root.iterdir():
        if p.is_dir():
            shutil.rmtree(p, ignore_errors=True)
            n += 1
        elif p.suffix == ".lock":
            p.unlink(missing_ok=True)
    return n
