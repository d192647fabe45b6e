"""The figures of ``dyncodegen seed2`` (matplotlib, the [plot] extra): A against the model (the seed's
Table 1 and Figs. 6-9), the differentiation errors, both routes against the noise, and the tracking."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

UNITS = {"arm2": ("rad", "rad"), "pantograph": ("rad", "m")}


def _plt() -> Any:
    from ...extras import require

    require("the seed2 figures", "matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def write_all(m: Any, res: dict[str, Any], out: Path, grid: np.ndarray, A_model: np.ndarray) -> None:
    plt = _plt()
    _A(plt, m, res, out, grid, A_model)
    _differentiation(plt, res, out)
    _routes(plt, res, out)
    _control(plt, m, res, out)


def _A(plt: Any, m: Any, res: dict[str, Any], out: Path, grid: np.ndarray, A_model: np.ndarray) -> None:
    est = {}
    if "table" in res:
        est["ANFIS"] = res["table"]["A"]
    if "regressor" in res:
        from .experiments import identified_A_H

        est["regressor"] = identified_A_H(m, res["regressor"], grid, np.zeros_like(grid))[0]
    if not est:
        return
    n = m.ni
    names = list(m.independent)
    units = UNITS.get(m.recipe.mechanism, ("", ""))
    if m.recipe.mechanism == "arm2":  # the seed's Table 1: against theta2
        fig, axes = plt.subplots(1, 4, figsize=(15, 3.8))
        panels = [((0, 0), "A11"), ((0, 1), "A12 from joint 1"), ((1, 0), "A12 from joint 2"), ((1, 1), "A22")]
        x = grid[:, 1]
        for ax, ((i, j), title) in zip(axes, panels, strict=True):
            ax.plot(x, A_model[:, i, j], "k-", lw=2, label="model")
            for (label, A), style in zip(est.items(), ("o--", "s:"), strict=False):
                ax.plot(x, A[:, i, j], style, ms=4, label=label)
            ax.set_title(title + " (kg m^2)", fontsize=10)
            ax.set_xlabel(f"{names[1]} ({units[1]}), {names[0]} = pi/2")
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=8)
        fig.suptitle(f"{m.name}: the inertia matrix against {names[1]} (the seed's Table 1), estimated and model",
                     fontsize=10)
    else:  # Figs. 6-9: each element over the workspace, at three values of the first coordinate
        fig, axes = plt.subplots(1, n * n, figsize=(15, 3.8))
        t = np.unique(grid[:, 0])
        picks = [t[0], t[len(t) // 2], t[-1]]
        for ax, (i, j) in zip(axes, [(i, j) for i in range(n) for j in range(n)], strict=True):
            for c, v in zip(("tab:blue", "tab:orange", "tab:green"), picks, strict=True):
                sel = np.isclose(grid[:, 0], v)
                ax.plot(grid[sel, 1], A_model[sel, i, j], "-", color=c, lw=2, label=f"model, {names[0]} = {v:.2f}")
                for (label, A), style in zip(est.items(), ("o", "s"), strict=False):
                    ax.plot(grid[sel, 1], A[sel, i, j], style, color=c, ms=3, mfc="none",
                            label=f"{label}, {names[0]} = {v:.2f}")
            unit = {(0, 0): "kg m^2", (1, 1): "kg"}.get((i, j), "kg m")
            ax.set_title(f"A{i + 1}{j + 1} ({unit}); row {i + 1} from joint {i + 1}'s map", fontsize=9)
            ax.set_xlabel(f"{names[1]} ({units[1]})")
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=6)
        fig.suptitle(f"{m.name}: the inertia matrix over the workspace (the seed's Figs. 6-9): lines the model, "
                     "markers estimated", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "A.png", dpi=90)
    plt.close(fig)


def _differentiation(plt: Any, res: dict[str, Any], out: Path) -> None:
    rows = res["differentiation"]
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
    for scheme, style in (("central", "o-"), ("parabola", "s--")):
        for joint in sorted({r["joint"] for r in rows}):
            sel = [r for r in rows if r["scheme"] == scheme and r["joint"] == joint]
            x = [max(r["noise"], 1e-7) for r in sel]
            a.loglog(x, [r["dq_rms"] for r in sel], style, label=f"{scheme}, joint {joint}")
            b.loglog(x, [r["ddq_rms"] for r in sel], style, label=f"{scheme}, joint {joint}")
    for ax, what in ((a, "rate"), (b, "acceleration")):
        ax.set_xlabel("position noise (rad or m; 0 drawn at 1e-7)")
        ax.set_ylabel(f"RMS {what} error (per s{'^2' if what == 'acceleration' else ''})")
        ax.grid(alpha=0.3, which="both")
    a.legend(fontsize=7)
    fig.suptitle("eqs. (7)-(8) central, (11)-(12) parabolas, against the simulator's rates", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "differentiation.png", dpi=90)
    plt.close(fig)


def _routes(plt: Any, res: dict[str, Any], out: Path) -> None:
    rows = res["routes"]
    fig, ax = plt.subplots(figsize=(6, 4))
    x = [max(r["noise"], 1e-7) for r in rows]
    curves = (("anfis_A_rel_err", "ANFIS route", "o-"), ("regressor_A_rel_err", "regressor route", "s-"),
              ("regressor_sg_A_rel_err", "regressor, its own rates", "^-"))
    for key, label, style in curves:
        if key in rows[0]:
            ax.loglog(x, [r[key] for r in rows], style, label=label)
    ax.set_xlabel("position noise (rad or m; 0 drawn at 1e-7)")
    ax.set_ylabel("max |A_ij - A_ij,model| / sqrt(A_ii A_jj)")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    ax.set_title("A from noisy positions (parabola rates)", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "routes.png", dpi=90)
    plt.close(fig)


def _control(plt: Any, m: Any, res: dict[str, Any], out: Path) -> None:
    runs = res.get("control_runs", {})
    units = UNITS.get(m.recipe.mechanism, ("", ""))
    fig, axes = plt.subplots(1, m.ni, figsize=(11, 3.8))
    for label, r in runs.items():
        for j, ax in enumerate(axes):
            ax.semilogy(r["t"], np.maximum(np.abs(r["error"][:, j]), 1e-16), lw=1, label=label)
    for j, ax in enumerate(axes):
        ax.set_xlabel("t (s)")
        ax.set_ylabel(f"|tracking error| of {m.independent[j]} ({units[j]})")
        ax.grid(alpha=0.3, which="both")
    axes[0].legend(fontsize=8)
    fig.suptitle(f"{m.name}: computed torque + PD (20 rad/s, critical damping) with each model, and PD alone",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "control.png", dpi=90)
    plt.close(fig)
