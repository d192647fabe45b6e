"""C statements from a CasADi SX function's instruction list.

We emit the instruction list ourselves instead of using CasADi's CodeGenerator: the output
then has no unused arguments, no unprefixed macros, no math constants such as M_PI, and
one operation per line that matches the op counter exactly. fmin/fmax become conditional
expressions (libm's are not inlined without fast-math); they only feed condition estimates,
whose NaNs also reach the outputs and are caught there. Work slots are CasADi's own
(``sz_w``), so the caller-owned work array stays small.
"""

from __future__ import annotations

import math

import casadi as ca

_BINARY = {ca.OP_ADD: "{0} + {1}", ca.OP_SUB: "{0} - {1}", ca.OP_MUL: "{0} * {1}",
           ca.OP_DIV: "{0} / {1}", ca.OP_ATAN2: "atan2({0}, {1})", ca.OP_FMIN: "{0} < {1} ? {0} : {1}",
           ca.OP_FMAX: "{0} > {1} ? {0} : {1}", ca.OP_POW: "pow({0}, {1})", ca.OP_CONSTPOW: "pow({0}, {1})",
           ca.OP_LT: "(double)({0} < {1})", ca.OP_LE: "(double)({0} <= {1})",
           ca.OP_EQ: "(double)({0} == {1})", ca.OP_NE: "(double)({0} != {1})",
           ca.OP_AND: "(double)({0} && {1})", ca.OP_OR: "(double)({0} || {1})",
           ca.OP_IF_ELSE_ZERO: "({0} ? {1} : 0.0)", ca.OP_COPYSIGN: "copysign({0}, {1})",
           ca.OP_FMOD: "fmod({0}, {1})"}
_UNARY = {ca.OP_NEG: "-{0}", ca.OP_SQ: "{0} * {0}", ca.OP_TWICE: "2.0 * {0}", ca.OP_INV: "1.0 / {0}",
          ca.OP_ASSIGN: "{0}", ca.OP_SIN: "sin({0})", ca.OP_COS: "cos({0})", ca.OP_TAN: "tan({0})",
          ca.OP_SQRT: "sqrt({0})", ca.OP_FABS: "fabs({0})", ca.OP_EXP: "exp({0})", ca.OP_LOG: "log({0})",
          ca.OP_ASIN: "asin({0})", ca.OP_ACOS: "acos({0})", ca.OP_ATAN: "atan({0})",
          ca.OP_TANH: "tanh({0})", ca.OP_NOT: "(double)(!{0})", ca.OP_FLOOR: "floor({0})",
          ca.OP_CEIL: "ceil({0})"}


def c_literal(value: float) -> str:
    """A C double literal that round-trips exactly (shortest repr)."""
    if not math.isfinite(value):
        raise ValueError(f"non-finite constant {value!r} in a generated function")
    text = repr(float(value))
    return text if any(ch in text for ch in ".e") else text + ".0"


def statements(f: ca.Function, trig_input: int | None = None) -> list[str]:
    """The body of ``f`` as C statements over ``arg[i][k]``, ``res[i][k]`` and ``W(k)``.

    ``W(k)`` is a macro of the kernel file: a local variable ``w_k`` by default (measured 15 %
    faster than an array on the rigid five-bar), or ``w[k]`` in the caller's work array when
    the file is compiled with ``<PREFIX>_INTERMEDIATES_IN_WORK`` (no stack use).

    ``trig_input``: the index of an input whose sines and cosines the caller supplies. Then
    ``sin`` and ``cos`` of its element k become reads of ``sn[k]`` and ``cs[k]``, so a caller that
    knows them (an integrator's stage, by the angle-addition formula) saves the libm calls.
    """
    out = []
    holds: dict[int, int] = {}  # work slot -> element of input ``trig_input`` it holds now
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        i = f.instruction_input(k)
        o = f.instruction_output(k)
        if trig_input is not None:
            src = holds.get(i[0]) if op in (ca.OP_SIN, ca.OP_COS) else None
            if op != ca.OP_OUTPUT:
                holds.pop(o[0], None)
                if op == ca.OP_INPUT and i[0] == trig_input:
                    holds[o[0]] = i[1]
            if src is not None:
                out.append(f"W({o[0]}) = {'sn' if op == ca.OP_SIN else 'cs'}[{src}];")
                continue
        if op == ca.OP_INPUT:
            out.append(f"W({o[0]}) = arg[{i[0]}][{i[1]}];")
        elif op == ca.OP_OUTPUT:
            out.append(f"res[{o[0]}][{o[1]}] = W({i[0]});")
        elif op == ca.OP_CONST:
            out.append(f"W({o[0]}) = {c_literal(f.instruction_constant(k))};")
        elif op in _BINARY:
            out.append(f"W({o[0]}) = " + _BINARY[op].format(f"W({i[0]})", f"W({i[1]})") + ";")
        elif op in _UNARY:
            out.append(f"W({o[0]}) = " + _UNARY[op].format(f"W({i[0]})") + ";")
        else:
            raise NotImplementedError(f"{f.name()}: CasADi operation {op} has no C emitter")
    return out
