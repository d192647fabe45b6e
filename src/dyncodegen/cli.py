"""The ``dyncodegen`` command: list, generate, build, bench, opcount, simulate, excite, identify, verify, lag-study,
cache."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from . import __version__
from .codegen import simulator
from .errors import BuildError, DyncodegenError

if TYPE_CHECKING:
    from .outputs import WriteReport


def _versions() -> str:
    import platform

    parts = [f"dyncodegen {__version__}", f"python {platform.python_version()}"]
    for mod in ("casadi", "numpy", "cffi", "jinja2"):
        try:
            parts.append(f"{mod} {__import__(mod).__version__}")
        except ImportError:
            parts.append(f"{mod} missing")
    try:
        from .codegen.build import compiler

        parts.append(f"cc: {compiler()[1]}")
    except DyncodegenError as exc:
        parts.append(f"cc: {exc}")
    return "\n".join(parts)


def _list(_args: argparse.Namespace) -> int:
    from .errors import RecipeError
    from .recipe import find_recipes, load_recipe

    found = find_recipes()
    for f in found:
        where = f"gen/{f.path.name}" if f.origin == "shipped" else str(f.path)
        try:
            r = load_recipe(f.path)
        except RecipeError as exc:
            print(f"{f.name:20s} (not usable: {exc})  [{where}]")
            continue
        print(f"{f.name:20s} {r.mechanism:10s} {'elastic' if r.elastic else 'rigid  '}  "
              f"methods: {', '.join(r.methods):26s} [{where}]  {r.description}")
    for f in found:
        for hidden in f.shadows:
            print(f"note: {f.path} shadows {hidden} (the first on the search path wins)")
    return 0


def _out_dir(args: argparse.Namespace, name: str) -> Path:
    """The folder --out names (checked, created), by default generated/<recipe> in the current folder
    (never inside the installed package; in the checkout, ``make generate`` refreshes generated/)."""
    from .outputs import ensure_dir

    return ensure_dir(Path(args.out) if args.out else Path.cwd() / "generated" / name, "--out")


def _report_write(report: WriteReport) -> str:
    """What write_model removed or kept, for the summary line."""
    removed, kept = report.removed, report.kept
    parts = [f"removed {len(removed)} stale file{'s' * (len(removed) != 1)} of this model"] if removed else []
    if kept:
        names = ", ".join(p.name for p in kept)
        parts.append(f"kept {len(kept)} stale file{'s' * (len(kept) != 1)} changed since ({names})")
    return ("; " + "; ".join(parts)) if parts else ""


def _generate(args: argparse.Namespace) -> int:
    from .codegen.render import generate
    from .outputs import write_model
    from .recipe import load_recipe

    recipe = load_recipe(args.recipe)
    out = _out_dir(args, recipe.name)
    gen = generate(recipe)
    report = write_model(out, recipe.name, gen.files)
    print(f"{recipe.name}: {len(report.written)} files in {out} ({sum(len(t) for t in gen.files.values()) / 1024:.0f} "
          f"KiB, {gen.seconds:.2f} s){_report_write(report)}")
    return 0


def _build(args: argparse.Namespace) -> int:
    from .codegen.build import build
    from .outputs import write_model
    from .recipe import load_recipe

    recipe = load_recipe(args.recipe)
    out = _out_dir(args, recipe.name)
    res = build(recipe, log=print)
    files = {p.name: p.read_text() for p in sorted(res.sources.iterdir()) if p.is_file()}
    report = write_model(out, recipe.name, files)
    state = ("cache hit" if res.cache_hit
             else f"built (generate {res.generate_seconds:.2f} s, compile {res.compile_seconds:.2f} s)")
    print(f"{recipe.name}: {state}; C in {out}; library in {res.directory}{_report_write(report)}")
    return 0


def _opcount(args: argparse.Namespace) -> int:
    from .recipe import load_recipe, recipe_names
    from .studies import opcount_report as report

    names = args.recipes or recipe_names()
    for n in names:
        load_recipe(n)  # a clear error for an unknown name before the long part
    if args.plot:
        from .extras import require

        require("opcount --plot", "matplotlib")
        _out_file(args.plot)  # checked before every recipe is built
    out = _out_file(args.out) if args.out else None
    if args.timings:
        text = report.timings(names, plot=args.plot)
    else:  # JSON carries the scaling study's ns per state too (it builds those recipes)
        text = report.render(report.collect(names, measure=args.format == "json"), args.format)
    if out is not None:
        from .outputs import write_text

        print(f"wrote {write_text(out, text, '--out')}")
    else:
        print(text, end="")
    return 0


def _out_file(text: str) -> Path:
    """A file --out names, checked before the long part (``outputs.out_file``)."""
    from .outputs import out_file

    return out_file(text, "--out")


def _floats(text: str | None, name: str, n: int) -> list[float] | None:
    """A comma-separated list of n numbers from the command line (None when not given)."""
    if text is None:
        return None
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"--{name}: expected {n} comma-separated numbers, got {text!r}") from None
    if len(vals) != n:
        raise ValueError(f"--{name}: expected {n} comma-separated numbers, got {len(vals)}")
    return vals


def _simulate(args: argparse.Namespace) -> int:
    import time

    import numpy as np

    from .runtime.mechanism import load

    out = _out_file(args.out)
    m = load(args.recipe)
    q0 = _floats(args.q0, "q0", m.ni) or list(m.home)
    dq0 = _floats(args.dq0, "dq0", m.ni) or [0.0] * m.ni
    tau = _floats(args.tau, "tau", m.nu)
    if tau is None:  # the torques that hold the start pose at rest (rigid part)
        q, dq = m.assemble(q0, [0.0] * m.ni)
        tau = list(m.inverse(q, dq, np.zeros(m.nq)))
        print(f"tau (holding the start pose at rest): {', '.join(f'{v:.6g}' for v in tau)}")
    baumgarte: object = "auto"
    if args.baumgarte is not None:
        baumgarte = None if args.baumgarte == "off" else _floats(args.baumgarte, "baumgarte", 2)
    tty = sys.stderr.isatty()

    def progress(done: float, total: float) -> None:
        if tty:
            print(f"\r  t = {done:.4g} / {total:.4g} s", end="", file=sys.stderr, flush=True)

    method = args.method or m.default_method
    t0 = time.perf_counter()
    res = m.simulate(method, q0, dq0, tau, args.t_end, args.dt, integrator=args.integrator,
                     record_every=args.record_every, baumgarte=baumgarte,
                     project={"auto": "auto", "on": True, "off": False}[args.project], lag=args.lag, state=args.state,
                     faithful=args.faithful, record_forces=args.record_forces, progress=progress)
    wall = time.perf_counter() - t0
    if tty:
        print(file=sys.stderr)
    extra = {k: v for k, v in (("f_cut", res.f_cut), ("lag_passes", res.lag_passes),
                               ("lag_change", res.lag_change)) if v is not None}
    from .outputs import write_with

    # written to exactly the path given (np.savez would add .npz to a name without it)
    write_with(out, lambda fh: np.savez(fh, t=res.t, q=res.q, dq=res.dq, closure_error=res.closure_error,
                                        coordinates=np.array(m.coordinates), method=method,
                                        options=json.dumps(res.options), **extra), "--out")
    n = len(res.t)
    def show(v: object) -> str:
        return f"({', '.join(f'{x:.6g}' for x in v)})" if isinstance(v, tuple) else str(v)

    shown = ("state", "integrator", "baumgarte", "project") + (("lag",) if method == "scdd_lagged" else ())
    opts = ", ".join(f"{k} {show(v)}" for k, v in res.options.items() if k in shown)
    print(f"{m.name}: {int(round(args.t_end / args.dt))} steps of {args.dt:g} s by {method} ({opts}) in "
          f"{wall:.3f} s ({args.t_end / wall:.0f}x real time); largest closure error {res.closure_error.max():.2e} m; "
          f"{n} records in {out}")
    for line in near_singular(m, res.t, res.q):
        print(line)
    return 0


NEAR_SINGULAR = 1e6  # a condition estimate above this is reported by ``dyncodegen simulate``


def near_singular(m: Any, t: Any, q: Any) -> list[str]:
    """One line per method whose condition estimate (``Mechanism.conditioning``) passed NEAR_SINGULAR at a
    recorded state: when first, the largest, and the kind of singularity its matrix marks."""
    import numpy as np

    if not len(t):
        return []
    lines = []
    for key, est in m.conditioning_batch(q).items():
        worst = est.max(axis=1)
        if worst.max() < NEAR_SINGULAR:
            continue
        first = int(np.argmax(worst >= NEAR_SINGULAR))
        peak = int(np.argmax(worst))
        built = "" if key in m.methods else f" ({key} is not built for {m.name}; what it would invert)"
        lines.append(f"near a singular pose: {key}'s condition estimate passed {NEAR_SINGULAR:.0e} at "
                     f"t = {t[first]:.6g} s (largest {worst.max():.3g} at t = {t[peak]:.6g} s){built}: "
                     f"{_kind(m, key)}")
    return lines


def _kind(m: Any, key: str) -> str:
    """What a large estimate of ``key``'s matrix means on this mechanism (docs/singularities.md)."""
    if key == "kkt":
        return "the closure Jacobian is losing rank (no method passes there)"
    drives = all(n in m.actuated for n in m.independent if n not in m.elastic)
    if key == "lda" and drives:
        return "a parallel singularity (the passive joints lose their hold on the end effector)"
    return "a chain folding or stretching (a serial singularity of that chain)"


