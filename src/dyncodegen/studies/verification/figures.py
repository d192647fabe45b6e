"""The verification experiment's figures, after the chapter's: the end-effector path (Fig. 2), the
forces in the elastic upper arms (Fig. 3) and the closure error (Fig. 4), drawn from a ``Summary``
with matplotlib (imported when a figure is drawn: ``dyncodegen[plot]``)."""

from __future__ import annotations

import math
import textwrap
from pathlib import Path
from typing import Any

import numpy as np

from .. import trajectory
from .experiment import Summary, Trace, line_distance

CLOSURE_FLOOR = 1e-18  # m, closure errors below (exact zeros) are shown and compared at this floor
CLOSURE_WINDOW = 1e-3  # s, fig4 draws the largest closure error of each window (rounding noise is a band)
# -- styles shared by the figures ---------------------------------------------------------------
_COLORS = {"lda": "C0", "scdd": "C1", "scdd_baumgarte": "C2", "scdd_lagged": "C3"}
_STYLES = ("-", "--", ":", "-.")


def _style(tr: Trace, dts: list[float]) -> dict[str, Any]:
    kind = tr.spec.method + ("_baumgarte" if tr.spec.baumgarte else "")
    rank = sorted(dts, reverse=True).index(tr.spec.dt) if tr.spec.dt in dts else 0
    label = tr.spec.label + (f" (diverged at t = {_t_fail(tr):.4g} s)" if tr.status == "diverged" else "")
    width = 2.4 if tr.spec.method == "lda" else 1.0  # wider, beneath: visible under runs that agree
    z = 1.0 if tr.status != "ok" else 2.0 if tr.spec.method == "lda" else 3.0
    return {"color": _COLORS.get(kind, "k"), "linestyle": _STYLES[rank % len(_STYLES)], "linewidth": width,
            "label": label, "zorder": z}


