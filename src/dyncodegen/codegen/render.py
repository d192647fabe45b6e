"""Emit a recipe's C sources through the jinja2 templates, deterministically.

One plain dictionary (``description``) feeds every template and is written next to the C as
``<name>.json``; the runtime reads sizes and names from it. Output files:
``<name>.h`` (the documented API), ``<name>_api.c`` (checked entry points),
``<name>_<function>.c`` (one kernel per file, so no single file gets huge) and
``<name>_internal.h``.
"""

from __future__ import annotations

import json
import re
import textwrap
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import jinja2

from .. import __version__
from ..mechanism.standard import standard_parameters
from ..outputs import manifest, manifest_name, write_model
from ..recipe import Recipe
from ..resources import shipped
from . import simulator
from .emit import statements
from .model import FunctionSpec, SymbolicModel, recipe_model

API_VERSION = 2  # 2: the standard parameters (NPI, npi in the dims) and the regressor
STATUSES = [
    ("OK", 0, "ok"),
    ("ERR_NULL", 1, "a required pointer argument is NULL"),
    ("ERR_NONFINITE_INPUT", 2, "an input is NaN or infinite"),
    ("ERR_SINGULAR", 3, "a matrix to invert is singular or too ill-conditioned (cond > COND_MAX)"),
    ("ERR_NO_ASSEMBLY", 4, "the closure has no solution for these independent coordinates"),
    ("ERR_CLOSURE", 5, "the accelerations violate the closure constraint"),
    ("ERR_NONFINITE_OUTPUT", 6, "a result is NaN or infinite"),
    ("ERR_ARGUMENT", 7, "an argument is out of range (a step that is not positive, a count of zero)"),
    ("ERR_DIVERGED", 8, "the run diverged: the state became NaN or infinite, or a step no longer resolved the motion"),
    ("ERR_NO_CONVERGENCE", 9, "the lagged loop did not converge within its iteration limit"),
    ("ERR_PARAMETER", 10, "a runtime parameter is not physical (a negative mass or length, an inertia that is not "
                          "physically consistent)"),
]
# Inputs a caller may pass as NULL, with the C expression used instead.
OPTIONAL_INPUTS = {"f_ext": "zero"}
# Inputs a batch shares between its states (not one per state): the runtime parameters.
SHARED_INPUTS = {"p"}
# Outputs a caller may pass as NULL (not wanted); the first output is always required.
OPTIONAL_OUTPUTS = {"f_cut", "residual"}


def c_comment(text: object) -> str:
    """User text (a description, a path) made safe inside a C block comment, on one line.

    Printable ASCII stays as it is, except that ``*/`` and ``/*`` are broken up (no comment can end
    or nest) and so is ``??`` (no trigraph). Every other character (newlines, control characters,
    non-ASCII, and the backslash, which could splice lines) becomes an escape such as ``\\x0a``,
    ``\\x5c`` or ``\\u20ac``, so the text can neither end the comment nor add a line of code. The
    JSON description next to the C keeps the text as it was."""
    out = []
    for ch in str(text):
        code = ord(ch)
        if 0x20 <= code < 0x7F and ch != "\\":
            out.append(ch)
        elif code < 0x100:
            out.append(f"\\x{code:02x}")
        elif code < 0x10000:
            out.append(f"\\u{code:04x}")
        else:
            out.append(f"\\U{code:08x}")
    s = "".join(out)
    while "*/" in s or "/*" in s or "??" in s:
        s = s.replace("*/", "*\\/").replace("/*", "/\\*").replace("??", "?\\?")
    return s


def _environment(**options: Any) -> jinja2.Environment:
    """The templates' jinja2 environment, with the ``c_comment`` filter for user text. Block tags
    ({% for %}, {% if %}, ...) stand on lines of their own, indented with the C they control: the
    newline after a tag and the indentation before it are not output (trim_blocks, lstrip_blocks)."""
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(template_dir())), undefined=jinja2.StrictUndefined,
                             trim_blocks=True, lstrip_blocks=True, **options)
    env.filters["c_comment"] = c_comment
    env.filters["comment_wrap"] = comment_wrap
    env.filters["shortest"] = lambda v: repr(float(v))  # the shortest text that reads back as the same double
    return env


def comment_wrap(text: str, width: int = 96) -> str:
    """Text as lines of a C block comment: broken at spaces into lines of at most ``width``
    characters, each after the first opening with " * " (the template writes the first one's)."""
    return "\n * ".join(textwrap.wrap(text, width, break_long_words=False, break_on_hyphens=False))


