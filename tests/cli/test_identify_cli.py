"""``dyncodegen excite`` and ``dyncodegen identify``: a trajectory written with its torques, identified
back (the recipe's own base values, computed here from its standard parameters), and bad files refused
in one line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import dyncodegen as dc
from dyncodegen import cli


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_excite_then_identify(tmp_path: Path, capsys) -> None:
    out = tmp_path / "run.npz"
    code, text, _ = run(capsys, "excite", "fivebar", "--out", str(out), "--iterations", "40", "--dt", "2e-3")
    assert code == 0 and "cond of the base regressor" in text and out.is_file()
    with np.load(out) as z:
        assert z["q_ind"].shape == (2000, 2) and z["tau"].shape == (2000, 2) and float(z["dt"]) == 2e-3
        assert float(z["cond_pose"]) <= float(z["cond_max"])
        q_ind, tau = z["q_ind"], z["tau"]
    m = dc.load("fivebar")
    # the file's torques are the recipe's inverse dynamics along its motion
    q, dq = m.assemble(q_ind[100], np.zeros(2))
    assert m.closure_error(q) < 1e-12 and np.isfinite(tau).all()
    code, text, _ = run(capsys, "identify", "fivebar", "--data", str(out), "--consistent")
    assert code == 0, text
    base = m.base_parameters()
    truth = base.values(m.standard_parameters()[1])
    lines = {line[:44].strip(): line for line in text.splitlines()}
    for name, value in zip(base.names, truth, strict=True):
        assert abs(float(lines[name[:44].strip()][44:].split()[0]) - value) <= 1e-6 * max(1.0, abs(value)), name
    assert "every frame a body" in text
    code, text, _ = run(capsys, "identify", "fivebar", "--data", str(out), "--positions-only")
    assert code == 0 and "rates by a 101-sample fit of degree 4" in text
    code, text, _ = run(capsys, "identify", "fivebar", "--data", str(out), "--positions-only", "--polyorder", "2",
                        "--window", "5")
    assert code == 0 and "rates by a 5-sample fit of degree 2" in text  # the seed's parabola
    code, _, err = run(capsys, "identify", "rrr3", "--data", str(out))
    assert code == 1 and "its columns are qa_1, qa_2; rrr3's independent coordinates are x, y, phi" in err


def test_identify_refuses_bad_files(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad.npz"
    bad.write_text("not a zip")
    code, _, err = run(capsys, "identify", "fivebar", "--data", str(bad))
    assert code == 1 and "not a readable .npz file" in err and len(err.strip().splitlines()) == 1
    code, _, err = run(capsys, "identify", "fivebar", "--data", str(tmp_path / "none.npz"))
    assert code == 1 and "no such file" in err
    np.savez(tmp_path / "q.npz", q_ind=np.zeros((10, 2)))
    code, _, err = run(capsys, "identify", "fivebar", "--data", str(tmp_path / "q.npz"))
    assert code == 1 and "no 'tau' array" in err
    np.savez(tmp_path / "t.npz", q_ind=np.zeros((10, 2)), tau=np.zeros((10, 2)), t=np.arange(10.0) ** 2)
    code, _, err = run(capsys, "identify", "fivebar", "--data", str(tmp_path / "t.npz"))
    assert code == 1 and "uniform step" in err
    np.savez(tmp_path / "n.npz", q_ind=np.full((500, 2), np.nan), tau=np.zeros((500, 2)), dt=1e-3)
    code, _, err = run(capsys, "identify", "fivebar", "--data", str(tmp_path / "n.npz"))
    assert code == 1 and "q_ind: 1000 values are NaN" in err


def test_identify_refuses_inconsistent_files(tmp_path: Path, capsys) -> None:
    q, tau = np.zeros((500, 2)), np.zeros((500, 2))
    np.save(tmp_path / "plain.npy", q)
    cases = {"plain.npy": "one array (.npy)",
             "half.npz": ("'dq_ind' without 'ddq_ind'", dict(q_ind=q, tau=tau, dq_ind=q, dt=1e-3)),
             "tlen.npz": ("'t' has 250 times, q_ind 500 samples", dict(q_ind=q, tau=tau, t=np.arange(250) * 2e-3)),
             "both.npz": ("'dt' (0.001 s) disagrees with the step of 't' (0.002 s)",
                          dict(q_ind=q, tau=tau, t=np.arange(500) * 2e-3, dt=1e-3)),
             "cplx.npz": ("expected real numbers, got complex", dict(q_ind=q + 1j, tau=tau, dt=1e-3)),
             "dtstr.npz": ("'dt' must hold real numbers", dict(q_ind=q, tau=tau, dt=np.array("abc"))),
             "obj.npz": ("not a readable .npz file", dict(q_ind=np.array([None] * 3, dtype=object), tau=tau))}
    for name, case in cases.items():
        if isinstance(case, tuple):
            np.savez(tmp_path / name, **case[1])
            case = case[0]
        code, _, err = run(capsys, "identify", "fivebar", "--data", str(tmp_path / name))
        assert code == 1 and case in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err, (name, err)


def test_excite_refuses_bad_sampling_before_the_search(tmp_path: Path, capsys) -> None:
    for args, words in ((("--dt", "inf"), "--dt: expected a positive number"),
                        (("--dt", "0.5"), "--dt: 0.5 s resolves the highest harmonic"),
                        (("--period", "0"), "--period: expected a positive number"),
                        (("--harmonics", "0"), "--harmonics: expected an integer >= 1"),
                        (("--iterations", "0"), "--periods, --iterations, --seed: expected")):
        code, out, err = run(capsys, "excite", "fivebar", "--out", str(tmp_path / "e.npz"), *args)
        assert code == 1 and words in err and "excite:" not in out, (args, err)
        assert not (tmp_path / "e.npz").exists()


def test_excite_refuses_an_elastic_recipe(tmp_path: Path, capsys) -> None:
    code, _, err = run(capsys, "excite", "fivebar_elastic", "--out", str(tmp_path / "e.npz"))
    assert code == 1 and "elastic coordinates cannot be prescribed" in err and not (tmp_path / "e.npz").exists()
