"""MuJoCo peer of the rigid five-bar, for the simulation benchmark (needs ``mujoco``).

The MJCF is written from a recipe's parameters: two nested hinge chains about z from (-a, 0) and
(a, 0) (so MuJoCo's hinge angles are exactly our tree coordinates: qa_i absolute, qp_i relative to
the upper arm), slender rods with explicit inertials (m l^2 / 12 about the centre), rotor inertia
``Jm`` as ``armature`` on the actuated hinges, the end-effector point mass as a body at chain 1's
tip, an optional elbow point mass, gravity -y, RK4, contacts off, zero damping, one ``<motor>`` per
drive (gear 1, no limits). The loop is closed by ``<equality><connect>`` from chain 2's tip to
chain 1's tip, a soft constraint: the stiffest setting the default ``refsafe`` accepts is
``solref="2*timestep 1"`` with ``solimp="0.9999 0.9999 0.001 0.5 2"``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

__all__ = ["COORDINATES", "MujocoFivebar", "MujocoRun", "mjcf"]

#: Our tree coordinates of the rigid five-bar, which are also the MJCF joint names.
COORDINATES = ("qa_1", "qp_1", "qa_2", "qp_2")
ACTUATED = ("qa_1", "qa_2")
SOLREF_TIMESTEPS = 2.0  # solref time constant in time steps (the smallest the default refsafe keeps); damping 1
SOLIMP = "0.9999 0.9999 0.001 0.5 2"
_TINY = 1e-12  # rotational inertia along a rod's axis / of a point mass: only out-of-plane, never excited


def _rod(mass: float, length: float) -> str:
    i_t = mass * length**2 / 12.0
    return (f'<inertial pos="{length / 2!r} 0 0" mass="{mass!r}" '
            f'diaginertia="{max(_TINY, _TINY * i_t)!r} {i_t!r} {i_t!r}"/>')


def _point(mass: float) -> str:
    return f'<inertial pos="0 0 0" mass="{mass!r}" diaginertia="{_TINY!r} {_TINY!r} {_TINY!r}"/>'


def mjcf(params: Mapping[str, float], dt: float) -> str:
    """The MJCF text of the rigid five-bar with recipe parameters ``params`` and time step ``dt``."""
    p = {k: float(params[k]) for k in ("a", "l1", "l2", "m1", "m2", "me", "Jm", "mj", "g")}
    chains = []
    for i, x in ((1, -p["a"]), (2, p["a"])):
        elbow = (f'<body name="elbow_{i}" pos="{p["l1"]!r} 0 0">{_point(p["mj"])}</body>'
                 if p["mj"] > 0.0 else "")
        ee = f'<body name="ee" pos="{p["l2"]!r} 0 0">{_point(p["me"])}</body>' if i == 1 else ""
        chains.append(f"""
    <body name="upper_{i}" pos="{x!r} 0 0">
      <joint name="qa_{i}" type="hinge" axis="0 0 1" armature="{p["Jm"]!r}" damping="0"/>
      {_rod(p["m1"], p["l1"])}
      {elbow}
      <body name="lower_{i}" pos="{p["l1"]!r} 0 0">
        <joint name="qp_{i}" type="hinge" axis="0 0 1" damping="0"/>
        {_rod(p["m2"], p["l2"])}
        <site name="tip_{i}" pos="{p["l2"]!r} 0 0"/>
        {ee}
      </body>
    </body>""")
    return f"""<mujoco model="fivebar">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="{dt!r}" integrator="RK4" gravity="0 {-p["g"]!r} 0">
    <flag contact="disable"/>
  </option>
  <worldbody>{"".join(chains)}
  </worldbody>
  <equality>
    <connect name="closure" site1="tip_2" site2="tip_1" solref="{SOLREF_TIMESTEPS * dt!r} 1" solimp="{SOLIMP}"/>
  </equality>
  <actuator>
    <motor name="tau_1" joint="qa_1" gear="1" ctrllimited="false"/>
    <motor name="tau_2" joint="qa_2" gear="1" ctrllimited="false"/>
  </actuator>
