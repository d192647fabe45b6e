"""The tree regressor (``symbolic.regressor``) against Pinocchio's ``computeJointTorqueRegressor`` on the
exported open tree, column by column, for every shipped recipe and for the exporter's synthetic
mechanisms (unaligned axes, rotated placements, full inertia tensors, coupled springs).

Pinocchio lumps each joint's bodies itself (``appendBodyToJoint``) and orders a joint's ten parameters
m, m c, then the inertia about the joint's origin as xx, xy, yy, xz, yz, zz; ours are in
``mechanism.standard`` order (xx, xy, xz, yy, yz, zz). A point end effector's mass is a point mass at
chain 1's tip, so its column is Pinocchio's block of that joint times the parameters of a unit mass
there; a rotor's ``Ia`` is that joint's block times a unit inertia a a' about its axis a. Spring columns
have the closed form: K[a,b] puts q_b on row a (D[a,b]: dq_b), and so have a drive's friction columns: dq
and tanh(dq / FRICTION_EPS) on its row. Every
column of Y_t is compared, and the sum Y_t pi against Pinocchio's rnea plus the springs."""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from dyncodegen.mechanism.parts import FRICTION_EPS, Body, MechanismDef, geared
from dyncodegen.recipe import load_recipe
from dyncodegen.runtime.export import export
from dyncodegen.symbolic.regressor import standard_tree, tree_regressor
from helpers import BAKED
from peers.test_pinocchio_export import KINDS, build_case

pytestmark = [pytest.mark.pin]
PIN_ORDER = {"m": 0, "mx": 1, "my": 2, "mz": 3, "Ixx": 4, "Ixy": 5, "Iyy": 6, "Ixz": 7, "Iyz": 8, "Izz": 9}


def _expected(mech: MechanismDef, ex, R: np.ndarray, specs, q: np.ndarray, dq: np.ndarray,
              geared_column: dict[str, np.ndarray] | None = None) -> np.ndarray:
    """Y_t's columns from Pinocchio's regressor R (rows in our coordinate order) and the closed forms;
    a geared rotor's ``Ia`` column is given (``_geared_columns``)."""
    model, names = ex.model, mech.coordinates
    pf = mech.platform
    out = np.zeros((len(names), len(specs)))
    for col, spec in enumerate(specs):
        if spec.name.startswith(("K[", "D[")):
            a, b = (names.index(n) for n in spec.name[2:-1].split(","))
            x = q if spec.name[0] == "K" else dq
            out[a, col] = x[b]
            continue
        frame, field = spec.name.rsplit(".", 1)
        if field in ("fv", "fc"):  # friction on a drive: dq, or the smoothed sign tanh(dq / eps)
            a = names.index(frame)
            out[a, col] = dq[a] if field == "fv" else np.tanh(dq[a] / FRICTION_EPS)
            continue
        if field == "Ia" and geared_column is not None and frame in geared_column:
            out[:, col] = geared_column[frame]
            continue
        if field == "Ia":  # a rotor about the joint's axis a: Pinocchio's inertia columns times a a'
            jid = model.getJointId(frame)
            a = np.array(next(j for ch in mech.chains for j in ch.joints if j.name == frame).axis, dtype=float)
            rotor = pin.Inertia(0.0, np.zeros(3), np.outer(a, a))
            out[:, col] = R[:, 10 * (jid - 1):10 * jid] @ rotor.toDynamicParameters()
            continue
        if pf.kind == "point" and frame == pf.name:
            jid = model.getJointId(mech.chains[0].joints[mech.chains[0].tip_frame].name)
            unit = pin.Inertia(1.0, np.array(mech.chains[0].tip, dtype=float), np.zeros((3, 3)))
            out[:, col] = R[:, 10 * (jid - 1):10 * jid] @ unit.toDynamicParameters()
            continue
        joint = pf.as_chain().joints[-1].name if frame == pf.name else frame
        out[:, col] = R[:, 10 * (model.getJointId(joint) - 1) + PIN_ORDER[field]]
    return out


def _without_geared_rotors(mech: MechanismDef) -> MechanismDef:
    """The mechanism without its geared rotors: Pinocchio's regressor has no mimic joints, so the other
    columns come from this tree (the same joints and ids: the rotors' joints come after the chain's)."""
    chains = tuple(replace(ch, joints=tuple(replace(j, bodies=tuple(b for b in j.bodies if not (
        isinstance(b, Body) and geared(b)))) for j in ch.joints)) for ch in mech.chains)
    return replace(mech, chains=chains)


