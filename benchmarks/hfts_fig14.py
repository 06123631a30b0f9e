"""Figure 14 of Appendix E: Alg. 1 on the six test objects, side by side with the seed.

For each object: the fingertip units, levels and nodes of its HFTS, the average time of
one run of Alg. 1 (maxIter = 100 per level, a stop condition that is always false) and the
average number of runs to a stable, collision-free grasp (a run whose grasp is not force
closure, collides with the object or cannot reach its contacts is followed by another run,
as in the seed's Sec. VI-A). Also: the reachability table's build time and size, and the
time of Q per grasp, the fast exact path against qhull, with their agreement.

    .venv/bin/python benchmarks/hfts_fig14.py                 # 100 grasps per object
    .venv/bin/python benchmarks/hfts_fig14.py --runs 20 --partial
    .venv/bin/python benchmarks/hfts_fig14.py --runs 20 --final-candidates 1 --max-refinements -1   # Alg. 1's result alone

``time(s)`` is the wall time of a run (``GraspPlan.time_s``), ``cpu(s)`` this process's CPU
time for it (less sensitive to other processes on the machine).

``--partial`` plans on a single-view depth-camera cloud (world/point_cloud.camera_cloud,
Kinect-like noise) instead of the whole-surface cloud; the collision check is against the
object's mesh and "stable" uses the mesh's normals at the planned contacts.
"""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from knowexec.primitives.hfts.planner import (FINAL_CANDIDATES, MAX_REFINEMENTS, ObjectCollider, build_hfts,
                                              plan_grasp)
from knowexec.primitives.hfts.quality import epsilon_qhull, fast_epsilon
from knowexec.primitives.hfts.reachability import reachability_table
from knowexec.world.allegro import allegro_model
from knowexec.world.objects import TEST_OBJECTS, grasp_object
from knowexec.world.point_cloud import camera_cloud, camera_looking_at, cloud_for_planning

#: Figure 14 of the seed: units, levels, nodes, average time (s), average runs.
SEED_FIG14 = {
    "bottle1": (2736, 6, 5672, 9.71, 1.04),
    "bottle2": (3102, 6, 6321, 10.23, 1.07),
    "jug": (2671, 5, 3227, 8.26, 1.12),
    "rivella": (2273, 6, 5124, 9.36, 1.02),
    "milk": (2696, 5, 3204, 7.32, 1.03),
    "spray": (3207, 6, 6926, 12.69, 1.06),
}
MAX_ATTEMPTS = 20


def _cloud(obj, partial: bool, seed: int):
    if not partial:
        c = cloud_for_planning(obj, seed=seed)
        return c.points, c.normals
    lo, hi = obj.mesh.bounds
    centre = (lo + hi) / 2.0
    pose = camera_looking_at(centre, 0.6, azimuth=0.3, elevation=0.35)
    c = camera_cloud(obj, pose, seed=seed)
    return c.points, c.normals


def _stable_on_mesh(plan, mesh, mu: float = 0.5) -> bool:
    """Force closure with the mesh's own normals at the contacts (partial clouds)."""
    _, _, tri = mesh.nearest.on_surface(plan.contacts)
    n = mesh.face_normals[tri]
    centre = mesh.centroid
    size = float(np.max(np.linalg.norm(mesh.vertices - centre, axis=1)))
    return fast_epsilon(plan.contacts, n, mu, 8, centre, size) > 0.0


