"""The committed op-count report is current, and its JSON has the promised shape."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from dyncodegen.studies import opcount_report as report
from dyncodegen.symbolic.opcount import KINDS

pytestmark = [pytest.mark.study]

REPO = Path(__file__).resolve().parents[2]


def test_committed_report_is_current() -> None:
    want = report.markdown(report.collect())
    have = (REPO / "docs" / "opcount.md").read_text()
    assert have == want, "docs/opcount.md is stale: run `make report`"


def test_table1_formulas_and_flags() -> None:
    rows = {r["robot"]: r for r in report.table1()}
    assert (rows["FIVE-BAR"]["scdd_formula"], rows["FIVE-BAR"]["lda_formula"]) == (54, 64)
    assert (rows["HEXA"]["scdd_formula"], rows["HEXA"]["lda_formula"]) == (384, 1728)
    assert (rows["TRIGLIDE"]["scdd_formula"], rows["TRIGLIDE"]["lda_formula"]) == (192, 216)
    assert [r["matches_paper"] for r in rows.values()] == [True, True, False]


def test_json_shape() -> None:
    out = subprocess.run([sys.executable, "-m", "dyncodegen", "opcount", "fivebar", "--format", "json"],
                         capture_output=True, text=True, check=True).stdout
    data = json.loads(out)
    keys = {"robot", "n_a", "n_pk", "n_ek", "scdd_formula", "lda_formula", "paper_scdd", "paper_lda",
            "matches_paper"}
    assert all(keys <= set(r) for r in data["table1"])
    counts = data["recipes"]["fivebar"]["lda"]
    assert set(counts["cse"]) == set(KINDS) | {"total"} and set(counts["tree"]) == set(KINDS) | {"total"}
    assert counts["tree"]["total"] >= counts["cse"]["total"]
    rows = data["sweep"]["fivebar"]
    assert [r["n_ek"] for r in rows] == [1, 2, 3, 4]
    assert all({"n_ek", "lda", "scdd", "lda_ns", "scdd_ns"} <= set(r) for r in rows)
    assert all(r["lda_ns"] > 0 and r["scdd_ns"] > 0 for r in rows)


def test_runtime_against_baked_times_both_builds() -> None:
    """The timings' runtime table: both builds timed on the same states (figures printed, never asserted
    beyond being measurements: positive and finite)."""
    import math

    from dyncodegen.recipe import load_recipe

    out = report.runtime_against_baked(load_recipe("fivebar_runtime"), n_batch=50, repeats=3)
    assert set(out) == {"lda", "scdd"}
    assert all(v > 0 and math.isfinite(v) for triple in out.values() for v in triple)
