"""dyncodegen: C code generation for the direct dynamics of rigid and elastic parallel manipulators.

The data path: recipe -> mechanism -> chain/closure -> methods -> model (CSE) -> emit/codegen
-> build (cffi) -> runtime (Mechanism). ``load`` is the entry point.
"""

from __future__ import annotations

__version__ = "0.1.0"


def load(name: str, params: dict | None = None, **kwargs: object) -> "Mechanism":  # noqa: F821
    """Load a recipe by name (in gen/) or path, build or reuse its compiled library."""
    from .runtime import load as _load

    return _load(name, params, **kwargs)


__all__ = ["__version__", "load"]
