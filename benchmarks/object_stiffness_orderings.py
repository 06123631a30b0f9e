"""Benchmark: eq. 9's learned stiffness orderings against the seed's Figs. 6-9 (Appendix C,
Section IV-A) for the wine glass, the cup and the screwdriver (a side and a top grasp).

Per object and grasp: ``--n`` demonstrations recorded through the function ``knowexec demo
record robust_grasp_glass`` uses (``impedance_demos.record_perturbation_demos``: the grasp
planned, reached and closed by ``hfts_grasp``, held by ``object_impedance`` with the
demonstrator's stiffness, the second person's pushes and twists, the 240 Hz tracker), eq. 9
over them pooled (``learn_impedance.pooled_stiffness``), each block scaled to the controller's
defaults (400 N/m, 0.3 N m/rad geometric means) and its ordering in the seed's notation
(``~``: within 25 %) beside the seed's.

**The demonstrator's stiffness is ours** (``DEMONSTRATOR``): chosen with the seed's orderings
of Figs. 6-9, so a match is a recovery test (does eq. 9 give back the ordering the hand held
the object with, through the grasp's own compliance?), not a discovery.

**The second person** pushes each object as hard relative to its mass as the learned glass
task pushes the 150 g glass (peaks up to 2 N and 0.04 N m): ``2 N x m / 0.15 kg`` and
``0.04 N m x m / 0.15 kg`` (the 80 g screwdriver 1.07 N / 0.021 N m, the 10 g cup 0.13 N /
0.0027 N m). Measured first with the glass's 2 N / 0.04 N m on all: the screwdriver fell or DART
diverged in all 6 demonstrations (both grasps), the cup fell in 1 of 2.

A demonstration whose simulation **diverged** (DART; every screwdriver demonstration, about
4.5 s into the pushes) is cut before the push or twist it diverged in and used if at least 1 s
is left (the row says how many); one that dropped the object otherwise is left out.

**The grasp**: ``hfts_grasp`` on the cloud of seed 0 with Alg. 1 seeds 0, 1, ... until the
planned palm approaches the object from the side (the approach, palm -> the contacts'
centroid, within 45 deg of horizontal) or from the top (within 45 deg of straight down), the
grasp that the seed's Fig. 5 calls so; the seed found is the demonstration's ``grasp_seed``.

Measured (2 demonstrations of 6 s each, 2026-12-23): 1 of the 8 blocks recovered (the
screwdriver side's rotations); the learned orderings are the grasp's (slip, rolling and the
grasp springs in series with the object impedance), not the demonstrator's (NOTES).

    python benchmarks/object_stiffness_orderings.py [--n 2] [--seconds 6] [--workers 2]
        [--cases glass cup screwdriver_side screwdriver_top] [--keep DIR] [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np

#: case -> (object, grasp: side | top | any, the seed's ordering (translational, rotational), its figure)
CASES = {
    "glass": ("wine_glass", "any", ("k_tx < k_tz < k_ty", "k_rx ~ k_rz < k_ry"), "Fig. 6"),
    "cup": ("cup", "any", ("k_tx ~ k_tz < k_ty", "k_rx < k_rz < k_ry"), "Fig. 7"),
    "screwdriver_side": ("screwdriver", "side", ("k_tx ~ k_tz < k_ty", "k_rx ~ k_rz < k_ry"), "Fig. 8"),
    # the seed's caption writes "k_ty < k_rx ~ k_rz", a typo for the rotational k_ry
    "screwdriver_top": ("screwdriver", "top", ("k_tx ~ k_tz < k_ty", "k_ry < k_rx ~ k_rz"), "Fig. 9"),
}
#: The demonstrator's diagonal (object frame; N/m, N m/rad), per case: the seed's orderings.
DEMONSTRATOR = {
    "glass": ((250.0, 900.0, 400.0), (0.15, 0.45, 0.15)),
    "cup": ((300.0, 900.0, 300.0), (0.15, 0.45, 0.25)),
    "screwdriver_side": ((300.0, 900.0, 300.0), (0.15, 0.45, 0.15)),
    "screwdriver_top": ((300.0, 900.0, 300.0), (0.30, 0.10, 0.30)),
}
MAX_GRASP_SEEDS = 100
GLASS_MASS, GLASS_FORCE, GLASS_TORQUE = 0.150, 2.0, 0.04     # kg; the learned glass task's peaks (N, N m)


def approach_kind(plan) -> tuple[str, float]:
    """'side' / 'top' / 'other' and the approach's elevation (deg, -90: straight down)."""
    approach = plan.contacts.mean(axis=0) - plan.palm_pose[:3, 3]
    approach /= max(float(np.linalg.norm(approach)), 1e-12)
    elevation = math.degrees(math.asin(max(-1.0, min(1.0, float(approach[2])))))
    return ("top" if elevation < -45.0 else "side" if abs(elevation) < 45.0 else "other"), elevation