def template_dir() -> Path:
    """The shipped templates/ folder (``dyncodegen.resources``)."""
    return shipped("templates")


@dataclass
class Generated:
    """The files of one generated model, as text, and how long generation took."""

    name: str
    files: dict[str, str]
    description: dict[str, Any]
    seconds: float

    def write(self, out: Path, what: str = "--out") -> list[Path]:
        """Write every file into ``out`` (created), only where the content changed; removes only the
        files this model's previous generation there made (``dyncodegen.outputs``)."""
        return write_model(out, self.name, self.files, what).written


def _function_entry(prefix: str, spec: FunctionSpec) -> dict[str, Any]:
    """Template data for one function: C signature, ports, checks, kernels, work layout.

    Work layout: the kernels' intermediates (when kept in work; two states' for the pair kernel),
    then each output's scratch, then (for the pair kernel) the second state's scratch.
    """
    f = spec.function
    P = prefix.upper()
    lean_for = [o.name for o in spec.outputs if o.name in OPTIONAL_OUTPUTS]
    # A pair kernel for batches (spec.pair: the methods' forward functions): two states interleaved
    # statement by statement, so the processor overlaps their dependency chains (measured ~15 % per state).
    pair_src = (spec.lean if spec.lean is not None else f) if spec.pair else None
    base = max(f.sz_w(), spec.lean.sz_w() if spec.lean is not None else 0)
    inputs = [{"name": p.name, "size": p.size, "doc": p.doc, "optional": p.name in OPTIONAL_INPUTS,
               "shared": p.name in SHARED_INPUTS,
               "default": f"{prefix}_zero_{p.name}"} for p in spec.inputs]
    outputs = _outputs(spec, 2 * base if pair_src is not None else base)
    scratch = sum(y["size"] for y in outputs)  # one state's outputs
    args = [_arg(P, x, True) for x in inputs] + [_arg(P, y, False) for y in outputs if not y["check"] and y["size"]]
    body = statements(f)
    kernels, sc = _kernels(prefix, spec, body, lean_for)
    pair = None
    if pair_src is not None:
        pair = {"scratch": scratch}
        kernels.append(_kernel(spec.name + "_pair", "two states at once, interleaved",
                               _interleave(statements(pair_src)), pair_src.sz_w(), pair=base,
                               zeros=lean_for if spec.lean is not None else []))
    for k in kernels:
        k["legend"] = _legend(P, inputs, outputs, k, sc["q"] if sc else [])
    return {"name": spec.name, "role": spec.role, "method": spec.method, "direct": spec.direct, "doc": spec.doc,
            "inputs": inputs,
            "outputs": outputs, "args": args,
            "c_args": ", ".join(f"{'const ' if a['input'] else ''}double *{a['name']}" for a in args)
            + ", double *work",
            "required": [a["name"] for a in args if not a["optional"]] + ["work"], "errors": _errors(P, spec),
            "kernels": kernels, "lean": spec.lean is not None, "lean_for": lean_for, "pair": pair,
            "pair_lean": spec.lean is not None, "sc": sc, "statements": body, "n_statements": len(body),
            "sz_w": f.sz_w(), "work": 2 * (base + scratch) if pair is not None else base + scratch}


def _outputs(spec: FunctionSpec, offset: int) -> list[dict[str, Any]]:
    """The outputs' template data, each with its scratch in work, one after another from ``offset``."""
    outputs = []
    for port in spec.outputs:
        outputs.append({"name": port.name, "size": port.size, "offset": offset, "doc": port.doc,
                        "check": spec.check.get(port.name, ""), "optional": port.name in OPTIONAL_OUTPUTS})
        offset += port.size
    return outputs


def _errors(P: str, spec: FunctionSpec) -> list[str]:
    """The status codes other than OK a function can return, in the order its checks run."""
    checks = set(spec.check.values())
    errors = [f"{P}_ERR_NULL", f"{P}_ERR_NONFINITE_INPUT"]
    errors += [f"{P}_ERR_{k}" for k, kinds in (("SINGULAR", ("cond", "rank")), ("NO_ASSEMBLY", ("margin",)),
                                               ("CLOSURE", ("closure",))) if checks & set(kinds)]
    errors.append(f"{P}_ERR_NONFINITE_OUTPUT")
    return errors