def _excite(args: argparse.Namespace) -> int:
    import time

    from .identification import excitation, files
    from .runtime.mechanism import load

    out = _out_file(args.out)
    try:  # what can be checked before the search
        excitation.check_sampling(args.period, args.harmonics, args.dt)
        if args.periods < 1 or args.iterations < 1 or args.seed < 0:
            raise ValueError(f"periods, iterations, seed: expected >= 1, >= 1, >= 0, got {args.periods}, "
                             f"{args.iterations}, {args.seed}")
    except ValueError as exc:
        names, _, why = str(exc).partition(": ")
        raise ValueError(", ".join(f"--{n.strip()}" for n in names.split(",")) + f": {why}") from None
    m = load(args.recipe)
    t0 = time.perf_counter()
    exc = excitation.optimise(m, harmonics=args.harmonics, period=args.period, cond_max=args.cond_max,
                              iterations=args.iterations, seed=args.seed, progress=print)
    samples = excitation.torques(m, exc.trajectory, args.dt, args.periods)
    files.write(out, m, exc, samples, args.dt)
    print(f"{m.name}: {args.harmonics} harmonics over {args.period:g} s, cond of the base regressor {exc.cond:.4g}, "
          f"largest pose condition {exc.cond_pose:.4g} (bound {exc.cond_max:.4g}); {len(samples['t'])} samples "
          f"every {args.dt:g} s with their torques in {out} ({time.perf_counter() - t0:.1f} s)")
    return 0


