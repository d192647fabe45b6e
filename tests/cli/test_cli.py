"""The dyncodegen command: each subcommand, its help, and one-line errors with exit code 1."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def run(*args: str, cache: Path | None = None) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    if cache is not None:
        env["DYNCODEGEN_CACHE"] = str(cache)
    return subprocess.run([sys.executable, "-m", "dyncodegen", *args], capture_output=True, text=True,
                          env=env, timeout=600)


def test_console_script_installed() -> None:
    assert shutil.which("dyncodegen"), "`make setup` installs the dyncodegen command"


def test_version() -> None:
    out = run("--version")
    assert out.returncode == 0 and "dyncodegen 0.1.0" in out.stdout and "casadi 3.8.2" in out.stdout
    assert "cc:" in out.stdout


@pytest.mark.parametrize("sub", ["list", "generate", "build", "bench", "cache", "opcount", "simulate", "excite",
                                 "identify"])
def test_help(sub: str) -> None:
    out = run(sub, "--help")
    assert out.returncode == 0 and "usage: dyncodegen" in out.stdout


def test_list() -> None:
    out = run("list")
    assert out.returncode == 0
    assert "fivebar " in out.stdout and "fivebar_elastic" in out.stdout


def test_generate_to_folder_matches_committed(tmp_path: Path) -> None:
    out = run("generate", "fivebar", "--out", str(tmp_path / "fb"))
    assert out.returncode == 0, out.stderr
    for p in (REPO / "generated" / "fivebar").iterdir():
        assert (tmp_path / "fb" / p.name).read_text() == p.read_text()


def test_build_then_cache_hit(tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    first = run("build", "fivebar", "--out", str(tmp_path / "c"), cache=cache)
    assert first.returncode == 0, first.stderr
    assert "built (generate" in first.stdout
    second = run("build", "fivebar", "--out", str(tmp_path / "c"), cache=cache)
    assert second.returncode == 0 and "cache hit" in second.stdout
    clear = run("cache", "clear", cache=cache)
    assert clear.returncode == 0 and "removed 1 cached builds" in clear.stdout


def test_errors_are_one_line(tmp_path: Path) -> None:
    out = run("build", "no_such_robot")
    assert out.returncode == 1
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("dyncodegen build: error:") and "no_such_robot" in lines[0]
    bad = tmp_path / "bad.toml"
    bad.write_text((REPO / "gen" / "fivebar.toml").read_text().replace("m1 = 1.5 ", "m1 = -1.0 "))
    out = run("generate", str(bad))
    assert out.returncode == 1 and "parameters.m1" in out.stderr and "must be >= 0" in out.stderr
    assert run("frobnicate").returncode == 2  # argparse's usage error


def test_simulate_writes_the_run(tmp_path: Path) -> None:
    """The command's .npz (run in chunks for progress) equals one Mechanism.simulate call."""
    import json

    import numpy as np

    import dyncodegen as dc

    out = tmp_path / "run.npz"
    res = run("simulate", "fivebar", "--t-end", "0.2", "--dt", "1e-4", "--q0", "2.0,1.1", "--record-every", "10",
              "--out", str(out))
    assert res.returncode == 0, res.stderr
    data = np.load(out)
    m = dc.load("fivebar")
    q, dq = m.assemble([2.0, 1.1], [0.0, 0.0])
    # the default method: kkt on the tree state, with Baumgarte (the recipe builds kkt)
    assert m.default_method == "kkt" and str(data["method"]) == "kkt"
    ref = m.simulate("kkt", [2.0, 1.1], [0.0, 0.0], m.inverse(q, dq, np.zeros(m.nq)), 0.2, 1e-4, record_every=10)
    assert np.allclose(data["t"], ref.t) and np.array_equal(data["q"], ref.q)
    assert json.loads(str(data["options"]))["state"] == "tree" and "by kkt (state tree" in res.stdout
    bad = run("simulate", "fivebar", "--t-end", "0.2", "--dt", "1e-4", "--q0", "2.0", "--out", str(out))
    assert bad.returncode == 1 and "--q0: expected 2" in bad.stderr


def test_simulate_tree_state_options(tmp_path: Path) -> None:
    """--method scdd (tree state, Baumgarte by default), --faithful, --record-forces reach the run."""
    import json

    import numpy as np

    import dyncodegen as dc

    out = tmp_path / "fb.npz"
    res = run("simulate", "fivebar_elastic", "--method", "scdd", "--t-end", "0.002", "--dt", "1e-5",
              "--record-every", "20", "--record-forces", "--out", str(out))
    assert res.returncode == 0, res.stderr
    data = np.load(out)
    opts = json.loads(str(data["options"]))
    assert opts["state"] == "tree" and np.allclose(opts["baumgarte"], [0.02 / 1e-5] * 2, rtol=1e-12)
    assert data["f_cut"].shape == (11, 4) and data["q"].shape == (11, 6)
    m = dc.load("fivebar_elastic")
    q, dq = m.assemble(m.home, np.zeros(m.ni))
    tau = m.inverse(q, dq, np.zeros(m.nq))
    ref = m.simulate("scdd", m.home, np.zeros(m.ni), tau, 0.002, 1e-5, record_every=20)
    assert np.abs(data["q"] - ref.q).max() < 1e-9  # the printed torques are rounded to 6 digits
    res = run("simulate", "fivebar_elastic", "--method", "scdd_lagged", "--faithful", "--t-end", "0.002", "--dt",
              "1e-5", "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert json.loads(str(np.load(out)["options"]))["lag"] == "previous"
    bad = run("simulate", "fivebar_elastic", "--method", "lda", "--baumgarte", "1,1", "--t-end", "0.002", "--dt",
              "1e-5", "--out", str(out))
    assert bad.returncode == 1 and "baumgarte: only scdd and kkt on the tree state" in bad.stderr


def test_simulate_reports_near_singular_poses(tmp_path: Path) -> None:
    """Released from rest, the five-bar's chains fold (scdd's estimate passes 1e6) while kkt, the default,
    goes on; the command says so, naming the kind. A run that stays regular prints no such line."""
    out = tmp_path / "fall.npz"
    res = run("simulate", "fivebar", "--q0", "2.0,1.1", "--tau", "0,0", "--t-end", "1", "--dt", "1e-4",
              "--record-every", "10", "--out", str(out))
    assert res.returncode == 0, res.stderr
    lines = [ln for ln in res.stdout.splitlines() if ln.startswith("near a singular pose")]
    assert any("scdd's condition estimate passed 1e+06" in ln and "a chain folding or stretching" in ln
               for ln in lines), res.stdout
    calm = run("simulate", "fivebar", "--t-end", "0.01", "--dt", "1e-4", "--out", str(out))
    assert calm.returncode == 0 and "near a singular pose" not in calm.stdout
