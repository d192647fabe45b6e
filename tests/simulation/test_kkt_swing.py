"""Simulation through singular poses with kkt on the tree state (docs/singularities.md): free motions that
pass a folded or stretched chain (and, on the five-bar, near a parallel singularity), our RK4 in C against
an independent reference: scipy's DOP853 at rtol = atol = 1e-12 over Pinocchio's ``constraintDynamics`` on
the exported tree (``Mechanism.to_pinocchio``), which shares none of our C.

The motions, all without drive torques (a drive that fails, a mechanism let go):
- ``fivebar``: released from rest at qa = (2.0, 1.1) under gravity for 1 s. Both chains fold (scdd's
  estimates pass 1e6 from 0.337 s and reach 1.9e9) and the elbows pass close to each other near 0.46 s,
  the parallel singularity that stops lda (measured: its estimate reaches about 600 at the recorded rows);
- ``fivebar_elastic``: the same release, at dt = 5e-5 (the elbow springs' modes want the smaller step);
- ``triglide``: from home with the platform thrown sideways at (1.0, 0.8, 0) m/s for 0.5 s: a rod passes
  perpendicular to its rail at 0.276 s (that chain's Jacobian is singular; scdd's estimate 7.9e9), where
  lda's assembly has no solution;
- ``hexa``: from home with (0.5 m/s, 3 rad/s about z) for 0.5 s: a chain stretches near 0.226 s (scdd's
  estimate 8.7e6), where lda's assembly fails and scdd refuses.

Checks, as the singular-pose issue words them: the largest coordinate error within 1e-9 while every
method's estimate along the reference path stays below 1e6, within 1e-5 to the end; the closure error below
1e-8 m throughout; and the motion really is a hard one: lda or scdd cannot pass it, and their error names
kkt.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import dyncodegen as dc
from dyncodegen.errors import SimulationError, StatusError

pytestmark = [pytest.mark.pin]
pytest.importorskip("pinocchio")
pytest.importorskip("scipy.integrate")
singularities = pytest.importorskip("dyncodegen.studies.singularities")

CASES: dict[str, dict[str, Any]] = {
    "fivebar": {"q0": [2.0, 1.1], "dq0": [0.0, 0.0], "t_end": 1.0, "dt": 1e-4},
    "fivebar_elastic": {"q0": [2.0, 0.0, 1.1, 0.0], "dq0": [0.0] * 4, "t_end": 1.0, "dt": 5e-5},
    "triglide": {"q0": "home", "dq0": [1.0, 0.8, 0.0], "t_end": 0.5, "dt": 1e-4},
    "hexa": {"q0": "home", "dq0": [0.5, 0.0, 0.0, 0.0, 0.0, 3.0], "t_end": 0.5, "dt": 1e-4},
}
REGULAR = 1e6  # every estimate below this: the 1e-9 bound holds
TIGHT, LOOSE, CLOSURE = 1e-9, 1e-5, 1e-8
RECORD = 1e-3  # s between recorded rows


def _reference(m: dc.runtime.Mechanism, q0: np.ndarray, dq0: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Tree coordinates at times t by DOP853 over Pinocchio's constraint dynamics, no drive torques."""
    return singularities.dop853_reference(m, q0, dq0, t)


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n == "hexa" else n for n in CASES])
def test_kkt_follows_the_motion_through_singular_poses(name: str) -> None:
    c = CASES[name]
    m = dc.load(name)
    x0 = m.home if c["q0"] == "home" else np.array(c["q0"])
    dt = c["dt"]
    every = int(round(RECORD / dt))
    res = m.simulate("kkt", x0, c["dq0"], np.zeros(m.nu), c["t_end"], dt, record_every=every,
                     record_conditioning=True)
    assert res.options["state"] == "tree" and res.options["baumgarte"] is not None  # the defaults
    q0, dq0 = m.assemble(x0, c["dq0"])
    want = _reference(m, q0, dq0, res.t)
    err = np.abs(res.q - want).max(axis=1)
    est = m.conditioning_batch(want)
    worst = np.column_stack(list(est.values())).max(axis=1)
    regular = np.argmax(worst >= REGULAR) if np.any(worst >= REGULAR) else len(worst)
    assert regular < len(worst), f"{name}: the motion never comes near a singular pose"
    assert err[:regular].max() <= TIGHT, f"{name}: {err[:regular].max():.2e} before t = {res.t[regular]:.3f} s"
    assert err.max() <= LOOSE, f"{name}: {err.max():.2e} by the end"
    assert res.closure_error.max() < CLOSURE, f"{name}: closure error {res.closure_error.max():.2e} m"
    # kkt's own estimate stays small all along (recorded at the rows of its own run)
    assert res.conditioning.shape == (len(res.t), 1) and res.conditioning.max() < 100
    for method in ("lda", "scdd"):  # the methods that invert what these poses make singular cannot pass
        with pytest.raises(SimulationError, match=r"kkt on the tree state follows the motion"):
            m.simulate(method, x0, c["dq0"], np.zeros(m.nu), c["t_end"], dt, record_every=every)


def test_kkt_stops_near_a_rank_loss_of_the_closure() -> None:
    """Released symmetrically (qa_2 = pi - qa_1), the five-bar swings through its spread pose qa = (pi, 0), where
    both chains fold onto one line and C itself loses rank: the two assembly branches meet, and which one the
    motion takes is decided by rounding (without the check, our run ends 4.5 rad from the reference). The run
    stops there with ERR_SINGULAR; the rows before the stop agree with the reference, and kkt refuses the
    spread pose itself."""
    m = dc.load("fivebar")
    x0 = [2.0, np.pi - 2.0]
    with pytest.raises(SimulationError) as exc:
        m.simulate("kkt", x0, [0.0, 0.0], np.zeros(2), 1.0, 1e-4, record_every=10)
    e = exc.value
    assert e.status == m.status["ERR_SINGULAR"] and "RANK_MAX" in str(e) and 0.3 < e.time < 0.36, str(e)
    part = e.partial
    q0, dq0 = m.assemble(x0, [0.0, 0.0])
    want = _reference(m, q0, dq0, part.t)
    assert np.abs(part.q - want).max() <= TIGHT
    with pytest.raises(StatusError) as refused:
        m.forward("kkt", [np.pi, np.pi, 0.0, np.pi], np.zeros(4), np.zeros(2))  # tips meet at the origin
    assert refused.value.status == m.status["ERR_SINGULAR"]


def test_kkt_recording_and_options() -> None:
    """record_conditioning gives the same rows in chunks as in one call; a kkt run is never projected."""
    m = dc.load("fivebar")
    args = ([2.0, 1.1], [0.0, 0.0], np.zeros(2), 0.05, 1e-4)
    one = m.simulate("kkt", *args, record_conditioning=True)
    parts = list(m.simulate_chunks("kkt", *args, chunk_steps=100, record_conditioning=True))
    assert np.array_equal(one.conditioning, np.concatenate([p.conditioning for p in parts]))
    assert np.array_equal(one.conditioning, m.conditioning_batch(one.q)["kkt"])
    with pytest.raises(ValueError, match="project: kkt's tree state is held on the closure by Baumgarte"):
        m.simulate("kkt", *args, project=True)
    with pytest.raises(ValueError, match="record_conditioning: expected True or False"):
        m.simulate("kkt", *args, record_conditioning="yes")
