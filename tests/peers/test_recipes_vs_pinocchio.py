"""Every recipe against Pinocchio: the exported model (Mechanism.to_pinocchio) and its
constraint dynamics, at 60 random assembled states inside the workspace, both methods."""

from __future__ import annotations

import pytest

import dyncodegen as dc
from dyncodegen.mechanism.parts import validate
from dyncodegen.recipe import load_recipe
from helpers import BAKED, rel_err, states

pytestmark = [pytest.mark.pin]

pytest.importorskip("pinocchio")


@pytest.mark.parametrize("name", BAKED)
def test_forward_matches_pinocchio(name: str) -> None:
    m = dc.load(name)
    ref = m.to_pinocchio()
    assert ref.coordinates == m.coordinates
    Q, dQ, TAU, FE = states(m, 60, seed=21)
    worst = {meth: 0.0 for meth in m.methods}
    ind = [m.coordinates.index(n) for n in m.independent]
    for k in range(60):
        assert ref.closure_error(Q[k]) < 1e-12  # our assembly closes Pinocchio's loops
        want = ref.forward(Q[k], dQ[k], TAU[k], FE[k])
        for meth in m.methods:  # the lagged SCDD is fed Pinocchio's independent accelerations
            kw = {"ddq_lagged": want[ind]} if meth == "scdd_lagged" else {}
            worst[meth] = max(worst[meth], rel_err(m.forward(meth, Q[k], dQ[k], TAU[k], FE[k], **kw), want))
    assert max(worst.values()) <= 1e-8, f"{name}: {worst}"


@pytest.mark.parametrize("name", BAKED)
def test_passive_forces(name: str) -> None:
    """Pinocchio's v-space spring/damper forces are -K qe - D dqe at the elastic indices."""
    m = dc.load(name)
    ref = m.to_pinocchio()
    Q, dQ, _, _ = states(m, 3, seed=22)
    for q, dq in zip(Q, dQ, strict=True):
        f = ref.passive_forces(q, dq)
        for k, n in enumerate(m.coordinates):
            want = -m.params["c"] * q[k] - m.params["d"] * dq[k] if n in m.elastic else 0.0
            assert f[ref.v_index[k]] == pytest.approx(want, rel=1e-12, abs=1e-12)


def test_validate_refuses_bad_parts() -> None:
    from dataclasses import replace

    mech = load_recipe("fivebar").mechanism_parts()
    ch = mech.chains[0]
    bad = replace(ch, joints=(replace(ch.joints[0], axis=(0.0, 0.0, 2.0)),) + ch.joints[1:])
    with pytest.raises(ValueError, match="not a unit vector"):
        validate(replace(mech, chains=(bad, mech.chains[1])))
    skew = replace(ch.joints[0], rotation=((1.0, 0.1, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)))
    with pytest.raises(ValueError, match="not a proper rotation"):
        validate(replace(mech, chains=(replace(ch, joints=(skew,) + ch.joints[1:]), mech.chains[1])))
    el = load_recipe("fivebar_elastic").mechanism_parts()
    with pytest.raises(ValueError, match="damping must be 1x1"):
        validate(replace(el, chains=(replace(el.chains[0], damping=()), el.chains[1])))
