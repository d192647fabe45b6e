#!/usr/bin/env python3
"""The mutation lane (``make mutate``; on demand, not in CI): does the suite fail when the core is wrong?

Two kinds of mutant, each run in a private copy of the checkout (``$TMPDIR/dyncodegen-mutate``):

- **operator mutants**, made from the AST of the core (``CORE``: the methods, the chains, the closure,
  the linear algebra): ``+`` <-> ``-``, ``*`` <-> ``/``, a unary minus dropped, a comparison negated, a
  number changed (an int by one, a float doubled). Error messages, asserts and docstrings are left alone.
- **hand-written mutants** (``HAND``): the six of issue 12, and mutations of the templates and the build
  digest that no operator mutant reaches.

Stage 1 runs the behavioural tests that need no compile with ``DYNCODEGEN_TEST_BACKEND=casadi``
(``tests/conftest.py`` then loads recipes as ``tests/symbolic_mechanism.SymbolicMechanism``): the
hand-built references, the textbook chains, the recipes' properties. A mutant that survives it, and
every hand-written one, goes to stage 2: ``generated/`` regenerated in the copy, then the non-HEXA tests
compiled for real (a cache of its own), C functions, simulator and C consumer included.

Tests that compare with committed output (``REGRESSION``: generated/ staleness, the frozen numbers, the
op-count and study documents) are left out of both stages: they fail on any change, so they would kill
every mutant without saying whether the physics is checked. Which tests ran at stage 1 is decided by a
baseline run of the unmutated copy: only those that pass there count.

    python tests/mutate.py                 # everything: one to three hours on 2 cores
    python tests/mutate.py --every 5       # a fifth of the operator mutants, and the hand-written ones
    python tests/mutate.py --list          # the mutants, without running them
    python tests/mutate.py --only scdd     # mutants whose id contains 'scdd'
    python tests/mutate.py --only "scdd.py:68,scdd.py:69"   # any of several
    python tests/mutate.py --hand          # the hand-written ones only

A hand-written mutant runs both stages to the end and names every test it fails; an operator mutant
stops at its first failure. Prints one line per mutant and, at the end, the survivors; ``--out FILE``
also writes every result as JSON.
docs/testing.md ("Mutation testing") records the last run and argues each survivor.
"""

from __future__ import annotations

import argparse
import ast
import json
import os
import queue
import re
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CORE = ("src/dyncodegen/methods/common.py", "src/dyncodegen/methods/kkt.py", "src/dyncodegen/methods/lda.py",
        "src/dyncodegen/methods/scdd.py",
        "src/dyncodegen/methods/scdd_lagged.py", "src/dyncodegen/symbolic/chain.py",
        "src/dyncodegen/symbolic/closure.py", "src/dyncodegen/symbolic/linalg.py")
# compared with committed output: any change fails them (see the module docstring)
REGRESSION = ("tests/codegen/test_generated.py::test_generated_is_up_to_date", "tests/runtime/test_numbers_frozen.py",
              "tests/symbolic/test_opcount.py", "tests/studies")
STAGE1 = ("tests/symbolic/test_linalg.py", "tests/symbolic/test_chain_textbook.py",
          "tests/peers/test_pinocchio_reference.py",
          "tests/peers/test_rrr3_reference.py", "tests/peers/test_triglide_reference.py",
          "tests/runtime/test_recipes.py", "tests/peers/test_vs_pinocchio.py",
          "tests/peers/test_recipes_vs_pinocchio.py", "tests/peers/test_cantilever.py",
          "tests/symbolic/test_hexa_geometry.py", "tests/peers/test_hexa_reference.py")
# stage 2: compiled, HEXA left out (minutes per build); the wheel and the fuzzers check packaging and
# robustness, which no mutant here touches
STAGE2_SKIP = ("tests/codegen/test_install.py", "tests/codegen/test_fuzz_c.py", "tests/runtime/test_fuzz_api.py")
TIMEOUT = 900  # s per stage and mutant; a mutant that hangs counts as killed (by the timeout)


