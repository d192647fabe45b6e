"""Compile generated C into a cffi extension, cached under a key of everything that went in.

The key hashes the recipe (after overrides), the generator's own sources and templates,
the CasADi, Python and dyncodegen versions, the compiler's version and the flags. The
key is part of the extension's module name, so a stale library is never loaded. Builds of
one key are serialised by a file lock and published by an atomic rename, so parallel
builds cannot corrupt the cache. A cache hit regenerates nothing.

Integrity: ``build.json`` records the size and SHA-256 of the library and of the model's JSON
description; an entry whose record is missing or unreadable, or whose files no longer match it,
is broken, and is rebuilt (and said so) instead of being loaded. The runtime also checks the
JSON's sizes against the library's own ``<name>_dimensions()``.

Ownership: the cache folder holds only what this module makes: entries ``<name>-<key>/`` (each
with ``build.json`` or the marker ``.dyncodegen-entry``), their ``.lock`` files, temporary build
folders ``.<name>-<key>.tmp-*`` (with the marker) and ``CACHEDIR.TAG``. ``clear_cache`` removes
only those, refuses a folder that holds anything else, and skips entries whose lock a running
build holds. Temporary folders left by killed builds are removed once their lock is free.

Compiling never touches process-wide state (no ``chdir``, no redirected file descriptors): the
cffi glue is written out as C and compiled like the model's own files, so builds from several
threads of one process are safe.
"""

from __future__ import annotations

import errno
import fcntl
import hashlib
import importlib.machinery
import importlib.util
import json
import os
import platform
import re
import secrets
import shutil
import subprocess
import sys
import sysconfig
import threading
import time
import warnings
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

from .. import __version__
from ..errors import BuildError, CacheError
from ..outputs import sha256_file
from ..progress import Progress
from ..recipe import Recipe

# -std=c99 alone turns floating-point contraction off (ISO C); -ffp-contract=fast lets the compiler
# fuse a * b + c into one rounding (FMA), measured 6 % faster on the five-bar's simulation. Results
# change at the rounding level only; the generated C itself is the same for every flag set.
# -fschedule-insns -fsched-pressure: scheduling before register allocation, aware of register
# pressure, suits the kernels' long straight-line bodies (4-5 % on the simulation; the largest
# HEXA file compiles in 4.9 s instead of 3.2 s).
FLAGS = ("-O3", "-march=native", "-fno-math-errno", "-ffp-contract=fast", "-fschedule-insns", "-fsched-pressure",
         "-std=c99", "-fPIC")
# A source file above LARGE_SOURCE bytes that is off the simulation's hot path (not a forward kernel, not
# the simulator) is compiled at -O2 without the pre-register-allocation scheduling (LARGE_DROP): on one
# straight-line body of that length those passes are superlinear. Measured with gcc 12.2 on a loaded
# machine, the HEXA elastic regressor (818 KB, 2,640 outputs) took 119 s at FLAGS and 23 s so. The forward
# kernels keep FLAGS at any size: at n_ek = 3 and 4 the lighter flags cost the HEXA's lda 2.5x per state.
LARGE_SOURCE = 600_000
LARGE_DROP = ("-fschedule-insns", "-fsched-pressure")
HOT = ("_forward_", "_simulate")


def flags_for(source: Path, flags: tuple[str, ...]) -> tuple[str, ...]:
    """The flags one source file is compiled with (LARGE_SOURCE)."""
    if source.stat().st_size <= LARGE_SOURCE or any(h in source.name for h in HOT):
        return flags
    return tuple("-O2" if f == "-O3" else f for f in flags if f not in LARGE_DROP)


PACKAGE = Path(__file__).resolve().parents[1]  # src/dyncodegen
_loaded: dict[str, ModuleType] = {}
_loaded_lock = threading.Lock()
ENTRY_MARK = ".dyncodegen-entry"  # written first into every folder this module makes
ENTRY_RE = re.compile(r"^(?P<stem>[A-Za-z][A-Za-z0-9_]*-[0-9a-f]{20})$")
LOCK_RE = re.compile(r"^(?P<stem>[A-Za-z][A-Za-z0-9_]*-[0-9a-f]{20})\.lock$")
TMP_RE = re.compile(r"^\.(?P<stem>[A-Za-z][A-Za-z0-9_]*-[0-9a-f]{20})\.tmp-[0-9a-f]{8}$")
CACHEDIR_TAG = ("Signature: 8a477f597d28d172789f06886806bc55\n"
                "# This file is a cache directory tag created by dyncodegen (build cache).\n"
                "# For information about cache directory tags see https://bford.info/cachedir/\n")


