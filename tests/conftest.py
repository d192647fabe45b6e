"""Shared fixtures (the two five-bar models, built once per test session) and the lanes.

The tests are in folders by capability (symbolic, codegen, runtime, simulation, peers, studies, cli).
Markers (registered in pyproject.toml): ``slow`` (a wheel, a venv, fuzzing, compiling every recipe,
or a HEXA, whose model takes about 30 s to build and seconds per check: every test whose id names a
HEXA recipe is marked here), ``study`` (the reports and experiments of studies/), ``pin`` (needs
Pinocchio). ``make test-fast`` runs ``-m "not slow and not study"``; ``make test`` runs everything.
``DYNCODEGEN_TEST_BACKEND=casadi`` (set by ``tests/mutate.py`` only) makes ``dc.load`` return the
recipe's CasADi model (``tests/symbolic_mechanism.py``) instead of compiling it.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
REPO = TESTS.parent
os.environ.setdefault("DYNCODEGEN_CACHE", str(REPO / ".cache" / "dyncodegen"))
sys.path.insert(0, str(TESTS))  # tests/helpers.py, for the tests in the folders

import dyncodegen as dc  # noqa: E402
import dyncodegen.runtime  # noqa: E402,F401

if os.environ.get("DYNCODEGEN_TEST_BACKEND") == "casadi":
    # the mutation lane's first stage (tests/mutate.py): recipes load as their CasADi models, nothing compiled
    from symbolic_mechanism import SymbolicMechanism  # noqa: E402

    def _symbolic_load(name: str, params: dict | None = None, **_: object) -> SymbolicMechanism:
        return SymbolicMechanism(name, params)

    dc.load = _symbolic_load


@pytest.fixture(scope="session")
def fivebar() -> dc.runtime.Mechanism:
    """The rigid five-bar of gen/fivebar.toml, compiled."""
    return dc.load("fivebar")


@pytest.fixture(scope="session")
def fivebar_elastic() -> dc.runtime.Mechanism:
    """The elastic five-bar of gen/fivebar_elastic.toml, compiled."""
    return dc.load("fivebar_elastic")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """A test on a HEXA recipe is slow (see the module docstring)."""
    for item in items:
        if "[hexa" in item.nodeid or "-hexa" in item.nodeid:
            item.add_marker(pytest.mark.slow)