@dataclass(frozen=True)
class Mutant:
    ident: str  # where (line:column) and what: "methods/scdd.py:70:22: '*' -> '/'"
    path: str  # relative to the checkout
    text: str  # the mutated file
    hand: bool = False


# -- operator mutants -----------------------------------------------------------------------------------------
SWAP = {ast.Add: ("+", "-"), ast.Sub: ("-", "+"), ast.Mult: ("*", "/"), ast.Div: ("/", "*")}
NEGATE = {ast.Lt: ("<", ">="), ast.Gt: (">", "<="), ast.LtE: ("<=", ">"), ast.GtE: (">=", "<"),
          ast.Eq: ("==", "!="), ast.NotEq: ("!=", "==")}
LITERALS = (ast.List, ast.Tuple, ast.JoinedStr, ast.Dict, ast.Set)


def _offsets(src: bytes) -> list[int]:
    starts, pos = [0], 0
    for line in src.splitlines(keepends=True):
        pos += len(line)
        starts.append(pos)
    return starts


def _skipped(tree: ast.AST) -> set[int]:
    """ids of the nodes inside an error message, an assert, a docstring or a type annotation."""
    out: set[int] = set()
    for node in ast.walk(tree):
        inside = []
        if isinstance(node, (ast.Raise, ast.Assert, ast.JoinedStr)):
            inside = [node]
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            inside = [a.annotation for a in node.args.args + node.args.kwonlyargs if a.annotation] + \
                     ([node.returns] if node.returns else [])
        elif isinstance(node, ast.AnnAssign):
            inside = [node.annotation]
        for sub in inside:
            out.update(id(n) for n in ast.walk(sub))
    return out


def operator_mutants(rel: str) -> list[Mutant]:
    """Every operator mutant of one file, in source order."""
    src = (ROOT / rel).read_bytes()
    tree = ast.parse(src)
    at = _offsets(src)
    skip = _skipped(tree)
    short = rel.removeprefix("src/dyncodegen/")
    found: list[tuple[int, int, bytes, str]] = []  # (start, end, replacement, what)

    def pos(line: int, col: int) -> int:
        return at[line - 1] + col

    def between(a: ast.AST, b: ast.AST, old: str, new: str) -> None:
        lo, hi = pos(a.end_lineno, a.end_col_offset), pos(b.lineno, b.col_offset)
        gap = src[lo:hi]
        k = gap.find(old.encode())
        if k >= 0 and gap.count(old.encode()) == 1:
            found.append((lo + k, lo + k + len(old), new.encode(), f"'{old}' -> '{new}'"))

    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.BinOp) and type(node.op) in SWAP:
            if isinstance(node.left, LITERALS) or isinstance(node.right, LITERALS):
                continue
            if any(isinstance(x, ast.Constant) and isinstance(x.value, str) for x in (node.left, node.right)):
                continue
            between(node.left, node.right, *SWAP[type(node.op)])
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            s = pos(node.lineno, node.col_offset)
            if src[s:s + 1] == b"-":
                found.append((s, s + 1, b"", "unary '-' dropped"))
        elif isinstance(node, ast.Compare) and len(node.ops) == 1 and type(node.ops[0]) in NEGATE:
            between(node.left, node.comparators[0], *NEGATE[type(node.ops[0])])
        elif isinstance(node, ast.Constant) and type(node.value) in (int, float):
            s, e = pos(node.lineno, node.col_offset), pos(node.end_lineno, node.end_col_offset)
            v = node.value
            new = repr(v + 1) if isinstance(v, int) else (repr(2.0 * v) if v else "1.0")
            found.append((s, e, new.encode(), f"{src[s:e].decode()} -> {new}"))
    out = []
    for s, e, new, what in sorted(found):
        line = src.count(b"\n", 0, s) + 1
        col = s - at[line - 1] + 1
        text = (src[:s] + new + src[e:]).decode()
        out.append(Mutant(f"{short}:{line}:{col}: {what}", rel, text))
    return out


