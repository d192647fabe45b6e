"""Draw the home poses of the 3-RRR, the TRIGLIDE and the pantograph leg, to scale, from the formulas of
docs/mechanisms.md and the recipes' numbers (gen/rrr3.toml, gen/triglide.toml, gen/pantograph.toml):
docs/figures/rrr3.png, docs/figures/triglide.png and docs/figures/pantograph_home.png.

Standalone (numpy, matplotlib, tomllib): it uses nothing of dyncodegen, so the figure shows what the doc says.
Run from the repository's root: ``python docs/figures/draw.py``.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
GEN = HERE.parents[1] / "gen"
ANGLES = [math.radians(a) for a in (90.0, 210.0, 330.0)]


def _params(name: str) -> dict[str, float]:
    return tomllib.loads((GEN / f"{name}.toml").read_text())["parameters"]


def _arrow(ax: plt.Axes, start: np.ndarray, vec: np.ndarray, text: str, color: str = "k") -> None:
    ax.annotate("", xy=start + vec, xytext=start, arrowprops={"arrowstyle": "->", "color": color, "lw": 1.2})
    ax.text(*(start + 1.15 * vec), text, color=color, ha="center", va="center", fontsize=9)


def rrr3() -> None:
    """Front view at home: x = y = phi = 0, elbows to the left of B_i -> A_i (qp_i < 0)."""
    p = _params("rrr3")
    fig, ax = plt.subplots(figsize=(6, 6))
    plat = []
    for i, t in enumerate(ANGLES, start=1):
        e = np.array([math.cos(t), math.sin(t)])
        B, A = p["Rb"] * e, p["Rp"] * e
        d = A - B
        qp = -math.acos((d @ d - p["l1"] ** 2 - p["l2"] ** 2) / (2 * p["l1"] * p["l2"]))
        qa = math.atan2(d[1], d[0]) - math.atan2(p["l2"] * math.sin(qp), p["l1"] + p["l2"] * math.cos(qp))
        E = B + p["l1"] * np.array([math.cos(qa), math.sin(qa)])
        ax.plot(*np.array([B, E]).T, "-", color="tab:blue", lw=4, solid_capstyle="round")
        ax.plot(*np.array([E, A]).T, "-", color="tab:orange", lw=3, solid_capstyle="round")
        ax.plot(*B, "ks", ms=8)
        ax.plot(*E, "o", color="tab:blue", ms=6)
        ax.text(*(B + 0.035 * e), f"$B_{i}$", ha="center", va="center")
        ax.text(*(E + 0.03 * (E - B) / p["l1"]), f"$E_{i}$", ha="center", va="center")
        ax.text(*(A + 0.025 * e + np.array([0.012, 0.0])), f"$A_{i}$", ha="center", va="center", fontsize=9)
        deg = math.degrees(qa) % 360 - (360 if math.degrees(qa) % 360 > 180 else 0)
        ax.text(*(0.5 * (B + E) + 0.03 * np.array([-math.sin(qa), math.cos(qa)])),
                f"$q_{{a{i}}}$ = {deg:.1f}°", fontsize=8, ha="center", va="center", color="tab:blue")
        plat.append(A)
    ax.fill(*np.array(plat).T, color="tab:green", alpha=0.4)
    ax.plot(0, 0, "k+", ms=10)
    ax.text(0.012, -0.012, "P", fontsize=9)
    _arrow(ax, np.array([-0.33, -0.3]), np.array([0.08, 0.0]), "+x")
    _arrow(ax, np.array([-0.33, -0.3]), np.array([0.0, 0.08]), "+y")
    ax.text(-0.33, -0.33, "+z towards the viewer, g along -y", fontsize=8)
    ax.set_title(f"3-RRR at home (x = y = phi = 0): Rb = {p['Rb']}, Rp = {p['Rp']}, "
                 f"l1 = {p['l1']}, l2 = {p['l2']} m\nupper arms blue, lower arms orange, "
                 f"qp_i = {math.degrees(qp):.1f}°", fontsize=9)
    ax.set_aspect("equal")
    ax.set_xlim(-0.37, 0.37)
    ax.set_ylim(-0.37, 0.37)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(HERE / "rrr3.png", dpi=90)
    plt.close(fig)


def triglide() -> None:
    """From above, and chain 1 from the side, at home: x = y = 0, z = -sqrt(L^2 - (Rb - Rp)^2), qa = 0."""
    p = _params("triglide")
    drop = math.sqrt(p["L"] ** 2 - (p["Rb"] - p["Rp"]) ** 2)
    tilt = math.atan2(drop, p["Rb"] - p["Rp"])
    fig, (top, side) = plt.subplots(1, 2, figsize=(10, 5))
    plat = []
    for i, t in enumerate(ANGLES, start=1):
        e = np.array([math.cos(t), math.sin(t)])
        a = np.array([math.sin(t), -math.cos(t)])
        C, A = p["Rb"] * e, p["Rp"] * e
        top.plot(*np.array([C, A]).T, "-", color="tab:orange", lw=3)
        top.plot(*C, "ks", ms=8)
        top.text(*(C + 0.06 * e), f"$C_{i}$ (rail {i})", ha="center", va="center", fontsize=9)
        _arrow(top, C, 0.1 * a, f"$a_{i}$", "tab:red")
        _arrow(top, C - 0.03 * a, -0.08 * e, f"$r_{i}$", "tab:purple")
        plat.append(A)
    top.fill(*np.array(plat).T, color="tab:green", alpha=0.4)
    top.plot(0, 0, "k+", ms=10)
    _arrow(top, np.array([-0.4, 0.25]), np.array([0.08, 0.0]), "+x")
    _arrow(top, np.array([-0.4, 0.25]), np.array([0.0, 0.08]), "+y")
    top.set_title("from above (+z towards the viewer); rods orange", fontsize=9)
    top.set_aspect("equal")
    top.set_xlim(-0.45, 0.45)
    top.set_ylim(-0.4, 0.45)
    top.grid(alpha=0.3)
    # side view of chain 1: horizontal axis along r_1 (from the rail towards the axis), vertical +z
    side.plot([0, 0], [-0.5, 0.1], "k-", lw=1)
    side.text(0.005, 0.08, "rail 1", fontsize=9)
    side.plot(0, 0, "ks", ms=8)
    side.text(-0.045, -0.04, "$C_1$", fontsize=9)
    A = np.array([p["Rb"] - p["Rp"], -drop])
    side.plot([0, A[0]], [0, A[1]], "-", color="tab:orange", lw=3)
    side.plot([A[0], p["Rb"] + p["Rp"] * 0], [A[1], A[1]], "-", color="tab:green", lw=6)
    side.text(A[0] - 0.02, A[1] - 0.03, "$T_1 = A_1$", fontsize=9)
    side.axvline(p["Rb"], color="k", ls=":", lw=1)
    side.text(p["Rb"] + 0.005, 0.05, "axis (x = y = 0)", fontsize=8)
    side.text(p["Rb"] + 0.005, -drop + 0.02, "P", fontsize=9)
    _arrow(side, np.zeros(2), np.array([0.12, 0.0]), "$r_1$ (zero)", "tab:purple")
    arc = np.linspace(0.0, -tilt, 30)
    side.plot(0.07 * np.cos(arc), 0.07 * np.sin(arc), "tab:red", lw=1)
    side.text(0.08, -0.06, f"$q_{{p1,1}}$ = {math.degrees(tilt):.2f}° (down: > 0)", color="tab:red", fontsize=9)
    side.text(0.01, 0.135, "$a_1$ into the page; $q_{p1,2}$ > 0 swings\nthe rod into the page (towards $+a_1$)",
              fontsize=8)
    side.annotate("", xy=(-0.02, 0.07), xytext=(-0.02, 0.01), arrowprops={"arrowstyle": "->"})
    side.text(-0.115, 0.035, "$q_{a1}$ > 0", fontsize=9)
    side.set_title(f"chain 1 from the side (r_1 to the right, +z up): Rb = {p['Rb']}, Rp = {p['Rp']},\n"
                   f"L = {p['L']} m, platform {drop:.2f} m below the carriages", fontsize=9)
    side.set_aspect("equal")
    side.set_xlim(-0.12, 0.42)
    side.set_ylim(-0.5, 0.2)
    side.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(HERE / "triglide.png", dpi=90)
    plt.close(fig)


def pantograph() -> None:
    """The leg's plane at home (u outwards along the leg frame's x, w up), and the hip from above."""
    p = _params("pantograph")
    a, b, k, d, e = p["a"], p["b"], p["k"], p["d"], p["e"]
    r = 0.02  # home
    H = np.array([r, -d])
    F = k * H  # F - V = k (H - V), V at the origin of the plane
    dist = float(np.hypot(*F))
    upper = math.atan2(-F[1], F[0]) - math.acos((a * a + dist * dist - b * b) / (2 * a * dist))
    knee = math.acos((dist * dist - a * a - b * b) / (2 * a * b))

    def bar(angle: float) -> np.ndarray:  # angles grow downwards from +u
        return np.array([math.cos(angle), -math.sin(angle)])

    V = np.zeros(2)
    K = a * bar(upper)
    N = (a / k) * bar(upper)
    M = K + (b / k) * bar(upper + knee)
    fig, (side, top) = plt.subplots(1, 2, figsize=(10, 5.6), gridspec_kw={"width_ratios": [1.2, 1]})
    for (P, Q), color, label in (((V, K), "tab:blue", "upper bar V-K"), ((K, F), "tab:orange", "lower bar K-F"),
                                 ((N, H), "tab:green", "short bar N-H"), ((H, M), "tab:purple", "bar H-M")):
        side.plot(*np.array([P, Q]).T, "-", color=color, lw=4, solid_capstyle="round", label=label)
    side.plot([-0.06, 0.12], [-d, -d], "k--", lw=1)
    side.text(0.125, -d, "slider r", fontsize=8, va="center")
    side.plot(*H, "ks", ms=9)
    side.plot([0, F[0]], [0, F[1]], ":", color="gray", lw=1)
    for name, P, off in (("V", V, (-0.025, 0.01)), ("N", N, (-0.03, -0.005)), ("K", K, (0.012, 0.0)),
                         ("M", M, (0.012, 0.0)), ("H", H, (-0.03, -0.02)), ("F (foot)", F, (0.012, -0.005))):
        side.plot(*P, "ko", ms=4)
        side.text(P[0] + off[0], P[1] + off[1], name, fontsize=9)
    side.text(-0.13, -0.47, f"F - V = k (H - V), k = {k:g}: the foot {k * d:.2f} m below V, {k * r:.2f} m out\n"
              f"q_vk = q_hm = {math.degrees(upper):.1f}°, q_kf = q_nh = {math.degrees(knee):.1f}° (down: > 0)",
              fontsize=8)
    _arrow(side, np.array([-0.12, 0.02]), np.array([0.05, 0.0]), "+x (out)")
    _arrow(side, np.array([-0.12, 0.02]), np.array([0.0, 0.05]), "+z")
    side.set_title(f"the leg's plane (y = e) at home: theta = 0, r = {r} m\na = {a}, b = {b}, d = {d} m; "
                   "gravity along -z; V on the locked slider r3", fontsize=9)
    side.set_xlabel("x in the leg frame (m)")
    side.set_ylabel("z (m)")
    side.legend(loc="upper right", fontsize=8)
    side.set_aspect("equal")
    side.set_xlim(-0.15, 0.25)
    side.set_ylim(-0.5, 0.1)
    side.grid(alpha=0.3)
    # from above: the hip axis at the origin, the leg's plane offset by e, turned by theta
    for theta, style in ((0.0, "-"), (0.5, "--")):
        c, s = math.cos(theta), math.sin(theta)
        R = np.array([[c, -s], [s, c]])
        ends = np.array([[-0.02, e], [F[0] + 0.05, e]]) @ R.T
        top.plot(*ends.T, style, color="tab:orange", lw=2, label=f"leg plane, theta = {theta:g} rad")
        foot = np.array([F[0], e]) @ R.T
        top.plot(*foot, "ko", ms=4)
    top.plot(0, 0, "k+", ms=12)
    top.text(0.005, -0.012, "hip axis (z)", fontsize=8)
    top.annotate("", xy=(0.0, e), xytext=(0.0, 0.0), arrowprops={"arrowstyle": "<->"})
    top.text(-0.012, e / 2, "e", fontsize=9)
    top.set_xlabel("x (m)")
    top.set_ylabel("y (m)")
    _arrow(top, np.array([-0.05, -0.05]), np.array([0.04, 0.0]), "+x")
    _arrow(top, np.array([-0.05, -0.05]), np.array([0.0, 0.04]), "+y")
    top.set_title(f"from above (+z towards the viewer): the plane offset e = {e} m\nfrom the hip axis, "
                  "turned by the hip drive theta", fontsize=9)
    top.legend(loc="upper left", fontsize=8)
    top.set_aspect("equal")
    top.set_xlim(-0.08, 0.18)
    top.set_ylim(-0.08, 0.16)
    top.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(HERE / "pantograph_home.png", dpi=90)
    plt.close(fig)


if __name__ == "__main__":
    rrr3()
    triglide()
    pantograph()