def cache_root() -> Path:
    """Where builds are cached: $DYNCODEGEN_CACHE, else $XDG_CACHE_HOME/dyncodegen, else ~/.cache/dyncodegen."""
    env = os.environ.get("DYNCODEGEN_CACHE")
    if env:
        return Path(env).expanduser().absolute()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return (Path(base) / "dyncodegen").expanduser().absolute()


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


# What makes the C, by folder and file of the package: the generator's identity. The runtime, the
# CLI, the studies and the peers are not part of it, so editing them rebuilds nothing.
GENERATOR = ("mechanism", "symbolic", "methods", "codegen", "recipe.py", "outputs.py")


def generator_digest() -> str:
    """Hash of the sources that produce the C (GENERATOR and the templates). The package version is
    hashed separately (it is printed in the generated files)."""
    from .render import template_dir

    h = hashlib.sha256()
    files = [p for part in GENERATOR for p in ([PACKAGE / part] if part.endswith(".py")
                                                else sorted((PACKAGE / part).rglob("*.py")))]
    files += sorted(template_dir().rglob("*.j2"))
    for p in files:
        if "__pycache__" in p.parts:
            continue
        base = PACKAGE if p.is_relative_to(PACKAGE) else template_dir()
        h.update(str(p.relative_to(base)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def build_key(recipe: Recipe, flags: tuple[str, ...] = FLAGS) -> tuple[str, dict[str, Any]]:
    """The cache key and the facts it hashes."""
    import casadi

    _, cc_version = compiler()
    facts = {"recipe": recipe.canonical(), "generator": generator_digest(), "casadi": casadi.__version__,
             "dyncodegen": __version__, "compiler": cc_version, "flags": list(flags),
             "large_source": [LARGE_SOURCE, *LARGE_DROP, *HOT],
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
    library: Path | None = None  # the extension file whose size and hash build.json records

    @property
    def sources(self) -> Path:
        """The folder holding the generated C for this build."""
        return self.directory / "src"


def module_name(recipe: Recipe, key: str) -> str:
    """The extension's module name, carrying the key (an extension cannot be reloaded)."""
    return f"_dcg_{recipe.name}_{key[:20]}"


# -- the cache folder ------------------------------------------------------------------------------
def _cache_error(root: Path, exc: OSError | str) -> CacheError:
    why = exc if isinstance(exc, str) else (exc.strerror or str(exc))
    return CacheError(f"the build cache {root} cannot be used: {why} (set DYNCODEGEN_CACHE to a writable folder)")


def prepare_root() -> Path:
    """The cache folder, created if needed (tagged CACHEDIR.TAG when it is new or empty)."""
    root = cache_root()
    try:
        root.mkdir(parents=True, exist_ok=True)
        if not root.is_dir():
            raise _cache_error(root, "it is not a folder")
        tag = root / "CACHEDIR.TAG"
        if not tag.exists() and not any(root.iterdir()):
            tag.write_text(CACHEDIR_TAG)
    except FileExistsError:
        raise _cache_error(root, "it exists and is not a folder") from None
    except NotADirectoryError:
        raise _cache_error(root, "a part of its path is a file, not a folder") from None
    except OSError as exc:
        raise _cache_error(root, exc) from None
    return root


def _open_lock(path: Path, blocking: bool) -> int | None:
    """An exclusive flock on ``path``, robust to the file being removed by ``clear_cache`` meanwhile:
    the lock counts only if the file locked is still the one at the path. None when busy (non-blocking)."""
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise _cache_error(path.parent, exc) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if blocking else fcntl.LOCK_NB))
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
                return None
            raise _cache_error(path.parent, exc) from None
        try:
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)


def _close_lock(fd: int) -> None:
    fcntl.flock(fd, fcntl.LOCK_UN)
    os.close(fd)


def _owned(p: Path) -> str | None:
    """What this module made ``p`` as ('entry', 'lock', 'tmp', 'tag'), or None when it is foreign."""
    name = p.name
    if p.is_symlink():
        return None
    if p.is_dir():
        if ENTRY_RE.fullmatch(name) and ((p / ENTRY_MARK).is_file() or (p / "build.json").is_file()):
            return "entry"
        if TMP_RE.fullmatch(name) and ((p / ENTRY_MARK).is_file() or not any(p.iterdir())):
            return "tmp"
        return None
    if p.is_file():
        if LOCK_RE.fullmatch(name):
            return "lock"
        if name == "CACHEDIR.TAG":
            return "tag"
    return None


