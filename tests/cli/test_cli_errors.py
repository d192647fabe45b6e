"""Every refused command prints one line naming the problem, exits non-zero, and shows no traceback
(``--debug`` shows one); outputs go exactly where asked."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from dyncodegen import cli
from dyncodegen.recipe import recipe_dir


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def one_line(code: int, err: str, *words: str) -> None:
    assert code != 0
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err and lines[0].startswith("dyncodegen ")
    for w in words:
        assert w in lines[0], (w, lines[0])


def recipe(tmp_path: Path, old: str, new: str, name: str = "r.toml") -> str:
    p = tmp_path / name
    p.write_text((recipe_dir() / "fivebar.toml").read_text().replace(old, new))
    return str(p)


SIM = ("--t-end", "0.001", "--dt", "1e-4")


def test_huge_parameter(tmp_path: Path, capsys) -> None:
    code, _, err = run(capsys, "generate", recipe(tmp_path, "l1 = 0.3 ", "l1 = 1e300 "), "--out", str(tmp_path / "o"))
    one_line(code, err, "key 'parameters'", "cannot be built from these values")


def test_deeply_nested_toml(tmp_path: Path, capsys) -> None:
    p = tmp_path / "deep.toml"
    p.write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    code, _, err = run(capsys, "generate", str(p))
    one_line(code, err, "deep.toml", "nested too deeply")


def test_methods_not_names(tmp_path: Path, capsys) -> None:
    code, _, err = run(capsys, "generate", recipe(tmp_path, 'methods = ["lda", "scdd", "scdd_lagged", "kkt"]',
                                                  'methods = [["lda"]]'))
    one_line(code, err, "key 'methods'", "unknown method ['lda']")


def test_long_recipe_name(capsys) -> None:
    code, _, err = run(capsys, "build", "x" * 300)
    one_line(code, err, "300 characters")


@pytest.mark.parametrize("command", ["generate", "build", "simulate", "opcount", "verify", "lag-study"])
def test_out_through_a_file(tmp_path: Path, capsys, command: str) -> None:
    (tmp_path / "file").write_text("")
    target = str(tmp_path / "file" / "x")
    args = {"generate": ["generate", "fivebar"], "build": ["build", "fivebar"],
            "simulate": ["simulate", "fivebar", *SIM], "opcount": ["opcount", "fivebar"],
            "verify": ["verify"], "lag-study": ["lag-study"]}[command]
    code, _, err = run(capsys, *args, "--out", target + ("/y.npz" if command == "simulate" else ""))
    one_line(code, err, "error: --out: ")
    assert "a part of this path is a file, not a folder" in err or "file exists and is not a folder" in err


def test_unusable_cache(tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "file").write_text("")
    monkeypatch.setenv("DYNCODEGEN_CACHE", str(tmp_path / "file" / "cache"))
    code, _, err = run(capsys, "build", "fivebar", "--out", str(tmp_path / "o"))
    one_line(code, err, "build cache", "DYNCODEGEN_CACHE")


def test_cache_clear_refuses_a_home_folder(tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / ".ssh").mkdir()
    monkeypatch.setenv("DYNCODEGEN_CACHE", str(tmp_path))
    code, _, err = run(capsys, "cache", "clear")
    one_line(code, err, "refusing to clear", ".ssh")
    assert (tmp_path / ".ssh").is_dir()


@pytest.mark.parametrize("module, argv, extra", [
    ("matplotlib", ["verify", "--out", "OUT"], "dyncodegen[plot]"),
    ("mujoco", ["bench", "simulate"], "dyncodegen[peers]"),
    ("pinocchio", ["bench", "all"], "dyncodegen[peers]"),
    ("matplotlib", ["opcount", "fivebar", "--timings", "--plot", "OUT/p.png"], "dyncodegen[plot]"),
])
def test_missing_extra_is_named_before_the_work(tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch,
                                                module: str, argv: list[str], extra: str) -> None:
    """Without the optional module the command names the extra to install, and builds nothing first."""
    monkeypatch.setitem(sys.modules, module, None)  # import of it now fails, as if not installed
    monkeypatch.setenv("DYNCODEGEN_CACHE", str(tmp_path / "cache"))
    code, _, err = run(capsys, *[a.replace("OUT", str(tmp_path / "out")) for a in argv])
    one_line(code, err, extra)
    assert not (tmp_path / "cache").exists()


def test_to_pinocchio_without_pin(fivebar, monkeypatch: pytest.MonkeyPatch) -> None:
    from dyncodegen.extras import MissingExtra

    monkeypatch.setitem(sys.modules, "pinocchio", None)
    with pytest.raises(MissingExtra, match=r"to_pinocchio needs pin, .*pip install 'dyncodegen\[peers\]'"):
        fivebar.to_pinocchio()


def test_simulate_output_path(tmp_path: Path, capsys) -> None:
    """Written exactly where --out says (no .npz added) and reported so; a folder or /dev/full refused."""
    out = tmp_path / "run"
    code, stdout, err = run(capsys, "simulate", "fivebar", *SIM, "--out", str(out))
    assert code == 0, err
    assert f"records in {out}\n" in stdout and out.is_file() and not (tmp_path / "run.npz").exists()
    assert np.load(out)["q"].shape == (11, 4)
    code, _, err = run(capsys, "simulate", "fivebar", *SIM, "--out", str(tmp_path))
    one_line(code, err, "is a folder")
    if Path("/dev/full").exists():
        code, _, err = run(capsys, "simulate", "fivebar", *SIM, "--out", "/dev/full")
        one_line(code, err, "/dev/full", "No space left")
        code, _, err = run(capsys, "opcount", "fivebar", "--out", "/dev/full")
        one_line(code, err, "/dev/full", "No space left")


def test_simulate_bad_numbers(tmp_path: Path, capsys) -> None:
    code, _, err = run(capsys, "simulate", "fivebar", *SIM, "--tau", "nan,0", "--out", str(tmp_path / "r.npz"))
    one_line(code, err, "tau: entry 0 is NaN")
    code, out, err = run(capsys, "simulate", "fivebar", *SIM, "--record-every", str(2**70), "--out",
                         str(tmp_path / "r.npz"))
    assert code == 0, err
    assert "1 records" in out


def test_debug_shows_the_traceback(capsys) -> None:
    with pytest.raises(Exception, match="no_such_robot"):
        cli.main(["--debug", "build", "no_such_robot"])


@pytest.mark.parametrize("name", ["fivebar", "hexa_elastic"])
def test_verify_needs_an_elastic_fivebar(tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch, name: str) -> None:
    monkeypatch.setenv("DYNCODEGEN_CACHE", str(tmp_path / "cache"))
    code, _, err = run(capsys, "verify", name, "--out", str(tmp_path / "v"))
    one_line(code, err, "verify runs the chapter's experiment on an elastic five-bar", name)
    assert not (tmp_path / "cache").exists()  # said before building anything
