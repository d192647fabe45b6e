"""Emit a recipe's C sources through the jinja2 templates, deterministically.

One plain dictionary (``description``) feeds every template and is written next to the C as
``<name>.json``; the runtime reads sizes and names from it. Output files:
``<name>.h`` (the documented API), ``<name>_api.c`` (checked entry points),
``<name>_<function>.c`` (one kernel per file, so no single file gets huge) and
``<name>_internal.h``.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import jinja2

from . import __version__
from .emit import statements
from .model import FunctionSpec, SymbolicModel, build_model
from .recipe import Recipe

API_VERSION = 1
STATUSES = [
    ("OK", 0, "ok"),
    ("ERR_NULL", 1, "a required pointer argument is NULL"),
    ("ERR_NONFINITE_INPUT", 2, "an input is NaN or infinite"),
    ("ERR_SINGULAR", 3, "a matrix to invert is singular or too ill-conditioned (cond > COND_MAX)"),
    ("ERR_NO_ASSEMBLY", 4, "the closure has no solution for these independent coordinates"),
    ("ERR_CLOSURE", 5, "the accelerations violate the closure constraint"),
    ("ERR_NONFINITE_OUTPUT", 6, "a result is NaN or infinite"),
]
# Inputs a caller may pass as NULL, with the C expression used instead.
OPTIONAL_INPUTS = {"f_ext": "zero"}
# Outputs a caller may pass as NULL (not wanted); the first output is always required.
OPTIONAL_OUTPUTS = {"f_cut", "residual"}


def template_dir() -> Path:
    """The repository's templates/ folder (the package is installed in editable mode)."""
    root = Path(__file__).resolve().parents[2] / "templates"
    if not root.is_dir():
        raise FileNotFoundError(f"templates folder not found at {root}")
    return root


@dataclass
class Generated:
    """The files of one generated model, as text, and how long generation took."""

    name: str
    files: dict[str, str]
    description: dict[str, Any]
    seconds: float

    def write(self, out: Path) -> list[Path]:
        """Write every file into ``out`` (created), only where the content changed."""
        out.mkdir(parents=True, exist_ok=True)
        written = []
        for fname, text in sorted(self.files.items()):
            path = out / fname
            if not path.exists() or path.read_text() != text:
                path.write_text(text)
            written.append(path)
        for stale in out.iterdir():
            if stale.is_file() and stale.name not in self.files:
                stale.unlink()
        return written


def _function_entry(prefix: str, spec: FunctionSpec) -> dict[str, Any]:
    """Template data for one function: C signature, ports, checks, offsets into work."""
    f = spec.function
    P = prefix.upper()
    # Output scratch lives after the kernels' own work slots (full and lean variants).
    offset = max(f.sz_w(), spec.lean.sz_w() if spec.lean is not None else 0)
    outputs = []
    for port in spec.outputs:
        outputs.append({"name": port.name, "size": port.size, "offset": offset, "doc": port.doc,
                        "check": spec.check.get(port.name, ""),
                        "optional": port.name in OPTIONAL_OUTPUTS})
        offset += port.size
    inputs = [{"name": p.name, "size": p.size, "doc": p.doc, "optional": p.name in OPTIONAL_INPUTS,
               "default": f"{prefix}_zero_{p.name}"} for p in spec.inputs]
    args = [{"name": x["name"], "size": x["size"], "doc": x["doc"], "input": True, "optional": x["optional"],
             "null": "none, zeros" if x["optional"] else "", "size_macro": _size_macro(P, x["name"], x["size"])}
            for x in inputs]
    args += [{"name": y["name"], "size": y["size"], "doc": y["doc"], "input": False, "optional": y["optional"],
              "null": "not wanted" if y["optional"] else "", "size_macro": _size_macro(P, y["name"], y["size"])}
             for y in outputs if not y["check"] and y["size"]]
    c_args = ", ".join(f"{'const ' if a['input'] else ''}double *{a['name']}" for a in args) + ", double *work"
    required = [a["name"] for a in args if not a["optional"]] + ["work"]
    checks = set(spec.check.values())
    errors = [f"{P}_ERR_NULL", f"{P}_ERR_NONFINITE_INPUT"]
    errors += [f"{P}_ERR_{k}" for k, kind in (("SINGULAR", "cond"), ("NO_ASSEMBLY", "margin"),
                                              ("CLOSURE", "closure")) if kind in checks]
    errors.append(f"{P}_ERR_NONFINITE_OUTPUT")
    body = statements(f)
    lean = statements(spec.lean) if spec.lean is not None else None
    lean_for = [p for p in sorted(OPTIONAL_OUTPUTS) if p in [o.name for o in spec.outputs]]
    return {"lean": lean, "lean_for": lean_for, "name": spec.name, "doc": spec.doc, "inputs": inputs,
            "outputs": outputs, "args": args, "c_args": c_args, "required": required, "errors": errors,
            "statements": body, "n_statements": len(body), "sz_w": f.sz_w(), "work": offset}


