"""Where the shipped data lives: the recipes (``gen/``) and the C templates (``templates/``).

The repository keeps them at its top level, the single source. A wheel carries copies inside the
package (``dyncodegen/gen``, ``dyncodegen/templates``, by the package-dir mapping in pyproject.toml);
an editable install finds the checkout's own folders. Either way a shipped recipe is shown as
``gen/<name>.toml``, so the generated header and the build key do not depend on the install.
"""

from __future__ import annotations

from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
SHIPPED = ("gen", "templates")


def shipped(name: str) -> Path:
    """The folder of shipped data ``name`` ('gen' or 'templates')."""
    if name not in SHIPPED:
        raise ValueError(f"not a shipped folder: {name!r}")
    for candidate in (PACKAGE / name, PACKAGE.parents[1] / name):  # a wheel's copy, then the checkout's
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"dyncodegen's {name}/ folder is missing from {PACKAGE} (a broken installation: "
                            "reinstall dyncodegen)")
