"""The operation counter on small expressions counted by hand."""

from __future__ import annotations

import casadi as ca

from dyncodegen.symbolic.opcount import KINDS, count


def fn(*outs: ca.SX, x: ca.SX) -> ca.Function:
    return ca.Function("f", [x], list(outs))


def test_kinds_and_special_ops() -> None:
    x = ca.SX.sym("x", 3)
    # x0*x1 + sin(x2) - x0/x1: one each of *, +, sin, -, /
    c = count(fn(x[0] * x[1] + ca.sin(x[2]) - x[0] / x[1], x=x))
    assert (c["*"], c["+"], c["sin"], c["-"], c["/"], c["total"]) == (1, 1, 1, 1, 1, 5)
    # neg -> '-', sq -> '*', twice -> '+', constants and inputs are free
    c = count(fn(-x[0], x[1] * x[1], 2 * x[2], x[0] * 1.0 + 0.0, x=x))  # x1*x1 becomes sq
    assert (c["-"], c["*"], c["+"], c["total"]) == (1, 1, 1, 3)
    c = count(fn(ca.sqrt(x[0]), ca.atan2(x[1], x[2]), ca.cos(x[0]), ca.fabs(x[1]), x=x))
    assert (c["sqrt"], c["atan2"], c["cos"], c["other"], c["total"]) == (1, 1, 1, 1, 4)
    assert set(c) == set(KINDS) | {"total"}


def test_cse_versus_tree() -> None:
    """y = (x0 + x1) * (x0 + x1) written with the sum shared: CSE counts 1 + and 1 *; the
    expanded tree has the sum twice: 2 + and 1 *. Two outputs that reuse y: tree counts y's
    subtree in each."""
    x = ca.SX.sym("x", 2)
    s = x[0] + x[1]
    y = s * s  # CasADi may turn this into sq(s): one '*' either way
    f = fn(y, x=x)
    assert count(f)["total"] == 2
    tree = count(f, tree=True)
    assert tree["*"] == 1 and tree["+"] in (1, 2)  # sq(s) has s once; s*s has it twice
    z = ca.sin(s) * ca.cos(s)
    g = fn(z, z + 1.0, x=x)
    assert count(g) == {**dict.fromkeys(KINDS, 0), "+": 2, "*": 1, "sin": 1, "cos": 1, "total": 5}
    # tree: z = sin(s) * cos(s) has 2 '+' (s twice), 1 '*', 1 sin, 1 cos -> 5; z + 1 -> 6
    t = count(g, tree=True)
    assert t["total"] == 5 + 6 and t["+"] == 2 + 3 and t["*"] == 2


def test_tree_grows_without_expanding() -> None:
    """y_k = y_{k-1} * (y_{k-1} + x): CSE counts n of each, the tree 2^n - 1 of each, computed
    without building the tree (n = 60 would have 1e18 nodes)."""
    x = ca.SX.sym("x")
    y = x
    for _ in range(60):
        y = y * (y + x)
    f = fn(y, x=x)
    assert (count(f)["*"], count(f)["+"]) == (60, 60)
    tree = count(f, tree=True)
    assert (tree["*"], tree["+"]) == (2**60 - 1, 2**60 - 1)
