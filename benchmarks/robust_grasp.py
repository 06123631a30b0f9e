"""Benchmark: the robust glass grasp (Appendix C, Section V-B) -- perturbations survived, the
learned object stiffness (eq. 9, with and without eq. 10's workspace) against a constant one
of the same norm.

The learned task is what ``knowexec learn robust_grasp_glass`` writes from demonstrations
recorded as ``knowexec demo record robust_grasp_glass`` records them (``--demos DIR``: from
that folder; else ``--n-demos`` of ``--demo-seconds`` recorded first, seeds 0, 1, ...). Each
condition runs that task through ``run_task`` (the path of ``knowexec run``) with
``--set``-style overrides of the hold segment (id 2):

* ``learned + workspace``: the task as learned (eq. 9's sqrt reading, eq. 10 gain 1);
* ``learned``: ``--set 2:workspace_gain=0`` (eq. 10 off);
* ``learned (eq. 9 as is)``: eq. 9's diagonal itself, ``--set 2:object_stiffness=...``
  (not run by default: ``--conditions``);
* ``constant``: every direction of a block the same, of the learned block's norm
  (``k_c = |k| / sqrt(3)``, translational and rotational apart), workspace off.

Each run is one seed (``perturb_seed`` 100 + i: never a demonstration's) of the second
person's schedule cut to ``--events`` pushes and twists (peaks up to 2 N / 0.04 N m, from a
quarter of them, the learned task's); the cloud the grasp is planned on stays the
demonstrations' (``cloud_seed`` 0), so every run holds the demonstrated grasp. An event is
**survived** when the glass is not dropped and, 1 s after the event ends, is back within
``--back-mm`` (10 mm) and ``--back-deg`` (10 deg) of its pose when the event started (the
held object's pose from ``object_impedance``'s ``obj_*`` signals, in the palm frame). A drop
ends the run: that event and the later ones are not survived. Also listed: the largest
excursion during events (mm, deg) and eq. 10's share of samples outside the 2-sigma workspace.

    python benchmarks/robust_grasp.py [--events 10] [--seeds 5] [--workers 2] [--demos DIR]
        [--conditions ...] [--json out.json]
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

from knowexec.executive.demos import DemoRequest
from knowexec.executive.impedance_demos import PerturbationDemoParams, record_perturbation_demos
from knowexec.executive.learn_impedance import (
    PERTURB_START,
    WORKSPACE_DIR,
    deployed_diagonal,
    fit_demo_workspace,
    pooled_stiffness,
    task_documents,
)
from knowexec.executive.overrides import apply_overrides, parse_override
from knowexec.executive.runner import RunOptions, run_task
from knowexec.executive.vocabulary import default_vocabulary
from knowexec.knowledge.loader import load_spec_file
from knowexec.world.perturbation import PerturbationParams, PerturbationSchedule

CONDITIONS = ("learned + workspace", "learned", "learned (eq. 9 as is)", "constant")
DEFAULT_CONDITIONS = ("learned + workspace", "learned", "constant")      # 15 runs: ~13 min on 2 cores
FORCE, TORQUE = 2.0, 0.04   # the learned task's second person
AFTER = 1.0                 # s after an event ends the glass is checked
OBJ = ("obj_dx", "obj_dy", "obj_dz", "obj_droll", "obj_dpitch", "obj_dyaw")


def learned_task(demos_dir: Path, out: Path) -> dict:
    """Learn as ``knowexec learn robust_grasp_glass`` does (its functions), into ``out``."""
    from knowexec.knowledge.demos.folder import list_demonstrations, read_demonstration

    demos = [read_demonstration(f) for f in list_demonstrations(demos_dir)]
    rs = pooled_stiffness(demos)
    k_t, k_r = deployed_diagonal(rs, "sqrt")
    e_t, e_r = deployed_diagonal(rs, "eq9")
    ws = fit_demo_workspace(demos)
    ws.save(out / WORKSPACE_DIR)
    return {"k_t": k_t.tolist(), "k_r": k_r.tolist(), "eq9_t": e_t.tolist(), "eq9_r": e_r.tolist(),
            "workspace": str(out / WORKSPACE_DIR), "demos": len(demos), "samples": rs.n_used}


def overrides(condition: str, learned: dict) -> list[str]:
    k_t, k_r = np.asarray(learned["k_t"]), np.asarray(learned["k_r"])
    if condition == "learned + workspace":
        return []
    if condition == "learned":
        return ["2:workspace_gain=0"]
    if condition == "learned (eq. 9 as is)":
        return ["2:workspace_gain=0", f"2:object_stiffness={list(learned['eq9_t'])}",
                f"2:object_rotational_stiffness={list(learned['eq9_r'])}"]
    c_t, c_r = float(np.linalg.norm(k_t) / math.sqrt(3)), float(np.linalg.norm(k_r) / math.sqrt(3))
    return ["2:workspace_gain=0", f"2:object_stiffness={[c_t] * 3}", f"2:object_rotational_stiffness={[c_r] * 3}"]


def schedule_end(seed: int, events: int) -> tuple[float, list]:
    """The perturb_end that cuts seed's schedule to ``events`` events, and those events."""
    full = PerturbationSchedule(PerturbationParams(start=PERTURB_START, end=PERTURB_START + 4.0 * events,
                                                   force_range=(0.25 * FORCE, FORCE),
                                                   torque_range=(0.25 * TORQUE, TORQUE)), seed=seed)
    ev = full.events[:events]
    return ev[-1].start + 1e-3, ev


