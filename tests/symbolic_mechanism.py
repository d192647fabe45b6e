"""A recipe's model evaluated through CasADi, with no C compiled: the part of ``Mechanism``'s API the
reference checks use (``assemble``, ``forward``, ``forward_batch``, ``to_pinocchio``, ``inverse``,
``mass_matrix``, ``energy``, ``closure_error``, and the sizes and names).

It evaluates the very functions the C is emitted from (``codegen.model.build_model``), so it checks the
model, not the emitted C or its build; ``test_recipes.test_c_equals_casadi`` ties the two together. The
variants that only the physics checks need (``n_ek`` = 3, the mutation lane of ``tests/mutate.py``) use it
to skip a compile of minutes.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from dyncodegen.codegen.model import build_model
from dyncodegen.errors import AssemblyError
from dyncodegen.recipe import load_recipe


def _col(x: Any) -> np.ndarray:
    return np.array(x, dtype=float).ravel()


class SymbolicMechanism:
    """``Mechanism``'s evaluation API on the CasADi model of recipe ``name`` (with ``params``)."""

    def __init__(self, name: str, params: Mapping[str, Any] | None = None) -> None:
        self.recipe = load_recipe(name, params)
        mech = self.recipe.mechanism_parts()
        self.model = build_model(mech, self.recipe.methods)
        self._f = {k: spec.function for k, spec in self.model.functions.items()}
        self._forward = {spec.method: k for k, spec in self.model.functions.items() if spec.role == "forward"}
        self.name = self.recipe.name
        self.methods = list(self.model.methods)
        self.coordinates, self.independent = list(mech.coordinates), list(mech.independent)
        self.actuated, self.elastic = list(mech.actuated), list(mech.elastic)
        self.home = np.array(mech.home, dtype=float)
        self.workspace = np.array(mech.workspace, dtype=float).reshape(-1, 2)
        self.params = dict(self.recipe.parameters)
        self.nq, self.ni, self.nu = self.model.tree.nq, len(mech.independent), len(mech.actuated)
        self.nf, self.ne, self.ncut = mech.n_ext, len(mech.elastic), len(mech.chains) * mech.dim

    def to_pinocchio(self) -> Any:
        """The exported Pinocchio model, as ``Mechanism.to_pinocchio``."""
        from dyncodegen.runtime.export import export

        return export(self.recipe.mechanism_parts())

    def _fe(self, f_ext: Any) -> np.ndarray:
        return np.zeros(self.nf) if f_ext is None else _col(f_ext)

    def assemble(self, q_ind: Any, dq_ind: Any) -> tuple[np.ndarray, np.ndarray]:
        q, dq, margin, _ = self._f["assemble"](_col(q_ind), _col(dq_ind))
        if np.min(_col(margin)) <= 0:
            raise AssemblyError(f"{self.name}: assemble: no assembly (margin {np.min(_col(margin)):.2e})")
        return _col(q), _col(dq)

    def forward(self, method: str, q: Any, dq: Any, tau: Any, f_ext: Any = None, backend: str = "casadi",
                return_forces: bool = False, ddq_lagged: Any = None) -> Any:
        """As ``Mechanism.forward``; either ``backend`` is CasADi here."""
        extra = [] if ddq_lagged is None else [_col(ddq_lagged)]
        out = self._f[self._forward[method]](_col(q), _col(dq), _col(tau), self._fe(f_ext), *extra)
        ddq, fc = _col(out[0]), _col(out[1])
        return (ddq, fc) if return_forces else ddq

    def forward_batch(self, method: str, Q: Any, dQ: Any, TAU: Any, F_EXT: Any = None, return_forces: bool = False,
                      ddq_lagged: Any = None) -> Any:
        rows = [self.forward(method, Q[k], dQ[k], TAU[k], None if F_EXT is None else F_EXT[k], return_forces=True,
                             ddq_lagged=None if ddq_lagged is None else ddq_lagged[k]) for k in range(len(Q))]
        ddq, fc = np.array([r[0] for r in rows]), np.array([r[1] for r in rows])
        return (ddq, fc) if return_forces else ddq

    def inverse(self, q: Any, dq: Any, ddq: Any, f_ext: Any = None, return_residual: bool = False) -> Any:
        tau, res, _, _ = self._f["inverse"](_col(q), _col(dq), _col(ddq), self._fe(f_ext))
        return (_col(tau), _col(res)) if return_residual else _col(tau)

    def mass_matrix(self, q: Any) -> np.ndarray:
        return _col(self._f["mass_matrix"](_col(q))[0]).reshape(self.ni, self.ni, order="F")

    def energy(self, q: Any, dq: Any) -> tuple[float, float]:
        kin, pot = _col(self._f["energy"](_col(q), _col(dq)))
        return float(kin), float(pot)

    def closure_error(self, q: Any) -> float:
        return float(self._f["closure_error"](_col(q)))
