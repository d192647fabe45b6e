"""The generated C simulator's choices and defaults, defined once.

The templates receive them through the description (``describe``: the enumerations' values are
part of the C API, so the order of each tuple is fixed), the runtime converts names to those values
and takes its defaults from here, and the CLI offers the same names as its ``choices``. The C's
``<name>_sim_options_default`` and Python's ``Mechanism.simulate`` therefore agree.

What depends on the method (which state it integrates, Baumgarte gains, projection) is decided in
``dyncodegen.runtime.simulation.resolve``, from the definitions here.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

METHODS = ("lda", "scdd", "scdd_lagged", "kkt")  # the methods a simulator can integrate, in C enumeration order
STATES = ("independent", "tree")
INTEGRATORS = ("rk4", "imex_euler")
LAG_MODES = ("previous", "fixed_point", "relaxed", "newton")
# The states each method and each integrator may run on. lda on the tree would integrate coordinates
# its closure ties together (its own run never drifts, so there is nothing to gain); IMEX Euler's implicit
# springs are those on the independent coordinates.
METHOD_STATES = {"lda": ("independent",), "scdd": STATES, "scdd_lagged": STATES, "kkt": STATES}
INTEGRATOR_STATES = {"rk4": STATES, "imex_euler": ("independent",)}
FAITHFUL_LAG = "previous"  # the chapter's lagged loop: the previous evaluation's accelerations

# The largest estimate of kkt's C M^-1 C' that its Baumgarte-stabilised variant (what the simulator integrates
# on the tree state) accepts, emitted as <NAME>_RANK_MAX: near a rank loss of C, assembly branches meet and
# which one a motion takes is no longer decided by the state to working accuracy, although each solve still
# is. A symmetric five-bar release passed its spread pose at 3.5e5 and ended 4.5 rad from the reference; the
# regular motions measured stay below 120 (docs/singularities.md).
RANK_MAX = 1e5

# Baumgarte's alpha = beta = BAUMGARTE_RATE / dt: the closure error's own dynamics then has a
# double pole at -BAUMGARTE_RATE / dt, far inside RK4's stability region (-2.78 / dt) at any step.
# Measured on the five-bars (docs/simulation.md): larger gains hold a truncation-driven drift
# tighter but amplify the RK4 stages' own off-closure excursions (error ~ gain^2 where the faithful
# drift is at rounding level), and they cost velocity accuracy, about as gain^3 (tests/c/main.c runs:
# dq error 9e-13 at 0.02/dt, 1.2e-11 at 0.05/dt, 8e-10 at 0.2/dt). 0.02 keeps the closure below
# 2e-13 m at dt = 1e-4 and 2e-4 and the velocities within about 1e-12 of lda's.
BAUMGARTE_RATE = 0.02


# The options a resumable state is saved with, as <name>_simulate.c stores them (one double each); a
# resumed call must give the same.
SAVED_OPTIONS = ("method", "state", "integrator", "baumgarte[0]", "baumgarte[1]", "project", "lag",
                 "lag_max_iter", "lag_tol", "lag_relax")


@dataclass(frozen=True)
class Defaults:
    """The options a run gets when the caller names none (C and Python alike)."""

    integrator: str = "rk4"
    lag: str = "newton"  # affine-exact closing of the lagged loop (faithful runs: FAITHFUL_LAG)
    lag_max_iter: int = 50  # passes allowed per evaluation (fixed point, relaxed)
    lag_tol: float = 1e-12  # relative change at which the iteration stops
    lag_relax: float = 0.5  # w of the relaxed iteration


DEFAULTS = Defaults()


def default_state(method: str, integrator: str) -> str:
    """The state a method integrates unless told: lda and the IMEX integrator the independent
    coordinates; scdd, scdd_lagged and kkt the tree (chains as separate states, as the chapter does)."""
    return "independent" if method == "lda" or integrator == "imex_euler" else "tree"


def work_layout(nq: int, ni: int, start: int) -> dict[str, Any]:
    """The simulator's pieces of its work array, after the functions' own ``start`` doubles: each
    piece's name (that of its pointer in <name>_simulate.c), size, offset into work and what it holds,
    and the total (``size``, <NAME>_SIMULATE_WORK_SIZE). The template emits the offsets as macros, so
    the C carves nothing by arithmetic of its own. State-sized pieces take the larger state, the tree's."""
    ny = 2 * nq
    pieces = [
        ("y", ny, "the state: [q_ind, dq_ind] or the tree's [q, dq]"),
        ("k1", ny, "RK4's stage rates (k1: the IMEX step's too)"),
        ("k2", ny, ""), ("k3", ny, ""), ("k4", ny, ""),
        ("yt", ny, "a stage's state; the projection's q_ind, dq_ind"),
        ("q", nq, "tree state and accelerations, last evaluation"),
        ("dq", nq, ""), ("ddq", nq, ""),
        ("lag", ni, "scdd_lagged: the lagged independent accelerations"),
        ("lag_x", ni, "scdd_lagged: a pass's input"),
        ("lag_base", ni, "scdd_lagged: the last pass's output g(x)"),
        ("lag_a", ni * ni, "scdd_lagged, Newton: the matrix I - A"),
        ("lag_rhs", ni, "scdd_lagged, Newton: g(lag + e_j); rhs, then x"),
        ("K", ni * ni, "IMEX: stiffness on the independent coordinates"),
        ("D", ni * ni, "IMEX: damping on them"),
        ("Mc", ni * ni, "IMEX: mass matrix, then the step's matrix"),
        ("rhs", ni, "IMEX: right-hand side, then the change of dq_ind"),
        ("lag_keep", ni, "the lagged input, kept over the last record"),
        ("mark", 1, "the SIM_MARK value: there is a state to resume from"),
        ("options", len(SAVED_OPTIONS), "the options that state belongs to"),
        ("sn0", nq, "sin of q at the step's start (the stages' base)"),
        ("cs0", nq, "cos of q there"),
        ("y0", nq, "the q they belong to"),
        ("trig_n", 1, "steps the run has taken (libm every TRIG_SYNC-th)"),
    ]
    out, offset = [], start
    for name, size, doc in pieces:
        out.append({"name": name, "size": size, "offset": offset, "doc": doc})
        offset += size
    return {"pieces": out, "size": offset}