def _stem(p: Path) -> str:
    """``<name>-<key20>`` of an entry, lock or temporary folder."""
    for rx in (ENTRY_RE, LOCK_RE, TMP_RE):
        m = rx.fullmatch(p.name)
        if m:
            return m.group("stem")
    raise ValueError(p)


def _remove_stale_tmp(root: Path, own_stem: str | None = None) -> None:
    """Remove temporary build folders whose build is gone (their lock is free). ``own_stem``: the key
    whose lock the caller holds, whose temporary folders are stale by definition."""
    for p in root.iterdir():
        if not (TMP_RE.fullmatch(p.name) and _owned(p) == "tmp"):
            continue
        stem = _stem(p)
        if stem == own_stem:
            shutil.rmtree(p, ignore_errors=True)
            continue
        fd = _open_lock(root / f"{stem}.lock", blocking=False)
        if fd is None:
            continue  # a build is running: its folder stays
        try:
            shutil.rmtree(p, ignore_errors=True)
        finally:
            _close_lock(fd)


def clear_cache() -> tuple[int, int]:
    """Remove every cached build: (entries removed, entries kept because a build holds their lock).

    Refuses (CacheError) a folder that holds anything dyncodegen did not make, naming a few of them."""
    root = cache_root()
    if not root.is_dir():
        return 0, 0
    items = sorted(root.iterdir())
    foreign = [p.name for p in items if _owned(p) is None]
    if foreign:
        shown = ", ".join(foreign[:5]) + (f" and {len(foreign) - 5} more" if len(foreign) > 5 else "")
        raise CacheError(f"refusing to clear {root}: it holds {len(foreign)} entr{'y' if len(foreign) == 1 else 'ies'} "
                         f"that dyncodegen did not make ({shown}); remove them yourself, or point DYNCODEGEN_CACHE "
                         "at a folder of its own")
    stems = sorted({_stem(p) for p in items if _owned(p) in ("entry", "lock", "tmp")})
    removed = busy = 0
    for stem in stems:
        fd = _open_lock(root / f"{stem}.lock", blocking=False)
        if fd is None:
            busy += 1
            continue
        try:
            had = (root / stem).is_dir()
            for p in [root / stem, *root.glob(f".{stem}.tmp-*")]:
                if p.is_dir() and _owned(p) is not None:
                    shutil.rmtree(p, ignore_errors=True)
            gone = not (root / stem).exists()
            if gone:
                (root / f"{stem}.lock").unlink(missing_ok=True)
            removed += had and gone
        finally:
            _close_lock(fd)
    return removed, busy


# -- entries ---------------------------------------------------------------------------------------
def entry_problem(final: Path, name: str, mod: str) -> str | None:
    """Why the cache entry ``final`` cannot be used, or None when it is whole."""
    try:
        info = json.loads((final / "build.json").read_text())
    except FileNotFoundError:
        return "build.json is missing"
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        return f"build.json is unreadable ({type(exc).__name__})"
    if not isinstance(info, dict) or info.get("module") != mod or not isinstance(info.get("files"), dict):
        return "build.json does not describe this build"
    for rel, rec in sorted(info["files"].items()):
        path = final / rel
        if not isinstance(rec, dict) or "/" in rel.replace("src/", "", 1) or ".." in rel:
            return "build.json does not describe this build"
        try:
            size = path.stat().st_size
        except OSError:
            return f"{rel} is missing"
        if size != rec.get("size"):
            return f"{rel} has {size} bytes, {rec.get('size')} recorded"
        if sha256_file(path) != rec.get("sha256"):
            return f"{rel} does not match its recorded SHA-256"
    if not any(rel.startswith(mod) for rel in info["files"]) or f"src/{name}.json" not in info["files"]:
        return "build.json does not record the library and the description"
    return None


def _record(final: Path, rels: list[str]) -> dict[str, dict[str, Any]]:
    return {rel: {"size": (final / rel).stat().st_size, "sha256": sha256_file(final / rel)} for rel in rels}


def record_digest(res: BuildResult) -> str | None:
    """SHA-256 of an entry's build.json (None when unreadable): which build of the entry one has seen."""
    try:
        return sha256_file(res.directory / "build.json")
    except OSError:
        return None