def _size_macro(P: str, name: str, size: int) -> str:
    return {"q": f"{P}_NQ", "dq": f"{P}_NQ", "ddq": f"{P}_NQ", "tau": f"{P}_NU", "f_ext": f"{P}_NF",
            "f_cut": f"{P}_NCUT", "q_ind": f"{P}_NI", "dq_ind": f"{P}_NI",
            "residual": f"{P}_NE"}.get(name, str(size))


def describe(recipe: Recipe, sm: SymbolicModel) -> dict[str, Any]:
    """The one serialised description every template reads."""
    mech = sm.mech
    p = recipe.name
    functions = [_function_entry(p, spec) for spec in sm.functions.values()]
    return {
        "name": p, "P": p.upper(), "p": p, "version": __version__, "casadi_version": ca.__version__,
        "api_version": API_VERSION, "recipe_file": recipe.display_path, "description": recipe.description,
        "mechanism": recipe.mechanism, "elastic": recipe.elastic, "methods": sm.methods,
        "coordinates": mech.coordinates, "independent": list(mech.independent), "actuated": mech.actuated,
        "elastic_coordinates": mech.elastic, "home": list(mech.home),
        "nq": sm.tree.nq, "ni": len(mech.independent), "nu": len(mech.actuated), "nf": mech.n_ext,
        "ne": len(mech.elastic), "ncut": len(mech.chains) * mech.dim, "dim": mech.dim,
        "f_ext_doc": "force (x, y) in N on the end effector point" if mech.dim == 2 else "force on the platform",
        "notes": [f"{k}: {v}" for k, v in sorted(mech.notes.items())],
        "parameters": [{"name": s.name, "value": recipe.parameters[s.name], "unit": s.unit, "doc": s.doc}
                       for s in recipe.specs],
        "statuses": [{"name": n, "code": c, "doc": d} for n, c, d in STATUSES],
        "functions": functions, "work_size": max(f["work"] for f in functions),
    }


def render(desc: dict[str, Any]) -> dict[str, str]:
    """All files of a model from its description."""
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(template_dir())), keep_trailing_newline=True,
                             undefined=jinja2.StrictUndefined, autoescape=False)
    name = desc["name"]
    files = {
        f"{name}.h": env.get_template("header.h.j2").render(**desc),
        f"{name}_internal.h": env.get_template("internal.h.j2").render(**desc),
        f"{name}_api.c": env.get_template("api.c.j2").render(**desc),
    }
    kernel = env.get_template("kernel.c.j2")
    for f in desc["functions"]:
        files[f"{name}_{f['name']}.c"] = kernel.render(f=f, **desc)
    slim = {k: v for k, v in desc.items() if k != "functions"}
    slim["functions"] = [{k: v for k, v in f.items() if k != "statements"} for f in desc["functions"]]
    files[f"{name}.json"] = json.dumps(slim, indent=1, sort_keys=True) + "\n"
    return files


def cdef(desc: dict[str, Any]) -> str:
    """The declarations cffi needs, from the same description."""
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(template_dir())), undefined=jinja2.StrictUndefined)
    return env.get_template("cdef.h.j2").render(**desc)


def generate(recipe: Recipe) -> Generated:
    """Build the symbolic model of a recipe and render its C."""
    t0 = time.perf_counter()
    sm = build_model(recipe.mechanism_parts(), recipe.methods)
    desc = describe(recipe, sm)
    files = render(desc)
    return Generated(recipe.name, files, desc, time.perf_counter() - t0)