# The method ``Mechanism.simulate`` and ``dyncodegen simulate`` integrate when told none: the first of these
# the recipe builds. kkt on the tree state follows motions through folded chains and parallel singularities,
# where lda and scdd stop, and agrees with them to rounding elsewhere (docs/singularities.md); lda is the
# fallback, since it applies to every mechanism.
PREFERRED = ("kkt", "lda", "scdd", "scdd_lagged")


def preferred_method(methods: list[str], standard: bool = False) -> str | None:
    """The default method of a simulation of a model built with ``methods`` (PREFERRED). With runtime standard
    parameters (``standard``), a link may be massless, which makes its chain's mass matrix singular for kkt
    (and scdd) while lda's projected one stays regular: lda is the default there."""
    order = ("lda", "kkt", "scdd", "scdd_lagged") if standard else PREFERRED
    return next((m for m in order if m in methods), None)


def description(methods: list[str], standard: bool = False) -> dict[str, Any]:
    """What the templates and the runtime read about the simulator of a model generated with
    ``methods`` (``description["sim"]``). ``default_method`` is what the C's sim_options_default sets: the first
    of METHODS it can integrate, with its default state (the C cannot pick Baumgarte gains, which depend on
    the step); ``preferred_method`` is what Python and the CLI integrate when told none."""
    first = next((m for m in METHODS if m in methods), None)
    return {"default_method": first, "default_state": first and default_state(first, DEFAULTS.integrator),
            "preferred_method": preferred_method(methods, standard),
            "methods": list(METHODS), "states": list(STATES), "integrators": list(INTEGRATORS),
            "lag_modes": list(LAG_MODES),
            "method_states": {m: list(v) for m, v in METHOD_STATES.items()},
            "integrator_states": {i: list(v) for i, v in INTEGRATOR_STATES.items()},
            "defaults": asdict(DEFAULTS), "baumgarte_rate": BAUMGARTE_RATE,
            "saved_options": list(SAVED_OPTIONS)}