def _geared_columns(mech: MechanismDef, ex, q_pin: np.ndarray, v_pin: np.ndarray, a_pin: np.ndarray
                    ) -> dict[str, np.ndarray]:
    """A geared rotor's ``Ia`` column: Pinocchio's rnea (which has mimic joints) of the exported model with
    every inertia zero but that rotor's, a unit inertia about its axis, and no gravity."""
    out = {}
    for ch in mech.chains:
        for j in ch.joints:
            for b in j.bodies:
                if not (isinstance(b, Body) and geared(b)):
                    continue
                model = ex.model.copy()
                model.gravity = pin.Motion.Zero()
                for k in range(len(model.inertias)):
                    model.inertias[k] = pin.Inertia.Zero()
                a = np.array(j.axis, dtype=float)
                model.inertias[model.getJointId(f"{j.name}.{b.name}")] = pin.Inertia(0.0, np.zeros(3), np.outer(a, a))
                out[j.name] = ex.from_pin_v(pin.rnea(model, model.createData(), q_pin, v_pin, a_pin))
    return out


def _check(mech: MechanismDef, seed: int) -> None:
    t, pi, specs = standard_tree(mech)
    ddq_s = ca.SX.sym("ddq", t.nq)
    f = ca.Function("Yt", [t.q, t.dq, ddq_s], [tree_regressor(t, pi, ddq_s)])
    ex = export(mech)
    from dyncodegen.mechanism.standard import standard_parameters

    values = np.array([float(v) for v in standard_parameters(mech)[1]])
    rng = np.random.default_rng(seed)
    for _ in range(5):
        q, dq, ddq = rng.normal(size=(3, t.nq))
        Y = np.array(f(q, dq, ddq))
        q_pin, v_pin = ex.to_pin(q, dq)
        a_pin = ex.to_pin(q, ddq)[1]
        plain = export(_without_geared_rotors(mech)) if ex.mimic else ex
        R = pin.computeJointTorqueRegressor(plain.model, plain.data, q_pin, v_pin, a_pin)[ex.v_index]
        geared_column = _geared_columns(mech, ex, q_pin, v_pin, a_pin) if ex.mimic else None
        want = _expected(mech, ex, R, specs, q, dq, geared_column)
        scale = max(1.0, np.abs(want).max())
        assert np.abs(Y - want).max() <= 1e-12 * scale, f"{mech.name}: worst column " \
            f"{specs[int(np.abs(Y - want).max(axis=0).argmax())].name}"
        # the whole: Y_t pi is Pinocchio's inverse dynamics of the open tree plus the springs
        tau = ex.from_pin_v(pin.rnea(ex.model, ex.data, q_pin, v_pin, a_pin) - ex.passive_forces(q, dq))
        assert np.abs(Y @ values - tau).max() <= 1e-11 * max(1.0, np.abs(tau).max())


@pytest.mark.parametrize("name", BAKED)
def test_tree_regressor_of_every_recipe(name: str) -> None:
    _check(load_recipe(name).mechanism_parts(), seed=41)


@pytest.mark.parametrize("kind", KINDS)
def test_tree_regressor_of_synthetic_mechanisms(kind: str) -> None:
    _check(build_case(kind, damped=True).ex.mech, seed=42)


def test_five_bar_base_count_against_pinocchios_projected_regressor(fivebar) -> None:
    """The rigid five-bar's inertial base count (11, ``base_parameters`` on our closed-loop regressor, and the
    drives' four friction parameters on their own) against the
    rank of Pinocchio's tree regressor projected by hand onto the motions the closure allows: at each
    assembled state, N spans the null space of the closure Jacobian (the tips' Pinocchio frame Jacobians,
    x and y rows), the accelerations are Pinocchio's constraintDynamics with random torques, and the rows
    are N' Y_pin. The rank is an SVD's, of the column-scaled stack (not our QR)."""
    from scipy.linalg import null_space

    ex = fivebar.to_pinocchio()
    rng = np.random.default_rng(43)
    lo, hi = fivebar.workspace[:, 0], fivebar.workspace[:, 1]
    rows = []
    for _ in range(100):
        q, dq = fivebar.assemble(rng.uniform(lo, hi), rng.normal(size=fivebar.ni))
        q_pin, v_pin = ex.to_pin(q, dq)
        a_pin = ex.to_pin(q, ex.forward(q, dq, rng.normal(size=fivebar.nu)))[1]
        J = [pin.computeFrameJacobian(ex.model, ex.data, q_pin, f, pin.LOCAL_WORLD_ALIGNED)[:2] for f in ex.tip_frames]
        N = null_space(J[1] - J[0])
        rows.append(N.T @ pin.computeJointTorqueRegressor(ex.model, ex.data, q_pin, v_pin, a_pin))
    W = np.vstack(rows)
    W = W[:, np.linalg.norm(W, axis=0) > 0]
    s = np.linalg.svd(W / np.linalg.norm(W, axis=0), compute_uv=False)
    rank = int(np.sum(s > 1e-8 * s[0]))
    ours = fivebar.base_parameters()
    inertial = [n for n in ours.names if not n.endswith((".fv", ".fc"))]  # Pinocchio's regressor has no friction
    assert rank == 11 == len(inertial) and ours.rank == 11 + 2 * fivebar.nu