def build(recipe: Recipe, flags: tuple[str, ...] = FLAGS, log: Callable[[str], None] | None = None,
          rebuild: str | bool | None = None) -> BuildResult:
    """Build (or reuse) the compiled extension of a recipe. A broken cache entry is rebuilt, and said
    so (through ``log``, or a RuntimeWarning). ``rebuild``: True replaces the entry whatever its state;
    a ``record_digest`` replaces it only if it is still the build seen (not rebuilt by another process
    meanwhile)."""
    say = log or (lambda _msg: None)
    key, facts = build_key(recipe, flags)
    root = prepare_root()
    stem = f"{recipe.name}-{key[:20]}"
    final = root / stem
    mod = module_name(recipe, key)
    if not rebuild and final.is_dir() and entry_problem(final, recipe.name, mod) is None:
        try:
            return _result(recipe, key, final, mod, True)
        except CacheError:
            pass  # removed or replaced meanwhile: decide under the lock
    fd = _open_lock(root / f"{stem}.lock", blocking=True)
    assert fd is not None
    try:
        problem = entry_problem(final, recipe.name, mod) if final.is_dir() else None
        if isinstance(rebuild, str) and problem is None and record_digest(
                BuildResult(recipe.name, key, final, mod, True, 0.0, 0.0)) != rebuild:
            rebuild = False  # rebuilt by another process since it was seen broken
        if final.is_dir() and problem is None and not rebuild:  # another process finished it meanwhile
            return _result(recipe, key, final, mod, True)
        if final.is_dir():
            why = problem or "a rebuild was asked for"
            _tell(log, f"cache entry {final} is broken ({why}); rebuilding it" if problem
                  else f"rebuilding cache entry {final} ({why})", warn=problem is not None)
            shutil.rmtree(final)
        _remove_stale_tmp(root, own_stem=stem)
        if log is None:  # a library call: say once that this takes a while, on stderr
            print(f"dyncodegen: building {recipe.name} (not in the cache {root}; {_typical(recipe)}, once)",
                  file=sys.stderr, flush=True)
        tmp = root / f".{stem}.tmp-{secrets.token_hex(4)}"
        try:
            try:
                tmp.mkdir()
                (tmp / ENTRY_MARK).write_text(f"dyncodegen build folder for {stem}\n")
            except OSError as exc:
                raise _cache_error(root, exc) from None
            gen_s, comp_s = _build_into(recipe, tmp, mod, flags, facts, say)
            if not tmp.is_dir():
                raise BuildError(f"the build folder {tmp} was removed during the build (by `dyncodegen cache clear`?)")
            os.rename(tmp, final)
        finally:
            if tmp.exists():
                shutil.rmtree(tmp, ignore_errors=True)
    finally:
        _close_lock(fd)
    res = _result(recipe, key, final, mod, False)
    res.generate_seconds, res.compile_seconds = gen_s, comp_s
    return res


def _typical(recipe: Recipe) -> str:
    """How long a cold build of this kind of recipe usually takes on a 2-core machine (docs/opcount_timings.md)."""
    return "usually about 30 s" if recipe.mechanism == "hexa" else "usually 2-10 s"


def _tell(log: Callable[[str], None] | None, msg: str, warn: bool) -> None:
    """Say something that matters: through ``log`` when given, else as a RuntimeWarning."""
    if log is not None:
        log(msg)
    elif warn:
        warnings.warn(f"dyncodegen: {msg}", RuntimeWarning, stacklevel=3)


def _result(recipe: Recipe, key: str, final: Path, mod: str, hit: bool) -> BuildResult:
    try:
        info = json.loads((final / "build.json").read_text())
        library = next(rel for rel in info["files"] if rel.startswith(mod))
        gen_s, comp_s = float(info.get("generate_seconds", 0.0)), float(info.get("compile_seconds", 0.0))
    except (OSError, ValueError, KeyError, TypeError, StopIteration) as exc:  # removed or replaced meanwhile
        raise CacheError(f"cache entry {final}: build.json is unreadable ({type(exc).__name__})") from None
    return BuildResult(recipe.name, key, final, mod, hit, gen_s, comp_s, final / library)


