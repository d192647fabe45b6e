"""Progress of long steps (compiling, studies over every recipe) on one line of a terminal.

Shown only when the stream (stderr by default) is a terminal, so logs, pipes and CI stay clean;
``DYNCODEGEN_PROGRESS=0`` switches it off and ``=1`` on whatever the stream. Thread safe: the
compiler's worker threads report through the same object.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from types import TracebackType
from typing import IO


def enabled(stream: IO[str]) -> bool:
    """Whether progress goes to ``stream``: $DYNCODEGEN_PROGRESS if set (0/1), else whether it is a terminal."""
    force = os.environ.get("DYNCODEGEN_PROGRESS", "").strip()
    if force in ("0", "1"):
        return force == "1"
    try:
        return stream.isatty()
    except (AttributeError, ValueError):  # closed or not a file
        return False


class Progress:
    """``label: done/total what (elapsed)`` rewritten in place; ``clear()`` before printing other lines,
    ``close()`` (or leaving the ``with`` block) removes it."""

    def __init__(self, label: str, total: int | None = None, what: str = "", stream: IO[str] | None = None) -> None:
        self.label, self.total = label, total
        self.stream = stream if stream is not None else sys.stderr
        self.on = enabled(self.stream)
        self.done, self.what = 0, what
        self._t0 = time.perf_counter()
        self._lock = threading.Lock()
        self._shown = False

    def update(self, done: int | None = None, what: str = "") -> None:
        """Show that ``done`` steps (default: one more) are finished, and what is being worked on."""
        with self._lock:
            self.done = self.done + 1 if done is None else done
            self.what = what
            self._draw()

    def clear(self) -> None:
        """Remove the line (before printing something else to the same terminal)."""
        with self._lock:
            if self.on and self._shown:
                self._write("\r\x1b[K")
                self._shown = False

    def close(self) -> None:
        self.clear()

    def __enter__(self) -> Progress:
        with self._lock:
            self._draw()
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        self.close()

    def _draw(self) -> None:
        if not self.on:
            return
        count = f" {self.done}/{self.total}" if self.total else ""
        what = f" {self.what}" if self.what else ""
        line = f"{self.label}:{count}{what} ({time.perf_counter() - self._t0:.0f} s)"
        width = _columns(self.stream)
        self._write("\r\x1b[K" + (line if len(line) < width else line[:width - 4] + "..."))
        self._shown = True

    def _write(self, text: str) -> None:
        try:
            self.stream.write(text)
            self.stream.flush()
        except (OSError, ValueError):  # a closed terminal is no reason to fail the work
            self.on = False


def _columns(stream: IO[str]) -> int:
    try:
        return os.get_terminal_size(stream.fileno()).columns
    except (AttributeError, OSError, ValueError):
        return 100