def run_one(args: tuple) -> dict:
    """One condition, one perturbation seed (runs in a worker)."""
    condition, seed, events, learned, folder, back_mm, back_deg = args
    from knowexec.learners.object_stiffness import Workspace

    end, ev = schedule_end(seed, events)
    hold = ev[-1].end + AFTER + 0.5 - 1.9                 # the hold segment starts ~1.9-2.1 s in
    docs = task_documents("robust_grasp_glass", np.asarray(learned["k_t"]), np.asarray(learned["k_r"]), hold=hold,
                          perturb_end=end, perturb_seed=seed, workspace=WORKSPACE_DIR)
    path = Path(folder) / f"task_{abs(hash((condition, seed))) % 10**8}.yaml"
    import yaml
    path.write_text(yaml.safe_dump_all(docs, sort_keys=False))
    vocab = default_vocabulary()
    obj, task = load_spec_file(path, vocab)
    task = apply_overrides(task, [parse_override(o) for o in overrides(condition, learned)])
    t0 = time.perf_counter()
    res = run_task(task, {obj.object: obj}, RunOptions(seed=seed, world_options={"cloud_seed": 0}), vocab)
    col = res.trace.series()
    t = np.asarray(col["true_t"] if "true_t" in col else col["t"], dtype=float)       # world time
    d = np.column_stack([np.asarray(col[c], dtype=float) for c in OBJ]) if OBJ[0] in col else np.full((len(t), 6), np.nan)
    dropped = res.status != "succeeded"
    t_last = float(t[-1])
    ws = Workspace.load(learned["workspace"])
    ok = np.isfinite(d).all(axis=1)
    disp = d[ok] * np.array([1e-3] * 3 + [1.0] * 3)        # m, deg (the workspace's units)
    outside = float(np.mean(~ws.inside(disp))) if ok.any() else math.nan
    per_event = []
    for e in ev:
        i0, i1 = np.searchsorted(t, e.start), np.searchsorted(t, e.end + AFTER)
        if dropped and e.end + AFTER > t_last - 1e-6 or i1 >= len(t) or not (ok[i0] and ok[i1]):
            per_event.append({"survived": False, "back_mm": math.nan, "back_deg": math.nan,
                              "peak_mm": math.nan, "peak_deg": math.nan, "kind": e.kind})
            continue
        back_mm_v = float(np.linalg.norm(d[i1, :3] - d[i0, :3]))
        back_deg_v = _angle(d[i0, 3:], d[i1, 3:])
        seg = d[i0:i1 + 1]
        peak_mm = float(np.nanmax(np.linalg.norm(seg[:, :3] - d[i0, :3], axis=1)))
        peak_deg = float(max(_angle(d[i0, 3:], r) for r in seg[::20, 3:]))
        per_event.append({"survived": bool(back_mm_v <= back_mm and back_deg_v <= back_deg), "back_mm": back_mm_v,
                          "back_deg": back_deg_v, "peak_mm": peak_mm, "peak_deg": peak_deg, "kind": e.kind})
    return {"condition": condition, "seed": seed, "status": res.status, "reason": res.reason, "dropped": dropped,
            "events": per_event, "outside": outside, "sim_s": res.sim_time, "wall_s": time.perf_counter() - t0}


def _angle(rpy_a: np.ndarray, rpy_b: np.ndarray) -> float:
    from knowexec.transforms import rpy_to_matrix

    ra, rb = rpy_to_matrix(np.radians(rpy_a)), rpy_to_matrix(np.radians(rpy_b))
    c = (np.trace(ra.T @ rb) - 1.0) / 2.0
    return float(np.degrees(math.acos(min(1.0, max(-1.0, c)))))


