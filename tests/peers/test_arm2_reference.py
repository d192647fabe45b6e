"""The second seed's two-link arm (gen/arm2.toml) against its textbook closed form, eq. (17) of the seed
(Sciavicco and Siciliano's geared two-link arm), written here from the recipe's numbers alone: a wrong
length, mass, inertia, gear or sign in ``mechanism/arm2.py`` fails here, which the Pinocchio export (the
same parts) would not see.

Against the compiled C at random states with theta1, theta2 in 0..pi (the seed's ranges): the mass matrix
A(theta), the inverse dynamics tau = A ddq + H, the forward dynamics, the tip's force on a payload, the
energies and the regressor. All agree to about 1e-15 relative; the bound is 1e-12.
"""

from __future__ import annotations

import numpy as np
import pytest

import dyncodegen as dc
from dyncodegen.errors import RecipeError
from dyncodegen.recipe import load_recipe


@pytest.fixture(scope="module")
def arm() -> dc.runtime.Mechanism:
    return dc.load("arm2")


def closed_form(p: dict[str, float], q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A(theta) and H(theta, theta') of the seed's eq. (17) (g along -y, theta2 relative to link 1)."""
    a1, l1, l2 = p["a1"], p["l1"], p["l2"]
    ml1, ml2, mm2, g = p["ml1"], p["ml2"], p["mm2"], p["g"]
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    a11 = (p["Il1"] + ml1 * l1**2 + p["kr1"] ** 2 * p["Im1"] + p["Il2"]
           + ml2 * (a1**2 + l2**2 + 2 * a1 * l2 * c2) + p["Im2"] + mm2 * a1**2)
    a12 = p["Il2"] + ml2 * (l2**2 + a1 * l2 * c2) + p["kr2"] * p["Im2"]
    a22 = p["Il2"] + ml2 * l2**2 + p["kr2"] ** 2 * p["Im2"]
    h1 = (-2 * ml2 * a1 * l2 * s2 * dq[0] * dq[1] - ml2 * a1 * l2 * s2 * dq[1] ** 2
          + (ml1 * l1 + mm2 * a1 + ml2 * a1) * g * np.cos(q[0]) + ml2 * l2 * g * np.cos(q[0] + q[1]))
    h2 = ml2 * a1 * l2 * s2 * dq[0] ** 2 + ml2 * l2 * g * np.cos(q[0] + q[1])
    return np.array([[a11, a12], [a12, a22]]), np.array([h1, h2])


def _states(n: int, seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    return (rng.uniform(0.0, np.pi, (n, 2)), rng.normal(0.0, 2.0, (n, 2)), rng.normal(0.0, 5.0, (n, 2)))


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / max(1.0, np.abs(b).max()))


def test_mass_matrix_and_inverse_dynamics_are_eq_17(arm: dc.runtime.Mechanism) -> None:
    p = arm.params
    assert p["kr2"] * p["Im2"] > 0.5  # the coupling term is there to be seen (1 kg m^2 of A12's 42)
    for q, dq, ddq in zip(*_states(40, 1), strict=True):
        A, H = closed_form(p, q, dq)
        assert _rel(arm.mass_matrix(q), A) < 1e-12
        assert _rel(arm.inverse(q, dq, ddq), A @ ddq + H) < 1e-12
        assert _rel(arm.forward("lda", q, dq, A @ ddq + H), ddq) < 1e-12
        kinetic, _ = arm.energy(q, dq)
        assert abs(kinetic - 0.5 * dq @ A @ dq) <= 1e-12 * max(1.0, kinetic)
        Y, y0 = arm.regressor(q, dq, ddq)
        _, pi = arm.standard_parameters()
        assert _rel(Y @ pi + y0, A @ ddq + H) < 1e-12


def test_tip_load_and_payload(arm: dc.runtime.Mechanism) -> None:
    """f_ext at the tip enters as J' f_ext; a payload bound at run time (``arm2_standard``: the tip's
    point mass ``tip.m``) as m_L J' (J ddq + J' dq - g)."""
    std = dc.load("arm2_standard")
    names, pi = std.standard_parameters()
    assert np.array_equal(pi, arm.standard_parameters()[1])
    pi = pi.copy()
    pi[names.index("tip.m")] = mL = 3.0
    heavy = std.with_parameters(standard=pi)
    p = arm.params
    a1, a2 = p["a1"], p["a2"]
    for q, dq, ddq in zip(*_states(10, 2), strict=True):
        c1, s1, c12, s12 = np.cos(q[0]), np.sin(q[0]), np.cos(q.sum()), np.sin(q.sum())
        J = np.array([[-a1 * s1 - a2 * s12, -a2 * s12], [a1 * c1 + a2 * c12, a2 * c12]])
        w12 = dq.sum()
        Jdot_dq = -np.array([a1 * c1 * dq[0] ** 2 + a2 * c12 * w12**2, a1 * s1 * dq[0] ** 2 + a2 * s12 * w12**2])
        f = np.array([3.0, -7.0])
        A, H = closed_form(p, q, dq)
        assert _rel(arm.inverse(q, dq, ddq, f), A @ ddq + H - J.T @ f) < 1e-12
        load = mL * J.T @ (J @ ddq + Jdot_dq + np.array([0.0, p["g"]]))
        assert _rel(heavy.inverse(q, dq, ddq, f), A @ ddq + H + load - J.T @ f) < 1e-12


def test_no_closure_methods_and_no_elastic_variant(tmp_path) -> None:
    """A serial arm has no closure: scdd and scdd_lagged are refused when the recipe is read, and so is
    an elastic variant, each naming the key."""
    text = load_recipe("arm2").path.read_text()
    for old, new, key in (('methods = ["lda", "kkt"]', 'methods = ["lda", "scdd"]', "methods"),
                          ("elastic = false", "elastic = true", "elastic")):
        path = tmp_path / "arm.toml"
        path.write_text(text.replace(old, new))
        with pytest.raises(RecipeError, match=f"key '{key}'"):
            load_recipe(path)
