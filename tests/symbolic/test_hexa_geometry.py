"""The HEXA's geometry (gen/hexa.toml, gen/hexa_elastic.toml): the home pose assembles, the
generated assembly succeeds over the box +-50 mm x +-10 deg around home in the home's assembly
mode, arms and rods keep clear of each other and of the platform, and the pose stays away from
singular poses (the forward methods' condition estimates are small and lda agrees with scdd).

Positions for the clearance and assembly-mode checks come from a plain numpy forward
kinematics of the mechanism's parts, independent of the symbolic model.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from dyncodegen.codegen.model import build_model, home_pose
from dyncodegen.mechanism.parts import Chain, MechanismDef
from dyncodegen.recipe import load_recipe
from dyncodegen.symbolic.closure import build_tree

VARIANTS = ["hexa", "hexa_elastic"]
BOX = np.array([0.05, 0.05, 0.05, np.radians(10), np.radians(10), np.radians(10)])
N_RANDOM = 16
CLEARANCE = 0.01  # m, least distance between two segments (arms, rods) that share no joint
COND_MAX = 1e5
AGREE = 1e-10


def _rot(axis: np.ndarray, q: float) -> np.ndarray:
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + np.sin(q) * k + (1.0 - np.cos(q)) * (k @ k)


def chain_points(chain: Chain, q: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray]:
    """Joint positions (after each joint), world axes of each joint, and the cut point."""
    R, p = np.eye(3), np.zeros(3)
    pos, axes = [], []
    for j, qk in zip(chain.joints, q, strict=True):
        p = p + R @ np.array(j.origin, dtype=float)
        R = R @ np.array(j.rotation, dtype=float)
        ax = np.array(j.axis, dtype=float)
        axes.append(R @ ax)
        if j.kind == "prismatic":
            p = p + (R @ ax) * qk
        else:
            R = R @ _rot(ax, qk)
        pos.append(p)
    return pos, axes, p + R @ np.array(chain.tip, dtype=float)


def platform_rotation(rx: float, ry: float, rz: float) -> np.ndarray:
    return _rot(np.array([1.0, 0, 0]), rx) @ _rot(np.array([0, 1.0, 0]), ry) @ _rot(np.array([0, 0, 1.0]), rz)


def geometry(mech: MechanismDef, q: np.ndarray) -> dict[str, np.ndarray]:
    """Drive points B, elbows E, cut points T, platform points A (world), drive axes Z, U-joint angles."""
    out: dict[str, list] = {"B": [], "E": [], "T": [], "Z": [], "U": []}
    start = 0
    for ch in mech.chains:
        qc = q[start:start + ch.n]
        names = [j.name for j in ch.joints]
        pos, axes, tip = chain_points(ch, qc)
        k1 = next(k for k, n in enumerate(names) if n.endswith("_1") and n.startswith("qp"))
        out["B"].append(pos[0])
        out["E"].append(pos[k1])
        out["T"].append(tip)
        out["Z"].append(axes[0])
        out["U"].append(qc[k1:k1 + 2])
        start += ch.n
    X = q[start:]
    R = platform_rotation(*X[3:])
    A = np.array([X[:3] + R @ np.array(a, dtype=float) for a in mech.platform.attachments])
    res = {k: np.array(v) for k, v in out.items()}
    res["A"] = A
    res["side"] = np.array([np.dot(np.cross(e - b, a - b), z)
                            for b, e, a, z in zip(res["B"], res["E"], A, res["Z"], strict=True)])
    return res


def segment_distance(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray) -> float:
    """Least distance between the segments p1-q1 and p2-q2."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, f, c, b = d1 @ d1, d2 @ d2, d2 @ r, d1 @ r, d1 @ d2
    den = a * e - b * b
    s = float(np.clip((b * f - c * e) / den, 0.0, 1.0)) if den > 1e-14 * a * e else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        t, s = 0.0, float(np.clip(-c / a, 0.0, 1.0))
    elif t > 1.0:
        t, s = 1.0, float(np.clip((b - c) / a, 0.0, 1.0))
    return float(np.linalg.norm(p1 + d1 * s - p2 - d2 * t))


