"""Bit identity across refactorings: every number the compiled code computes on fixed states
equals what the code computed before (tests/data/numbers.json, written by an earlier version of
the code with ``python tests/frozen.py --write``; see tests/frozen.py)."""

from __future__ import annotations

import json

import pytest

import dyncodegen as dc
from frozen import DATA, compute, recipes

FROZEN = json.loads(DATA.read_text())


def test_every_shipped_recipe_is_frozen() -> None:
    assert sorted(FROZEN) == recipes()


@pytest.mark.parametrize("name", recipes())
def test_numbers_bit_identical(name: str) -> None:
    now, before = compute(dc.load(name)), FROZEN[name]
    assert sorted(now) == sorted(before), "the set of computed quantities changed"
    for key in before:
        if now[key] != before[key]:
            diff = [(i, a, b) for i, (a, b) in enumerate(zip(now[key], before[key], strict=False)) if a != b][:3]
            pytest.fail(f"{name}: {key} differs from the frozen numbers: first (index, now, before) {diff}")