def _identify(args: argparse.Namespace) -> int:
    from .identification import files
    from .identification.estimate import identify
    from .runtime.mechanism import load

    data = files.read(args.data, positions_only=args.positions_only)
    m = load(args.recipe)
    files.check_columns(args.data, data.pop("columns"), m)
    res = identify(m, **data, holdout=args.holdout, window=args.window,
                   **({} if args.polyorder is None else {"polyorder": args.polyorder}))
    print(res.table())
    if args.consistent:
        c = res.consistent()
        names = res.standard_names
        print(f"consistent standard parameters ({'every frame a body' if c.holds else 'NOT consistent'}; smallest "
              f"pseudo-inertia eigenvalue {c.min_eigenvalue.min() if len(c.min_eigenvalue) else float('nan'):.3g})")
        for n, v in zip(names, c.values, strict=True):
            print(f"  {n:<24} {v:>14.7g}")
    return 0


def _seed2(args: argparse.Namespace) -> int:
    from .progress import Progress
    from .runtime.mechanism import load
    from .studies.seed2 import report

    try:
        noise = tuple(float(x) for x in args.noise.split(","))
    except ValueError:
        raise ValueError(f"--noise: expected comma-separated numbers (rad or m), got {args.noise!r}") from None
    opts = report.Options(method=args.method, noise=noise, samples=args.samples, epochs=args.epochs,
                          seconds=args.seconds, control_seconds=args.control_seconds, seed=args.seed,
                          figures=not args.no_figures)
    report.check_options(opts)
    if opts.figures:
        from .extras import require

        require("seed2's figures", "matplotlib")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out: {out} exists and is not a folder")
    m = load(args.recipe)
    with Progress("seed2") as bar:
        def log(text: str) -> None:
            bar.clear()
            print(text, flush=True)

        report.run(m, out, opts, log=log, progress=lambda what: bar.update(0, what))
    return 0


