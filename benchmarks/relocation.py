"""Figure 19 and part of Figure 23 of Appendix E: fingertip relocation by Alg. 2 in the HFTS
against Appendix D's local exploration ([5]), on the six test objects of Fig. 13.

For each object: its planning cloud (world/point_cloud.cloud_for_planning), the planned best
grasp (primitives/grasp.plan_usable_grasp, the CLI's path), its rest lengths L0, and
``--samples`` desired rest lengths L* uniform in the 0.02 m ball around L0 (Fig. 19: 10^5).

* **Alg. 2** (primitives/hfts/relocation.plan_relocation, F1 and F2, the lower eq. 19 value
  wins): the residual |L - L*| at the contacts it returns. Time per call (both fingertips)
  ``warm``: the index's residual memo kept between calls of this grasp (the same contacts);
  ``cold``: the memo emptied before each call (contacts never seen: every R is a k-d query);
  nodes explored (tuples popped, per fingertip) and the pops the printed Alg. 2 would make
  (eq. 20's pruned tuples and repeats included).
* **[5]** (primitives/local_exploration.exploration_step, finger 1 = index): ``--steps``
  (N_max = 5) steps of alpha = 0.03; after each step the desired contact (centre - r n) is
  pressed back onto the surface: onto the tangent plane of its nearest cloud point, whose
  normal is the next step's (``--press nearest``: to the nearest cloud point itself, as first
  planned; with the 4 mm cloud and steps below a millimetre the fingertip then never moves);
  a step whose desired contact was more than 5 mm from the cloud "left the object" (Fig. 18).
* **bound**: the best |L - L*| any single fingertip unit gives F1 or F2 (the others fixed),
  ignoring reachability: what no one-fingertip relocation can beat on this cloud.

    .venv/bin/python benchmarks/relocation.py                       # 1000 targets per object
    .venv/bin/python benchmarks/relocation.py --samples 100000      # the seed's count
    .venv/bin/python benchmarks/relocation.py --objects bottle1 --samples 200 --beta 0.2 --eps-r 0.01
"""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from scipy.spatial import cKDTree

from knowexec.primitives.grasp import HFTSGraspParameters, plan_usable_grasp
from knowexec.primitives.hfts.relocation import BETA, EPS_R, plan_relocation, relocation_index, rest_lengths
from knowexec.primitives.local_exploration import ALPHA, N_MAX, exploration_step
from knowexec.world.allegro import allegro_model
from knowexec.world.objects import TEST_OBJECTS, grasp_object
from knowexec.world.point_cloud import cloud_for_planning

#: Fig. 23 of the seed: Alg. 2's average computation time (ms) and nodes explored.
SEED_FIG23 = {"bottle1": (30.7, 279.2), "bottle2": (32.1, 221.7), "jug": (19.4, 140.4),
              "rivella": (38.6, 194.1), "milk": (24.9, 137.6), "spray": (29.2, 197.7)}
#: A step of [5] whose desired contact is farther than this from the cloud left the object (m).
LEFT_OBJECT = 0.005
BALL = 0.02


def ball_targets(centre: np.ndarray, radius: float, n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, 3) points uniform in the ball of ``radius`` around ``centre``."""
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    return centre + radius * rng.random((n, 1)) ** (1.0 / 3.0) * v


def local_exploration(cloud_tree: cKDTree, cloud_p: np.ndarray, cloud_n: np.ndarray, contacts: np.ndarray,
                      normals: np.ndarray, target: np.ndarray, radius: float, steps: int, alpha: float,
                      finger: int = 0, press: str = "plane") -> tuple[np.ndarray, int]:
    """[5]'s steps on the cloud: (rest lengths after ``steps``, steps that left the object).

    Each step's desired contact (centre - r n) is pressed back onto the surface: ``plane``, onto
    the tangent plane of its nearest cloud point; ``nearest``, to that point itself (with the
    4 mm cloud a step of < 2 mm then never moves the fingertip). The normal becomes that point's."""
    tips = contacts + radius * normals
    n = normals[finger].copy()
    left = 0
    for _ in range(steps):
        centre = exploration_step(tips, n, target, alpha=alpha, finger=finger)
        want = centre - radius * n                                   # the desired contact point
        dist, j = cloud_tree.query(want)
        left += dist > LEFT_OBJECT
        n = cloud_n[j]
        q = cloud_p[j] if press == "nearest" else want - float((want - cloud_p[j]) @ n) * n
        tips = tips.copy()
        tips[finger] = q + radius * n
    return np.linalg.norm(tips - tips.mean(axis=0), axis=1), left


