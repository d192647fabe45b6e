"""Optional dependencies: which extra of the package provides a module, checked before the work.

``pip install 'dyncodegen[plot]'`` gives matplotlib (the figures of ``verify`` and ``opcount --plot``),
``[peers]`` gives Pinocchio and MuJoCo (``to_pinocchio``, the benchmarks' peers) and ``[test]``
everything the test suite needs.
"""

from __future__ import annotations

import importlib

from .errors import DyncodegenError

# module -> (the distribution on PyPI, the extra that installs it)
PROVIDERS = {"matplotlib": ("matplotlib", "plot"), "pinocchio": ("pin", "peers"), "mujoco": ("mujoco", "peers")}


class MissingExtra(DyncodegenError, ImportError):
    """An optional dependency is not installed; the message says which extra installs it."""


def missing(*modules: str) -> list[str]:
    """The modules among ``modules`` that cannot be imported."""
    out = []
    for name in modules:
        try:
            importlib.import_module(name)
        except Exception:  # ImportError, or a broken installation failing while it loads
            out.append(name)
    return out


def require(what: str, *modules: str) -> None:
    """MissingExtra naming the extra to install when one of ``modules`` is missing; call it before the work."""
    lack = missing(*modules)
    if not lack:
        return
    extras = sorted({PROVIDERS[m][1] for m in lack if m in PROVIDERS})
    dists = ", ".join(PROVIDERS.get(m, (m, ""))[0] for m in lack)
    how = " or ".join(f"pip install 'dyncodegen[{e}]'" for e in extras) or f"pip install {dists}"
    raise MissingExtra(f"{what} needs {dists}, which is not installed: {how}")