def report(runs: list[dict], learned: dict, args) -> None:
    n = args.events * args.seeds
    kt, kr = learned["k_t"], learned["k_r"]
    print(f"\nLearned (eq. 9 over {learned['demos']} demonstration(s), {learned['samples']} tracked poses), sqrt "
          f"reading: k_t = {', '.join(f'{v:.0f}' for v in kt)} N/m, k_r = {', '.join(f'{v:.3f}' for v in kr)} N m/rad;"
          f" eq. 9 as is: k_t = {', '.join(f'{v:.0f}' for v in learned['eq9_t'])}, "
          f"k_r = {', '.join(f'{v:.3f}' for v in learned['eq9_r'])}; constant: "
          f"{np.linalg.norm(kt) / math.sqrt(3):.0f} N/m, {np.linalg.norm(kr) / math.sqrt(3):.3f} N m/rad\n")
    print(f"Survived: no drop and back within {args.back_mm:g} mm and {args.back_deg:g} deg of the pre-event pose "
          f"{AFTER:g} s after the event; {args.seeds} runs x {args.events} events (perturbation seeds "
          f"{args.seed}..{args.seed + args.seeds - 1})\n")
    print("| stiffness | survived | dropped runs | back mm (median / max) | back deg (median / max) | "
          "peak mm (median) | peak deg (median) | outside 2-sigma |")
    print("|---|---|---|---|---|---|---|---|")
    for c in CONDITIONS:
        rs = [r for r in runs if r["condition"] == c]
        if not rs:
            continue
        ev = [e for r in rs for e in r["events"]]
        surv = sum(e["survived"] for e in ev)
        def stat(key, f):
            v = np.array([e[key] for e in ev], dtype=float)
            v = v[np.isfinite(v)]
            return f(v) if len(v) else math.nan
        print(f"| {c} | {surv}/{n} | {sum(r['dropped'] for r in rs)}/{len(rs)} | "
              f"{stat('back_mm', np.median):.1f} / {stat('back_mm', np.max):.1f} | "
              f"{stat('back_deg', np.median):.1f} / {stat('back_deg', np.max):.1f} | "
              f"{stat('peak_mm', np.median):.1f} | {stat('peak_deg', np.median):.1f} | "
              f"{100 * np.nanmean([r['outside'] for r in rs]):.1f} % |")
    fails = [(r["condition"], r["seed"], r["reason"]) for r in runs if r["dropped"]]
    for c, s, why in fails:
        print(f"\n- {c}, seed {s}: {why}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--events", type=int, default=10, help="pushes/twists per run (default 10)")
    ap.add_argument("--seeds", type=int, default=5, help="runs per condition (default 5)")
    ap.add_argument("--seed", type=int, default=100, help="the first perturbation seed (default 100)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--demos", type=Path, help="demonstration folders (default: record --n-demos first)")
    ap.add_argument("--n-demos", type=int, default=2)
    ap.add_argument("--demo-seconds", type=float, default=6.0)
    ap.add_argument("--back-mm", type=float, default=10.0)
    ap.add_argument("--back-deg", type=float, default=10.0)
    ap.add_argument("--conditions", nargs="+", default=list(DEFAULT_CONDITIONS), choices=CONDITIONS,
                    help="default: the learned with and without the workspace and the constant")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    wall0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        demos = args.demos
        if demos is None:
            demos = tmp / "demos"
            print(f"recording {args.n_demos} demonstration(s) of {args.demo_seconds:g} s ...", file=sys.stderr)
            record_perturbation_demos(DemoRequest(task="robust_grasp_glass", n=args.n_demos, out=demos, seed=0,
                                                  say=lambda m: print(m, file=sys.stderr)),
                                      PerturbationDemoParams(seconds=args.demo_seconds))
        learned = learned_task(demos, tmp)
        jobs = [(c, args.seed + i, args.events, learned, str(tmp), args.back_mm, args.back_deg)
                for c in args.conditions for i in range(args.seeds)]
        with ProcessPoolExecutor(max_workers=args.workers, mp_context=get_context("spawn")) as pool:
            runs = []
            for r in pool.map(run_one, jobs):
                runs.append(r)
                print(f"  {r['condition']}, seed {r['seed']}: {r['status']}, "
                      f"{sum(e['survived'] for e in r['events'])}/{len(r['events'])} survived, "
                      f"{r['wall_s']:.0f} s", file=sys.stderr)
    report(runs, learned, args)
    print(f"\n{len(runs)} runs in {time.perf_counter() - wall0:.0f} s wall")
    if args.json:
        args.json.write_text(json.dumps({"learned": learned, "runs": runs, "args": {
            k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()}}, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