def _legend(fig: Any, ax: Any, bottom: float = 0.0) -> float:
    """One legend for the figure, below the axes; returns the height it takes (figure fraction)."""
    handles, labels = ax.get_legend_handles_labels()
    ncol = 3 if fig.get_figwidth() >= 12 else 2
    rows = -(-len(labels) // ncol)
    height = 0.035 * rows * 6.0 / fig.get_figheight() + 0.02
    fig.legend(handles, labels, loc="lower center", ncol=ncol, fontsize=7, bbox_to_anchor=(0.5, bottom),
               frameon=False)
    return bottom + height


def _t_fail(tr: Trace) -> float:
    return float(tr.failed_step * tr.spec.dt) if tr.failed_step is not None else float("nan")


def _fit(ax: Any, ys: list[np.ndarray], traces: list[Trace]) -> None:
    """Limit the y axis to the runs that completed (diverged ones leave it) and mark the failures."""
    if ys and any(tr.status == "diverged" for tr in traces):
        lo, hi = min(float(np.min(y)) for y in ys), max(float(np.max(y)) for y in ys)
        pad = 0.08 * (hi - lo) if hi > lo else 1.0
        ax.set_ylim(lo - pad, hi + pad)
    for tr in traces:
        if tr.status == "diverged":
            ax.axvline(_t_fail(tr), color=_COLORS.get(tr.spec.method, "k"), linestyle=":", linewidth=0.8)


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> Path:
    fig.savefig(path, dpi=130, metadata={"Software": None})
    _pyplot().close(fig)
    return path


def _dts(summary: Summary) -> list[float]:
    return list(summary.data["scenario"]["dts_s"])


# -- the figures -------------------------------------------------------------------------------
def _linkage(mech: Any, q: np.ndarray) -> np.ndarray:
    """Base 1, elbow 1, end effector, elbow 2, base 2 of a five-bar tree state (elbows undeflected)."""
    p = mech.params
    X = trajectory.end_effector(mech, q[None, :])[0]
    pts = []
    for i, side in ((1, -1.0), (2, 1.0)):
        qa = q[mech.coordinates.index(f"qa_{i}")]
        base = np.array([side * p["a"], 0.0])
        pts.append([base, base + p["l1"] * np.array([math.cos(qa), math.sin(qa)])])
    return np.array([pts[0][0], pts[0][1], X, pts[1][1], pts[1][0]])


def path_figure(summary: Summary, path: Path) -> Path:
    """fig2_path.png: the path with the linkage at start and end, its distance from the line and from the
    reference point at the same time."""
    plt = _pyplot()
    ref = summary.reference
    pa, pe, t_move = ref["p_a"], ref["p_e"], ref["t_move"]
    fig, (ax, ax_n, ax_t) = plt.subplots(1, 3, figsize=(15, 4.8))
    for mech, q, what in ((ref["elastic"], ref["q_start"], "start"), (ref["rigid"], ref["q_end_rigid"], "end")):
        pts = _linkage(mech, q) * 1e3
        ax.plot(pts[:, 0], pts[:, 1], "-o", color="0.75", markersize=3, linewidth=1.2, zorder=0,
                label=f"five-bar at the {what}")
    ax.plot(*(np.array([pa, pe]) * 1e3).T, "k-", linewidth=2.5, label="reference line")
    dts = _dts(summary)
    traces = summary.recorded()
    ys: dict[str, list[np.ndarray]] = {"n": [], "t": []}
    for tr in traces:
        st = _style(tr, dts)
        assert tr.X is not None and tr.t is not None
        dist = line_distance(tr.X, pa, pe) * 1e6
        err = np.linalg.norm(tr.X - trajectory.line(tr.t, pa, pe, t_move)[0], axis=1) * 1e6
        ax.plot(tr.X[:, 0] * 1e3, tr.X[:, 1] * 1e3, **st)
        ax_n.plot(tr.t, dist, **st)
        ax_t.plot(tr.t, err, **st)
        if tr.status == "ok":
            ys["n"].append(dist)
            ys["t"].append(err)
    _fit(ax_n, ys["n"], traces)
    _fit(ax_t, ys["t"], traces)
    box = np.array([_linkage(ref["elastic"], ref["q_start"]), _linkage(ref["rigid"], ref["q_end_rigid"])]) * 1e3
    ax.set(xlim=(box[..., 0].min() - 30, box[..., 0].max() + 30), ylim=(box[..., 1].min() - 30,
                                                                        box[..., 1].max() + 30))
    ax.set(xlabel="x (mm)", ylabel="y (mm)", title="End-effector path (Fig. 2)", aspect="equal")
    ax_n.set(xlabel="t (s)", ylabel="distance (µm)", title="Distance from the reference line (+: above)")
    ax_t.set(xlabel="t (s)", ylabel="error (µm)", title="Distance from the reference point at the same time")
    for a in (ax_n, ax_t):
        a.axvline(t_move, color="0.6", linewidth=0.8)
        a.grid(alpha=0.3)
    fig.suptitle(f"{summary.data['recipe']}: rigid-model torques applied open-loop (move ends at the gray line; "
                 "a run that diverged is drawn until it leaves the axes, its stop dotted)")
    fig.tight_layout(rect=(0, _legend(fig, ax), 1, 1))
    return _save(fig, path)


def forces_figure(summary: Summary, path: Path) -> Path:
    """fig3_arm_forces.png: per upper arm, c * q_e against the rigid motion's, and their difference."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(13, 7.5), sharex=True)
    dts = _dts(summary)
    traces = summary.recorded()
    for i in range(2):
        ax, ax_v = axes[0, i], axes[1, i]
        rigid_drawn = False
        ys: dict[str, list[np.ndarray]] = {"f": [], "v": []}
        for tr in traces:
            assert tr.forces is not None and tr.t is not None
            st = _style(tr, dts)
            ax.plot(tr.t, tr.forces[:, i], **st)
            if tr.status == "ok":
                ys["f"].append(tr.forces[:, i])
            if tr.forces_rigid is not None:
                vib = tr.forces[:, i] - tr.forces_rigid[:, i]
                ax_v.plot(tr.t, vib, **st)
                if tr.status == "ok":
                    ys["v"].append(vib)
                if not rigid_drawn:
                    ax.plot(tr.t, tr.forces_rigid[:, i], color="k", linestyle=(0, (4, 4)), linewidth=0.8,
                            label="rigid motion (deflections locked)")
                    rigid_drawn = True
        _fit(ax, ys["f"], traces)
        _fit(ax_v, ys["v"], traces)
        ax.set(ylabel=f"c q_e{i + 1} (N)", title=f"Force in upper arm {i + 1} ({'left' if i == 0 else 'right'})")
        ax_v.set(xlabel="t (s)", ylabel=f"c q_e{i + 1} - rigid motion's (N)", title=f"Arm {i + 1}: vibration")
        for a in (ax, ax_v):
            a.axvline(summary.reference["t_move"], color="0.6", linewidth=0.8)
            a.grid(alpha=0.3)
    fig.suptitle("Lateral forces in the elastic upper arms, c * q_e (Fig. 3); a run that diverged is drawn until "
                 "it leaves the axes, its stop dotted")
    fig.tight_layout(rect=(0, _legend(fig, axes[0, 0]), 1, 1))
    return _save(fig, path)


def closure_figure(summary: Summary, path: Path) -> Path:
    """fig4_closure.png: the largest closure error per CLOSURE_WINDOW, with a caption naming missing runs."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(10, 6))
    dts = _dts(summary)
    for tr in summary.recorded():
        assert tr.closure is not None and tr.t is not None
        w = max(1, int(round(CLOSURE_WINDOW / (tr.t[1] - tr.t[0])))) if len(tr.t) > 1 else 1
        m = len(tr.t) // w * w
        if m == 0:
            continue
        env = np.maximum(tr.closure[:m].reshape(-1, w).max(axis=1), CLOSURE_FLOOR)
        ax.semilogy(tr.t[:m].reshape(-1, w)[:, -1], env, **_style(tr, dts))
    ax.axhline(1e-14, color="0.5", linewidth=0.8, linestyle=":", label="1e-14 m (the chapter's L-D'A level)")
    ax.set(xlabel="t (s)", ylabel="distance between the chain tips (m)", ylim=(CLOSURE_FLOOR / 3, None),
           title="Closure error (Fig. 4)")
    ax.grid(alpha=0.3, which="both")
    caption = (f"Largest closure error over each {CLOSURE_WINDOW * 1e3:g} ms; values below {CLOSURE_FLOOR:g} m "
               f"(exact zeros) drawn at {CLOSURE_FLOOR:g} m.")
    missing: dict[tuple[str, str], list[str]] = {}
    for r in summary.data["runs"]:
        if r["status"] != "ok":
            kind = r["label"].split(", dt =")[0]
            missing.setdefault((r["status"], kind), []).append(f"{r['dt']:g}")
    for (status, kind), dt in missing.items():
        caption += f" {kind} at dt = {', '.join(dt)} s: {status}."
    fig.text(0.01, 0.01, textwrap.fill(caption, 160), fontsize=7, va="bottom")
    fig.tight_layout(rect=(0, _legend(fig, ax, 0.06), 1, 1))
    return _save(fig, path)