# -- hand-written mutants -------------------------------------------------------------------------------------
# (id, file, text as it is, text as mutated): the first six are issue 12's
HAND = (
    ("baumgarte damping alpha c' instead of 2 alpha c'", "src/dyncodegen/methods/scdd.py",
     "out[i] = 2.0 * alpha * cdot", "out[i] = alpha * cdot"),
    ("no ERR_NONFINITE_OUTPUT in the API", "templates/api.c.j2",
     "  if ({{ y.name ~ \" && \" if y.optional }}!{{ p }}_finite_here(res[{{ loop.index0 }}], {{ y.size }})) "
     "return {{ P }}_ERR_NONFINITE_OUTPUT;\n", ""),
    ("the simulator ignores f_ext", "templates/simulate.c.j2", "  c.f_ext = f_ext;", "  c.f_ext = NULL;"),
    ("the build digest leaves out the templates", "src/dyncodegen/codegen/build.py",
     "    files += sorted(template_dir().rglob(\"*.j2\"))\n", ""),
    ("exact SCDD: the platform velocity product's sign", "src/dyncodegen/methods/scdd.py",
     "rhs_x = rhs_x + ca.mtimes(GL, b - g)", "rhs_x = rhs_x + ca.mtimes(GL, b + g)"),
    ("the chains lose the gyroscopic term", "src/dyncodegen/symbolic/chain.py",
     "N = ca.mtimes(Iw, alk) + ca.cross(wk, ca.mtimes(Iw, wk))", "N = ca.mtimes(Iw, alk)"),
    ("inputs' NaN check always passes", "templates/api.c.j2", "s += x[i] * 0.0;", "s += 0.0 * 0.0;"),
    ("condition estimates never too large", "templates/api.c.j2", "c[i] <= {{ P }}_COND_MAX", "c[i] <= 1e308"),
    ("paired batch: the second state's results go to the first", "templates/api.c.j2",
     "status = {{ p }}_{{ f.name }}_finish(res2, {{ outputs_at(f, \"(k + 1)\") }});",
     "status = {{ p }}_{{ f.name }}_finish(res2, {{ outputs_at(f, \"k\") }});"),
    ("the simulator's sine series one term short", "templates/simulate.c.j2",
     "d2 * (-1.0 / 5040.0 + d2 * (1.0 / 362880.0))", "d2 * (-1.0 / 5040.0)"),
    ("RK4: k4 weighted as k3", "templates/simulate.c.j2", "2.0 * k3[k] + k4[k]", "2.0 * k3[k] + 2.0 * k4[k]"),
)


def hand_mutants() -> list[Mutant]:
    out = []
    for ident, rel, old, new in HAND:
        text = (ROOT / rel).read_text()
        if text.count(old) < 1:
            raise SystemExit(f"mutate.py: HAND {ident!r}: {rel} no longer contains {old!r}; update the mutation")
        out.append(Mutant(f"hand: {ident}", rel, text.replace(old, new), hand=True))
    return out


# -- running --------------------------------------------------------------------------------------------------
def _copy(dest: Path) -> Path:
    """The checkout's tracked files (the working tree's contents) in ``dest``."""
    files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    for rel in filter(None, files.decode().split("\0")):
        src = ROOT / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)
    return dest


def _env(ws: Path, stage: int) -> dict[str, str]:
    env = dict(os.environ, PYTHONPATH=str(ws / "src"), PYTHONDONTWRITEBYTECODE="1",
               DYNCODEGEN_CACHE=str(ws / ".cache" / f"stage{stage}"))
    if stage == 1:
        env["DYNCODEGEN_TEST_BACKEND"] = "casadi"
    else:
        env.pop("DYNCODEGEN_TEST_BACKEND", None)
    return env


def _basetemp(ws: Path) -> list[str]:
    """A temporary folder of the copy's own: pytest's default one under /tmp is shared, and any other pytest
    run on the machine removes the oldest of those folders, under a mutant's tests."""
    return ["--basetemp", str(ws / ".pytest-tmp")]


def _deselect() -> list[str]:
    return [a for r in REGRESSION for a in ("--deselect", r) if "::" in r] + \
           [a for r in REGRESSION for a in ("--ignore", r) if "::" not in r]


