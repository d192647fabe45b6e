"""Installed from a wheel, the package works from any folder: the shipped recipes and templates travel
inside it, shipped recipes keep their ``gen/<name>.toml`` identity, and nothing is written into the
installed package. Marked slow: it builds a wheel and installs it into a fresh virtual environment
(which sees this interpreter's packages for the dependencies, so nothing is downloaded but the build
backend)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.slow]

REPO = Path(__file__).resolve().parents[2]


def _run(cmd: list[str], cwd: Path, env: dict[str, str], timeout: float = 600) -> str:
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, f"$ {' '.join(cmd)}\n{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}"
    return proc.stdout


@pytest.mark.slow
def test_wheel_works_from_an_empty_folder(tmp_path: Path, fivebar_elastic) -> None:
    wheels, venv, work = tmp_path / "wheels", tmp_path / "venv", tmp_path / "work"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "DYNCODEGEN_RECIPES")}
    _run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", str(REPO), "-w", str(wheels)], tmp_path, env)
    wheel = next(wheels.glob("dyncodegen-*.whl"))
    _run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)], tmp_path, env)
    py = str(venv / "bin" / "python")
    _run([py, "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)], tmp_path, env)
    site = Path(_run([py, "-c", "import dyncodegen, pathlib; print(pathlib.Path(dyncodegen.__file__).parent)"],
                     work, env).strip())
    assert venv in site.parents, f"dyncodegen was imported from {site}, not from the wheel"
    before = sorted(p for p in site.rglob("*") if "__pycache__" not in p.parts)

    fresh = {**env, "DYNCODEGEN_CACHE": str(tmp_path / "cache")}  # builds from the wheel's own templates
    listed = _run([py, "-m", "dyncodegen", "list"], work, fresh)
    assert "fivebar " in listed and "[gen/fivebar.toml]" in listed and "hexa_elastic" in listed
    built = _run([py, "-m", "dyncodegen", "build", "fivebar"], work, fresh)
    assert "built (generate" in built and (work / "generated" / "fivebar" / "fivebar.h").is_file()
    _run([py, "-m", "dyncodegen", "generate", "fivebar", "--out", str(tmp_path / "c")], work, fresh)
    for p in (REPO / "generated" / "fivebar").iterdir():  # the same C as the checkout's, byte for byte
        assert (tmp_path / "c" / p.name).read_bytes() == p.read_bytes(), p.name
    loaded = _run([py, "-c", "import dyncodegen as dc; print(dc.load('fivebar'))"], work, fresh)
    assert loaded.startswith("<Mechanism fivebar")
    # the experiment, on the suite's cache (the same build keys as the checkout's: gen/<name>.toml)
    _run([py, "-m", "dyncodegen", "verify", "fivebar_elastic", "--out", str(tmp_path / "verify")], work, env)
    assert (tmp_path / "verify" / "summary.md").is_file() and (tmp_path / "verify" / "fig2_path.png").is_file()
    after = sorted(p for p in site.rglob("*") if "__pycache__" not in p.parts)
    assert after == before, "something was written into the installed package"