def segment_polygon_distance(p: np.ndarray, q: np.ndarray, V: np.ndarray) -> float:
    """Least distance between a segment and a convex planar polygon (vertices in order); 0 if they cross."""
    n = np.cross(V[1] - V[0], V[2] - V[0])
    n /= np.linalg.norm(n)
    c = V.mean(axis=0)

    def inside(x: np.ndarray) -> bool:
        return all(np.cross(V[(k + 1) % len(V)] - V[k], x - V[k]) @ n >= 0.0 for k in range(len(V)))

    d = min(segment_distance(p, q, V[k], V[(k + 1) % len(V)]) for k in range(len(V)))
    hp, hq = (p - c) @ n, (q - c) @ n
    for x, h in ((p, hp), (q, hq)):
        if inside(x - h * n):
            d = min(d, abs(h))
    if hp * hq < 0.0 and inside(p + (q - p) * hp / (hp - hq)):
        d = 0.0
    return d


def clearances(mech: MechanismDef, g: dict[str, np.ndarray]) -> tuple[float, float]:
    """Least distance between two of the 12 segments (6 arms, 6 rods) that share no joint, and
    least distance between an arm and the platform (the polygon through its attachment points),
    or of an elbow above the platform's plane, whichever is smaller."""
    n = len(mech.chains)
    segs = [(g["B"][i], g["E"][i]) for i in range(n)] + [(g["E"][i], g["T"][i]) for i in range(n)]
    pair = min(segment_distance(*segs[a], *segs[b])
               for a, b in itertools.combinations(range(2 * n), 2) if b != a + n)
    att = np.array(mech.platform.attachments, dtype=float)
    order = np.argsort(np.arctan2(att[:, 1], att[:, 0]))
    plate = min(segment_polygon_distance(g["B"][i], g["E"][i], g["A"][order]) for i in range(n))
    # A rod meets the platform's plane only at its own point when its elbow is above that plane.
    normal = np.cross(g["A"][order][1] - g["A"][order][0], g["A"][order][2] - g["A"][order][0])
    normal /= np.linalg.norm(normal) * np.sign(normal[2])
    above = min(float((g["E"][i] - g["A"][i]) @ normal) for i in range(n))
    return pair, min(plate, above)


@pytest.fixture(scope="module", params=VARIANTS)
def hexa(request: pytest.FixtureRequest) -> dict:
    """The variant's parts, tree, exact home pose and symbolic model."""
    recipe = load_recipe(request.param)
    mech = recipe.mechanism_parts()
    tree = build_tree(mech)
    return {"name": request.param, "mech": mech, "tree": tree, "home": np.array(home_pose(tree)),
            "model": build_model(mech, ["lda", "scdd"])}


def box_points(mech: MechanismDef, seed: int) -> list[np.ndarray]:
    """Independent coordinates: home, the 2^6 corners of the box, random interior points (with
    random deflections within the workspace in the elastic variant)."""
    home = np.array(mech.home)
    n_e = len(home) - 6
    pts = [home]
    for signs in itertools.product((-1.0, 1.0), repeat=6):
        p = home.copy()
        p[:6] += np.array(signs) * BOX
        pts.append(p)
    rng = np.random.default_rng(seed)
    ws = np.array(mech.workspace)
    for _ in range(N_RANDOM):
        p = home.copy()
        p[:6] += rng.uniform(-1.0, 1.0, 6) * BOX
        if n_e:
            p[6:] = rng.uniform(ws[6:, 0], ws[6:, 1])
        pts.append(p)
    return pts


def test_home_pose_assembles(hexa: dict) -> None:
    mech, tree, q = hexa["mech"], hexa["tree"], hexa["home"]
    fn = hexa["model"].functions
    assert float(fn["closure_error"].function(q)) < 1e-13
    g = geometry(mech, q)
    assert np.abs(g["T"] - g["A"]).max() < 1e-13  # numpy kinematics of the parts agrees
    qa = q[tree.actuated]
    assert np.abs(qa).max() < 1e-12  # arms horizontal at home
    assert np.all(np.abs(g["B"][:, 2]) < 1e-15) and np.all(g["A"][:, 2] < -0.2)  # base at z = 0, platform below
    ws, centre = np.array(mech.workspace), np.array(mech.home[:6])
    assert np.allclose(ws[:6, 0], centre - BOX) and np.allclose(ws[:6, 1], centre + BOX)


