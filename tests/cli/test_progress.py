"""Progress of long steps: one line rewritten in place on a terminal, nothing elsewhere."""

from __future__ import annotations

import io
import os
import subprocess
import sys

from dyncodegen.progress import Progress, enabled


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_terminal_gets_one_rewritten_line(monkeypatch) -> None:
    monkeypatch.delenv("DYNCODEGEN_PROGRESS", raising=False)
    out = _Tty()
    with Progress("compiling x", total=3, stream=out) as bar:
        bar.update(what="a.c")
        bar.update(what="b.c")
    text = out.getvalue()
    assert "compiling x: 1/3 a.c" in text and "compiling x: 2/3 b.c" in text
    assert "\n" not in text  # rewritten in place, never a new line
    assert text.endswith("\r\x1b[K")  # and removed at the end


def test_pipes_and_logs_get_nothing(monkeypatch) -> None:
    monkeypatch.delenv("DYNCODEGEN_PROGRESS", raising=False)
    out = io.StringIO()
    assert not enabled(out)
    with Progress("x", total=2, stream=out) as bar:
        bar.update()
    assert out.getvalue() == ""
    monkeypatch.setenv("DYNCODEGEN_PROGRESS", "0")
    assert not enabled(_Tty())
    monkeypatch.setenv("DYNCODEGEN_PROGRESS", "1")
    assert enabled(io.StringIO())


def test_cold_build_shows_what_is_compiled(tmp_path) -> None:
    """An uncached load says it is building and how long that takes, then counts the files compiled."""
    env = {**os.environ, "DYNCODEGEN_CACHE": str(tmp_path / "cache"), "DYNCODEGEN_PROGRESS": "1"}
    proc = subprocess.run([sys.executable, "-c", "import dyncodegen as dc; dc.load('fivebar')"], env=env,
                          capture_output=True, timeout=300)  # bytes: text mode would turn \r into \n
    err = proc.stderr.decode()
    assert proc.returncode == 0, err
    assert "building fivebar (not in the cache" in err and "usually" in err
    assert "generating C" in err
    steps = [s for s in err.split("\r\x1b[K") if s.startswith("dyncodegen: compiling fivebar:")]
    total = int(steps[-1].split(":")[2].split("/")[1].split()[0])
    assert [int(s.split(":")[2].split("/")[0]) for s in steps] == list(range(total + 1))
    assert "the cffi extension" in steps[-1]


def test_a_ticking_bar_shows_time_going_on(monkeypatch) -> None:
    import time

    monkeypatch.delenv("DYNCODEGEN_PROGRESS", raising=False)
    out = _Tty()
    with Progress("generating", what="CasADi", stream=out, tick=0.05):
        time.sleep(0.3)
    assert out.getvalue().count("generating: CasADi") >= 3  # redrawn while nothing else happened