def _pytest(ws: Path, stage: int, args: list[str], first: bool = True) -> tuple[int, str, float]:
    """pytest in the copy; ``first``: stop at the first failure."""
    cmd = [sys.executable, "-m", "pytest", *(["-x"] if first else []), "-q", "-rfE", "-p", "no:cacheprovider",
           *_basetemp(ws), *_deselect(), *args]
    t = time.perf_counter()
    try:
        proc = subprocess.run(cmd, cwd=ws, env=_env(ws, stage), capture_output=True, text=True, timeout=TIMEOUT)
        return proc.returncode, proc.stdout + proc.stderr, time.perf_counter() - t
    except subprocess.TimeoutExpired:
        return -1, f"timeout after {TIMEOUT} s", time.perf_counter() - t


def _generate(ws: Path) -> None:
    """generated/ of the non-HEXA recipes rewritten by the copy's (mutated) generator."""
    for toml in sorted((ws / "gen").glob("*.toml")):
        if toml.stem.startswith("hexa"):
            continue
        subprocess.run([sys.executable, "-m", "dyncodegen", "generate", str(toml), "--out",
                        str(ws / "generated" / toml.stem)], cwd=ws, env=_env(ws, 2), capture_output=True,
                       timeout=TIMEOUT)


def _stage2_args(ws: Path) -> list[str]:
    """Every test file but STAGE2_SKIP and the REGRESSION files (given explicitly, pytest would not
    --ignore them), without the studies and the HEXA."""
    files = sorted(str(p.relative_to(ws)) for p in (ws / "tests").rglob("test_*.py"))
    left_out = STAGE2_SKIP + tuple(r for r in REGRESSION if "::" not in r)
    return [f for f in files if not f.startswith(left_out)] + ["-m", "not study", "-k", "not hexa"]


def _killer(out: str) -> str:
    """The failing tests' ids (comma separated), or the output's last line."""
    found = re.findall(r"^(?:FAILED|ERROR) (\S+)", out, re.M)
    if found:
        return ", ".join(dict.fromkeys(found))
    return out.strip().splitlines()[-1] if out.strip() else "?"


def baseline(ws: Path) -> list[str]:
    """The stage-1 tests that pass on the unmutated copy (node ids, in STAGE1's order)."""
    cmd = [sys.executable, "-m", "pytest", "-q", "-rA", "-p", "no:cacheprovider", *_basetemp(ws), *_deselect(),
           *STAGE1]
    proc = subprocess.run(cmd, cwd=ws, env=_env(ws, 1), capture_output=True, text=True)
    passed = re.findall(r"^PASSED (\S+)", proc.stdout, re.M)
    failed = re.findall(r"^(?:FAILED|ERROR) (\S+)", proc.stdout, re.M)
    print(f"baseline: {len(passed)} stage-1 tests pass on the CasADi backend, {len(failed)} need the C "
          "(left to stage 2)", flush=True)
    if not passed:
        raise SystemExit(f"mutate.py: no stage-1 test passes on the unmutated copy:\n{proc.stdout[-3000:]}")
    return passed


def baseline2(ws: Path) -> None:
    """Stage 2 on the unmutated copy must pass, or it would kill every mutant."""
    rc, out, sec = _pytest(ws, 2, _stage2_args(ws))
    shutil.rmtree(ws / ".cache" / "stage2", ignore_errors=True)
    if rc != 0:
        raise SystemExit(f"mutate.py: stage 2 fails on the unmutated copy ({_killer(out)}):\n{out[-3000:]}")
    print(f"baseline: stage 2 passes on the unmutated copy ({sec:.0f} s)", flush=True)


