"""Draw docs/hexa.png: the HEXA's layout at home (top view) and one chain seen along its drive axis.

Run from the repository root: ``python docs/hexa_figure.py`` (needs matplotlib and Pinocchio, with
``src`` on the path). The geometry comes from the hand-built reference model
(``dyncodegen.peers.pinocchio_hexa``), which follows docs/mechanisms.md, "HEXA in detail".
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from dyncodegen.peers.pinocchio_hexa import PinHexa  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    peer = PinHexa.from_recipe(ROOT / "gen" / "hexa.toml")
    p = peer.p
    home = peer.home()  # every arm horizontal
    q, _ = peer.assemble(home, np.zeros(6))
    tips, targets = peer.tips_and_targets(q)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 5.4), gridspec_kw={"width_ratios": [1.25, 1]})
    hexagon = np.array([ch["C"] for ch in sorted(peer.chains, key=lambda c: math.atan2(c["C"][1], c["C"][0]))])
    ax.fill(hexagon[:, 0], hexagon[:, 1], color="0.9", zorder=0)
    for ch, tip in zip(peer.chains, tips, strict=True):
        B, D = ch["B"], ch["D"]
        E = B + p["l1"] * D[:, 0]
        colour = "C0" if ch["s"] < 0 else "C3"
        ax.plot(*np.array([B, E])[:, :2].T, color=colour, lw=3)
        ax.plot(*np.array([E, tip])[:, :2].T, color=colour, lw=1, ls="--")
        ax.plot(*np.array([B - 0.04 * D[:, 2], B + 0.04 * D[:, 2]])[:, :2].T, color="k", lw=1.2)
        ax.annotate("", B[:2] + 0.07 * D[:2, 2], B[:2] + 0.04 * D[:2, 2], arrowprops={"arrowstyle": "->"})
        ax.plot(*B[:2], "ko", ms=4)
        ax.plot(*tip[:2], "o", color=colour, ms=5)
        ax.text(*(B[:2] * 1.12), f"{ch['i']}", ha="center", va="center", fontsize=11, weight="bold")
        ax.text(*(tip[:2] * 1.4 + np.array([0.0, 0.02])), f"C{ch['i']}", ha="center", va="center", fontsize=8,
                color=colour)
    ax.annotate("", (0.12, 0), (0, 0), arrowprops={"arrowstyle": "->"})
    ax.annotate("", (0, 0.12), (0, 0), arrowprops={"arrowstyle": "->"})
    ax.text(0.13, -0.02, "x", fontsize=9)
    ax.text(-0.025, 0.125, "y", fontsize=9)
    ax.set_aspect("equal")
    ax.set_xlim(-0.5, 0.5)
    ax.set_ylim(-0.4, 0.52)
    ax.set_title("top view at home (z up): chains 1..6, drive axes z_D (arrows),\n"
                 "arms (thick: blue s = -1, red s = +1), rods (dashed) to platform points C_i", fontsize=9)
    # one chain (1) in its drive plane: x_D to the right, y_D = -z down, drive axis z_D out of the page
    ch, tip = peer.chains[0], tips[0]
    D, B = ch["D"], ch["B"]
    qa = math.radians(25.0)
    xa = math.cos(qa) * np.array([1.0, 0.0]) + math.sin(qa) * np.array([0.0, 1.0])  # in (x_D, y_D)
    ya = np.array([-xa[1], xa[0]])
    E = p["l1"] * xa
    T = D.T @ (tip - B)
    bx.plot([0, p["l1"]], [0, 0], color="0.6", lw=2, ls=":")
    bx.plot([0, E[0]], [0, E[1]], color="C0", lw=3)
    bx.plot([p["l1"], T[0]], [0, T[1]], color="0.6", lw=1, ls=":")
    bx.plot(0, 0, "ko")
    bx.annotate("", (0.1, 0), (0, 0), arrowprops={"arrowstyle": "->"})
    bx.annotate("", (0, 0.1), (0, 0), arrowprops={"arrowstyle": "->"})
    bx.text(0.105, -0.012, "x_D", fontsize=9)
    bx.text(-0.03, 0.11, "y_D = -z", fontsize=9)
    bx.text(0.015, -0.03, "z_D (drive axis) out of the page", fontsize=8)
    bx.annotate("", tuple(0.09 * xa), (0.09, 0.0),
                arrowprops={"arrowstyle": "->", "connectionstyle": "arc3,rad=-0.3"})
    bx.text(0.1, 0.03, "qa > 0", fontsize=9)
    bx.annotate("", tuple(E + 0.06 * ya), tuple(E), arrowprops={"arrowstyle": "->", "color": "C2"})
    bx.text(*(E + 0.06 * ya + np.array([-0.13, 0.0])), "qe > 0 (along y_A)", fontsize=8, color="C2")
    bx.annotate("", tuple(E + 0.06 * xa), tuple(E), arrowprops={"arrowstyle": "->"})
    bx.text(*(E + 0.065 * xa + np.array([-0.07, 0.03])), "x_A: axis of qp_2\nat qp_1 = 0", fontsize=8)
    bx.plot(*E, "o", color="C0", ms=7)
    bx.text(E[0] - 0.11, E[1] + 0.005, "elbow: qp_1 about z_A = z_D,\nthen qp_2 about x_A turned by qp_1", fontsize=8)
    rod = E + p["l2"] * ya * 0.55
    bx.plot(*np.array([E, rod]).T, color="C0", lw=1, ls="--")
    bx.text(*(rod + np.array([0.005, 0.0])), "rod along y_A at qp = 0", fontsize=8)
    bx.set_aspect("equal")
    bx.invert_yaxis()
    bx.set_xlim(-0.06, 0.45)
    bx.set_ylim(0.36, -0.08)
    bx.set_title("a chain seen along its drive axis (y_D points down)", fontsize=9)
    fig.tight_layout()
    fig.savefig(ROOT / "docs" / "hexa.png", dpi=110)


if __name__ == "__main__":
    main()
