"""The Python API: a ``Mechanism`` over one recipe's compiled library.

Arguments are converted to contiguous float64 arrays and their shapes checked here, so C
never reads or writes past a buffer; finiteness, conditioning and closure are checked in C
and reported through its status codes, which become Python exceptions naming the argument
or the reason. The sizes of the JSON description are checked against the library's own
(``<name>_dimensions()``) before any buffer is allocated from them.

Threads: cffi releases the GIL during a C call, so calls from several threads run at once.
Every thread gets its own work array (``threading.local``), which is what the C needs to be
reentrant; a ``Mechanism`` can be shared between threads freely.
"""

from __future__ import annotations

import copy
import json
import threading
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..codegen import build as _build
from ..codegen.simulator import DEFAULTS as _DEF
from ..errors import CacheError
from ..mechanism.params import ParamSpec
from ..recipe import Recipe, load_recipe
from . import simulation as _sim
from .library import CLibrary
from .simulation import SimulationResult

__all__ = ["Mechanism", "SimulationResult", "load"]



def load(name: str | Path, params: Mapping[str, Any] | None = None, log: Any = None) -> "Mechanism":
    """Load a recipe (a name on the search path, or a path), build or reuse its library, return a Mechanism.

    A cache entry that fails to load or whose sizes disagree with its library is rebuilt once, and
    said so (through ``log``, or a RuntimeWarning)."""
    return load_recipe_object(load_recipe(name, params), log)


def load_recipe_object(recipe: Recipe, log: Any = None) -> "Mechanism":
    """``load`` of a recipe already parsed (e.g. a variant made in code)."""
    res = _build.build(recipe, log=log)
    for _ in range(3):
        try:
            return Mechanism(recipe, res)
        except CacheError as exc:
            seen = _build.record_digest(res)
            if seen is None or not res.directory.is_dir():  # removed meanwhile (cache clear): build again
                res = _build.build(recipe, log=log)
                continue
            _build._tell(log, f"{exc}: the entry is broken; rebuilding it", warn=True)
            res = _build.build(recipe, log=log, rebuild=seen)
    return Mechanism(recipe, res)


class _Work(threading.local):
    """One work array per thread (and its cffi pointer), made on the thread's first call."""

    def __init__(self, ffi: Any, size: int) -> None:
        self.array = np.zeros(size)
        self.ptr = ffi.from_buffer("double[]", self.array)


def _not_numbers(x: Any, name: str) -> ValueError:
    return ValueError(f"{name}: expected numbers, got {type(x).__name__} {str(x)[:60]!r}")