def find_grasp(obj_name: str, want: str, cloud_seed: int = 0) -> tuple[int, str, float, float]:
    """The first hfts_grasp seed whose usable grasp is of the kind wanted (module doc)."""
    from knowexec.executive.learn_impedance import GRASP_TABLE_SIZE
    from knowexec.primitives.grasp import HFTSGraspParameters, plan_usable_grasp
    from knowexec.world.allegro import allegro_model
    from knowexec.world.objects import grasp_object
    from knowexec.world.point_cloud import cloud_for_planning

    obj = grasp_object(obj_name)
    cloud = cloud_for_planning(obj, seed=cloud_seed)
    model = allegro_model()
    kinds: dict[str, int] = {}
    for seed in range(MAX_GRASP_SEEDS):       # one run of Alg. 1 each: hfts_grasp's first run at that seed
        found = plan_usable_grasp(cloud.points, cloud.normals, model,
                                  HFTSGraspParameters(seed=seed, table_size=GRASP_TABLE_SIZE, max_runs=1),
                                  mesh=obj.mesh, progress=False)
        kind, elev = approach_kind(found.plan)
        key = f"{kind}{'' if found.usable else ' (unusable)'}"
        kinds[key] = kinds.get(key, 0) + 1
        if found.usable and (want == "any" or kind == want):
            return seed, kind, elev, float(found.plan.quality)
    raise RuntimeError(f"no usable {want} grasp of the {obj_name} in hfts seeds 0..{MAX_GRASP_SEEDS - 1} "
                       f"(planned: {', '.join(f'{v} {k}' for k, v in sorted(kinds.items()))})")


def _before_divergence(demo, folder: Path):
    """A demonstration whose simulation diverged (DART, the screwdriver), cut before the push or
    twist it diverged in (the hand still held the object then), as held; None for any other."""
    import dataclasses
    import re

    from knowexec.executive.learn_impedance import PERTURB_START

    grasp = (demo.metadata.get("world") or {}).get("grasp") or {}
    found = re.search(r"t = ([0-9.]+) s", str(grasp.get("diverged") or ""))
    if not found:
        return None
    t_div = float(found.group(1))
    events = json.loads((folder / "ground_truth" / "teacher.json").read_text())["events"]
    start = max([e["start"] for e in events if e["start"] <= t_div], default=PERTURB_START)
    keep = demo.t < start - PERTURB_START
    if keep.sum() < 240:                                  # under 1 s held: nothing to learn from
        return None
    world = {**demo.metadata["world"], "dropped": False, "cut_before_divergence_s": start}
    return dataclasses.replace(demo, t=demo.t[keep], data=demo.data[keep], metadata={**demo.metadata, "world": world})


