"""Operation counts over CasADi functions, from the instruction list (not the C text).

Kinds: '+', '-', '*', '/', 'sin', 'cos', 'sqrt', 'atan2', 'other', and 'total' (their sum).
CasADi's special operations map as: neg -> '-' (one subtraction from zero), sq -> '*',
twice -> '+' (x + x), inv -> '/', fma (not produced by CasADi 3.8 SX) would be '*' and '+';
fabs, fmin, fmax, comparisons and the like -> 'other'. Inputs, outputs and constants are
not operations.

``tree=True`` counts the operations of the same outputs written as expression trees
without any sharing (what a computer-algebra system without common-subexpression
elimination would print): each instruction's subtree size is propagated over the shared
graph, never by expanding it. A square counts as one '*' over one copy of its operand (as a
CAS writes x^2), a twice as one '+' over one copy.
"""

from __future__ import annotations

import casadi as ca

KINDS = ("+", "-", "*", "/", "sin", "cos", "sqrt", "atan2", "other")
_KIND = {ca.OP_ADD: "+", ca.OP_TWICE: "+", ca.OP_SUB: "-", ca.OP_NEG: "-", ca.OP_MUL: "*", ca.OP_SQ: "*",
         ca.OP_DIV: "/", ca.OP_INV: "/", ca.OP_SIN: "sin", ca.OP_COS: "cos", ca.OP_SQRT: "sqrt",
         ca.OP_ATAN2: "atan2"}
_FREE = {ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST, ca.OP_ASSIGN}


def count(f: ca.Function, tree: bool = False) -> dict[str, int]:
    """Operations of ``f`` by kind; ``tree`` counts the unshared expression trees."""
    if not f.is_a("SXFunction"):
        f = f.expand()
    totals = dict.fromkeys(KINDS, 0)
    # per work slot: the operation counts of the subtree currently stored there
    slot: dict[int, dict[str, int]] = {}
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        if op == ca.OP_OUTPUT:
            if tree:
                for kind, n in slot.get(f.instruction_input(k)[0], {}).items():
                    totals[kind] += n
            continue
        if op in (ca.OP_INPUT, ca.OP_CONST):
            slot[f.instruction_output(k)[0]] = {}
            continue
        kind = _KIND.get(op, "other")
        if not tree:
            if op not in _FREE:
                totals[kind] += 1
            continue
        sub: dict[str, int] = {} if op in _FREE else {kind: 1}
        for i in f.instruction_input(k):
            for kk, n in slot.get(i, {}).items():
                sub[kk] = sub.get(kk, 0) + n
        slot[f.instruction_output(k)[0]] = sub
    totals["total"] = sum(totals[k] for k in KINDS)
    return totals
