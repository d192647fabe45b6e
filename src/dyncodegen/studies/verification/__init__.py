"""The chapter's verification experiment (section 5.3) on the elastic FIVE-BAR.

A straight end-effector line p_A -> p_E (quintic time law, then at rest); drive torques from the
*rigid* model's inverse dynamics along it, sampled at each step's start and held over the step;
applied open-loop to the elastic model, started at rest in static equilibrium under the first
torques (no start jolt). Each configured run (method, step, Baumgarte or not) is simulated in C;
the outputs are the chapter's three figures (path, arm forces, closure error), the traces as CSV
and the numbers as summary.md / summary.json.

Runs whose method the compiled simulator does not offer yet are recorded as "not available"; a
run that diverges is recorded with the step and time at which it stopped.

The parts: the scenario (line, timing, steps, recipes, locked-rigid override) is
``studies.scenario``'s; ``experiment`` runs the simulations and computes the numbers, ``figures``
draws them, ``report`` writes traces.csv, summary.json, summary.md and the figures, ``cli`` is
``dyncodegen verify``.
"""

from ..scenario import DTS, P_A, P_E, RECIPE, RIGID_RECIPE, T_MOVE, T_REST, locked_rigid_params
from .cli import main, parser
from .experiment import (
    BAUMGARTE_GAIN,
    CSV_DT,
    EQUILIBRIUM_TOL,
    LAGGED_LOOP,
    LOCKED_TOL,
    METHODS,
    RECORD_DT,
    RunSpec,
    Start,
    Summary,
    Trace,
    planned_runs,
    run,
    summarize,
)
from .figures import CLOSURE_FLOOR, CLOSURE_WINDOW
from .report import markdown, write, write_csv

__all__ = ["BAUMGARTE_GAIN", "CLOSURE_FLOOR", "CLOSURE_WINDOW", "CSV_DT", "DTS", "EQUILIBRIUM_TOL", "LAGGED_LOOP",
           "LOCKED_TOL", "METHODS", "P_A", "P_E", "RECIPE", "RECORD_DT", "RIGID_RECIPE", "T_MOVE", "T_REST", "RunSpec",
           "Start", "Summary", "Trace", "locked_rigid_params", "main", "markdown", "parser", "planned_runs", "run",
           "summarize", "write", "write_csv"]