def run_case(args: tuple) -> dict:
    case, n, seconds, out = args
    from knowexec.executive.demos import DemoRequest
    from knowexec.executive.impedance_demos import PerturbationDemoParams, record_perturbation_demos
    from knowexec.executive.learn_impedance import held_demos, pooled_stiffness, scaled_diagonal
    from knowexec.knowledge.demos.folder import list_demonstrations, read_demonstration

    obj, want, seed_order, fig = CASES[case]
    t0 = time.perf_counter()
    grasp_seed, kind, elev, quality = find_grasp(obj, want)
    k_t, k_r = DEMONSTRATOR[case]
    folder = Path(out) / case
    from knowexec.world.objects import grasp_object

    mass = grasp_object(obj).mass
    params = PerturbationDemoParams(object=obj, seconds=seconds, object_stiffness=k_t, rotational_stiffness=k_r,
                                    grasp_seed=grasp_seed, perturb_force=GLASS_FORCE * mass / GLASS_MASS,
                                    perturb_torque=GLASS_TORQUE * mass / GLASS_MASS)
    if not (folder.is_dir() and list_demonstrations(folder)):        # --keep DIR again: learn only
        record_perturbation_demos(DemoRequest(task="robust_grasp_glass", n=n, out=folder, seed=0), params)
    recorded = [read_demonstration(f) for f in list_demonstrations(folder)]
    cut = [_before_divergence(d, f) for d, f in zip(recorded, list_demonstrations(folder))]
    demos = held_demos([c or d for c, d in zip(cut, recorded)])   # as knowexec learn: a dropped one is left out
    rs = pooled_stiffness(demos)
    lt, lr = scaled_diagonal(rs.K)
    t_order, r_order = rs.ordering()
    return {"case": case, "object": obj, "grasp": kind, "elevation_deg": elev, "grasp_seed": grasp_seed,
            "quality": quality, "figure": fig, "perturb": [params.perturb_force, params.perturb_torque], "demonstrator_t": list(k_t), "demonstrator_r": list(k_r),
            "k_t": lt.tolist(), "k_r": lr.tolist(), "learned": [t_order, r_order], "seed": list(seed_order),
            "holds": [t_order == seed_order[0], r_order == seed_order[1]], "samples": rs.n_used,
            "truncated": sum(c is not None for c in cut),
            "dropped": [bool(d.metadata["world"]["dropped"]) for d in recorded], "wall_s": time.perf_counter() - t0}


def report(rows: list[dict], n: int, seconds: float) -> None:
    print(f"\n{seconds:g} s demonstrations; eq. 9 scaled per block to 400 N/m, "
          "0.3 N m/rad geometric means; ~ within 25 %. The demonstrator's stiffness was chosen with the seed's "
          "orderings (a match is a recovery test, not a discovery).\n")
    print("| object | grasp (hfts seed, approach elevation) | demonstrator k_t / k_r | learned k_t (N/m) | "
          "learned k_r (N m/rad) | learned ordering | seed's ordering | holds (t, r) |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        if "error" in r:
            print(f"| {r['object']} | {r['case']}: {r['error']} | | | | | | |")
            continue
        drop = f"; held through {len(r['dropped']) - sum(r['dropped'])} of {len(r['dropped'])} demonstrations"
        if r.get("truncated"):
            drop += f", {r['truncated']} used up to the push the simulation diverged in"
        print(f"| {r['object']} | {r['grasp']} (seed {r['grasp_seed']}, {r['elevation_deg']:.0f} deg; pushes "
              f"{r['perturb'][0]:.2g} N / {r['perturb'][1]:.2g} N m){drop} | "
              f"{'/'.join(f'{v:g}' for v in r['demonstrator_t'])} / {'/'.join(f'{v:g}' for v in r['demonstrator_r'])} | "
              f"{', '.join(f'{v:.0f}' for v in r['k_t'])} | {', '.join(f'{v:.3f}' for v in r['k_r'])} | "
              f"{r['learned'][0]}; {r['learned'][1]} | {r['seed'][0]}; {r['seed'][1]} ({r['figure']}) | "
              f"{'yes' if r['holds'][0] else 'no'}, {'yes' if r['holds'][1] else 'no'} |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=2, help="demonstrations per object/grasp (default 2)")
    ap.add_argument("--seconds", type=float, default=6.0, help="s perturbed per demonstration (default 6)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--keep", type=Path, help="keep the demonstrations in DIR/CASE (given again: learn from them)")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    wall0 = time.perf_counter()
    rows = []
    with tempfile.TemporaryDirectory() as tmp, \
            ProcessPoolExecutor(max_workers=args.workers, mp_context=get_context("spawn")) as pool:
        out = str(args.keep) if args.keep is not None else tmp
        futures = {c: pool.submit(run_case, (c, args.n, args.seconds, out)) for c in args.cases}
        for c, f in futures.items():
            try:
                rows.append(f.result())
            except Exception as exc:                     # one case's failure is a row, not the end
                rows.append({"case": c, "object": CASES[c][0], "error": f"{type(exc).__name__}: {exc}"})
            print(f"  {c} done", file=sys.stderr)
    report(rows, args.n, args.seconds)
    print(f"\n{len(rows)} cases in {time.perf_counter() - wall0:.0f} s wall")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