def _build_into(recipe: Recipe, tmp: Path, mod: str, flags: tuple[str, ...], facts: dict[str, Any],
                say: Callable[[str], None]) -> tuple[float, float]:
    from .render import generate

    say(f"generating C for {recipe.name} ...")
    with Progress(f"dyncodegen: {recipe.name}", what="generating C (CasADi, CSE)", tick=1.0):
        gen = generate(recipe)
    src = tmp / "src"
    gen.write(src, "the build folder")
    say(f"  {len(gen.files)} files, {sum(len(t) for t in gen.files.values()) / 1024:.0f} KiB "
        f"in {gen.seconds:.2f} s; compiling ...")
    t0 = time.perf_counter()
    sources = sorted(src.glob("*.c"))
    with Progress(f"dyncodegen: compiling {recipe.name}", total=len(sources) + 1) as bar:
        objects = compile_sources(sources, tmp / "obj", flags, progress=bar)
        bar.update(what="the cffi extension")
        library = _compile_extension(gen.description, src, objects, tmp, mod, flags)
    comp = time.perf_counter() - t0
    say(f"  compiled in {comp:.2f} s")
    files = _record(tmp, [library.name, f"src/{recipe.name}.json"])
    (tmp / "build.json").write_text(json.dumps({**facts, "generate_seconds": gen.seconds, "compile_seconds": comp,
                                                "module": mod, "files": files}, indent=1))
    return gen.seconds, comp


def compile_sources(sources: list[Path], out: Path, flags: tuple[str, ...],
                    include: tuple[Path, ...] = (), progress: Progress | None = None) -> list[Path]:
    """Compile each C file to an object, as many at a time as there are cores, the largest first (the
    longest jobs start first, so none is left alone at the end); compiler errors are shown verbatim.
    ``progress`` is told of each finished file. The objects come back in the order of ``sources``."""
    cc, _ = compiler()
    out.mkdir(parents=True, exist_ok=True)

    def one(src: Path) -> Path:
        obj = out / (src.stem + ".o")
        cmd = [cc, *flags_for(src, flags), "-Wall", "-Wextra", *[f"-I{p}" for p in include], "-c", str(src), "-o",
               str(obj)]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise BuildError(f"compiling {src.name} failed:\n$ {' '.join(cmd)}\n{proc.stderr.strip()}")
        if progress is not None:
            progress.update(what=src.name)
        return obj

    with ThreadPoolExecutor(max_workers=max(1, min(len(sources), os.cpu_count() or 1))) as pool:
        order = sorted(sources, key=lambda p: (-p.stat().st_size, p.name))
        done = dict(zip(order, pool.map(one, order), strict=True))
    return [done[src] for src in sources]


def _link_flags() -> list[str]:
    """How this platform links a Python extension module."""
    if sys.platform == "darwin":
        return ["-bundle", "-undefined", "dynamic_lookup"]
    return ["-shared"]


def _compile_extension(desc: dict[str, Any], src: Path, objects: list[Path], tmp: Path, mod: str,
                       flags: tuple[str, ...]) -> Path:
    """The cffi extension: its C written by cffi, compiled and linked here with the model's objects."""
    import cffi
    from cffi import recompiler

    from .render import cdef

    ffi = cffi.FFI()
    ffi.cdef(cdef(desc))
    glue = tmp / "cffi" / f"{mod}.c"
    glue.parent.mkdir(parents=True, exist_ok=True)
    recompiler.make_c_source(ffi, mod, f'#include "{desc["name"]}.h"', str(glue), verbose=False)
    cc, _ = compiler()
    include = Path(sysconfig.get_paths()["include"])
    obj = tmp / "cffi" / f"{mod}.o"
    cmd = [cc, *flags, f"-I{src}", f"-I{include}", "-c", str(glue), "-o", str(obj)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"building the cffi extension {mod} failed:\n$ {' '.join(cmd)}\n{proc.stderr.strip()}")
    library = tmp / (mod + importlib.machinery.EXTENSION_SUFFIXES[0])
    cmd = [cc, *_link_flags(), str(obj), *[str(o) for o in objects], "-lm", "-o", str(library)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"linking the cffi extension {mod} failed:\n$ {' '.join(cmd)}\n{proc.stderr.strip()}")
    return library


def load_module(res: BuildResult) -> ModuleType:
    """Import the built extension (once per process). CacheError when it does not import."""
    with _loaded_lock:
        if res.module_name in _loaded:
            return _loaded[res.module_name]
        so = res.library
        if so is None or not so.is_file():
            raise CacheError(f"cache entry {res.directory} has no compiled extension")
        try:
            spec = importlib.util.spec_from_file_location(res.module_name, so)
            assert spec is not None and spec.loader is not None
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
        except (ImportError, OSError) as exc:
            raise CacheError(f"cache entry {res.directory}: the library does not load ({exc})") from None
        _loaded[res.module_name] = module
        return module
