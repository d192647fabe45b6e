"""One recipe's compiled library as Python sees it: its C functions by name, array pointers, and
its status codes turned into text and exceptions. ``Mechanism`` and the simulation runner both
go through it (``Mechanism.library``), so neither reaches into the other's internals."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import AssemblyError, StatusError

OWN_TYPES = ("dims", "sim_options")  # the generated header's typedefs, without the recipe's prefix


class CLibrary:
    """The cffi module of one compiled recipe; every exported symbol is prefixed by ``prefix``."""

    def __init__(self, prefix: str, ffi: Any, lib: Any, statuses: list[dict[str, Any]]) -> None:
        self.prefix, self.ffi, self.lib = prefix, ffi, lib
        self.status: dict[str, int] = {st["name"]: st["code"] for st in statuses}  # the C's own codes

    def function(self, name: str) -> Any:
        """The C function ``<prefix>_<name>``."""
        return getattr(self.lib, f"{self.prefix}_{name}")

    def new(self, ctype: str) -> Any:
        """A zeroed C object owned by Python: ``new("sim_options *")`` for the model's own type
        ``<prefix>_sim_options`` (its types: OWN_TYPES), ``new("size_t *")`` for any other C type as written."""
        own = ctype.split()[0].rstrip("*[")
        return self.ffi.new(f"{self.prefix}_{ctype}" if own in OWN_TYPES else ctype)

    def ptr(self, a: np.ndarray | None) -> Any:
        """A C ``double *`` into a contiguous float64 array (NULL for None); the array must outlive the call."""
        return self.ffi.NULL if a is None else self.ffi.from_buffer("double[]", a)

    def status_text(self, status: int) -> str:
        """The C's own sentence for a status code (``<prefix>_status_string``)."""
        return self.ffi.string(self.function("status_string")(status)).decode()

    def error(self, fn: str, status: int, named: dict[str, np.ndarray | None], index: int | None = None) -> Exception:
        """The exception for a nonzero status of ``fn``; ``named`` are its inputs, so a NaN is traced to
        the argument that holds it; ``index`` the state of a batch."""
        msg = self.status_text(status)
        at = f" (state {index})" if index is not None else ""
        if status == self.status["ERR_NONFINITE_INPUT"]:
            bad = [k for k, v in named.items() if v is not None and not np.all(np.isfinite(v))]
            return ValueError(f"{fn}: {', '.join(bad) or 'an input'} contains NaN or inf{at}")
        if status == self.status["ERR_NO_ASSEMBLY"]:
            return AssemblyError(f"{fn}: {msg}{at}")
        if status == self.status["ERR_CLOSURE"]:
            return ValueError(f"{fn}: ddq {msg}{at}")
        return StatusError(fn, status, msg, index)
