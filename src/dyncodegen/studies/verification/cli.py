"""``dyncodegen verify`` (and ``python -m dyncodegen.studies.verification``): the experiment from the
command line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from ...errors import DyncodegenError
from ..scenario import DTS, P_A, P_E, RECIPE, T_MOVE, T_REST
from .experiment import METHODS, run


def parser() -> argparse.ArgumentParser:
    """``dyncodegen verify [recipe] --out DIR [--dt DT ...] [--p-a X Y] [--p-e X Y] [--t-move T] [--t-rest T]``."""
    p = argparse.ArgumentParser(prog="dyncodegen verify", description="The chapter's verification experiment "
                                "(section 5.3): rigid-model torques applied to the elastic five-bar.")
    p.add_argument("recipe", nargs="?", default=RECIPE, help=f"elastic five-bar recipe (default {RECIPE})")
    p.add_argument("--out", required=True, type=Path, help="output directory (figures, traces.csv, summaries)")
    p.add_argument("--recipes", action="append", metavar="DIR", default=[], dest="recipe_dirs",
                   help="a folder of your own recipes, searched before the shipped ones (repeatable)")
    p.add_argument("--dt", action="append", type=float,
                   help=f"step size in s, repeatable (default {' '.join(map(str, DTS))})")
    p.add_argument("--p-a", nargs=2, type=float, default=P_A, metavar=("X", "Y"),
                   help=f"start point in m (default {P_A})")
    p.add_argument("--p-e", nargs=2, type=float, default=P_E, metavar=("X", "Y"),
                   help=f"end point in m (default {P_E})")
    p.add_argument("--t-move", type=float, default=T_MOVE, help=f"duration of the move in s (default {T_MOVE})")
    p.add_argument("--t-rest", type=float, default=T_REST, help=f"time at rest after the move in s (default {T_REST})")
    p.add_argument("--method", action="append", choices=METHODS, help="method, repeatable (default: all)")
    return p


def main(argv: Sequence[str] | None = None, debug: bool = False) -> int:
    """Run the experiment from the command line; 0 on success, 2 on a refused input (``debug``: raise it)."""
    a = parser().parse_args(argv)
    try:
        from ...extras import require
        from ...outputs import ensure_dir
        from ...recipe import add_search_dirs

        add_search_dirs(a.recipe_dirs)
        require("dyncodegen verify (its figures)", "matplotlib")  # before the 20 s of simulation
        ensure_dir(a.out, "--out")
        run(a.recipe, a.out, tuple(a.p_a), tuple(a.p_e), a.t_move, a.t_rest, tuple(a.dt) if a.dt else DTS,
            tuple(a.method) if a.method else METHODS)
    except (DyncodegenError, ValueError) as exc:
        if debug:
            raise
        print(f"dyncodegen verify: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    return 0