def unit_bound(h, contacts: np.ndarray, normals: np.ndarray, targets: np.ndarray, radius: float) -> np.ndarray:
    """(n,) the best |L - L*| over every unit for F1 or F2 (module doc)."""
    best = np.full(targets.shape[0], np.inf)
    for fo in (0, 1):
        p = np.repeat(contacts[None], h.n_units, axis=0)
        q = np.repeat(normals[None], h.n_units, axis=0)
        p[:, fo], q[:, fo] = h.space.points, h.space.normals
        ls = rest_lengths(p, q, radius)                              # (units, 3)
        for s in range(0, targets.shape[0], 256):
            t = targets[s:s + 256]
            d = np.linalg.norm(ls[None] - t[:, None], axis=2).min(axis=1)
            best[s:s + 256] = np.minimum(best[s:s + 256], d)
    return best


def run_object(name: str, args, hand) -> dict:
    obj = grasp_object(name)
    cloud = cloud_for_planning(obj, seed=args.seed)
    params = HFTSGraspParameters(seed=args.seed, table_size=args.table_size)
    found = plan_usable_grasp(cloud.points, cloud.normals, hand, params, mesh=obj.mesh, progress=False)
    plan, h, table = found.plan, found.hfts, found.table
    r = hand.fingertip_radius
    l0 = rest_lengths(plan.contacts, plan.normals, r)
    rng = np.random.default_rng(args.seed)
    targets = ball_targets(l0, BALL, args.samples, rng)
    ix = relocation_index(h, r)

    res, warm, nodes, pops, f1, moved, descended, dr = [], [], [], [], 0, 0, 0, []
    for t in targets:
        ch = plan_relocation(h, table, hand, plan.contacts, plan.normals, t, eps_R=args.eps_r, beta=args.beta, index=ix)
        b = ch.best
        res.append(float(np.linalg.norm(b.rest_lengths - t)))
        warm.append(ch.seconds)
        nodes += [c.explored for c in ch.candidates]
        pops += [c.literal_pops for c in ch.candidates]
        f1 += b.fingertip == 0
        moved += b.moved
        descended += b.descended > 0
        dr.append(b.residual - b.residual_old)
    cold = []
    for t in targets[:min(args.cold, len(targets))]:
        ix.residuals.clear()
        cold.append(plan_relocation(h, table, hand, plan.contacts, plan.normals, t, eps_R=args.eps_r,
                                    beta=args.beta, index=ix).seconds)

    tree = cKDTree(cloud.points)
    ex, left = [], 0
    for t in targets:
        ls, lft = local_exploration(tree, cloud.points, cloud.normals, plan.contacts, plan.normals, t, r,
                                    args.steps, args.alpha, press=args.press)
        ex.append(float(np.linalg.norm(ls - t)))
        left += lft
    start = np.linalg.norm(targets - l0, axis=1)
    bound = unit_bound(h, plan.contacts, plan.normals, targets, r)
    return dict(name=name, units=h.n_units, nodes_g=h.n_nodes, usable=found.usable, r0=plan.residual,
                start=start, alg2=np.array(res), ex=np.array(ex), bound=bound, warm=np.array(warm) * 1e3,
                cold=np.array(cold) * 1e3, nodes=np.array(nodes), pops=np.array(pops),
                f1=f1 / len(targets), moved=moved / len(targets), descended=descended / len(targets),
                left=left / (len(targets) * max(args.steps, 1)), dr=np.array(dr))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=1000, help="desired rest lengths per object (seed: 100000)")
    ap.add_argument("--objects", nargs="*", default=list(TEST_OBJECTS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--table-size", type=int, default=1_000_000)
    ap.add_argument("--eps-r", type=float, default=EPS_R)
    ap.add_argument("--beta", type=float, default=BETA)
    ap.add_argument("--steps", type=int, default=N_MAX, help="[5]'s steps (N_max)")
    ap.add_argument("--alpha", type=float, default=ALPHA, help="[5]'s step size")
    ap.add_argument("--press", choices=("plane", "nearest"), default="plane",
                    help="[5]'s step pressed back onto the nearest cloud point's tangent plane, or to the point")
    ap.add_argument("--cold", type=int, default=100, help="calls timed with an empty residual memo")
    args = ap.parse_args(argv)
    if args.samples < 1 or args.cold < 0 or args.steps < 0:
        ap.error("--samples must be >= 1, --cold and --steps >= 0")

    hand = allegro_model()
    print(f"# Fingertip relocation: {args.samples} desired rest lengths in a {BALL} m ball per object; "
          f"Alg. 2 eps_R = {args.eps_r}, beta = {args.beta}; [5] alpha = {args.alpha}, {args.steps} steps, "
          f"press {args.press}; "
          f"table {args.table_size}; seed {args.seed}\n")
    rows = []
    for name in args.objects:
        t = time.perf_counter()
        rows.append(run_object(name, args, hand))
        print(f"{name}: {time.perf_counter() - t:.1f} s", file=sys.stderr, flush=True)

    print("## Fig. 19: residual |L - L*| (mm), mean / median\n")
    print("| object | units | start | Alg. 2 | [5] local exploration | [5] steps off the object | one-unit bound "
          "| Alg. 2: F1 wins | moved | descended | R - R_o (mm) mean / max |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for w in rows:
        mm = lambda a: f"{1e3 * a.mean():.2f} / {1e3 * np.median(a):.2f}"     # noqa: E731
        print(f"| {w['name']} | {w['units']} | {mm(w['start'])} | {mm(w['alg2'])} | {mm(w['ex'])} | "
              f"{100 * w['left']:.1f} % | {mm(w['bound'])} | {100 * w['f1']:.0f} % | {100 * w['moved']:.0f} % | "
              f"{100 * w['descended']:.0f} % | {1e3 * w['dr'].mean():.2f} / {1e3 * w['dr'].max():.2f} |")
    print("\nThe seed's Fig. 19 is a plot without printed numbers: Alg. 2's residuals lower than [5]'s and "
          "less object dependent.\n")
    print("## Fig. 23 (part): Alg. 2 per call, F1 and F2 one after the other\n")
    print("| object | HFTS nodes | warm ms mean / p95 | cold ms mean / p95 | nodes explored / fingertip "
          "| printed Alg. 2's pops | seed ms | seed nodes |")
    print("|---|---|---|---|---|---|---|---|")
    for w in rows:
        s_ms, s_nodes = SEED_FIG23.get(w["name"], (float("nan"), float("nan")))
        cold = (f"{w['cold'].mean():.2f} / {np.percentile(w['cold'], 95):.2f}" if w["cold"].size else "-")
        print(f"| {w['name']} | {w['nodes_g']} | {w['warm'].mean():.2f} / {np.percentile(w['warm'], 95):.2f} | "
              f"{cold} | {w['nodes'].mean():.1f} | {w['pops'].mean():.0f} | {s_ms} | {s_nodes} |")
    allres = np.concatenate([w["alg2"] for w in rows])
    allex = np.concatenate([w["ex"] for w in rows])
    print(f"\nAll objects: Alg. 2 {1e3 * allres.mean():.2f} mm, [5] {1e3 * allex.mean():.2f} mm mean residual; "
          f"grasps usable: {', '.join(w['name'] for w in rows if w['usable']) or 'none'}.")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