</mujoco>
"""


@dataclass
class MujocoRun:
    """A recorded MuJoCo run: times (s), tree states (rows = recorded times, row 0 = start) and
    the distance between the two chain tips (MuJoCo's own kinematics)."""

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    closure_error: np.ndarray


class MujocoFivebar:
    """The rigid five-bar in MuJoCo; states in our tree coordinates ``COORDINATES``."""

    def __init__(self, params: Mapping[str, float], dt: float) -> None:
        """Compile the model of ``mjcf(params, dt)``."""
        self.dt = float(dt)
        self.xml = mjcf(params, self.dt)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        self._scratch = mujoco.MjData(self.model)
        m = self.model
        jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in COORDINATES]
        self.qpos_index = np.array([m.jnt_qposadr[j] for j in jid])
        self.qvel_index = np.array([m.jnt_dofadr[j] for j in jid])
        self.ctrl_index = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"tau_{i}") for i in (1, 2)])
        self._tips = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"tip_{i}") for i in (1, 2)]
        self._nstate = mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS.value)
        # FULLPHYSICS state rows are [time, qpos, qvel, ...]
        self._state_q = 1 + self.qpos_index
        self._state_v = 1 + m.nq + self.qvel_index

    @classmethod
    def from_mechanism(cls, mech: Any, dt: float) -> "MujocoFivebar":
        """The peer of a loaded rigid five-bar ``Mechanism``."""
        if list(mech.coordinates) != list(COORDINATES) or mech.elastic:
            raise ValueError(f"{mech.name}: the MuJoCo peer models the rigid five-bar {COORDINATES} only")
        return cls(mech.params, dt)

    def _set(self, data: mujoco.MjData, q: Any, dq: Any) -> None:
        data.qpos[self.qpos_index] = np.asarray(q, dtype=float)
        data.qvel[self.qvel_index] = np.zeros(4) if dq is None else np.asarray(dq, dtype=float)

    def reset(self, q_tree: Any, dq_tree: Any) -> None:
        """Start state from our tree coordinates (time 0, no control, solver warm start cleared)."""
        mujoco.mj_resetData(self.model, self.data)
        self._set(self.data, q_tree, dq_tree)

    def accelerations(self, q_tree: Any, dq_tree: Any, tau: Any) -> np.ndarray:
        """Tree accelerations ``qacc`` after ``mj_forward`` at one state (soft closure included)."""
        d = self._scratch
        mujoco.mj_resetData(self.model, d)
        self._set(d, q_tree, dq_tree)
        d.ctrl[self.ctrl_index] = np.asarray(tau, dtype=float)
        mujoco.mj_forward(self.model, d)
        return d.qacc[self.qvel_index].copy()

    def closure_error(self, q_tree: Any) -> float:
        """Distance between the two chain tips, from MuJoCo's forward kinematics."""
        d = self._scratch
        d.qpos[self.qpos_index] = np.asarray(q_tree, dtype=float)
        mujoco.mj_kinematics(self.model, d)
        return float(np.linalg.norm(d.site_xpos[self._tips[0]] - d.site_xpos[self._tips[1]]))

    def run(self, tau_table: Any, record_every: int = 1, how: str = "rollout") -> MujocoRun:
        """Step from the ``reset`` state, one step per row of ``tau_table`` (ctrl held over the step),
        recording every ``record_every``-th step: :meth:`run_states`, then the closure error of each
        recorded state by :meth:`closure_error` (one ``mj_kinematics`` each)."""
        t, q, dq = self.run_states(tau_table, record_every, how)
        err = np.array([self.closure_error(x) for x in q])
        return MujocoRun(t, q, dq, err)

    def run_states(self, tau_table: Any, record_every: int = 1,
                   how: str = "rollout") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The stepping of :meth:`run` alone: times, tree q and dq at the recorded steps (row 0 = start).

        A per-step torque table needs one ``mj_step`` per row (``nstep=1``) with ctrl set in between.
        ``how="rollout"`` (default): one call of ``mujoco.rollout`` on the calling thread, which
        sets ctrl and steps in C for every row and writes every step's full state (the recorded
        rows are picked afterwards); ``how="loop"``: a Python loop of ``ctrl[:] = row;
        mj_step(m, d)``. Measured on the five-bar scenario (10^4 steps, 2 shared cores, best of 9):
        rollout 105 ms, as fast as ``mj_step(nstep=10^4)`` at constant ctrl (110 ms), i.e. about
        10 us per step, nearly all MuJoCo's four ``mj_forward`` per RK4 step (2.6 us each); the
        Python loop 116 ms (about 1 us per step more). Wall time of a call includes building the
        ctrl table and the outputs."""
        m, d = self.model, self.data
        tau = np.ascontiguousarray(tau_table, dtype=np.float64)
        if tau.ndim != 2 or tau.shape[1] != len(ACTUATED):
            raise ValueError(f"tau_table: expected shape (n, {len(ACTUATED)}), got {tau.shape}")
        if not (isinstance(record_every, int) and record_every >= 1):
            raise ValueError(f"record_every: must be a whole number >= 1, got {record_every!r}")
        n = tau.shape[0]
        rows = np.arange(record_every, n + 1, record_every)  # steps done at each record after the start
        q0, dq0 = d.qpos[self.qpos_index].copy(), d.qvel[self.qvel_index].copy()
        ctrl = np.zeros((1, n, m.nu))  # in MuJoCo's actuator order
        ctrl[0][:, self.ctrl_index] = tau
        if how == "rollout":
            state0 = np.empty(self._nstate)
            mujoco.mj_getState(m, d, state0, mujoco.mjtState.mjSTATE_FULLPHYSICS.value)
            states, _ = mj_rollout.rollout(m, d, state0[None], ctrl)
            st = states[0, rows - 1]
            mujoco.mj_setState(m, d, states[0, -1], mujoco.mjtState.mjSTATE_FULLPHYSICS.value)
            q, dq = st[:, self._state_q], st[:, self._state_v]
        elif how == "loop":
            q, dq = np.empty((rows.size, 4)), np.empty((rows.size, 4))
            ctrl_view, step, k = d.ctrl, mujoco.mj_step, 0
            qpos, qvel, qi, vi = d.qpos, d.qvel, self.qpos_index, self.qvel_index
            for j, row in enumerate(ctrl[0]):
                ctrl_view[:] = row
                step(m, d)
                if (j + 1) % record_every == 0:
                    q[k], dq[k] = qpos[qi], qvel[vi]
                    k += 1
        else:
            raise ValueError(f"how: expected 'rollout' or 'loop', got {how!r}")
        t = np.concatenate([[0.0], rows * self.dt])
        return t, np.vstack([q0, q]), np.vstack([dq0, dq])