def _vec(x: Any, n: int, name: str) -> np.ndarray:
    """``x`` as a contiguous float64 vector of length n, or ValueError naming the argument (on the hot
    path: the conversion is inline)."""
    try:
        a = np.ascontiguousarray(x, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise _not_numbers(x, name) from None
    if a.shape != (n,):
        raise ValueError(f"{name}: expected a vector of length {n}, got shape {a.shape}")
    return a


def _mat(x: Any, n: int, name: str, rows: int | None = None) -> np.ndarray:
    try:
        a = np.ascontiguousarray(x, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise _not_numbers(x, name) from None
    if a.ndim != 2 or a.shape[1] != n or (rows is not None and a.shape[0] != rows):
        want = f"({rows if rows is not None else 'N'}, {n})"
        raise ValueError(f"{name}: expected an array of shape {want}, got shape {a.shape}")
    return a


class Parameter(NamedTuple):
    """One parameter of a Mechanism (``Mechanism.parameters``)."""

    name: str
    value: float
    unit: str
    doc: str
    runtime: bool  # bound at run time (``with_parameters``), else baked into the C


def _scalar(x: Any, name: str) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError, OverflowError):
        raise _not_numbers(x, name) from None
    return v


def check_runtime(rt: dict[str, Any], values: np.ndarray) -> None:
    """ValueError naming the first runtime parameter that is not finite or not physical, with the C's
    rules (templates/api.c.j2: bounds; a standard frame's pseudo-inertia positive semidefinite)."""
    params = rt["parameters"]
    for k, x in enumerate(params):
        if not np.isfinite(values[k]):
            raise ValueError(f"{x['name']}: must be finite, got {values[k]!r}")
        why = ParamSpec(x["name"], x["unit"], x["bound"], x["doc"]).violation(float(values[k]))  # the recipe's rule
        if why:
            raise ValueError(f"{x['name']}: {why}")
    for k in rt.get("masses", []):
        if not values[k] >= 0:
            raise ValueError(f"{params[k]['name']}: must be >= 0 (a point mass or a rotor inertia), got {values[k]!r}")
    for k in rt.get("frames", []):
        why = _frame_violation(values[k:k + 10])
        if why:
            frame = params[k]["name"].rsplit(".", 1)[0]
            raise ValueError(f"standard parameters of frame {frame} ({params[k]['name']} .. {params[k + 9]['name']}): "
                             f"{why}")


def _frame_violation(f: np.ndarray) -> str | None:
    """Why (m, m c, I_O as xx, xy, xz, yy, yz, zz) is not a body of non-negative density, or None: the
    pseudo-inertia [S, h; h', m] with S = tr(I_O)/2 - I_O must be positive semidefinite."""
    m, h = f[0], f[1:4]
    i_o = np.array([[f[4], f[5], f[6]], [f[5], f[7], f[8]], [f[6], f[8], f[9]]])
    if m < 0:
        return f"negative mass {m!r}"
    S = np.trace(i_o) / 2 * np.eye(3) - i_o
    J = np.block([[S, h[:, None]], [h[None, :], np.array([[m]])]])
    tol = 1e-12 * max(abs(f[4]) + abs(f[7]) + abs(f[9]), abs(m), 1e-300)
    low = float(np.linalg.eigvalsh(J).min())
    if low < -tol:
        return (f"not physically consistent (the pseudo-inertia has eigenvalue {low:.3g} < 0: an inertia that "
                "fails the triangle inequalities, or a centre of mass the mass cannot have)")
    return None


def _with_parameters(c_fn: Any, at: int, par: Any) -> Any:
    """``c_fn`` with the runtime parameters ``par`` inserted as argument ``at``."""
    def call(*args: Any) -> Any:
        return c_fn(*args[:at], par, *args[at:])

    return call


class Mechanism:
    """A compiled mechanism: forward and inverse dynamics, closure, mass matrix, energy."""

    def __init__(self, recipe: Recipe, res: _build.BuildResult) -> None:
        self.recipe = recipe
        self.build_info = res
        mod = _build.load_module(res)
        self.description: dict[str, Any] = _description(res, recipe.name, mod.ffi, mod.lib)
        d = self.description
        # the compiled C, for the simulation runner and for callers who want its functions directly
        self.library = CLibrary(recipe.name, mod.ffi, mod.lib, d["statuses"])
        self._ffi = mod.ffi  # the hot paths' shortcut
        self._p = self.library.ptr  # a C double * into an array (NULL for None)
        self.name: str = recipe.name
        self.coordinates: list[str] = d["coordinates"]
        self.independent: list[str] = d["independent"]
        self.actuated: list[str] = d["actuated"]
        self.elastic: list[str] = d["elastic_coordinates"]
        self.home = np.array(d["home"], dtype=float)
        self.workspace = np.array(d["workspace"], dtype=float).reshape(-1, 2)
        self.loads: list[str] = d["loads"]
        self.methods: list[str] = d["methods"]
        self.params: dict[str, float] = dict(recipe.parameters)
        self.nq, self.ni, self.nu, self.nf, self.ne = d["nq"], d["ni"], d["nu"], d["nf"], d["ne"]
        self.ncut = d["ncut"]
        self.npi: int = d["npi"]  # standard parameters (regressor columns)
        self._tls = _Work(self._ffi, d["work_size"])
        # runtime parameters (docs/parameters.md): the values bound to this Mechanism, passed to every C call
        self.runtime: dict[str, Any] | None = d.get("runtime")
        defaults = [x["default"] for x in self.runtime["parameters"]] if self.runtime else []
        self._bind(np.array(defaults, dtype=float))
        self._symbolic: Any = None
        self._symbolic_lock = threading.Lock()
        # status codes by name, from the generated description (the C's own macros)
        self.status: dict[str, int] = self.library.status

    def _bind(self, values: np.ndarray) -> None:
        """Bind the runtime parameters ``values`` (checked): every C function this Mechanism calls gets
        them, inserted after its last input (the C's order); also for its batch variant."""
        d = self.description
        self._par = values
        self._par.setflags(write=False)
        self._par_ptr = self.library.ptr(values) if self.runtime else None
        self._fn = {}
        for f in d["functions"]:
            for suffix, shift in (("", 0), ("_batch", 1)):
                c_fn = self.library.function(f["name"] + suffix)
                at = len(f["inputs"]) - 1 + shift if self.runtime else None
                self._fn[f["name"] + suffix] = c_fn if at is None else _with_parameters(c_fn, at, self._par_ptr)
        # each method's forward function (by its flags), and those taking exactly (q, dq, tau, f_ext):
        # the fast path of forward()
        forward = [f for f in d["functions"] if f["role"] == "forward"]
        self._forward_fn: dict[str, str] = {f["method"]: f["name"] for f in forward}
        self._direct = {f["method"]: self._fn[f["name"]] for f in forward if f["direct"]}
        self._lagged = {f["method"] for f in forward if not f["direct"]}  # they take the loop's input too
        self.direct_methods: list[str] = list(self._direct)  # the methods needing nothing but the state and load

    @property
    def _pw(self) -> Any:
        """This thread's work array, as the C's ``work`` argument."""
        return self._tls.ptr

    def __repr__(self) -> str:
        return f"<Mechanism {self.name}: {self.nq} tree coordinates, methods {', '.join(self.methods)}>"

    # -- helpers -------------------------------------------------------------------------------
    def _raise(self, fn: str, status: int, named: dict[str, np.ndarray], index: int | None = None) -> None:
        raise self.library.error(fn, status, named, index)

    def _method(self, method: str) -> str:
        """The C forward function of ``method``, or ValueError naming the methods there are."""
        if not isinstance(method, str) or method not in self._forward_fn:
            raise ValueError(f"method: {method!r} is not generated for {self.name} (have: {', '.join(self.methods)})")
        return self._forward_fn[method]

    def to_pinocchio(self) -> Any:
        """The same mechanism as a Pinocchio model with its closure constraints (needs ``pin``: the
        ``[peers]`` extra)."""
        from ..extras import require

        require("to_pinocchio", "pinocchio")
        from .export import export

        return export(self.parts())

    def parts(self) -> Any:
        """The mechanism's parts (``mechanism.parts``) at the bound parameter values."""
        from ..mechanism.standard import with_standard

        rt = self.runtime
        if rt is None:
            return self.recipe.mechanism_parts()
        if rt["mode"] == "standard":
            return with_standard(self.recipe.mechanism_parts(), [float(v) for v in self._par])
        return self.recipe.build_parts(self.params)

    # -- runtime parameters -------------------------------------------------------------------
    @property
    def parameters(self) -> dict[str, Parameter]:
        """Every parameter with its unit, meaning, current value and whether it is a runtime one (bound
        to this Mechanism, changeable by ``with_parameters``) or baked into the build. Standard-mode
        builds list the standard parameters as the runtime ones."""
        runtime = {x["name"]: k for k, x in enumerate(self.runtime["parameters"])} if self.runtime else {}
        standard = bool(self.runtime) and self.runtime["mode"] == "standard"
        out = {s.name: Parameter(s.name, self.params[s.name], s.unit, s.doc, s.name in runtime and not standard)
               for s in self.recipe.specs}
        if standard:
            out.update({x["name"]: Parameter(x["name"], float(self._par[k]), x["unit"], x["doc"], True)
                        for k, x in enumerate(self.runtime["parameters"])})
        return out

    def with_parameters(self, standard: Any = None, **values: Any) -> Mechanism:
        """The same compiled mechanism bound to other values of its runtime parameters; nothing is compiled.

        ``with_parameters(me=1.2)`` for a build with recipe-level runtime parameters, or
        ``with_parameters(standard=pi)`` for a ``"standard"`` one (pi in ``standard_parameters()`` order).
        Values are checked (finite, within their bounds; a standard frame physically consistent): a
        ValueError names the parameter. The result shares the library and is independent of this one."""
        rt = self.runtime
        if rt is None:
            raise ValueError(f"{self.name}: no runtime parameters (the recipe has no runtime_parameters key); "
                             f"dc.load({self.name!r}, params={{...}}) builds one with other values")
        names = [x["name"] for x in rt["parameters"]]
        if rt["mode"] == "standard":
            if values or standard is None:
                raise ValueError(f"{self.name}: its C takes the standard parameters: use with_parameters(standard=pi), "
                                 f"pi of length {len(names)} ({', '.join(names[:3])}, ...)")
            new = _vec(standard, len(names), "standard").copy()
        else:
            if standard is not None:
                raise ValueError(f"standard: {self.name} takes recipe parameters ({', '.join(names)}), not the "
                                 "standard vector")
            new = self._par.copy()
            for k, v in values.items():
                if k not in names:
                    why = "is baked into this build" if k in self.params else f"is not a parameter of {self.name}"
                    raise ValueError(f"{k}: {why}; its runtime parameters are {', '.join(names)}")
                new[names.index(k)] = _scalar(v, k)
        check_runtime(rt, new)
        out = copy.copy(self)
        out._bind(new)
        if rt["mode"] == "recipe":
            out.params = {**self.params, **{n: float(new[k]) for k, n in enumerate(names)}}
            if any(x["unit"] not in ("kg", "kg m^2") for x in rt["parameters"]):
                # geometry at run time: the home pose and the workspace box follow the new values (the
                # builder refuses a geometry it cannot assemble, naming it)
                try:
                    parts = out.parts()
                except (ValueError, ArithmeticError) as exc:
                    raise ValueError(f"{', '.join(values)}: {exc}") from None
                out.home = np.array(parts.home, dtype=float)
                out.workspace = np.array(parts.workspace, dtype=float).reshape(-1, 2)
        return out

    def symbolic(self) -> Any:
        """The CasADi model (built on first use), for ``backend='casadi'``."""
        with self._symbolic_lock:
            if self._symbolic is None:
                from ..codegen.model import recipe_model

                self._symbolic = recipe_model(self.recipe)
        return self._symbolic

    # -- API ------------------------------------------------------------------------------------
    def assemble(self, q_ind: Any, dq_ind: Any) -> tuple[np.ndarray, np.ndarray]:
        """Tree coordinates and rates consistent with the closure, from the independent ones."""
        qi, dqi = _vec(q_ind, self.ni, "q_ind"), _vec(dq_ind, self.ni, "dq_ind")
        q, dq = np.empty(self.nq), np.empty(self.nq)
        st = self._fn["assemble"](self._p(qi), self._p(dqi), self._p(q), self._p(dq), self._tls.ptr)
        if st:
            self._raise("assemble", st, {"q_ind": qi, "dq_ind": dqi})
        return q, dq

    def assemble_batch(self, Q_ind: Any, dQ_ind: Any) -> tuple[np.ndarray, np.ndarray]:
        """``assemble`` of every row (state) of Q_ind, dQ_ind in one C call."""
        QI = _mat(Q_ind, self.ni, "Q_ind")
        n = QI.shape[0]
        DQI = _mat(dQ_ind, self.ni, "dQ_ind", n)
        Q, dQ = np.empty((n, self.nq)), np.empty((n, self.nq))
        failed = self._ffi.new("size_t *")
        st = self._fn["assemble_batch"](n, self._p(QI), self._p(DQI), self._p(Q), self._p(dQ), self._tls.ptr, failed)
        if st:
            k = int(failed[0])
            self._raise("assemble_batch", st, {"Q_ind": QI[k], "dQ_ind": DQI[k]}, k)
        return Q, dQ

    def _extra(self, method: str, ddq_lagged: Any, n: int | None) -> list[np.ndarray]:
        """The lagged input of ``scdd_lagged`` (required there, refused elsewhere), checked."""
        needs = method in self._lagged
        if needs and ddq_lagged is None:
            raise ValueError("ddq_lagged: scdd_lagged needs the lagged independent accelerations")
        if not needs and ddq_lagged is not None:
            raise ValueError(f"ddq_lagged: only scdd_lagged takes it, not {method!r}")
        if not needs:
            return []
        if n is None:
            return [_vec(ddq_lagged, self.ni, "ddq_lagged")]
        return [_mat(ddq_lagged, self.ni, "ddq_lagged", n)]

    def forward(self, method: str, q: Any, dq: Any, tau: Any, f_ext: Any = None, backend: str = "c",
                return_forces: bool = False, ddq_lagged: Any = None) -> Any:
        """Tree accelerations (and, with ``return_forces``, the cut forces) by ``method``.

        ``scdd_lagged`` also takes ``ddq_lagged``, the lagged independent accelerations."""
        q, dq, tau = _vec(q, self.nq, "q"), _vec(dq, self.nq, "dq"), _vec(tau, self.nu, "tau")
        fe = None if f_ext is None else _vec(f_ext, self.nf, "f_ext")
        try:
            direct = self._direct.get(method)
        except TypeError:  # not a name at all (a list, ...): refused below with the method's message
            direct = None
        if direct is not None and ddq_lagged is None and backend == "c":  # the hot path, kept thin
            ffi, ddq = self._ffi, np.empty(self.nq)
            fc = np.empty(self.ncut) if return_forces else None
            st = direct(ffi.from_buffer("double[]", q), ffi.from_buffer("double[]", dq),
                        ffi.from_buffer("double[]", tau), ffi.NULL if fe is None else ffi.from_buffer("double[]", fe),
                        ffi.from_buffer("double[]", ddq), ffi.NULL if fc is None else ffi.from_buffer("double[]", fc),
                        self._tls.ptr)
            if st:
                self._raise(self._forward_fn[method], st, {"q": q, "dq": dq, "tau": tau, "f_ext": fe})
            return (ddq, fc) if return_forces else ddq
        fn = self._method(method)
        extra = self._extra(method, ddq_lagged, None)
        if backend == "casadi":
            out = self.symbolic().functions[fn].function(q, dq, tau, np.zeros(self.nf) if fe is None else fe, *extra,
                                                         *([self._par] if self.runtime else []))
            ddq, fc = np.array(out[0]).ravel(), np.array(out[1]).ravel()
            return (ddq, fc) if return_forces else ddq
        if backend != "c":
            raise ValueError(f"backend: expected 'c' or 'casadi', got {backend!r}")
        ddq = np.empty(self.nq)
        fc = np.empty(self.ncut) if return_forces else None
        ffi = self._ffi
        st = self._fn[fn](ffi.from_buffer("double[]", q), ffi.from_buffer("double[]", dq),
                          ffi.from_buffer("double[]", tau), self._p(fe), *[self._p(x) for x in extra],
                          ffi.from_buffer("double[]", ddq), self._p(fc), self._tls.ptr)
        if st:
            self._raise(fn, st, {"q": q, "dq": dq, "tau": tau, "f_ext": fe,
                                 **({"ddq_lagged": extra[0]} if extra else {})})
        return (ddq, fc) if return_forces else ddq

    def forward_batch(self, method: str, Q: Any, dQ: Any, TAU: Any, F_EXT: Any = None,
                      return_forces: bool = False, DDQ_LAGGED: Any = None) -> Any:
        """Accelerations of N states in one C call; rows are states."""
        fn = self._method(method)
        Q = _mat(Q, self.nq, "Q")
        n = Q.shape[0]
        dQ, TAU = _mat(dQ, self.nq, "dQ", n), _mat(TAU, self.nu, "TAU", n)
        FE = None if F_EXT is None else _mat(F_EXT, self.nf, "F_EXT", n)
        extra = self._extra(method, DDQ_LAGGED, n)
        ddq = np.empty((n, self.nq))
        fc = np.empty((n, self.ncut)) if return_forces else None
        failed = self._ffi.new("size_t *")
        st = self._fn[fn + "_batch"](n, self._p(Q), self._p(dQ), self._p(TAU), self._p(FE),
                                     *[self._p(x) for x in extra], self._p(ddq), self._p(fc), self._tls.ptr, failed)
        if st:
            k = int(failed[0])
            self._raise(fn + "_batch", st, {"Q": Q[k], "dQ": dQ[k], "TAU": TAU[k],
                                            "F_EXT": None if FE is None else FE[k],
                                            **({"DDQ_LAGGED": extra[0][k]} if extra else {})}, k)
        return (ddq, fc) if return_forces else ddq

    @property
    def default_method(self) -> str:
        """The method ``simulate`` integrates when given None: kkt where the recipe builds it (it follows motions
        through singular poses), else lda (``codegen.simulator.PREFERRED``)."""
        return str(self.description["sim"]["preferred_method"])

    def simulate(self, method: str | None, q0: Any, dq0: Any, tau: Any, t_end: float, dt: float,
                 integrator: str = _DEF.integrator, record_every: int = 1, baumgarte: Any = "auto",
                 project: Any = "auto", state: str | None = None, lag: str | None = None,
                 lag_max_iter: int = _DEF.lag_max_iter, lag_tol: float = _DEF.lag_tol,
                 lag_relax: float = _DEF.lag_relax, faithful: bool = False, record_forces: bool = False,
                 f_ext: Any = None, progress: Any = None, closure_limit: Any = "auto",
                 max_bytes: Any = None, record_conditioning: bool = False) -> SimulationResult:
        """Integrate from the independent state (q0, dq0) for t_end seconds in fixed steps of dt in C, by
        ``method`` (None: ``default_method``, kkt on the tree state where the recipe builds it).

        ``tau``: a constant vector of drive torques or a table with one row per step (held during the
        step). Records the tree state every ``record_every`` steps (and the cut forces with
        ``record_forces``). Which state each method integrates, the Baumgarte/projection defaults and
        ``faithful`` are described in ``dyncodegen.runtime.simulation``. ``progress(t_done, t_end)``, if given,
        is called between pieces of the run (at most a tenth of it each; the C resumes exactly where it
        stopped). ``closure_limit`` (m; 'auto': 1e-6 on the tree state unless faithful, None: off) stops a
        run whose recorded closure error exceeds it. ``record_conditioning`` also records, at every recorded
        row, the condition estimates of the matrices the integrated method inverts (``conditioning``; the
        lagged SCDD gets lda's) on ``.conditioning``, the partial result of a failed run included.

        The recorded output's size is known before the run: more than ``max_bytes`` (None: the smaller of
        4 GiB and half the available memory) is refused with ValueError; ``simulate_chunks`` runs a
        longer one piece by piece. Ctrl-C stops a run within about a quarter second and raises
        KeyboardInterrupt with the rows recorded so far on ``.partial``. A run that diverges or fails
        raises SimulationError with the step, the time and the rows recorded before it (``.partial``).
        """
        n, every, opt, q0, dq0, table, fe = self._sim_setup(method, q0, dq0, tau, t_end, dt, integrator, record_every,
                                                            baumgarte, project, state, lag, lag_max_iter, lag_tol,
                                                            lag_relax, faithful, f_ext, closure_limit)
        if not isinstance(record_conditioning, bool):
            raise ValueError(f"record_conditioning: expected True or False, got {record_conditioning!r}")
        rows = n // every + 1
        _sim.check_size(rows, _sim.row_bytes(self, opt, record_forces, record_conditioning), max_bytes, "simulate")
        rec = _sim.Recording.allocate(self, rows, record_forces, opt.method == "scdd_lagged", 0, every)
        runner = _sim.Runner(self, opt)
        report, tenth = None, None
        if progress is not None:
            tenth = max(1, -(-n // 10))

            def report(done: int) -> None:
                progress(done * dt, t_end)

        _sim.fill_recording(self, runner, rec, record_conditioning, n, q0, dq0, table, dt, fe, report, tenth)
        res = rec.result(opt, dt, rows)
        if record_conditioning:
            _sim.attach_conditioning(self, res)
        return res

    def simulate_chunks(self, method: str | None, q0: Any, dq0: Any, tau: Any, t_end: float, dt: float,
                        chunk_steps: int, integrator: str = _DEF.integrator, record_every: int = 1,
                        baumgarte: Any = "auto", project: Any = "auto", state: str | None = None,
                        lag: str | None = None, lag_max_iter: int = _DEF.lag_max_iter,
                        lag_tol: float = _DEF.lag_tol, lag_relax: float = _DEF.lag_relax,
                        faithful: bool = False, record_forces: bool = False, f_ext: Any = None,
                        closure_limit: Any = "auto", max_bytes: Any = None,
                        record_conditioning: bool = False) -> Iterator[SimulationResult]:
        """``simulate`` as a generator of pieces of ``chunk_steps`` steps (a multiple of record_every), each
        resuming the last: chunk i holds the records of the steps from i * chunk_steps up to, not
        including, (i + 1) * chunk_steps; the last chunk also holds the final step. Joined, the chunks
        equal one ``simulate`` call exactly. ``max_bytes`` bounds each chunk's output; the arguments are
        checked when the generator is made, before the first chunk is asked for. ``record_conditioning`` as in
        ``simulate``."""
        n, every, opt, q0, dq0, table, fe = self._sim_setup(method, q0, dq0, tau, t_end, dt, integrator, record_every,
                                                            baumgarte, project, state, lag, lag_max_iter, lag_tol,
                                                            lag_relax, faithful, f_ext, closure_limit)
        if isinstance(chunk_steps, bool) or not isinstance(chunk_steps, (int, np.integer)) or chunk_steps < 1:
            raise ValueError(f"chunk_steps: must be a whole number >= 1, got {chunk_steps!r}")
        chunk_steps = int(chunk_steps)
        if every <= n and chunk_steps % every:
            raise ValueError(f"chunk_steps: must be a multiple of record_every = {every}, got {chunk_steps}")
        if not isinstance(record_conditioning, bool):
            raise ValueError(f"record_conditioning: expected True or False, got {record_conditioning!r}")
        per_row = _sim.row_bytes(self, opt, record_forces, record_conditioning)
        _sim.check_size(min(n, chunk_steps) // every + 1, per_row, max_bytes, "simulate_chunks")
        return self._chunks(n, every, opt, q0, dq0, table, fe, dt, chunk_steps, record_forces, record_conditioning)

    def _chunks(self, n: int, every: int, opt: Any, q0: np.ndarray, dq0: np.ndarray, table: np.ndarray,
                fe: np.ndarray | None, dt: float, chunk_steps: int, record_forces: bool,
                record_conditioning: bool = False) -> Iterator[SimulationResult]:
        runner = _sim.Runner(self, opt)
        done = 0
        while done < n:
            k = min(chunk_steps, n - done)
            row0 = -(-done // every)  # the recorded steps in [done, done + k]
            rows = (done + k) // every - row0 + 1
            rec = _sim.Recording.allocate(self, rows, record_forces, opt.method == "scdd_lagged", row0, every)
            _sim.fill_recording(self, runner, rec, record_conditioning, k, q0, dq0, table, dt, fe)
            done += k
            # the row at the chunk's end belongs to the next chunk (computed there as one call would)
            res = rec.result(opt, dt, rows if done == n or done % every else rows - 1)
            if record_conditioning:
                _sim.attach_conditioning(self, res)
            yield res

    def _sim_setup(self, method: str, q0: Any, dq0: Any, tau: Any, t_end: float, dt: float, integrator: str,
                   record_every: Any, baumgarte: Any, project: Any, state: str | None, lag: str | None,
                   lag_max_iter: int, lag_tol: float, lag_relax: float, faithful: bool, f_ext: Any,
                   closure_limit: Any) -> tuple[Any, ...]:
        """Every simulation argument checked, before any work: (steps, record_every, options, q0, dq0,
        torque table, f_ext)."""
        n = _sim.steps(t_end, dt)
        every = _sim.record_every_checked(record_every, n)
        method = self.default_method if method is None else method
        opt = _sim.resolve(self, method, dt, integrator, state, baumgarte, project, lag, lag_max_iter, lag_tol,
                           lag_relax, faithful, closure_limit)
        q0, dq0 = _vec(q0, self.ni, "q0"), _vec(dq0, self.ni, "dq0")
        for name, v in (("q0", q0), ("dq0", dq0)):
            if not np.all(np.isfinite(v)):
                raise ValueError(f"{name}: contains NaN or inf")
        table = _sim.torque_table(tau, n, self.nu)
        fe = None if f_ext is None else _vec(f_ext, self.nf, "f_ext")
        if fe is not None and not np.all(np.isfinite(fe)):
            raise ValueError("f_ext: contains NaN or inf")
        return n, every, opt, q0, dq0, table, fe

    def equilibrium(self, tau: Any, q_guess: Any, f_ext: Any = None, tol: float = 1e-10) -> np.ndarray:
        """Independent coordinates at which the mechanism rests under constant torques ``tau``
        (Newton from ``q_guess``; see ``dyncodegen.runtime.statics.equilibrium``)."""
        from .statics import equilibrium

        return equilibrium(self, tau, q_guess, f_ext=f_ext, tol=tol)

    def ode(self, method: str, tau: Any, f_ext: Any = None) -> Any:
        """A right-hand side f(t, y) for scipy.integrate.solve_ivp, y = [q_ind, dq_ind], over the
        compiled C (assemble, then forward); tau is a constant vector or a function of t."""
        ind = [self.coordinates.index(n) for n in self.independent]
        ni = self.ni

        def f(t: float, y: np.ndarray) -> np.ndarray:
            q, dq = self.assemble(y[:ni], y[ni:])
            u = tau(t) if callable(tau) else tau
            return np.concatenate([y[ni:], self.forward(method, q, dq, u, f_ext)[ind]])

        return f

    def lag_matrix(self, q: Any, dq: Any, tau: Any, f_ext: Any = None) -> np.ndarray:
        """The matrix A of scdd_lagged's affine map from lagged to new independent accelerations,
        out = A in + b (exact: columns are differences of unit inputs). Its spectral radius says
        whether the plain lagged loop converges."""
        ind = [self.coordinates.index(n) for n in self.independent]
        base = self.forward("scdd_lagged", q, dq, tau, f_ext, ddq_lagged=np.zeros(self.ni))[ind]
        cols = [self.forward("scdd_lagged", q, dq, tau, f_ext, ddq_lagged=np.eye(self.ni)[k])[ind] - base
                for k in range(self.ni)]
        return np.array(cols).T

    def inverse(self, q: Any, dq: Any, ddq: Any, f_ext: Any = None, return_residual: bool = False) -> Any:
        """Drive torques producing the (closure-consistent) accelerations ``ddq``.

        Elastic models: tau comes from the actuated rows; ``return_residual`` also returns the
        generalized force the elastic rows would need (zero when ddq came from ``forward``).
        """
        q, dq, ddq = _vec(q, self.nq, "q"), _vec(dq, self.nq, "dq"), _vec(ddq, self.nq, "ddq")
        fe = None if f_ext is None else _vec(f_ext, self.nf, "f_ext")
        tau = np.empty(self.nu)
        args = [self._p(q), self._p(dq), self._p(ddq), self._p(fe), self._p(tau)]
        res = np.empty(self.ne) if self.ne else None
        if self.ne:
            args.append(self._p(res))
        st = self._fn["inverse"](*args, self._tls.ptr)
        if st:
            self._raise("inverse", st, {"q": q, "dq": dq, "ddq": ddq, "f_ext": fe})
        if return_residual:
            return tau, (res if res is not None else np.empty(0))
        return tau

    def standard_parameters(self) -> tuple[list[str], np.ndarray]:
        """The standard parameters' names and the values the recipe gives them: per frame that carries a
        body, mass, first moment m c and inertia about the frame's origin; a point end effector's mass;
        the elastic chains' stiffness and damping entries (docs/parameters.md). The order of Y's columns.
        Values at the bound runtime parameters (``with_parameters``), else the recipe's."""
        names = [s["name"] for s in self.description["standard"]]
        if self.runtime is None:
            return names, np.array([s["value"] for s in self.description["standard"]], dtype=float)
        if self.runtime["mode"] == "standard":
            return names, self._par.copy()
        from ..mechanism.standard import standard_parameters

        return names, np.array([float(v) for v in standard_parameters(self.parts())[1]])

    def regressor(self, q: Any, dq: Any, ddq: Any, f_ext: Any = None) -> tuple[np.ndarray, np.ndarray]:
        """Y (NU + NE rows, NPI columns) and y0 with [tau; r_e] = Y pi + y0 for a closure-consistent
        motion: the drive torques (``actuated`` order), then the elastic rows (``elastic`` order, zero when
        ddq came from ``forward``), linear in the standard parameters pi (``standard_parameters``); y0 is
        the share of the load ``f_ext``."""
        q, dq, ddq = _vec(q, self.nq, "q"), _vec(dq, self.nq, "dq"), _vec(ddq, self.nq, "ddq")
        fe = None if f_ext is None else _vec(f_ext, self.nf, "f_ext")
        nr = self.nu + self.ne
        Y, y0 = np.empty((nr, self.npi)), np.empty(nr)
        st = self._fn["regressor"](self._p(q), self._p(dq), self._p(ddq), self._p(fe), self._p(Y), self._p(y0),
                                   self._tls.ptr)
        if st:
            self._raise("regressor", st, {"q": q, "dq": dq, "ddq": ddq, "f_ext": fe})
        return Y, y0

    def regressor_batch(self, Q: Any, dQ: Any, ddQ: Any, F_EXT: Any = None) -> tuple[np.ndarray, np.ndarray]:
        """``regressor`` of N states in one C call: Y of shape (N, NU + NE, NPI) and y0 of shape (N, NU + NE)."""
        Q = _mat(Q, self.nq, "Q")
        n = Q.shape[0]
        dQ, ddQ = _mat(dQ, self.nq, "dQ", n), _mat(ddQ, self.nq, "ddQ", n)
        FE = None if F_EXT is None else _mat(F_EXT, self.nf, "F_EXT", n)
        nr = self.nu + self.ne
        Y, y0 = np.empty((n, nr, self.npi)), np.empty((n, nr))
        failed = self._ffi.new("size_t *")
        st = self._fn["regressor_batch"](n, self._p(Q), self._p(dQ), self._p(ddQ), self._p(FE), self._p(Y),
                                         self._p(y0), self._tls.ptr, failed)
        if st:
            k = int(failed[0])
            self._raise("regressor_batch", st, {"Q": Q[k], "dQ": dQ[k], "ddQ": ddQ[k],
                                                "F_EXT": None if FE is None else FE[k]}, k)
        return Y, y0

    def base_parameters(self, n_states: int = 200, seed: int = 0, tol: float | None = None) -> Any:
        """The identifiable combinations of the standard parameters (``identification.base``): QR with
        column pivoting of the regressor stacked over ``n_states`` random states; deterministic for a seed."""
        from ..identification import base

        return base.base_parameters(self, n_states, seed, base.RANK_TOL if tol is None else tol)

    def closure_error(self, q: Any) -> float:
        """Largest distance between a chain's cut point and the end effector point."""
        q = _vec(q, self.nq, "q")
        out = np.empty(1)
        st = self._fn["closure_error"](self._p(q), self._p(out), self._tls.ptr)
        if st:
            self._raise("closure_error", st, {"q": q})
        return float(out[0])

    def closure_error_batch(self, Q: Any) -> np.ndarray:
        """closure_error of every row (state) of Q, in one C call."""
        Q = _mat(Q, self.nq, "Q")
        out = np.empty(len(Q))
        failed = self._ffi.new("size_t *")
        st = self._fn["closure_error_batch"](len(Q), self._p(Q), self._p(out), self._tls.ptr, failed)
        if st:
            self._raise("closure_error", st, {"q": Q[int(failed[0])]}, int(failed[0]))
        return out

    def mass_matrix(self, q: Any) -> np.ndarray:
        """The L-D'A mass matrix W' M W on the independent coordinates."""
        q = _vec(q, self.nq, "q")
        out = np.empty(self.ni * self.ni)
        st = self._fn["mass_matrix"](self._p(q), self._p(out), self._tls.ptr)
        if st:
            self._raise("mass_matrix", st, {"q": q})
        return out.reshape(self.ni, self.ni, order="F")

    def conditioning(self, q: Any) -> dict[str, np.ndarray]:
        """The condition estimates that each method compares with COND_MAX at the pose q, whichever method
        runs: ``lda`` of its dependent block of C (one per independent block), ``scdd`` of each chain's
        J_i M_i^-1 J_i', ``kkt`` of C M^-1 C' (docs/singularities.md). A method that inverts nothing here, or
        does not apply, has no entry (a serial arm has none); 1e300 means at or past a rank loss."""
        q = _vec(q, self.nq, "q")
        outs = self._conditioning_outputs()
        bufs = {name: np.empty(size) for name, size in outs}
        if not bufs:
            return bufs
        st = self._fn["conditioning"](self._p(q), *[self._p(b) for b in bufs.values()], self._tls.ptr)
        if st:
            self._raise("conditioning", st, {"q": q})
        return bufs

    def conditioning_batch(self, Q: Any) -> dict[str, np.ndarray]:
        """``conditioning`` of every row (state) of Q in one C call: each entry has one row per state."""
        Q = _mat(Q, self.nq, "Q")
        bufs = {name: np.empty((len(Q), size)) for name, size in self._conditioning_outputs()}
        if not bufs:
            return bufs
        failed = self._ffi.new("size_t *")
        st = self._fn["conditioning_batch"](len(Q), self._p(Q), *[self._p(b) for b in bufs.values()], self._tls.ptr,
                                            failed)
        if st:
            self._raise("conditioning_batch", st, {"Q": Q[int(failed[0])]}, int(failed[0]))
        return bufs

    def _conditioning_outputs(self) -> list[tuple[str, int]]:
        """(name, size) of ``conditioning``'s outputs; none for a serial arm, which inverts nothing."""
        fn = next((f for f in self.description["functions"] if f["name"] == "conditioning"), None)
        return [] if fn is None else [(o["name"], int(o["size"])) for o in fn["outputs"]]

    def energy(self, q: Any, dq: Any) -> tuple[float, float]:
        """Kinetic and potential (gravity plus springs) energy."""
        q, dq = _vec(q, self.nq, "q"), _vec(dq, self.nq, "dq")
        out = np.empty(2)
        st = self._fn["energy"](self._p(q), self._p(dq), self._p(out), self._tls.ptr)
        if st:
            self._raise("energy", st, {"q": q, "dq": dq})
        return float(out[0]), float(out[1])


# Description keys that size a buffer, and the library's answer for each (``<name>_dimensions()``).
SIZED = ("api_version", "nq", "ni", "nu", "nf", "ne", "ncut", "npi", "np", "work_size")


def _description(res: _build.BuildResult, name: str, ffi: Any, lib: Any) -> dict[str, Any]:
    """The model's JSON description, checked against the library's own sizes and symbols:
    CacheError (a broken entry) when they disagree, so no buffer is ever sized from a wrong number."""
    where = res.sources / f"{name}.json"
    try:
        d = json.loads(where.read_text())  # FileNotFoundError too: the entry was removed meanwhile
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise CacheError(f"cache entry {res.directory}: {where.name} is unreadable ({type(exc).__name__})") from None
    dims = ffi.new(f"{name}_dims *")
    if not isinstance(d, dict) or getattr(lib, f"{name}_dimensions")(dims) != 0:
        raise CacheError(f"cache entry {res.directory}: {where.name} is not this model's description")
    for key in SIZED:
        if d.get(key) != getattr(dims, key) or isinstance(d.get(key), bool):
            raise CacheError(f"cache entry {res.directory}: {where.name} says {key} = {d.get(key)!r}, "
                             f"the library {getattr(dims, key)}")
    try:
        for f in d["functions"]:
            for suffix in ("", "_batch"):
                getattr(lib, f"{name}_{f['name']}{suffix}")
    except (KeyError, TypeError, AttributeError) as exc:
        raise CacheError(f"cache entry {res.directory}: {where.name} names functions the library lacks "
                         f"({exc})") from None
    return d
