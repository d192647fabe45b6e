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

    def __init__(self, label: str, total: int | None = None, what: str = "", stream: IO[str] | None = None,
                 tick: float | None = None) -> None:
        """``tick``: redraw every so many seconds while open, so a long step without sub-steps (CasADi's
        generation) still shows its time going on."""
        self.label, self.total = label, total
        self.stream = stream if stream is not None else sys.stderr
        self.on = enabled(self.stream)
        self.done, self.what = 0, what
        self._t0 = time.perf_counter()
        self._lock = threading.Lock()
        self._shown = False
        self._stop = threading.Event()
        self._ticker: threading.Thread | None = None
        if tick and self.on:
            self._ticker = threading.Thread(target=self._tick, args=(tick,), daemon=True)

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
        self._stop.set()
        if self._ticker is not None and self._ticker.is_alive():
            self._ticker.join()
        self.clear()

    def __enter__(self) -> Progress:
        with self._lock:
            self._draw()
        if self._ticker is not None:
            self._ticker.start()
        return self

    def _tick(self, every: float) -> None:
        while not self._stop.wait(every):
            with self._lock:
                self._draw()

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
