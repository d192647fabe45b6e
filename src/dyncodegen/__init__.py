"""dyncodegen: C code generation for the direct dynamics of rigid and elastic parallel manipulators.

The data path is the folder list: ``recipe`` (a TOML file, checked) -> ``mechanism/`` (the parts a
builder makes from the parameters) -> ``symbolic/`` (chains, closure, tree, operation counts) ->
``methods/`` (lda, scdd, scdd_lagged) -> ``codegen/`` (the functions to emit, C through the
templates, the cached cffi build) -> ``runtime/`` (``Mechanism``, simulation, statics, export).
``studies/`` (reports, benchmarks, the verification experiment) and ``peers/`` (hand-built Pinocchio
and MuJoCo models) sit apart: the library never imports them. ``identification/`` estimates parameters
from motion and torques on the compiled regressor. ``load`` is the entry point; ``dc.runtime`` and
``dc.identification`` import on first use.
"""

from __future__ import annotations

__version__ = "0.1.0"


def load(name: str, params: dict | None = None, **kwargs: object) -> "Mechanism":  # noqa: F821
    """Load a recipe by name (on the search path: $DYNCODEGEN_RECIPES, then the shipped gen/) or by path,
    build or reuse its compiled library."""
    from .runtime.mechanism import load as _load

    return _load(name, params, **kwargs)


def __getattr__(name: str) -> object:
    """``dc.runtime``, ``dc.identification``: imported on first use (``import dyncodegen`` stays light)."""
    if name in ("runtime", "identification"):
        import importlib

        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'dyncodegen' has no attribute {name!r}")


__all__ = ["__version__", "identification", "load", "runtime"]
