"""The standing guard on the Python API: tests/runtime/fuzz_api.py's hypothesis properties (every public method
with random good and bad arguments, and calls from threads against serial ones), run in a subprocess
so that a crash is seen as one. CI runs DYNCODEGEN_HYPOTHESIS_SECONDS (default 20) of it; `make fuzz`
runs it for ten minutes."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.slow]

WORKER = Path(__file__).resolve().parent / "fuzz_api.py"


def test_api_fuzz(fivebar, fivebar_elastic) -> None:  # the fixtures build the two models first
    pytest.importorskip("hypothesis")
    seconds = float(os.environ.get("DYNCODEGEN_HYPOTHESIS_SECONDS", "20"))
    proc = subprocess.run([sys.executable, str(WORKER), str(seconds)], capture_output=True, text=True,
                          timeout=seconds * 3 + 120, env=os.environ.copy())
    print(proc.stdout.strip())
    assert proc.returncode == 0, f"exit {proc.returncode} (a negative code is a signal: a crash)\n" \
                                 f"{proc.stdout[-4000:]}\n{proc.stderr[-6000:]}"
    assert "fuzz_api:" in proc.stdout
