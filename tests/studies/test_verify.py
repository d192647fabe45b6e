"""The chapter's verification experiment (dyncodegen.studies.verification): it reproduces the committed
docs/verification numbers, and its result passes physics checks of its own."""

from __future__ import annotations

import csv
import functools
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import dyncodegen as dc
from dyncodegen import runtime
from dyncodegen.errors import SimulationError
from dyncodegen.runtime import statics
from dyncodegen.studies import trajectory
from dyncodegen.studies import verification as verify

pytestmark = [pytest.mark.study]

COMMITTED = Path(__file__).resolve().parents[2] / "docs" / "verification"
REGENERATE = "python -m dyncodegen.studies.verification --out docs/verification"
ROUNDING = 1e-13  # m; closure errors (and differences) below this are rounding and compared only as such
# m or N; closure errors and differences above this come from the physics and the step (a force difference
# of 1.2 mN between steps, a closure drift of 1e-5 m), not from rounding: compared to the run's relative
# tolerance. Between ROUNDING and PHYSICAL, rounding amplified by the run: within a factor of 10.
PHYSICAL = 1e-6
REL_LDA = 1e-6  # lda numbers: deterministic up to compiler flags; the open-loop drift amplifies ~50x in 0.7 s
REL_OTHER = 1e-3  # runs whose closure drifts (scdd without Baumgarte, lagged) are more sensitive


@pytest.fixture(scope="module")
def result(tmp_path_factory: pytest.TempPathFactory) -> tuple[verify.Summary, Path]:
    """The full default experiment (about 20 s: the rigid inverse kinematics dominates)."""
    out = tmp_path_factory.mktemp("verification")
    return verify.run(out_dir=out, log=lambda _m: None), out


def _lda(summary: verify.Summary, dt: float) -> verify.Trace:
    return next(t for t in summary.traces if t.spec.method == "lda" and t.spec.dt == dt and t.status == "ok")


# -- (a) reproduces docs/verification ------------------------------------------------------------
def _close(key: str, new: Any, old: Any, rel: float, where: str) -> None:
    if isinstance(old, list):
        assert isinstance(new, list) and len(new) == len(old), f"{where}.{key}: {new} vs {old}"
        for a, b in zip(new, old, strict=True):
            _close(key, a, b, rel, where)
        return
    if old is None or isinstance(old, (str, bool)):
        assert new == old, f"{where}.{key}: {new!r} vs committed {old!r}"
        return
    if key.endswith("_at_s"):  # an event time, found on the recorded states
        assert new == pytest.approx(old, abs=2 * verify.RECORD_DT), f"{where}.{key}: {new} vs {old}"
        return
    if "closure" in key or "diff" in key:  # small differences of large numbers
        if abs(old) < ROUNDING:
            assert abs(new) < ROUNDING, f"{where}.{key}: {new} (committed {old}, rounding level)"
        elif abs(old) > PHYSICAL:  # a difference the physics makes (truncation, a method's drift): reproducible
            assert new == pytest.approx(old, rel=rel), f"{where}.{key}: {new} vs committed {old}"
        else:  # rounding amplified by the run: reproducible in its order of magnitude only
            lo = math.log10(max(abs(new), verify.CLOSURE_FLOOR))
            assert abs(lo - math.log10(max(abs(old), verify.CLOSURE_FLOOR))) < 1.0, f"{where}.{key}: {new} vs {old}"
        return
    assert new == pytest.approx(old, rel=rel, abs=1e-15), f"{where}.{key}: {new} vs committed {old}"


