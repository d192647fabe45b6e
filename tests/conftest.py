"""Shared fixtures: the two five-bar models, built once per test session."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
os.environ.setdefault("DYNCODEGEN_CACHE", str(REPO / ".cache" / "dyncodegen"))

import dyncodegen as dc  # noqa: E402
import dyncodegen.runtime  # noqa: E402,F401


@pytest.fixture(scope="session")
def fivebar() -> dc.runtime.Mechanism:
    """The rigid five-bar of gen/fivebar.toml, compiled."""
    return dc.load("fivebar")


@pytest.fixture(scope="session")
def fivebar_elastic() -> dc.runtime.Mechanism:
    """The elastic five-bar of gen/fivebar_elastic.toml, compiled."""
    return dc.load("fivebar_elastic")