def _q_timing(h, n_grasps: int, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    pts, nrm = h.space.points, h.space.normals
    fast_fc, fast_nfc, ref_t, mismatch, maxdiff, n_pos = [], [], [], 0, 0.0, 0
    for _ in range(n_grasps):
        i = rng.choice(h.n_units, 3, replace=False)
        p, n = pts[i], nrm[i]
        t = time.process_time()
        a = fast_epsilon(p, n, 0.5, 8, h.centre, h.size)
        dt = time.process_time() - t
        (fast_fc if a > 0 else fast_nfc).append(dt)
        t = time.process_time()
        b = epsilon_qhull(p, n, centre=h.centre, length=h.size)
        ref_t.append(time.process_time() - t)
        mismatch += (a > 0) != (b > 0)
        if b > 0:
            n_pos += 1
            maxdiff = max(maxdiff, abs(a - b))
    return dict(fast_fc=np.mean(fast_fc) * 1e6 if fast_fc else float("nan"),
                fast_nfc=np.mean(fast_nfc) * 1e6 if fast_nfc else float("nan"),
                fast_all=np.mean(fast_fc + fast_nfc) * 1e6, qhull=np.mean(ref_t) * 1e6,
                n_fc=len(fast_fc), n=n_grasps, mismatch=mismatch, maxdiff=maxdiff, n_pos=n_pos)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100, help="stable grasps to plan per object (seed: 100)")
    ap.add_argument("--max-iter", type=int, default=100)
    ap.add_argument("--table-size", type=int, default=1_000_000)
    ap.add_argument("--objects", nargs="*", default=list(TEST_OBJECTS))
    ap.add_argument("--partial", action="store_true", help="single-view camera clouds")
    ap.add_argument("--cache-dir", default=None)
    ap.add_argument("--q-grasps", type=int, default=2000, help="random grasps for the Q timing")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--final-candidates", type=int, default=FINAL_CANDIDATES,
                    help="bottom-level tuples given a hand per run (1: Alg. 1's result alone)")
    ap.add_argument("--max-refinements", type=int, default=MAX_REFINEMENTS,
                    help="hand refinements per run over all final candidates (-1: hand candidates x tuples)")
    args = ap.parse_args(argv)

    hand = allegro_model()
    t = time.perf_counter()
    table = reachability_table(hand, size=args.table_size, cache_dir=args.cache_dir)
    load_s = time.perf_counter() - t
    size_mb = table.path.stat().st_size / 1e6 if table.path is not None else float("nan")
    print(f"reachability table: {table.size} configurations, built in {table.build_seconds:.1f} s, "
          f"{size_mb:.1f} MB on disk ({table.path}); loaded + k-d tree in {load_s:.1f} s")

    rows, qrows = [], []
    for name in args.objects:
        obj = grasp_object(name)
        pts, nrm = _cloud(obj, args.partial, args.seed)
        t = time.perf_counter()
        h = build_hfts(pts, nrm, radius=hand.fingertip_radius)
        build_s = time.perf_counter() - t
        collider = ObjectCollider(mesh=obj.mesh)
        times, cpu, attempts, reached = [], [], [], []
        fails = {"not force closure": 0, "collision": 0, "not reached": 0}
        seed = args.seed * 1_000_003
        for _ in range(args.runs):
            for k in range(1, MAX_ATTEMPTS + 1):
                c0 = time.process_time()
                plan = plan_grasp(pts, nrm, hand_model=hand, table=table, seed=seed, max_iter=args.max_iter,
                                  stop=lambda s: False, hfts=h, collider=collider,
                                  final_candidates=args.final_candidates,
                                  max_refinements=None if args.max_refinements < 0 else args.max_refinements)
                cpu.append(time.process_time() - c0)
                seed += 1
                times.append(plan.time_s)
                stable = plan.force_closure and (not args.partial or _stable_on_mesh(plan, obj.mesh))
                ok = stable and plan.collision_free and plan.reach_error <= 0.004
                if ok:
                    break
                fails["not force closure" if not stable else "collision" if not plan.collision_free
                      else "not reached"] += 1
            attempts.append(k)
            reached.append(ok)
        capped = sum(1 for a, ok in zip(attempts, reached) if not ok)
        rows.append((name, h.n_units, h.n_levels, h.n_nodes, float(np.mean(times)), float(np.mean(attempts)),
                     build_s, fails, capped, float(np.mean(cpu))))
        qrows.append((name, _q_timing(h, args.q_grasps, args.seed)))
        r = rows[-1]
        print(f"  {name}: {r[1]} units, {r[2]} levels, {r[3]} nodes, {r[4]:.3f} s/run ({r[9]:.3f} s CPU), {r[5]:.2f} runs "
              f"(HFTS built in {build_s:.2f} s; failed runs: {fails}; {r[8]} grasps without success in "
              f"{MAX_ATTEMPTS} runs)", flush=True)

    kind = "partial single-view clouds" if args.partial else "whole-surface clouds"
    print(f"\nFigure 14 ({kind}; {args.runs} stable grasps per object, maxIter = {args.max_iter}, "
          f"stopCondition always false; runs per grasp capped at {MAX_ATTEMPTS}: 'capped' grasps count {MAX_ATTEMPTS})")
    hdr = (f"{'object':<9}{'#units':>8}{'#levels':>8}{'#nodes':>8}{'time(s)':>9}{'cpu(s)':>8}{'runs':>6}"
           f"{'capped':>7}  |{'seed:units':>11}{'levels':>7}{'nodes':>7}{'time(s)':>8}{'runs':>6}  |{'time ratio':>11}")
    print(hdr)
    print("-" * len(hdr))
    for name, units, levels, nodes, tm, runs, _, _, capped, cpu_s in rows:
        s = SEED_FIG14.get(name, (0, 0, 0, float("nan"), float("nan")))
        print(f"{name:<9}{units:>8}{levels:>8}{nodes:>8}{tm:>9.3f}{cpu_s:>8.3f}{runs:>6.2f}{capped:>7}  |"
              f"{s[0]:>11}{s[1]:>7}{s[2]:>7}{s[3]:>8.2f}{s[4]:>6.2f}  |{s[3] / tm:>10.1f}x")
    print(f"\nQ per grasp (process CPU time, {args.q_grasps} random unit triples per object; "
          "fast exact path vs scipy qhull on the 24 wrenches)")
    print(f"{'object':<9}{'fast FC(us)':>12}{'fast nonFC':>11}{'fast all':>9}{'qhull(us)':>10}{'ratio':>7}"
          f"{'#FC':>6}{'sign diff':>10}{'max|dQ| (FC)':>14}")
    for name, q in qrows:
        print(f"{name:<9}{q['fast_fc']:>12.1f}{q['fast_nfc']:>11.1f}{q['fast_all']:>9.1f}{q['qhull']:>10.1f}"
              f"{q['qhull'] / q['fast_all']:>6.1f}x{q['n_fc']:>6}{q['mismatch']:>10}{q['maxdiff']:>14.2e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
