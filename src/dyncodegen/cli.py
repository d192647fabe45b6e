"""The ``dyncodegen`` command: list, generate, build, bench, cache."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import __version__
from .errors import DyncodegenError


def _versions() -> str:
    import platform

    parts = [f"dyncodegen {__version__}", f"python {platform.python_version()}"]
    for mod in ("casadi", "numpy", "cffi", "jinja2"):
        try:
            parts.append(f"{mod} {__import__(mod).__version__}")
        except ImportError:
            parts.append(f"{mod} missing")
    try:
        from .build import compiler

        parts.append(f"cc: {compiler()[1]}")
    except DyncodegenError as exc:
        parts.append(f"cc: {exc}")
    return "\n".join(parts)


def _list(_args: argparse.Namespace) -> int:
    from .recipe import load_recipe, recipe_names

    for name in recipe_names():
        r = load_recipe(name)
        print(f"{name:20s} {r.mechanism:10s} {'elastic' if r.elastic else 'rigid  '}  "
              f"methods: {', '.join(r.methods):14s} {r.description}")
    return 0


def _generate(args: argparse.Namespace) -> int:
    from .codegen import generate
    from .recipe import REPO, load_recipe

    recipe = load_recipe(args.variant)
    out = Path(args.out) if args.out else REPO / "generated" / recipe.name
    gen = generate(recipe)
    paths = gen.write(out)
    print(f"{recipe.name}: {len(paths)} files in {out} ({sum(len(t) for t in gen.files.values()) / 1024:.0f} KiB, "
          f"{gen.seconds:.2f} s)")
    return 0


def _build(args: argparse.Namespace) -> int:
    import shutil

    from .build import build
    from .recipe import REPO, load_recipe

    recipe = load_recipe(args.variant)
    res = build(recipe, log=print)
    out = Path(args.out) if args.out else REPO / "generated" / recipe.name
    out.mkdir(parents=True, exist_ok=True)
    for src in sorted(res.sources.iterdir()):
        dst = out / src.name
        if not dst.exists() or dst.read_bytes() != src.read_bytes():
            shutil.copyfile(src, dst)
    state = ("cache hit" if res.cache_hit
             else f"built (generate {res.generate_seconds:.2f} s, compile {res.compile_seconds:.2f} s)")
    print(f"{recipe.name}: {state}; C in {out}; library in {res.directory}")
    return 0


def _opcount(args: argparse.Namespace) -> int:
    from . import report
    from .recipe import load_recipe, recipe_names

    names = args.recipes or recipe_names()
    for n in names:
        load_recipe(n)  # a clear error for an unknown name before the long part
    if args.timings:
        text = report.timings(names, plot=args.plot)
    else:  # JSON carries the scaling study's ns per state too (it builds those variants)
        text = report.render(report.collect(names, measure=args.format == "json"), args.format)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(text)
        print(f"wrote {args.out}")
    else:
        print(text, end="")
    return 0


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

    from .runtime import load

    m = load(args.variant)
    q0 = _floats(args.q0, "q0", m.ni) or list(m.home)
    dq0 = _floats(args.dq0, "dq0", m.ni) or [0.0] * m.ni
    tau = _floats(args.tau, "tau", m.nu)
    if tau is None:  # the torques that hold the start pose at rest (rigid part)
        q, dq = m.assemble(q0, [0.0] * m.ni)
        tau = list(m.inverse(q, dq, np.zeros(m.nq)))
        print(f"tau (holding the start pose at rest): {', '.join(f'{v:.6g}' for v in tau)}")
    n = int(round(args.t_end / args.dt))
    chunks = max(1, min(10, n // max(1, args.record_every)))
    per = -(-n // chunks)
    per += (-per) % args.record_every  # chunk boundaries fall on recorded steps
    ind = [m.coordinates.index(c) for c in m.independent]
    ts, qs, dqs, errs = [], [], [], []
    done, t0 = 0, time.perf_counter()
    while done < n:
        steps = min(per, n - done)
        res = m.simulate(args.method, q0, dq0, tau, steps * args.dt, args.dt, record_every=args.record_every)
        keep = slice(0 if done == 0 else 1, None)
        ts.append(res.t[keep] + done * args.dt)
        qs.append(res.q[keep])
        dqs.append(res.dq[keep])
        errs.append(res.closure_error[keep])
        q0, dq0 = list(res.q[-1, ind]), list(res.dq[-1, ind])
        done += steps
        if sys.stderr.isatty():
            print(f"\r  t = {done * args.dt:.4g} / {args.t_end:.4g} s", end="", file=sys.stderr, flush=True)
    wall = time.perf_counter() - t0
    if sys.stderr.isatty():
        print(file=sys.stderr)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez(out, t=np.concatenate(ts), q=np.concatenate(qs), dq=np.concatenate(dqs),
             closure_error=np.concatenate(errs), coordinates=np.array(m.coordinates), method=args.method)
    print(f"{m.name}: {n} steps of {args.dt:g} s by {args.method} in {wall:.3f} s "
          f"({args.t_end / wall:.0f}x real time); {sum(len(t) for t in ts)} records in {out}")
    return 0


def _cache(args: argparse.Namespace) -> int:
    from .build import cache_root, clear_cache

    if args.action == "clear":
        print(f"removed {clear_cache()} cached builds from {cache_root()}")
    else:
        print(cache_root())
    return 0


def _bench(args: argparse.Namespace) -> int:
    from .bench import run, summary
    from .recipe import recipe_names

    if args.variant == "all":
        return summary(recipe_names(), n_batch=min(args.n, 2000), repeats=args.repeats)
    return run(args.variant, n_batch=args.n, repeats=args.repeats)


def parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for tests and docs)."""
    p = argparse.ArgumentParser(prog="dyncodegen", description="Generate, compile and run C for the direct "
                                "dynamics of parallel manipulators.")
    p.add_argument("--version", action="store_true", help="print the versions of dyncodegen, its dependencies "
                   "and the C compiler")
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("list", help="list the recipes in gen/")
    s.set_defaults(func=_list)
    s = sub.add_parser("generate", help="generate C for a recipe into generated/VARIANT (or --out)")
    s.add_argument("variant", help="recipe name in gen/ or path to a recipe TOML")
    s.add_argument("--out", help="output folder (default: generated/<name>)")
    s.set_defaults(func=_generate)
    s = sub.add_parser("build", help="generate and compile a recipe (reuses the cache when nothing changed)")
    s.add_argument("variant", help="recipe name in gen/ or path to a recipe TOML")
    s.add_argument("--out", help="where to put the C (default: generated/<name>)")
    s.set_defaults(func=_build)
    s = sub.add_parser("bench", help="time forward dynamics against Pinocchio and CasADi")
    s.add_argument("variant", nargs="?", default="fivebar", help="a recipe, or 'all' for a one-line summary of each")
    s.add_argument("-n", type=int, default=10000, help="states in the batch (default 10000)")
    s.add_argument("--repeats", type=int, default=7, help="repetitions; medians are reported (default 7)")
    s.set_defaults(func=_bench)
    s = sub.add_parser("opcount", help="operation counts: the chapter's Tables 1 and 2, for every recipe")
    s.add_argument("recipes", nargs="*", help="recipes to count (default: all in gen/)")
    s.add_argument("--format", choices=["markdown", "csv", "json"], default="markdown")
    s.add_argument("--out", help="write to this file instead of standard output")
    s.add_argument("--timings", action="store_true",
                   help="instead: C size, generation and compile time and ns per state (builds every recipe)")
    s.add_argument("--plot", help="with --timings: write the scaling study's PNG plot here")
    s.set_defaults(func=_opcount)
    s = sub.add_parser("simulate", help="fixed-step simulation in C (RK4), written to an .npz file")
    s.add_argument("variant", help="recipe name in gen/ or path to a recipe TOML")
    s.add_argument("--method", default="lda", help="the method integrated (default lda; the only one so far)")
    s.add_argument("--t-end", type=float, required=True, help="duration in s")
    s.add_argument("--dt", type=float, required=True, help="step in s")
    s.add_argument("--q0", help="independent start coordinates, comma-separated (default: the home pose)")
    s.add_argument("--dq0", help="independent start rates, comma-separated (default: at rest)")
    s.add_argument("--tau", help="constant drive torques, comma-separated (default: those holding the start pose)")
    s.add_argument("--record-every", type=int, default=1, help="record every k steps (default 1)")
    s.add_argument("--out", required=True, help="the .npz file (t, q, dq, closure_error, coordinates)")
    s.set_defaults(func=_simulate)
    s = sub.add_parser("cache", help="show or clear the build cache ($DYNCODEGEN_CACHE)")
    s.add_argument("action", choices=["clear", "path"])
    s.set_defaults(func=_cache)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point: one-line reason and exit code 1 on a dyncodegen error."""
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--version"]:
        print(_versions())
        return 0
    args = parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (DyncodegenError, ValueError, FileNotFoundError) as exc:
        # One line of reason; a build error keeps the compiler's own output below it.
        print(f"dyncodegen {args.command}: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