def _kernels(prefix: str, spec: FunctionSpec, body: list[str],
             lean_for: list[str]) -> tuple[list[dict[str, Any]], dict[str, Any] | None]:
    """A function's one-state kernels (the full one, the lean one without the optional outputs, the
    one that reads sin and cos of q) and, when it has the last, what the simulator needs to know of it."""
    f = spec.function
    kernels = [_kernel(spec.name, spec.doc, body, f.sz_w())]
    if spec.lean is not None:
        kernels.append(_kernel(spec.name + "_lean", f"the same without {', '.join(lean_for)} (written as zeros)",
                               statements(spec.lean), spec.lean.sz_w(), zeros=lean_for))
    if not spec.trig:
        return kernels, None
    # The tree-state simulator knows sin and cos of q at every RK4 stage (from the step's
    # start by the angle-addition formula), so forward functions get a kernel that reads them.
    sc_src = spec.lean if spec.lean is not None else f
    sc_body = statements(sc_src, trig_input=0)
    sc = {"lean": spec.lean is not None,
          "q": sorted({int(k) for k in re.findall(r"\b(?:sn|cs)\[(\d+)\]", " ".join(sc_body))})}
    kernels.append(_kernel(spec.name + "_sc", "the same" + (f" without {', '.join(lean_for)}" if sc["lean"] else "")
                           + ", sin and cos of q given (sn, cs)", sc_body, sc_src.sz_w(), trig=True,
                           zeros=lean_for if sc["lean"] else []))
    # The plain kernel of the same body takes sin and cos itself and calls it: one copy of the body.
    plain = next(k for k in kernels if k["name"] == spec.name + ("_lean" if sc["lean"] else ""))
    plain.update(statements=[], decls=[], wraps={"kernel": spec.name + "_sc", "q": sc["q"]},
                 doc=plain["doc"] + f"; takes sin and cos of q and runs {prefix}_kernel_{spec.name}_sc")
    return kernels, sc


def _arg(P: str, port: dict[str, Any], is_input: bool) -> dict[str, Any]:
    """One C parameter of a public function."""
    null = ("none, zeros" if is_input else "not wanted") if port["optional"] else ""
    return {"name": port["name"], "size": port["size"], "doc": port["doc"], "input": is_input,
            "optional": port["optional"], "shared": port.get("shared", False), "null": null,
            "size_macro": _size_macro(P, port["name"], port["size"])}


def _kernel(name: str, doc: str, body: list[str], sz_w: int, pair: int = 0, trig: bool = False,
            zeros: list[str] | None = None) -> dict[str, Any]:
    """One kernel of a kernel file; ``pair`` is the slot offset of the second state's intermediates,
    ``trig`` that it reads sin and cos of q from ``sn`` and ``cs``, ``zeros`` the outputs it writes as
    zeros (a lean kernel's)."""
    decls = _decls(sz_w) + (_decls(sz_w, "v") if pair else [])
    return {"name": name, "doc": doc, "statements": body, "decls": decls, "pair": bool(pair), "sz": pair,
            "trig": trig, "wraps": None, "n_w": sz_w, "zeros": zeros or []}


def _legend(P: str, inputs: list[dict[str, Any]], outputs: list[dict[str, Any]], kernel: dict[str, Any],
            trig_q: list[int], width: int = 96) -> list[str]:
    """The comment lines that open a kernel: what its ports hold (arg[i], res[j], sn/cs, arg2/res2,
    with sizes, named by the header's macro where there is one) and what its body is."""
    def size(port: dict[str, Any]) -> str:  # "NQ = 4", or "3" when no macro names the size
        macro = _size_macro(P, port["name"], port["size"])
        return f"{macro.removeprefix(P + '_')} = {port['size']}" if macro.startswith(P + "_") else str(port["size"])

    def wrap(text: str) -> list[str]:  # breaking only after commas: "\xa0" holds the rest together
        return [line.replace("\xa0", " ") for line in
                textwrap.wrap(text.replace(" ", "\xa0").replace(",\xa0", ", "), width, subsequent_indent=" " * 5,
                              break_on_hyphens=False)]

    lines = wrap("in:  " + ", ".join(f"arg[{i}] = {x['name']} [{size(x)}]" for i, x in enumerate(inputs)))
    lines += wrap("out: " + ", ".join(f"res[{j}] = {y['name']} [{size(y)}]"
                                      + (" (zeros)" if y["name"] in kernel["zeros"] else "")
                                      for j, y in enumerate(outputs)))
    if kernel["trig"]:
        lines += wrap(f"sn[k], cs[k] = sin and cos of q[k] (arg[0][k]), read for k = {', '.join(map(str, trig_q))}")
    if kernel["pair"]:
        lines.append("arg2, res2: the second state's ports, laid out as arg, res")
    if kernel["wraps"]:
        lines += wrap(f"sn[k], cs[k] computed here for k = {', '.join(map(str, kernel['wraps']['q']))}")
        return lines
    n = len(kernel["statements"])
    var = (f"W(k) = w_k and V(k) = v_k, the second state's (with -D{P}_INTERMEDIATES_IN_WORK: w[k] and "
           f"w[{kernel['sz']} + k])" if kernel["pair"] else
           f"W(k) = w_k (with -D{P}_INTERMEDIATES_IN_WORK: w[k])")
    count = f"{n} statements ({n // 2} per state), {kernel['n_w']} intermediates per state" if kernel["pair"] else \
        f"{n} statements, {kernel['n_w']} intermediates"
    lines += wrap(f"{count}: {var}")
    return lines