def test_reproduces_committed_summary(result: tuple[verify.Summary, Path]) -> None:
    old = json.loads((COMMITTED / "summary.json").read_text())
    new = json.loads((result[1] / "summary.json").read_text())
    for k in ("recipe", "rigid", "parameters", "scenario"):
        assert new[k] == old[k], f"{k} changed: regenerate with `{REGENERATE}`"
    for k, v in old["start"].items():
        if k == "modes":
            for m, vals in v.items():
                _close(m, new["start"][k][m], vals, 1e-4, "start.modes")  # from finite differences
        elif k == "max_abs_ddq":  # rounding level
            assert new["start"][k] < 1e-10
        else:
            _close(k, new["start"][k], v, REL_LDA, "start")
    ok_new = {r["key"]: r for r in new["runs"]}
    ok_old = {r["key"]: r for r in old["runs"]}
    assert ok_new.keys() == ok_old.keys()
    changed = [k for k in ok_old if ok_new[k]["status"] != ok_old[k]["status"]]
    assert not changed, (f"runs {changed} changed status ({[ok_old[k]['status'] for k in changed]} -> "
                         f"{[ok_new[k]['status'] for k in changed]}): regenerate with `{REGENERATE}`")
    for key, o in ok_old.items():
        n = ok_new[key]
        rel = REL_LDA if o["method"] == "lda" else REL_OTHER
        for k, v in o.items():
            if k == "message":
                continue
            if o["status"] == "diverged":  # how a blow-up ends is not reproducible digit for digit
                _diverged(k, n.get(k), v, key)
            else:
                _close(k, n.get(k), v, rel, key)


def _diverged(key: str, new: Any, old: Any, where: str) -> None:
    """Times (when it stopped, when it left the closure or lda) within 5 %, sizes within a factor 10."""
    if isinstance(old, list):
        assert isinstance(new, list) and len(new) == len(old), f"{where}.{key}: {new} vs {old}"
        for a, b in zip(new, old, strict=True):
            _diverged(key, a, b, where)
    elif old is None or isinstance(old, (str, bool)) or key in ("dt", "baumgarte"):
        assert new == old, f"{where}.{key}: {new!r} vs committed {old!r}"
    elif key.endswith("_s") or key == "failed_step":
        assert new == pytest.approx(old, rel=0.05), f"{where}.{key}: {new} vs committed {old}"
    else:
        floor = verify.CLOSURE_FLOOR
        assert abs(math.log10(max(abs(new), floor)) - math.log10(max(abs(old), floor))) < 1.0, f"{where}.{key}"


def _read_csv(path: Path) -> dict[str, list[str]]:
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    return {h: [r[j] for r in rows[1:]] for j, h in enumerate(rows[0])}


def test_reproduces_committed_traces(result: tuple[verify.Summary, Path]) -> None:
    """Every committed trace within tolerance: lda positions 1e-9 m (the CSV keeps 10 digits: 1e-10 m), forces
    1e-6 N (vibration ~0.07 N), other methods 1e-8 m and 1e-4 N, closure errors as in the summary; a diverged
    run up to 10 ms before its arm forces left lda's."""
    old, new = _read_csv(COMMITTED / "traces.csv"), _read_csv(result[1] / "traces.csv")
    assert list(new) == list(old), f"traces.csv columns changed: regenerate with `{REGENERATE}`"
    assert (COMMITTED / "traces.csv").stat().st_size < 5e6
    runs = {r["key"]: r for r in json.loads((COMMITTED / "summary.json").read_text())["runs"]}
    t = np.array([float(v) for v in old["t_s"]])
    for h, o in old.items():
        a = np.array([float(v) if v else np.nan for v in new[h]])
        b = np.array([float(v) if v else np.nan for v in o])
        run = runs.get(h.split(":")[0], {"method": "lda", "status": "ok"})
        if run["status"] == "diverged":
            until = (run["arm_forces_leave_lda_by_1mN_at_s"] or run["t_end_s"]) - 0.01
            a, b = a[t < until], b[t < until]
        assert np.array_equal(np.isnan(a), np.isnan(b)), f"{h}: recorded at other times"
        a, b = a[~np.isnan(a)], b[~np.isnan(b)]
        loose = run["method"] != "lda"
        if h.endswith("closure_m"):
            if b.max(initial=0.0) < ROUNDING:
                assert a.max(initial=0.0) < ROUNDING, h
            else:
                fl = verify.CLOSURE_FLOOR
                assert np.abs(np.log10(np.maximum(a, fl)) - np.log10(np.maximum(b, fl))).max() < 1.0, h
        elif h.endswith("_N"):
            assert np.abs(a - b).max(initial=0.0) < (1e-4 if loose else 1e-6), h
        else:
            assert np.abs(a - b).max(initial=0.0) < (1e-8 if loose else 1e-9), h