def run(mutant: Mutant, ws: Path, selected: list[str], stage2: bool) -> dict[str, object]:
    """Apply one mutant to the copy ``ws``, run its stages, put the copy back."""
    target = ws / mutant.path
    original = target.read_text()
    target.write_text(mutant.text)
    regenerated = False
    try:
        result: dict[str, object] = {"id": mutant.ident, "path": mutant.path}
        killers: list[str] = []
        seconds = 0.0
        rc, out, sec = _pytest(ws, 1, selected, first=not mutant.hand)  # a hand one: every killer, both stages
        seconds += sec
        if rc != 0:
            killers.append(_killer(out))
            if not mutant.hand:
                return {**result, "stage": 1, "seconds": round(seconds, 1), "outcome": "killed", "by": killers[0]}
        elif not (stage2 or mutant.hand):
            return {**result, "stage": 1, "seconds": round(seconds, 1), "outcome": "survived stage 1"}
        regenerated = True
        _generate(ws)
        rc, out, sec = _pytest(ws, 2, _stage2_args(ws), first=not mutant.hand)
        seconds += sec
        if rc != 0:
            killers.append(_killer(out))
        result.update(stage=2, seconds=round(seconds, 1))
        if killers:
            return {**result, "outcome": "killed", "by": ", ".join(killers)}
        return {**result, "outcome": "survived"}
    finally:
        target.write_text(original)
        shutil.rmtree(ws / ".cache" / "stage2", ignore_errors=True)
        if regenerated:  # put back what _generate rewrote
            shutil.rmtree(ws / "generated", ignore_errors=True)
            shutil.copytree(ROOT / "generated", ws / "generated")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--list", action="store_true", help="print the mutants and stop")
    ap.add_argument("--only", default="", help="run the mutants whose id contains this text (several: "
                    "comma-separated, any of them)")
    ap.add_argument("--hand", action="store_true", help="the hand-written mutants only")
    ap.add_argument("--every", type=int, default=1, help="every k-th operator mutant only (a quicker sample)")
    ap.add_argument("--no-stage2", action="store_true", help="stop at stage 1 (no compile)")
    ap.add_argument("--jobs", type=int, default=max(1, min(2, os.cpu_count() or 1)))
    ap.add_argument("--out", type=Path, help="write every result as JSON here")
    a = ap.parse_args(argv)
    ops = [] if a.hand else [m for rel in CORE for m in operator_mutants(rel)][:: max(1, a.every)]
    mutants = hand_mutants() + ops
    wanted = [w.strip() for w in a.only.split(",")]
    mutants = [m for m in mutants if any(w in m.ident for w in wanted)]
    if a.list:
        for m in mutants:
            print(m.ident)
        print(f"{len(mutants)} mutants")
        return 0
    base = Path(tempfile.gettempdir()) / "dyncodegen-mutate"
    shutil.rmtree(base, ignore_errors=True)
    spaces: queue.Queue[Path] = queue.Queue()
    for k in range(a.jobs):
        spaces.put(_copy(base / f"w{k}"))
    with ThreadPoolExecutor(max_workers=2) as pool:  # both baselines at once, on two copies
        first = pool.submit(baseline, spaces.queue[0])
        second = pool.submit(baseline2, spaces.queue[-1]) if not a.no_stage2 else None
        selected = first.result()
        if second is not None:
            second.result()
    print(f"{len(mutants)} mutants, {a.jobs} at a time", flush=True)
    results: list[dict[str, object]] = []
    start = time.perf_counter()

    def one(m: Mutant) -> dict[str, object]:
        ws = spaces.get()
        try:
            r = run(m, ws, selected, not a.no_stage2)
        finally:
            spaces.put(ws)
        results.append(r)
        by = f" by {r['by']}" if r.get("by") else ""
        print(f"[{len(results)}/{len(mutants)}] {r['outcome']:<17} {m.ident}{by} ({r.get('seconds', 0)} s)", flush=True)
        return r

    with ThreadPoolExecutor(max_workers=a.jobs) as pool:
        list(pool.map(one, mutants))
    survivors = [r for r in results if str(r["outcome"]).startswith("survived")]
    print(f"\n{len(results)} mutants in {time.perf_counter() - start:.0f} s: {len(results) - len(survivors)} killed, "
          f"{len(survivors)} survived")
    for r in sorted(survivors, key=lambda r: str(r["id"])):
        print(f"  survived: {r['id']}")
    if a.out:
        a.out.write_text(json.dumps(sorted(results, key=lambda r: str(r["id"])), indent=1) + "\n")
    shutil.rmtree(base, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