def _interleave(stmts: list[str]) -> list[str]:
    """Each statement for state 1 (W, arg, res) followed by its copy for state 2 (V, arg2, res2)."""
    out = []
    for st in stmts:
        out.append(st)
        out.append(re.sub(r"\bW\(", "V(", st).replace("arg[", "arg2[").replace("res[", "res2["))
    return out


def _decls(n: int, letter: str = "w", per_line: int = 12) -> list[str]:
    """Declarations of the local intermediates w_0 .. w_{n-1}, a few per line."""
    names = [f"{letter}_{k}" for k in range(n)]
    return [", ".join(names[i:i + per_line]) for i in range(0, n, per_line)]


def _size_macro(P: str, name: str, size: int) -> str:
    return {"q": f"{P}_NQ", "dq": f"{P}_NQ", "ddq": f"{P}_NQ", "tau": f"{P}_NU", "f_ext": f"{P}_NF",
            "f_cut": f"{P}_NCUT", "q_ind": f"{P}_NI", "dq_ind": f"{P}_NI",
            "residual": f"{P}_NE", "Y": f"({P}_NU + {P}_NE) * {P}_NPI", "y0": f"{P}_NU + {P}_NE",
            "p": f"{P}_NP"}.get(name, str(size))


def describe(recipe: Recipe, sm: SymbolicModel) -> dict[str, Any]:
    """The one serialised description every template reads."""
    mech = sm.mech
    p = recipe.name
    functions = [_function_entry(p, spec) for spec in sm.functions.values()]
    specs, values = standard_parameters(recipe.mechanism_parts())  # numeric: the recipe's values
    standard = [{"name": s.name, "unit": s.unit, "doc": s.doc, "value": float(v)}
                for s, v in zip(specs, values, strict=True)]
    work_size = max(f["work"] for f in functions)  # the largest function's
    return {
        "name": p, "P": p.upper(), "p": p, "version": __version__, "casadi_version": ca.__version__,
        "api_version": API_VERSION, "recipe_file": recipe.display_path, "description": recipe.description,
        "mechanism": recipe.mechanism, "elastic": recipe.elastic, "methods": sm.methods,
        "coordinates": mech.coordinates, "independent": list(mech.independent), "actuated": mech.actuated,
        "elastic_coordinates": mech.elastic, "angles": mech.angles, "home": list(mech.home),
        "workspace": [list(r) for r in mech.workspace], "loads": list(mech.loads),
        "nq": sm.tree.nq, "ni": len(mech.independent), "nu": len(mech.actuated), "nf": mech.n_ext,
        "ne": len(mech.elastic), "ncut": len(mech.chains) * mech.dim, "dim": mech.dim,
        "npi": len(standard), "standard": standard, "platform": mech.platform.kind,
        "runtime": _runtime(sm), "np": sm.binding.size if sm.binding else 0,
        "f_ext_doc": _load_doc(mech),
        "notes": [f"{k}: {v}" for k, v in sorted(mech.notes.items())],
        "parameters": [{"name": s.name, "value": recipe.parameters[s.name], "unit": s.unit, "doc": s.doc,
                        "runtime": bool(sm.binding) and sm.binding.mode == "recipe" and s.name in sm.binding.names}
                       for s in recipe.specs],
        "statuses": [{"name": n, "code": c, "doc": d} for n, c, d in STATUSES],
        "functions": functions, "work_size": work_size,
        "independent_index": [mech.coordinates.index(n) for n in mech.independent],
        "simulate": [m for m in simulator.METHODS if m in sm.methods], "sim": simulator.description(
            sm.methods, standard=bool(sm.binding) and sm.binding.mode == "standard"),
        "sim_fn": _sim_functions(sm),
        "sim_work": simulator.work_layout(sm.tree.nq, len(mech.independent), work_size),
        "stabilised": [s.method for s in sm.functions.values() if s.role == "stabilised"],
        "rank_max": simulator.RANK_MAX,
        "trig_q": sorted({k for f in functions if f["sc"] for k in f["sc"]["q"]}),
    }