def _cache(args: argparse.Namespace) -> int:
    from .codegen.build import cache_root, clear_cache

    if args.action == "clear":
        removed, busy = clear_cache()
        kept = f"; kept {busy} that a running build holds" if busy else ""
        print(f"removed {removed} cached builds from {cache_root()}{kept}")
    else:
        print(cache_root())
    return 0


def _bench(args: argparse.Namespace) -> int:
    from .extras import require
    from .recipe import recipe_names
    from .studies.bench import run, summary

    if args.recipe == "all":
        require("bench all", "pinocchio")
        return summary(recipe_names(), n_batch=min(args.n, 2000), repeats=args.repeats)
    if args.recipe == "regressor":
        from .studies.regbench import run as reg_run

        return reg_run(n=min(args.n, 100_000), repeats=args.repeats)
    if args.recipe == "simulate":
        require("bench simulate", "mujoco", "pinocchio")
        from .studies.simbench import run as sim_run

        sim_run(repeats=args.repeats)
        return 0
    return run(args.recipe, n_batch=args.n, repeats=args.repeats)


def parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for tests and docs)."""
    p = argparse.ArgumentParser(prog="dyncodegen", description="Generate, compile and run C for the direct "
                                "dynamics of parallel manipulators.")
    p.add_argument("--version", action="store_true", help="print the versions of dyncodegen, its dependencies "
                   "and the C compiler")
    p.add_argument("--debug", action="store_true", help="show the Python traceback of an error")
    sub = p.add_subparsers(dest="command", required=True)
    recipes = argparse.ArgumentParser(add_help=False)
    recipes.add_argument("--recipes", action="append", metavar="DIR", default=[], dest="recipe_dirs",
                         help="a folder of your own recipes, searched before the shipped ones (repeatable; "
                         "also $DYNCODEGEN_RECIPES, colon-separated)")
    s = sub.add_parser("list", parents=[recipes], help="list the recipes: yours (--recipes, $DYNCODEGEN_RECIPES) "
                       "and the shipped ones, with where each comes from")
    s.set_defaults(func=_list)
    s = sub.add_parser("generate", parents=[recipes], help="generate C for a recipe into ./generated/RECIPE "
                       "(or --out)")
    s.add_argument("recipe", help="recipe name (on the search path) or path to a recipe TOML")
    s.add_argument("--out", help="output folder (default: ./generated/<recipe>)")
    s.set_defaults(func=_generate)
    s = sub.add_parser("build", parents=[recipes], help="generate and compile a recipe (reuses the cache when "
                       "nothing changed)")
    s.add_argument("recipe", help="recipe name (on the search path) or path to a recipe TOML")
    s.add_argument("--out", help="where to put the C (default: ./generated/<recipe>)")
    s.set_defaults(func=_build)
    s = sub.add_parser("bench", parents=[recipes], help="time forward dynamics against Pinocchio and CasADi")
    s.add_argument("recipe", nargs="?", default="fivebar",
                   help="a recipe, 'all' for a one-line summary of each, 'simulate' for the simulation benchmark "
                   "(rigid five-bar: ours against MuJoCo and a Python RK4 loop around Pinocchio), or 'regressor' "
                   "(the closed-loop regressor against Pinocchio's tree regressor, and identification times)")
    s.add_argument("-n", type=int, default=10000, help="states in the batch (default 10000)")
    s.add_argument("--repeats", type=int, default=7, help="repetitions; medians are reported (default 7)")
    s.set_defaults(func=_bench)
    s = sub.add_parser("opcount", parents=[recipes], help="operation counts: the chapter's Tables 1 and 2, "
                       "for every recipe")
    s.add_argument("recipes", nargs="*", help="recipes to count (default: every recipe on the search path)")
    s.add_argument("--format", choices=["markdown", "csv", "json"], default="markdown")
    s.add_argument("--out", help="write to this file instead of standard output")
    s.add_argument("--timings", action="store_true",
                   help="instead: C size, generation and compile time and ns per state (builds every recipe)")
    s.add_argument("--plot", help="with --timings: write the scaling study's PNG plot here")
    s.set_defaults(func=_opcount)
    _simulate_parser(sub.add_parser("simulate", parents=[recipes], help="fixed-step simulation in C, written to "
                                    "an .npz file"))
    _identification_parsers(sub, recipes)
    # Listed for --help; main() hands their arguments to the modules' own parsers.
    sub.add_parser("verify", help="the chapter's verification experiment on the elastic five-bar "
                   "(figures, CSV, summary); see dyncodegen verify --help", add_help=False)
    sub.add_parser("lag-study", help="how the lagged SCDD's loop closings behave in simulation; "
                   "see dyncodegen lag-study --help", add_help=False)
    s = sub.add_parser("cache", help="show or clear the build cache ($DYNCODEGEN_CACHE)")
    s.add_argument("action", choices=["clear", "path"])
    s.set_defaults(func=_cache)
    return p


def _identification_parsers(sub: argparse._SubParsersAction, recipes: argparse.ArgumentParser) -> None:
    """``excite`` and ``identify`` (docs/identification.md)."""
    s = sub.add_parser("excite", parents=[recipes], help="an excitation trajectory for identification (Fourier "
                       "series optimised for the regressor's condition) and its torques, to an .npz file")
    s.add_argument("recipe", help="a recipe name or a path to a TOML file (rigid recipes)")
    s.add_argument("--out", required=True, help="the .npz file (t, q_ind, dq_ind, ddq_ind, tau, the series)")
    s.add_argument("--harmonics", type=int, default=3, help="harmonics per coordinate (default 3)")
    s.add_argument("--period", type=float, default=4.0, help="period in s (default 4)")
    s.add_argument("--dt", type=float, default=1e-3, help="sample step in s (default 1e-3)")
    s.add_argument("--periods", type=int, default=1, help="periods sampled (default 1)")
    s.add_argument("--cond-max", type=float, help="largest condition estimate allowed on the way (default: 10 "
                   "times the home pose's)")
    s.add_argument("--iterations", type=int, default=600, help="objective evaluations of the search (default 600)")
    s.add_argument("--seed", type=int, default=0, help="the search's seed (default 0)")
    s.set_defaults(func=_excite)
    s = sub.add_parser("identify", parents=[recipes], help="least-squares identification of the base parameters "
                       "from samples of motion and torques (.npz)")
    s.add_argument("recipe", help="a recipe name or a path to a TOML file")
    s.add_argument("--data", required=True, help="an .npz file with q_ind and tau, and dq_ind, ddq_ind or dt "
                   "(as `dyncodegen excite` writes)")
    s.add_argument("--positions-only", action="store_true", help="ignore the file's rates: differentiate q_ind")
    s.add_argument("--window", type=int, help="samples in the Savitzky-Golay window (odd; default: 0.2 s)")
    s.add_argument("--polyorder", type=int, help="degree of the Savitzky-Golay fit (default 4; 2 with --window 5 "
                   "is the second seed's parabola)")
    s.add_argument("--holdout", type=float, default=0.2, help="fraction of samples held out to validate (default 0.2)")
    s.add_argument("--consistent", action="store_true", help="also print the physically consistent standard "
                   "parameters")
    s.set_defaults(func=_identify)
    s = sub.add_parser("seed2", parents=[recipes], help="the second seed's experiments (arm2, pantograph): its "
                       "method (differentiation, ANFIS, extraction of A and H) and the regressor route, a "
                       "computed-torque controller; CSV, figures and summary.md into --out")
    s.add_argument("recipe", help="arm2 or pantograph (or a recipe of the same mechanism)")
    s.add_argument("--method", default="both", choices=("anfis", "regressor", "both"), help="default both")
    s.add_argument("--noise", default="0,1e-5,1e-4", help="position-noise levels, comma-separated (rad or m; "
                   "default 0,1e-5,1e-4)")
    s.add_argument("--samples", type=int, default=4096, help="random states (the seed's 4096), and samples per "
                   "noise level")
    s.add_argument("--epochs", type=int, default=40, help="ANFIS training epochs per joint (default 40)")
    s.add_argument("--seconds", type=float, default=20.0, help="simulated time series in s (default 20)")
    s.add_argument("--control-seconds", type=float, default=4.0, help="tracking run in s (default 4)")
    s.add_argument("--seed", type=int, default=0, help="seed of the data (default 0); training draws nothing")
    s.add_argument("--no-figures", action="store_true", help="CSV and summary only (no matplotlib needed)")
    s.add_argument("--out", required=True, help="the folder to write into (made if missing)")
    s.set_defaults(func=_seed2)


def _simulate_parser(s: argparse.ArgumentParser) -> None:
    """The options of ``simulate``: the simulator's choices and defaults (``codegen.simulator``)."""
    s.add_argument("recipe", help="recipe name (on the search path) or path to a recipe TOML")
    s.add_argument("--method", choices=simulator.METHODS,
                   help="default: kkt where the recipe builds it (it follows motions through singular poses), "
                   "else lda")
    s.add_argument("--state", choices=simulator.STATES, help="what to integrate (default: the independent "
                   "coordinates for lda and IMEX, the tree for scdd, scdd_lagged and kkt)")
    s.add_argument("--t-end", type=float, required=True, help="duration in s")
    s.add_argument("--dt", type=float, required=True, help="step in s")
    s.add_argument("--integrator", default=simulator.DEFAULTS.integrator, choices=simulator.INTEGRATORS,
                   help=f"default {simulator.DEFAULTS.integrator}")
    s.add_argument("--q0", help="independent start coordinates, comma-separated (default: the home pose)")
    s.add_argument("--dq0", help="independent start rates, comma-separated (default: at rest)")
    s.add_argument("--tau", help="constant drive torques, comma-separated (default: those holding the start pose)")
    s.add_argument("--baumgarte", help="'off', or alpha,beta in 1/s (default: scdd and kkt on the tree are stabilised "
                   f"with alpha = beta = {simulator.BAUMGARTE_RATE}/dt)")
    s.add_argument("--project", choices=["auto", "on", "off"], default="auto",
                   help="re-assemble the tree after every step (default: on for scdd_lagged only)")
    s.add_argument("--lag", choices=simulator.LAG_MODES, help="how scdd_lagged closes its loop (default "
                   f"{simulator.DEFAULTS.lag}; the chapter's: {simulator.FAITHFUL_LAG})")
    s.add_argument("--faithful", action="store_true",
                   help="the chapter's behaviour: no Baumgarte, no projection, previous-step lag")
    s.add_argument("--record-every", type=int, default=1, help="record every k steps (default 1)")
    s.add_argument("--record-forces", action="store_true", help="also record the cut forces (f_cut)")
    s.add_argument("--out", required=True, help="the .npz file (t, q, dq, closure_error, coordinates, options, ...)")
    s.set_defaults(func=_simulate)