def test_outputs_written(result: tuple[verify.Summary, Path]) -> None:
    out = result[1]
    for name in ("fig2_path.png", "fig3_arm_forces.png", "fig4_closure.png", "traces.csv", "summary.md",
                 "summary.json"):
        assert (out / name).stat().st_size > 1000, name
    assert (out / "fig2_path.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "| lda, dt = 1e-05 s | ok |" in (out / "summary.md").read_text()


# -- (b) physics of the result -------------------------------------------------------------------
def test_lda_follows_the_line(result: tuple[verify.Summary, Path]) -> None:
    """Measured: 1.25 µm below the line at the start (the static deflection), 1.26 µm at most during the move,
    3.2 µm after 0.2 s at rest (open-loop drift, unstable modes of ~0.2 s). Bounds: 1.5 and 4 µm."""
    s, _ = result
    pa, pe = np.array(verify.P_A), np.array(verify.P_E)
    for dt in verify.DTS:
        tr = _lda(s, dt)
        assert tr.X is not None and tr.t is not None
        u = (pe - pa) / np.linalg.norm(pe - pa)
        dist = np.abs((tr.X[:, 1] - pa[1]) * u[0] - (tr.X[:, 0] - pa[0]) * u[1])
        assert dist[tr.t <= verify.T_MOVE].max() < 1.5e-6
        assert dist.max() < 4e-6
        assert np.abs(tr.X[-1] - pe).max() < 1e-5


def test_tracking_lag_is_the_torque_hold(result: tuple[verify.Summary, Path]) -> None:
    """Holding each step's torques delays them by dt/2: against the reference delayed by dt/2 both steps track
    alike (1.77 µm), against the undelayed one the coarser step lags more (5.5 vs 3.0 µm)."""
    runs = {r["key"]: r for r in result[0].data["runs"]}
    a, b = runs["lda_dt1e-05"], runs["lda_dt5e-06"]
    assert a["max_tracking_error_move_vs_delayed_reference_m"] == pytest.approx(
        b["max_tracking_error_move_vs_delayed_reference_m"], rel=0.05)
    assert a["max_tracking_error_move_m"] > 1.5 * b["max_tracking_error_move_m"]


def test_start_forces_balance_the_static_load(result: tuple[verify.Summary, Path]) -> None:
    """c * qe at t = 0 equals the lateral elbow load from the rigid model's statics at p_A (cut force f_i on the end
    effector, lower arm and elbow weights, along the upper arm's normal), to the 1e-4 the deflected geometry moves."""
    s, _ = result
    rigid, c = s.reference["rigid"], s.data["parameters"]["c"]
    p = rigid.params
    qk = np.array(s.data["start"]["q_ind_rigid_ik"])[[0, 2]]
    q_r, _ = rigid.assemble(qk, np.zeros(2))
    _, f_cut = rigid.forward("lda", q_r, np.zeros(4), np.array(s.data["start"]["tau0_Nm"]), return_forces=True)
    tr = _lda(s, verify.DTS[0])
    assert tr.forces is not None
    for i in (0, 1):
        qa = q_r[rigid.coordinates.index(f"qa_{i + 1}")]
        weight = np.array([0.0, (p["m2"] + p["mj"]) * p["g"]])
        load = np.array([-math.sin(qa), math.cos(qa)]) @ (-f_cut[2 * i:2 * i + 2] - weight)
        assert tr.forces[0, i] == pytest.approx(load, rel=1e-4)
        assert s.data["start"]["arm_forces_N"][i] == pytest.approx(tr.forces[0, i], rel=1e-12)
    assert abs(c * s.data["start"]["deflections_m"][0]) > 5.0


def test_no_start_jolt(result: tuple[verify.Summary, Path]) -> None:
    """Started in equilibrium the arm forces barely move in the first 0.1 ms (measured 2.4e-4 N, from the torque
    ramp), against a vibration of ~0.07 N later and the ~20 N jolt of a start with undeflected arms."""
    s, _ = result
    tr = _lda(s, verify.DTS[0])
    assert tr.forces is not None and tr.t is not None and tr.forces_rigid is not None
    first = np.abs(tr.forces[tr.t <= 1e-4] - tr.forces[0]).max()
    vib = np.abs(tr.forces - tr.forces_rigid).max()
    assert first < 1e-2 * vib
    # the same run started from the rigid pose with zero deflections
    m = s.reference["elastic"]
    q_naive = np.array(s.data["start"]["q_ind_rigid_ik"])
    tau0 = np.array(s.data["start"]["tau0_Nm"])
    naive = m.simulate("lda", q_naive, np.zeros(m.ni), tau0, 2e-3, verify.DTS[0])
    arms = [m.coordinates.index(n) for n in m.elastic]
    jolt = np.abs(s.data["parameters"]["c"] * naive.q[:, arms] - tr.forces[0]).max()
    assert jolt > 10.0 and first < 1e-4 * jolt


def test_vibration_is_the_elastic_mode_and_decays(result: tuple[verify.Summary, Path]) -> None:
    """The vibration after the move rings at the linearized modes (537 and 550 Hz at the start) and the damping
    d (time constant ~20 ms) leaves under 2 % of it after 0.1 s at rest."""
    s, _ = result
    tr = _lda(s, min(verify.DTS))
    assert tr.forces is not None and tr.t is not None and tr.forces_rigid is not None
    vib = tr.forces[:, 0] - tr.forces_rigid[:, 0]
    win = (tr.t > verify.T_MOVE) & (tr.t <= verify.T_MOVE + 0.05)
    seg = vib[win] - vib[win].mean()
    freq = np.fft.rfftfreq(len(seg), tr.t[1] - tr.t[0])
    peak = freq[np.argmax(np.abs(np.fft.rfft(seg * np.hanning(len(seg)))))]
    modes = s.data["start"]["modes"]["frequencies_hz"]
    assert 0.95 * min(modes) < peak < 1.05 * max(modes), (peak, modes)
    late = np.abs(vib[tr.t > verify.T_MOVE + 0.1]).max()
    assert late < 0.02 * np.abs(vib[win]).max()


def test_lda_closure_at_rounding(result: tuple[verify.Summary, Path]) -> None:
    """lda integrates the independent coordinates: the chain tips meet to rounding (chapter: 1e-14 m)."""
    for dt in verify.DTS:
        tr = _lda(result[0], dt)
        assert tr.closure is not None and tr.closure.max() < 1e-14


def test_exact_scdd_agrees_with_lda(result: tuple[verify.Summary, Path]) -> None:
    """The exact SCDD integrates the chains separately, without stabilisation, and still gives lda's arm forces to
    rounding (measured 2e-13 / 4e-13 N) with the chain tips together to ~3e-14 m (the chapter's Fig. 3 and 4)."""
    runs = {r["key"]: r for r in result[0].data["runs"]}
    for dt in verify.DTS:
        r = runs[f"scdd_dt{dt:g}"]
        assert r["status"] == "ok"
        assert r["arm_force_diff_vs_lda_N"] < 1e-9
        assert r["closure_error_max_m"] < 1e-12
        assert r["max_path_deviation_m"] == pytest.approx(runs[f"lda_dt{dt:g}"]["max_path_deviation_m"], rel=1e-6)


def test_lda_and_scdd_trajectories_agree(result: tuple[verify.Summary, Path]) -> None:
    """Over the whole experiment lda and scdd (faithful and with Baumgarte) give the same motion. The
    open-loop motion is unstable (modes of 0.18 and 0.29 s), so differences grow: measured from 5e-15
    at 0.1 s to 1.1e-13 rad at 0.7 s (dt 1e-5), a growth of about 20x; the bound allows 100x of the
    0.1 s difference plus rounding. With Baumgarte the closure error stays below 1e-9 m (issue check;
    measured 4e-13 m at dt = 1e-4 and 5e-15 m at 1e-5)."""
    import dyncodegen as dc
    from dyncodegen.studies import lagstudy

    runs = {r["key"]: r for r in result[0].data["runs"]}
    for dt in verify.DTS:
        assert runs[f"scdd_baumgarte_dt{dt:g}"]["status"] == "ok"
        assert runs[f"scdd_baumgarte_dt{dt:g}"]["closure_error_max_m"] < 1e-9
    m, dt = dc.load("fivebar_elastic"), 1e-5
    rigid = dc.load(verify.RIGID_RECIPE, verify.locked_rigid_params())
    q0, tau, n = lagstudy._setup(m, rigid, dt)  # same start and torques, built anew
    assert np.abs(q0 - np.array(result[0].data["start"]["q_ind"])).max() < 1e-9
    a = m.simulate("lda", q0, np.zeros(m.ni), tau, n * dt, dt, record_every=100)
    for kw in ({"faithful": True}, {}):
        b = m.simulate("scdd", q0, np.zeros(m.ni), tau, n * dt, dt, record_every=100, **kw)
        d = np.abs(a.q - b.q).max(axis=1)
        assert d.max() < 100 * d[100] + 1e-13, (kw, d[100], d.max())


def test_start_is_the_static_equilibrium(result: tuple[verify.Summary, Path]) -> None:
    s, _ = result
    m = s.reference["elastic"]
    tau0 = np.array(s.data["start"]["tau0_Nm"])
    r = statics.residual(m, s.data["start"]["q_ind"], tau0)
    assert np.abs(r).max() < 1e-10
    assert s.data["start"]["max_abs_ddq"] < 1e-10


# -- configuration, failures, command line -------------------------------------------------------
def test_planned_runs() -> None:
    runs = verify.planned_runs(("lda", "scdd", "scdd_lagged"), (1e-5,))
    assert [r.key for r in runs] == ["lda_dt1e-05", "scdd_dt1e-05", "scdd_baumgarte_dt1e-05", "scdd_lagged_dt1e-05"]
    assert runs[2].baumgarte == pytest.approx((0.02 / 1e-5, 0.02 / 1e-5))  # the simulator's default gains
    with pytest.raises(ValueError, match="methods: unknown method 'rk4'"):
        verify.planned_runs(("rk4",), (1e-5,))


def test_refuses_mismatched_rigid_model_and_steps() -> None:
    with pytest.raises(ValueError, match=r"differ in shared parameters: mj: rigid 0\.0 vs elastic 0\.2"):
        verify.run(rigid_overrides={"mj": 0.0}, log=lambda _m: None)
    with pytest.raises(ValueError, match="does not divide"):
        verify.run(dts=(7e-5,), log=lambda _m: None)
    with pytest.raises(ValueError, match="not a whole number of steps"):
        verify.run(t_move=0.50001, dts=(1e-4,), log=lambda _m: None)


def test_refuses_a_rigid_model_that_is_not_the_locked_elastic_one(tmp_path: Path) -> None:
    """With n_ek = 2 the elastic model puts mj / 2 at mid-arm, which the rigid recipe cannot: refused."""
    text = (Path(__file__).resolve().parents[2] / "gen" / "fivebar_elastic.toml").read_text()
    recipe = tmp_path / "fivebar_elastic_nek2.toml"
    recipe.write_text(text.replace('name = "fivebar_elastic"', 'name = "fivebar_elastic_nek2"')
                      .replace("n_ek = 1 ", "n_ek = 2 "))
    with pytest.raises(ValueError, match="is not fivebar_elastic_nek2 with its deflections locked"):
        verify.run(recipe, t_move=0.01, t_rest=0.0, dts=(1e-5,), methods=("lda",), log=lambda _m: None)


def test_unavailable_and_diverged_runs_are_recorded(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """A short scenario with simulate patched: scdd diverges at step 123 (with a partial result attached),
    scdd_lagged is not available; lda runs. All are recorded, and the outputs are written."""
    original = runtime.Mechanism.simulate

    @functools.wraps(original)
    def fake(self: runtime.Mechanism, method: str, *args: Any, **kwargs: Any) -> Any:
        if method == "scdd_lagged":
            raise NotImplementedError("scdd_lagged: not yet")
        if method == "scdd":
            res = original(self, "lda", *args, **{**kwargs, "baumgarte": None})
            keep = 123 // kwargs.get("record_every", 1) + 1
            partial = runtime.SimulationResult("scdd", res.dt, res.t[:keep], res.q[:keep], res.dq[:keep],
                                               res.closure_error[:keep])
            raise SimulationError(8, "diverged at step 123", 123, 123 * res.dt, partial)
        return original(self, method, *args, **kwargs)

    monkeypatch.setattr(runtime.Mechanism, "simulate", fake)
    s = verify.run(out_dir=tmp_path, t_move=0.02, t_rest=0.01, dts=(1e-5,), log=lambda _m: None)
    runs = {r["key"]: r for r in s.data["runs"]}
    assert runs["lda_dt1e-05"]["status"] == "ok"
    for k in ("scdd_dt1e-05", "scdd_baumgarte_dt1e-05"):
        assert runs[k]["status"] == "diverged" and runs[k]["failed_step"] == 123
        assert runs[k]["failed_time_s"] == pytest.approx(123e-5)
        assert runs[k]["t_end_s"] == pytest.approx(123e-5)  # what ran is kept
    assert runs["scdd_lagged_dt1e-05"]["status"] == "not available"
    assert "max_path_deviation_m" not in runs["scdd_lagged_dt1e-05"]
    cols = _read_csv(tmp_path / "traces.csv")
    assert "scdd_dt1e-05:x_m" in cols and "scdd_lagged_dt1e-05:x_m" not in cols
    assert cols["scdd_dt1e-05:x_m"][12] != "" and cols["scdd_dt1e-05:x_m"][13] == ""
    assert "diverged at t = 0.00123 s" in (tmp_path / "summary.md").read_text()


def test_command_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    a = verify.parser().parse_args(["fivebar_elastic", "--out", str(tmp_path), "--dt", "1e-5", "--dt", "5e-6",
                                    "--p-a", "-0.1", "0.4", "--t-move", "0.3", "--method", "lda"])
    assert a.dt == [1e-5, 5e-6] and a.p_a == [-0.1, 0.4] and a.t_move == 0.3 and a.method == ["lda"]
    assert verify.main(["--out", str(tmp_path), "--dt", "7e-5"]) == 2
    assert "does not divide" in capsys.readouterr().err


def test_rigid_model_matches_the_default_recipe_check() -> None:
    """The default rigid model is the elastic one with its deflections locked: same shared parameters."""
    assert verify.locked_rigid_params() == {"mj": 0.2}  # the elbow masses, read from the two recipes
    e, r = dc.load(verify.RECIPE), dc.load(verify.RIGID_RECIPE, verify.locked_rigid_params())
    assert all(e.params[k] == v for k, v in r.params.items())
    # and its holding torques at p_A are the experiment's tau(0)
    m = trajectory.joint_motion(r, np.zeros(1), *trajectory.line(np.zeros(1), verify.P_A, verify.P_E, verify.T_MOVE))
    assert np.abs(trajectory.torques(r, m)[0] - r.inverse(m.q[0], np.zeros(4), np.zeros(4))).max() < 1e-9