def _runtime(sm: SymbolicModel) -> dict[str, Any] | None:
    """The runtime parameters for the templates and the runtime: each with its unit, meaning, default and
    bound; in standard mode also where each frame's ten parameters start (checked for physical consistency)
    and the point masses and rotor inertias (checked >= 0)."""
    b = sm.binding
    if b is None:
        return None
    params = [{"name": n, "unit": u, "doc": d, "default": v, "bound": bd}
              for n, u, d, v, bd in zip(b.names, b.units, b.docs, b.defaults, b.bounds, strict=True)]
    frames, masses = [], []
    if b.mode == "standard":
        for k, n in enumerate(b.names):
            if n.endswith(".m"):
                is_frame = k + 1 < len(b.names) and b.names[k + 1] == n[:-2] + ".mx"
                (frames if is_frame else masses).append(k)
            elif n.endswith(".Ia"):
                masses.append(k)
    return {"mode": b.mode, "parameters": params, "frames": frames, "masses": masses}


def _sim_functions(sm: SymbolicModel) -> dict[str, Any]:
    """What the simulator calls for each method, by the functions' flags: the forward function, whether
    it is direct (else it takes the lagged loop's input), its stabilised variant; and the direct
    function that starts a lagged loop (exact SCDD where there is one)."""
    specs = list(sm.functions.values())
    stab = {s.method: s.name for s in specs if s.role == "stabilised"}
    fns = {s.method: {"name": s.name, "direct": s.direct, "stab": stab.get(s.method)}
           for s in specs if s.role == "forward"}
    direct = [m for m, f in fns.items() if f["direct"]]
    start = "scdd" if "scdd" in direct else (direct[0] if direct else None)
    return {"methods": fns, "lag_start": fns[start]["name"] if start else None}


def _load_doc(mech: Any) -> str:
    """What f_ext holds, in words."""
    names = ", ".join(mech.loads)
    if mech.platform.kind == "point":
        return f"({names}): force in N on the end effector point, world axes"
    if not any(n.startswith("m") for n in mech.loads):
        return f"({names}): force in N on the platform, world axes (the platform does not rotate)"
    return (f"({names}): forces in N along world axes and moments in N m about world axes, acting at "
            "the platform frame's origin")


def render(desc: dict[str, Any]) -> dict[str, str]:
    """All files of a model from its description."""
    env = _environment(keep_trailing_newline=True, autoescape=False)
    name = desc["name"]
    files = {
        f"{name}.h": env.get_template("header.h.j2").render(**desc),
        f"{name}_internal.h": env.get_template("internal.h.j2").render(**desc),
        f"{name}_api.c": env.get_template("api.c.j2").render(**desc),
    }
    if desc["simulate"]:
        files[f"{name}_simulate.c"] = env.get_template("simulate.c.j2").render(**desc)
    kernel = env.get_template("kernel.c.j2")
    for f in desc["functions"]:
        # The trig-input kernel goes to a file of its own, so the compiler takes the two in parallel.
        plain = [k for k in f["kernels"] if not k["trig"]]
        files[f"{name}_{f['name']}.c"] = kernel.render(f=f, kernels=plain, **desc)
        if f["sc"]:
            files[f"{name}_{f['name']}_sc.c"] = kernel.render(f=f, kernels=[k for k in f["kernels"] if k["trig"]],
                                                              **desc)
    slim = {k: v for k, v in desc.items() if k != "functions"}
    # The JSON is the model's description for the runtime; the C bodies live in the .c files.
    slim["functions"] = [{k: v for k, v in f.items() if k not in ("statements", "kernels")}
                         for f in desc["functions"]]
    files[f"{name}.json"] = json.dumps(slim, indent=1, sort_keys=True) + "\n"
    files[manifest_name(name)] = manifest(name, files)
    return files


def cdef(desc: dict[str, Any]) -> str:
    """The declarations cffi needs, from the same description."""
    return _environment().get_template("cdef.h.j2").render(**desc)


def generate(recipe: Recipe) -> Generated:
    """Build the symbolic model of a recipe and render its C."""
    t0 = time.perf_counter()
    sm = recipe_model(recipe)
    desc = describe(recipe, sm)
    files = render(desc)
    return Generated(recipe.name, files, desc, time.perf_counter() - t0)
