"""docs/lagged.md and docs/lagged.json are what ``dyncodegen lag-study`` writes today (``make verify``).

The study is rerun and its numbers compared with the committed JSON: the same runs and the same stops
(step and reason); spectral radii to 1e-6; the lagged loop's mean passes to 1e-3 (whole counts that move
by one where a change sits at the tolerance: measured 6e-5 between machines); closure and trajectory errors
to 1e-3 where the physics makes them (above PHYSICAL) and within a factor of 10 where they are rounding
amplified by the run; every average of a run that stops to 1e-3. The timings (us per step) are the
machine's and not compared. The committed markdown must be the committed JSON's rendering.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest

from dyncodegen.studies import lagstudy

pytestmark = pytest.mark.study

COMMITTED = Path(__file__).resolve().parents[2] / "docs" / "lagged.json"
REGENERATE = "dyncodegen lag-study --out docs/lagged.md"
ROUNDING, PHYSICAL = 1e-13, 1e-8  # m or rad


@pytest.fixture(scope="module")
def rerun(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[dict[str, Any]], Path]:
    out = tmp_path_factory.mktemp("lagged") / "lagged.md"
    assert lagstudy.main(["--out", str(out)]) == 0
    return json.loads(out.with_suffix(".json").read_text()), out


def _close(key: str, new: Any, old: Any, where: str, rel: float = 1e-6) -> None:
    if isinstance(old, dict):
        assert isinstance(new, dict) and new.keys() == old.keys(), f"{where}: {new} vs {old}"
        # a run that stops is steered by its growing error: its averages reproduce to 1e-3 (measured
        # 8e-5 between machines), a run that goes through to 1e-6
        rel = 1e-3 if old.get("stopped") else rel
        for k in old:
            _close(k, new[k], old[k], f"{where}.{k}", rel)
    elif isinstance(old, list):
        assert isinstance(new, list) and len(new) == len(old), f"{where}: {len(new)} vs {len(old)} entries"
        for i, (a, b) in enumerate(zip(new, old, strict=True)):
            _close(key, a, b, f"{where}[{i}]", rel)
    elif key == "us_per_step":
        assert new > 0
    elif key == "passes":  # a mean of whole counts: a pass more or less where a change sits at the tolerance
        assert new == pytest.approx(old, rel=1e-3), f"{where}: {new} vs committed {old}"
    elif old is None or isinstance(old, (str, bool, int)):
        assert new == old, f"{where}: {new!r} vs committed {old!r}: regenerate with `{REGENERATE}`"
    elif key in ("closure_max", "traj_err"):
        if abs(old) < ROUNDING:
            assert abs(new) < ROUNDING, f"{where}: {new} vs committed {old} (rounding level)"
        elif abs(old) > PHYSICAL:
            assert new == pytest.approx(old, rel=1e-3), f"{where}: {new} vs committed {old}"
        else:
            assert abs(math.log10(abs(new) or 1e-300) - math.log10(abs(old))) < 1.0, f"{where}: {new} vs {old}"
    else:
        assert new == pytest.approx(old, rel=rel, abs=1e-12), f"{where}: {new} vs committed {old}"


def test_reproduces_committed_numbers(rerun: tuple[list[dict[str, Any]], Path]) -> None:
    _close("", rerun[0], json.loads(COMMITTED.read_text()), "lagged")


def test_committed_markdown_is_the_committed_json() -> None:
    """docs/lagged.md is the rendering of docs/lagged.json: neither edited by hand nor left behind."""
    committed = json.loads(COMMITTED.read_text())
    assert lagstudy.markdown(committed) == COMMITTED.with_suffix(".md").read_text(), f"regenerate: `{REGENERATE}`"
