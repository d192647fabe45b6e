"""libFuzzer runs of the committed generated C (``tests/c/fuzz.c``) under ASan and UBSan.

The harness is built once per model and target with clang's ``-fsanitize=fuzzer,address,undefined
-fno-sanitize-recover=undefined -g -O1 -std=c99``; the model's own ``.c`` files (all of them) are
compiled once per model into objects with the same flags but ``-fsanitize=fuzzer-no-link``, in
parallel and in the background, so the first run starts as soon as its harness is linked. Every
binary runs from a fresh corpus in ``tmp_path`` (seeded with a few control-byte inputs) with
``-seed=1``, must exit with 0, and its number of executions is printed (``pytest -s`` shows it).
``tests/c/fuzz.c`` says what it checks: documented status codes, finite outputs on OK, untouched
outputs on errors (batch: only the states before ``*failed`` written), ERR_NULL for NULL required
pointers, no dependence on the work array's old contents, batch against single calls, and ASan on
work arrays of exactly ``<P>_WORK_SIZE`` doubles.

Budget (about 40 s on two cores at the default): the elastic five-bar is the model fuzzed for
time, its three targets (``forward``, which covers all four forward methods, ``inverse`` and
``assemble``; each also calls its ``_batch`` variant when the input's control byte asks for it)
for ``DYNCODEGEN_FUZZ_SECONDS`` seconds each (default 10, so 30 s of ``-max_total_time`` in all;
libFuzzer adds about a second per run). It is the larger of the two and exercises everything the
rigid one does plus the elastic rows (the ``residual`` output of inverse). The rigid five-bar is
compiled and run for a fixed, small number of executions (``RIGID_RUNS``, well under a second
each), which checks that the harness builds for a model without elastic coordinates (``inverse``
without ``residual``) and smoke-tests its code without taking from the time budget.
``DYNCODEGEN_FUZZ_SECONDS=0`` runs every target for ``RIGID_RUNS`` executions only. Skipped, with
the command that installs it, when no clang with libFuzzer is found (``clang``, then ``clang-14``).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from collections.abc import Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import pytest

pytestmark = [pytest.mark.slow]

REPO = Path(__file__).resolve().parents[2]
FUZZ_C = REPO / "tests" / "c" / "fuzz.c"
GENERATED = REPO / "generated"
SAN = ("-fsanitize=address,undefined", "-fno-sanitize-recover=undefined", "-g", "-O1", "-std=c99")
TARGETS = ("forward", "inverse", "assemble")
TIMED_MODEL = "fivebar_elastic"  # fuzzed for DYNCODEGEN_FUZZ_SECONDS per target
RIGID_MODEL = "fivebar"  # built and run for RIGID_RUNS executions per target
MODELS = (TIMED_MODEL, RIGID_MODEL)
RIGID_RUNS = 2000
# Start inputs: no doubles (all zero), only control bytes (tests/c/fuzz.c): squash + chain through
# assemble, the same with the batch variant (n = 3), and plain.
SEEDS = (b"\x18", b"\x1c\x01", b"\x00")
INSTALL_HINT = "install clang with libFuzzer, e.g. `apt-get install clang-14 libclang-rt-14-dev`"


def _fuzz_seconds() -> int:
    raw = os.environ.get("DYNCODEGEN_FUZZ_SECONDS", "10")
    try:
        return int(raw)
    except ValueError:
        pytest.fail(f"DYNCODEGEN_FUZZ_SECONDS={raw!r} is not a whole number of seconds")


def _run(cmd: list[str], cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, check=False)


def _find_clang(scratch: Path) -> tuple[str | None, str]:
    """The first of clang, clang-14 that links a libFuzzer program with the sanitizers, and why not."""
    probe = scratch / "probe.c"
    probe.write_text(
        "#include <stddef.h>\n#include <stdint.h>\n"
        "int LLVMFuzzerTestOneInput(const uint8_t *d, size_t n);\n"
        "int LLVMFuzzerTestOneInput(const uint8_t *d, size_t n) { (void)d; (void)n; return 0; }\n"
    )
    reasons = []
    for name in ("clang", "clang-14"):
        path = shutil.which(name)
        if path is None:
            reasons.append(f"{name}: not on PATH")
            continue
        r = _run([path, *SAN, "-fsanitize=fuzzer", str(probe), "-o", str(scratch / "probe")])
        if r.returncode == 0:
            return path, ""
        reasons.append(f"{name}: cannot build with -fsanitize=fuzzer ({r.stderr.strip().splitlines()[-1:]})")
    return None, "; ".join(reasons)


def _upper_prefix(model: str) -> str:
    """The macro prefix of a model, read from its header (FIVEBAR_ELASTIC for fivebar_elastic)."""
    header = (GENERATED / model / f"{model}.h").read_text()
    m = re.search(r"^#define (\w+)_API_VERSION ", header, re.MULTILINE)
    assert m, f"no <P>_API_VERSION in generated/{model}/{model}.h"
    return m.group(1)


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[tuple[str, str], Future[Path]]]:
    """Every (model, target) harness, building in the background, the timed model first and the path
    to its first harness (``forward``) first of all: its run starts as soon as that harness is linked,
    and the rest builds on the other core meanwhile."""
    root = tmp_path_factory.mktemp("fuzz_c")
    clang, why = _find_clang(root)
    if clang is None:
        message = f"no clang supporting -fsanitize=fuzzer ({why}): {INSTALL_HINT}"
        if os.environ.get("DYNCODEGEN_REQUIRE_CLANG"):  # CI sets it: the guard must run there, not skip
            pytest.fail(message)
        pytest.skip(message)

    def check(r: subprocess.CompletedProcess[str], what: str) -> None:
        assert r.returncode == 0, f"{what} failed:\n{r.stderr}"

    def compile_object(model: str, src: Path) -> Path:
        obj = root / model / f"{src.stem}.o"
        cmd = [clang, *SAN, "-fsanitize=fuzzer-no-link", f"-I{GENERATED / model}", "-c", str(src), "-o", str(obj)]
        check(_run(cmd), f"compiling {src}")
        return obj

    def compile_harness(model: str, target: str) -> Path:
        obj = root / model / f"fuzz_{target}.o"
        cmd = [clang, *SAN, "-fsanitize=fuzzer", "-Wall", "-Wextra", f"-I{GENERATED / model}",
               f"-DFUZZ_PREFIX={model}", f"-DFUZZ_PREFIX_UPPER={_upper_prefix(model)}",
               f"-DFUZZ_TARGET_{target.upper()}", "-c", str(FUZZ_C), "-o", str(obj)]
        check(_run(cmd), f"compiling the {target} harness of {model}")
        return obj

    def link(model: str, target: str, harness: Future[Path], objects: list[Future[Path]]) -> Path:
        exe = root / f"fuzz_{model}_{target}"
        cmd = [clang, *SAN, "-fsanitize=fuzzer", str(harness.result()), *(str(o.result()) for o in objects),
               "-lm", "-o", str(exe)]
        check(_run(cmd), f"linking the {target} harness of {model}")
        return exe

    # FIFO queue: a task only waits for tasks queued before it, so the pool cannot deadlock.
    pool = ThreadPoolExecutor(max_workers=os.cpu_count() or 2)
    binaries: dict[tuple[str, str], Future[Path]] = {}
    try:
        for model in MODELS:
            # the largest files first, so that the compiles finish together
            sources = sorted((GENERATED / model).glob("*.c"), key=lambda p: -p.stat().st_size)
            assert sources, f"no generated C in generated/{model}"
            (root / model).mkdir()
            first = pool.submit(compile_harness, model, TARGETS[0])
            objects = [pool.submit(compile_object, model, src) for src in sources]
            for target in TARGETS:
                harness = first if target == TARGETS[0] else pool.submit(compile_harness, model, target)
                binaries[(model, target)] = pool.submit(link, model, target, harness, objects)
        yield binaries
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _executions(log: str) -> int | None:
    m = re.search(r"stat::number_of_executed_units:\s*(\d+)", log)
    if m is None:
        m = re.search(r"^#(\d+)\s+DONE", log, re.MULTILINE)
    return int(m.group(1)) if m else None


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("target", TARGETS)
def test_fuzz(built: dict[tuple[str, str], Future[Path]], model: str, target: str, tmp_path: Path) -> None:
    exe = built[(model, target)].result()
    seconds = _fuzz_seconds()
    corpus = tmp_path / "corpus"
    corpus.mkdir()
    for i, seed in enumerate(SEEDS):
        (corpus / f"seed{i}").write_bytes(seed)
    if model == TIMED_MODEL and seconds > 0:
        budget = [f"-max_total_time={seconds}"]
    else:
        budget = [f"-runs={RIGID_RUNS}"]
    cmd = [str(exe), *budget, "-seed=1", "-print_final_stats=1", "-timeout=30",
           f"-artifact_prefix={tmp_path}{os.sep}", str(corpus)]
    env = dict(os.environ)
    env.setdefault("UBSAN_OPTIONS", "print_stacktrace=1")
    r = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, env=env, check=False)
    log = r.stdout + r.stderr
    executions = _executions(log)
    print(f"\nfuzz {model} {target} ({' '.join(budget)}): {executions} executions")
    artifacts = sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(("crash-", "leak-", "timeout-", "oom-")))
    assert r.returncode == 0, (
        f"libFuzzer stopped with exit code {r.returncode} (artifacts in {tmp_path}: {artifacts}):\n{log[-6000:]}"
    )
    assert executions, f"no execution count in libFuzzer's output:\n{log[-3000:]}"
