"""The second seed's experiments (``dyncodegen seed2``, studies/seed2): a reduced run of each mechanism
(640 random states, 4 ANFIS epochs, 2 s of simulation, noise 0 and 1e-4, 0.5 s of tracking; no figures)
reproduces the committed figures in tests/data/seed2/<recipe>/results.json, and holds the issue's checks:
the regressor route with exact rates recovers A to 1e-8, the computed-torque controller with the true
model tracks at least 10x better than PD alone with the same fixed gains, and the ANFIS route's error stays
within the reduced run's reported figure with a margin of 1.5x. The full runs are docs/identification/.

Regenerate the committed figures (after a deliberate change) with:
    dyncodegen seed2 NAME --samples 640 --epochs 4 --seconds 2 --control-seconds 0.5 --noise 0,1e-4 \
        --no-figures --out tests/data/seed2/NAME
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest

import dyncodegen as dc
from dyncodegen.studies.seed2 import report

pytestmark = [pytest.mark.study]

DATA = Path(__file__).resolve().parents[1] / "data" / "seed2"
OPTS = report.Options(samples=640, epochs=4, seconds=2.0, control_seconds=0.5, noise=(0.0, 1e-4), figures=False)
REL = 1e-6  # deterministic, up to the BLAS's summation order (amplified by the training's steps)


@pytest.fixture(scope="module", params=["arm2", "pantograph"])
def run(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> tuple[str, dict, dict]:
    name = request.param
    out = tmp_path_factory.mktemp(f"seed2_{name}")
    report.run(dc.load(name), out, OPTS, log=lambda _s: None)
    got = json.loads((out / "results.json").read_text())
    want = json.loads((DATA / name / "results.json").read_text())
    return name, got, want


def _compare(a: Any, b: Any, where: str) -> list[str]:
    if isinstance(b, dict):
        return [e for k in b for e in _compare(a.get(k), b[k], f"{where}.{k}")] + \
            [f"{where}.{k}: not committed" for k in a if k not in b]
    if isinstance(b, list):
        if not isinstance(a, list) or len(a) != len(b):
            return [f"{where}: {a!r} != {b!r}"]
        return [e for i, (x, y) in enumerate(zip(a, b, strict=True)) for e in _compare(x, y, f"{where}[{i}]")]
    if isinstance(b, float):
        ok = isinstance(a, float) and (math.isclose(a, b, rel_tol=REL, abs_tol=1e-12)
                                       or (math.isnan(a) and math.isnan(b)))
        return [] if ok else [f"{where}: {a!r} != {b!r}"]
    return [] if a == b else [f"{where}: {a!r} != {b!r}"]


def test_reproduces_the_committed_figures(run: tuple) -> None:
    name, got, want = run
    assert got["options"] == want["options"], "the committed run used other options"
    bad = _compare(got, want, name)
    assert not bad, "\n".join(bad[:20])


def test_the_issues_checks(run: tuple) -> None:
    name, got, want = run
    assert got["regressor_A_rel"] < 1e-8  # exact rates: A back to 1e-8 of its largest entry
    rows = {r["controller"]: r for r in got["control"]}
    for key in [k for k in rows["PD alone"] if k.startswith("rms_error")]:
        assert rows["true model"][key] * 10 <= rows["PD alone"][key], key
        assert rows["regressor-identified"][key] * 10 <= rows["PD alone"][key], key
    assert got["anfis_A_rel"] <= 1.5 * want["anfis_A_rel"]


def test_bad_options() -> None:
    for opts, match in ((report.Options(method="fuzzy"), "--method"), (report.Options(noise=(-1e-5,)), "--noise"),
                        (report.Options(samples=10), "--samples"), (report.Options(seconds=0.0), "--seconds")):
        with pytest.raises(ValueError, match=match):
            report.check_options(opts)
    with pytest.raises(ValueError, match="set up for arm2, pantograph"):
        report.run(dc.load("fivebar"), Path("/nonexistent"), OPTS)