def _delegate(command: str, rest: list[str], debug: bool) -> int:
    """``verify`` and ``lag-study`` parse their own arguments."""
    from .studies import lagstudy
    from .studies import verification as verify

    if command == "verify":
        return int(verify.main(rest, debug=debug) or 0)
    return int(lagstudy.main(rest) or 0)


def _one_line(text: str) -> str:
    return " ".join(text.split())


def main(argv: list[str] | None = None) -> int:
    """Entry point: one line of reason and exit code 1 on an error (with ``--debug``, the traceback
    instead); 130 on Ctrl-C; argparse's usage errors exit 2."""
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]
    if argv[:1] == ["--version"]:
        print(_versions())
        return 0
    command = argv[0] if argv and not argv[0].startswith("-") else "dyncodegen"
    try:
        if argv[:1] in (["verify"], ["lag-study"]):  # own parsers: the experiment modules
            return _delegate(argv[0], argv[1:], debug)
        args = parser().parse_args(argv)
        from .recipe import add_search_dirs

        add_search_dirs(getattr(args, "recipe_dirs", []))
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        if debug:
            raise
        print(f"dyncodegen {command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (`dyncodegen list | head -1`): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except BuildError as exc:  # one line of reason; a compiler's own output stays below it
        if debug:
            raise
        text = str(exc) if exc.__class__ is BuildError else _one_line(str(exc))
        print(f"dyncodegen {command}: error: {text}", file=sys.stderr)
        return 1
    except (DyncodegenError, ValueError, OSError, OverflowError, MemoryError, RecursionError) as exc:
        if debug:
            raise
        text = exc.strerror + (f": {exc.filename}" if exc.filename else "") if (
            isinstance(exc, OSError) and not isinstance(exc, DyncodegenError) and exc.strerror) else str(exc)
        print(f"dyncodegen {command}: error: {_one_line(text) or type(exc).__name__}", file=sys.stderr)
        return 1
    except Exception as exc:  # a bug of ours: still one line, with the way to the traceback
        if debug:
            raise
        print(f"dyncodegen {command}: internal error: {type(exc).__name__}: {_one_line(str(exc))} (run with "
              "--debug for the traceback, and please report it)", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