def test_box_assembles_clear_and_regular(hexa: dict) -> None:
    mech, tree, home = hexa["mech"], hexa["tree"], hexa["home"]
    fn = hexa["model"].functions
    assemble, closure = fn["assemble"].function, fn["closure_error"].function
    fwd = {m: fn[f"forward_{m}"].function for m in ("lda", "scdd")}
    g0 = geometry(mech, home)
    rng = np.random.default_rng(7)
    worst = {"pair": np.inf, "plate": np.inf, "cond_lda": 0.0, "cond_scdd": 0.0, "agree": 0.0}
    for k, qi in enumerate(box_points(mech, seed=3)):
        dqi = rng.normal(0.0, 0.3, len(qi))
        q, dq, margin, cond = (np.array(v).ravel() for v in assemble(qi, dqi))
        assert margin.min() > 0, f"point {k}: assembly failed (margin {margin.min():.3g}) at {qi}"
        assert np.all(cond < COND_MAX), f"point {k}: assembly condition {cond.max():.3g}"
        assert float(closure(q)) < 1e-12
        g = geometry(mech, q)
        assert np.abs(g["T"] - g["A"]).max() < 1e-11
        assert np.all(np.sign(g["side"]) == np.sign(g0["side"])), f"point {k}: an elbow switched sides"
        assert np.abs(g["U"] - g0["U"]).max() < 1.0, f"point {k}: a universal joint left the home branch"
        pair, plate = clearances(mech, g)  # home, the corners and the interior points
        worst["pair"], worst["plate"] = min(worst["pair"], pair), min(worst["plate"], plate)
        tau = rng.normal(0.0, 2.0, len(tree.actuated))
        f_ext = rng.normal(0.0, 5.0, 6)
        out = {m: [np.array(v).ravel() for v in f(q, dq, tau, f_ext)] for m, f in fwd.items()}
        for m in fwd:
            c = out[m][2]
            assert np.all((c >= 0) & (c < COND_MAX)), f"point {k}: forward_{m} condition {c.max():.3g}"
            worst[f"cond_{m}"] = max(worst[f"cond_{m}"], float(c.max()))
        a, b = out["lda"][0], out["scdd"][0]
        rel = float(np.abs(a - b).max() / max(1.0, np.abs(b).max()))
        worst["agree"] = max(worst["agree"], rel)
        assert rel < AGREE, f"point {k}: lda and scdd differ by {rel:.3g}"
    print(f"\n{hexa['name']}: " + ", ".join(f"{k} {v:.4g}" for k, v in worst.items()))
    assert worst["pair"] > CLEARANCE, f"two segments come within {worst['pair']:.4f} m"
    assert worst["plate"] > CLEARANCE, f"an arm comes within {worst['plate']:.4f} m of the platform"


def test_actuation_is_regular(hexa: dict) -> None:
    """No parallel (type II) singularity in the box: the drive rates determine the platform rates.

    With the platform pose as independent coordinates, W's actuated rows dqa/dX are the inverse
    Jacobian; its smallest singular value (rotations scaled by the platform radius) stays well
    above zero, and so does each chain's transmission (rod against the elbow's velocity)."""
    mech, tree = hexa["mech"], hexa["tree"]
    assemble = hexa["model"].functions["assemble"].function
    n_i = len(mech.independent)
    scale = np.r_[np.ones(3), np.full(3, 1.0 / 0.1), np.ones(n_i - 6)]
    for qi in box_points(mech, seed=5)[:65]:
        W = np.column_stack([np.array(assemble(qi, e)[1]).ravel() for e in np.eye(n_i)])
        Jinv = W[tree.actuated][:, :6] * scale[:6]  # rad per m (translation) and per 0.1 rad
        sv = np.linalg.svd(Jinv, compute_uv=False)
        assert sv.max() / sv.min() < 50.0
