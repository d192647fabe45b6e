"""The pantograph leg (gen/pantograph.toml) against its hand-built Pinocchio reference
(``peers/pinocchio_pantograph.py``, written from docs/mechanisms.md and the recipe's numbers, not from the
project's parts or exporter): at random states of the workspace, our closed-form assembly against the
reference's, the pantograph's defining property F - V = k (H - V) and the loops' closure on the
reference's own kinematics, the projection W, the forward dynamics (lda against Pinocchio's
``constraintDynamics``), the mass matrix W' M W, the energies and the inverse dynamics. All agree to about
1e-14; the bound is the issue's 1e-9. Also: scdd refused for loops inside a chain, and bad loops refused."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import dyncodegen as dc
from dyncodegen.errors import RecipeError
from dyncodegen.mechanism.parts import validate
from dyncodegen.recipe import load_recipe
from helpers import rel_err, states

pytestmark = [pytest.mark.pin]
TOL = 1e-9


@pytest.fixture(scope="module")
def leg() -> tuple[dc.runtime.Mechanism, object]:
    from dyncodegen.peers.pinocchio_pantograph import PinPantograph

    return dc.load("pantograph"), PinPantograph(load_recipe("pantograph").parameters)


def test_against_the_hand_built_reference(leg: tuple) -> None:
    m, ref = leg
    assert ref.names == m.coordinates and ref.independent == m.independent == m.actuated
    k = m.params["k"]
    Q, dQ, TAU, FE = states(m, 30, seed=81)
    worst: dict[str, float] = {}
    for q, dq, tau, fe in zip(Q, dQ, TAU, FE, strict=True):
        pts = ref.points(q)
        got = {
            "assemble": rel_err(ref.assemble(q[:2]), q),
            "loops": float(np.abs(pts["loops"]).max()),
            "F - V = k (H - V)": float(np.abs(pts["F"] - pts["V"] - k * (pts["H"] - pts["V"])).max()),
            "W": rel_err(ref.projection(q) @ dq[:2], dq),
        }
        ddq = ref.forward(q, dq, tau, fe)
        got["forward"] = rel_err(m.forward("lda", q, dq, tau, fe), ddq)
        got["mass matrix"] = rel_err(m.mass_matrix(q), ref.reduced_mass_matrix(q))
        got["energy"] = rel_err(np.array(m.energy(q, dq)), np.array(ref.energy(q, dq)))
        got["inverse"] = rel_err(m.inverse(q, dq, ddq, fe), tau)
        for key, v in got.items():
            worst[key] = max(worst.get(key, 0.0), v)
    print("\npantograph vs hand-built Pinocchio: " + ", ".join(f"{k}={v:.1e}" for k, v in worst.items()))
    bad = {key: v for key, v in worst.items() if not v <= TOL}
    assert not bad, bad


def test_the_leg_at_home(leg: tuple) -> None:
    """The recipe's numbers put the foot k d = 0.4 m below the hip and k r = 0.08 m out, on the plane y = e;
    the sideways offset couples the hip and the slider (A12 != 0), the magnification shows in A22."""
    m, ref = leg
    q, _ = m.assemble(np.array(m.home), np.zeros(2))
    F = ref.points(q)["F"]
    assert np.allclose(F, [0.08, 0.05, -0.4], atol=1e-15)
    A = m.mass_matrix(q)
    assert abs(A[0, 1]) > 0.05 and A[1, 1] > 10 * m.params["ms"]


def test_the_leg_turned_a_quarter(leg: tuple) -> None:
    """At theta = pi/2 (outside the sampled box, a pose the leg can take) the leg's plane is normal to world
    x: loops written in world rows x and z would lose a row there; written in the leg frame's, they hold."""
    m, ref = leg
    q, dq = m.assemble(np.array([np.pi / 2, 0.03]), np.array([0.4, -0.05]))
    assert rel_err(q, ref.assemble(q[:2])) < 1e-12
    tau, fe = np.array([0.3, -2.0]), np.array([1.0, -0.5, 2.0])
    assert rel_err(m.forward("lda", q, dq, tau, fe), ref.forward(q, dq, tau, fe)) <= TOL


def test_scdd_is_refused_and_bad_loops_are_named(tmp_path) -> None:
    text = load_recipe("pantograph").path.read_text()
    path = tmp_path / "leg.toml"
    path.write_text(text.replace('methods = ["lda", "kkt"]', 'methods = ["lda", "scdd"]'))
    with pytest.raises(RecipeError, match=r"key 'methods'.*loops close inside a chain \(M, H\)"):
        load_recipe(path)
    mech = load_recipe("pantograph").mechanism_parts()
    for change, match in (({"joint_b": 9}, r"loop M\.joint_b: 9 is not a joint"),
                          ({"axes": (0, 0)}, r"loop M\.axes: expected distinct rows"),
                          ({"joint_b": 2}, "both points are on the same link")):
        bad = replace(mech, loops=(replace(mech.loops[0], **change), mech.loops[1]))
        with pytest.raises(ValueError, match=match):
            validate(bad)
