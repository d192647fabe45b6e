"""Exceptions raised by dyncodegen, each naming what is wrong and where."""

from __future__ import annotations


class DyncodegenError(Exception):
    """Base class of every error dyncodegen raises on purpose."""


class RecipeError(DyncodegenError, ValueError):
    """A recipe file is malformed: names the file, the key and the reason."""

    def __init__(self, path: object, key: str | None, reason: str) -> None:
        where = f"{path}" + (f": key '{key}'" if key else "")
        super().__init__(f"{where}: {reason}")
        self.path, self.key, self.reason = path, key, reason


class BuildError(DyncodegenError):
    """Generating or compiling the C failed; carries the compiler's own output."""


class AssemblyError(DyncodegenError, ValueError):
    """A configuration cannot be assembled (the closure has no solution there)."""


class StatusError(DyncodegenError, RuntimeError):
    """A generated C function returned a nonzero status."""

    def __init__(self, function: str, status: int, message: str, index: int | None = None) -> None:
        at = f" at state {index}" if index is not None else ""
        super().__init__(f"{function}{at}: status {status}: {message}")
        self.function, self.status, self.index, self.message = function, status, index, message


class SimulationError(StatusError):
    """A simulation stopped: says at which step and time, and keeps the rows recorded before it
    (``partial``, a SimulationResult or None) so a divergent run can still be inspected."""

    def __init__(self, status: int, message: str, step: int, time: float, partial: object = None) -> None:
        super().__init__("simulate", status, message)
        self.step, self.time, self.partial = step, time, partial
        self.index = step


class OutputError(DyncodegenError, OSError):
    """An output path cannot be written, or writing would overwrite or remove what the tool did not make."""


class CacheError(BuildError):
    """The build cache cannot be used as asked, or one of its entries is broken."""
