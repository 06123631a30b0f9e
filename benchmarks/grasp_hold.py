"""The supported-weight test (Appendix D, Table II; Appendix E, Fig. 17) and the shaking test
(Appendix E, Fig. 22) on the six test objects of Fig. 13, for the three systems side by side:
no adaptation, Appendix D's adaptation (stiffness by GMR, else local exploration of finger 1,
the seed's [5]) and Appendix E's (stiffness by GMR, else Alg. 2 relocation in the HFTS).

Each run is the shipped ``grasp_and_hold`` task (``knowexec run grasp_and_hold``: the same spec,
model and ``run_task``; only the object, the adaptation and the pour or the shake differ): plan
in the HFTS and close (``hfts_grasp``, the same plan seed for the three systems: the same grasp),
lift 8 cm and hold (``grasp_hold``) while pepper is poured in at ``--rate`` kg/s; the supported
weight is the object's weight (empty + poured) when the seed's criterion ends the hold (predicted
unstable for 2 s, or the object slipped 2 cm in the hand), or the limit if it never does.
Repeats differ in the world's seed (the tactile noise), not in the perceived cloud (the plan).
Runs go to ``--workers`` processes.

    python benchmarks/grasp_hold.py                                   # 6 objects x 3 systems x 5 repeats
    python benchmarks/grasp_hold.py --objects bottle1 --repeats 2     # a quick look
    python benchmarks/grasp_hold.py --test shake --axis z             # Fig. 22's vertical shaking

Printed: mean ± std per object and system (grams; m/s^2 for shaking), beside the seed's
figures, and the adaptation statistics of Fig. 23 from the runs' events (relocations per run,
Alg. 2's time per call and nodes explored, the rest-length error after a relocation, the share
of adaptations that were relocations).
"""
from __future__ import annotations

import argparse
import json
import shutil
import statistics
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

OBJECTS = ("bottle1", "bottle2", "jug", "rivella", "milk", "spray")
SYSTEMS = {"without": "none", "with [5]": "local_exploration", "improved": "hfts"}
HAND = Path(__file__).resolve().parents[1] / "knowledge" / "shipped" / "hand"
SHIPPED = HAND / "grasp_and_hold.yaml"
SHIPPED_TEXT = SHIPPED.read_text(encoding="utf-8")      # read once: the runs share one spec

#: Fig. 17 (grams): the object's weight, without, with [5], improved (mean, std).
SEED_FIG17 = {
    "bottle1": (34, (55.1, 7.11), (153.1, 12.31), (165.3, 13.27)),
    "bottle2": (39, (62.8, 6.63), (102.3, 13.38), (121.3, 9.91)),
    "jug": (112, (125.3, 14.90), (147.4, 9.62), (162.1, 13.12)),
    "rivella": (24, (36.0, 6.96), (76.5, 9.4), (92.7, 7.45)),
    "milk": (34, (63.5, 8.20), (151.8, 7.24), (157.4, 8.35)),
    "spray": (63, (75.7, 7.21), (102.2, 6.02), (121.6, 7.15)),
}


#: Fig. 22's shaking: the directions (the horizontal one perpendicular to the palm) and the fills (kg).
SHAKES = {"horizontal": ("palm", (1.0, 0.0, 0.0)), "vertical": ("world", (0.0, 0.0, 1.0))}
SHAKE_FILLS = (0.01, 0.02, 0.03, 0.04, 0.05)
SHAKE_RAMP = 24.0            # s from 2 to 8 m/s^2


def task_text(name: str, adaptation: str, plan_seed: int, *, rate: float = 0.0, limit: float = 0.0,
              shake: str | None = None, fill: float = 0.0) -> str:
    """The shipped grasp_and_hold spec for another object and adaptation, with the pour of the
    supported-weight test, or ``fill`` kg in it and the shaking of Fig. 22 (no pour)."""
    text = SHIPPED_TEXT
    text = text.replace("bottle1", name).replace("adaptation: hfts", f"adaptation: {adaptation}")
    start = text.index("initial_state:")
    end = text.index("\n", start)
    if shake is None:
        state = f"initial_state: {{{name}: {{pour_start: 4.0, pour_rate: {rate}, pour_limit: {limit}}}}}"
        hold = (limit / rate) + 10.0
    else:
        state = ""
        hold = 2.0 + SHAKE_RAMP + 4.0
        frame, direction = SHAKES[shake]
        text = text.replace("      adaptation:", f"      shake_direction: {list(direction)}\n      shake_frame: {frame}\n"
                            f"      shake_ramp: {SHAKE_RAMP:g}\n      adaptation:")
    text = text[:start] + state + text[end:]
    text = text.replace("parameters: {seed: 0, max_runs: 10}", f"parameters: {{seed: {plan_seed}, max_runs: 10}}")
    text = text.replace("stop: {elapsed: {seconds: 60}}", f"stop: {{elapsed: {{seconds: {hold:g}}}}}") \
               .replace("timeout: 65", f"timeout: {hold + 5:g}")
    objects = f"object: {name}\nkind: rigid\nmesh: {name}\nload: {fill}\n---\n"
    return objects + text


def run_one(job: dict) -> dict:
    """One run of the task (in a worker process): what it held, or the acceleration it withstood,
    and what the adaptation did."""
    from knowexec.executive.runner import RunOptions, run_task
    from knowexec.executive.vocabulary import default_vocabulary
    from knowexec.knowledge.loader import load_spec_file

    name, system, repeat = job["object"], job["system"], job["repeat"]
    work = Path(job["folder"]) / f"{name}-{SYSTEMS[system]}-{repeat}-{job.get('fill', 0)}-{job.get('shake')}"
    work.mkdir(parents=True, exist_ok=True)
    shutil.copytree(HAND / "models", work / "models", dirs_exist_ok=True)
    path = work / "task.yaml"
    path.write_text(task_text(name, SYSTEMS[system], job["plan_seed"], rate=job.get("rate", 0.0),
                              limit=job.get("limit", 0.0), shake=job.get("shake"), fill=job.get("fill", 0.0)),
                    encoding="utf-8")
    obj, task = load_spec_file(path, default_vocabulary())
    t0 = time.perf_counter()
    # the repeats differ in the tactile noise; the perceived cloud (so the plan) is the same
    r = run_task(task, {name: obj}, RunOptions(seed=repeat, world_options={"cloud_seed": 0}))
    events = [e for e in r.trace.events if e.kind in ("relocation", "relocated", "stiffness", "stability")]
    hold = r.segments[1] if len(r.segments) == 2 else None
    held = r.outcome.get("mass_kg", float("nan")) if hold is not None else float("nan")
    # the shaking: the acceleration of the stroke under way when the hold ended (8: it never gave out)
    if hold is None:
        accel = float("nan")
    elif hold.status == "succeeded":
        accel = 8.0
    else:
        accel = max(2.0, float(hold.final_internals.get("shake_acceleration", 2.0)))
    return {**{k: v for k, v in job.items() if k != "folder"}, "status": r.status, "reason": r.reason,
            "grams": 1e3 * held, "accel": accel, "lifted": hold is not None, "wall": time.perf_counter() - t0,
            "events": [{"kind": e.kind, **{k: v for k, v in e.data.items() if k != "path"}} for e in events]}


def _mean_std(xs: list[float]) -> str:
    xs = [x for x in xs if x == x]
    if not xs:
        return "-"
    return f"{statistics.fmean(xs):.1f} ± {statistics.stdev(xs) if len(xs) > 1 else 0.0:.1f}"


def print_weights(results: list[dict], objects: list[str]) -> None:
    print("\n**Supported weight (g)**, mean ± std over the repeats; seed's Fig. 17 in brackets\n")
    print("| object | empty (seed) | " + " | ".join(SYSTEMS) + " |")
    print("|---|---|" + "---|" * len(SYSTEMS))
    for name in objects:
        seed = SEED_FIG17[name]
        cells = []
        for i, system in enumerate(SYSTEMS):
            xs = [r["grams"] for r in results if r["object"] == name and r["system"] == system]
            s_mean, s_std = seed[1 + i]
            cells.append(f"{_mean_std(xs)} ({s_mean:g} ± {s_std:g})")
        print(f"| {name} | {seed[0]} | " + " | ".join(cells) + " |")


def plot_weights(path: Path, results: list[dict], objects: list[str]) -> None:
    """Fig. 17 as bars: ours (filled, std as error bars) beside the seed's (hatched)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(9, 3.8))
    width = 0.13
    for i, system in enumerate(SYSTEMS):
        ours = [[r["grams"] for r in results if r["object"] == o and r["system"] == system and r["grams"] == r["grams"]]
                for o in objects]
        x = np.arange(len(objects)) + (i - 1) * 2.2 * width
        ax.bar(x - width / 2, [np.mean(v) if v else 0 for v in ours], width,
               yerr=[np.std(v) if v else 0 for v in ours], label=f"{system} (here)", color=f"C{i}")
        ax.bar(x + width / 2, [SEED_FIG17[o][1 + i][0] for o in objects], width, yerr=[SEED_FIG17[o][1 + i][1] for o in objects],
               label=f"{system} (seed)", color=f"C{i}", alpha=0.35, hatch="//")
    ax.set_xticks(np.arange(len(objects)), objects)
    ax.set_ylabel("supported weight (g)")
    ax.set_title("Supported weight (Fig. 17): here vs the seed")
    ax.legend(fontsize=7, ncol=3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def print_shaking(results: list[dict], objects: list[str]) -> None:
    print("\n**Shaking test (m/s^2 withstood)**, mean ± std over fills and repeats (Fig. 22: 2 = not even "
          "picked up or dropped at once, 8 = never gave out)\n")
    print("| object | direction | " + " | ".join(SYSTEMS) + " |")
    print("|---|---|" + "---|" * len(SYSTEMS))
    for name in objects:
        for shake in SHAKES:
            cells = [_mean_std([r["accel"] for r in results if r["object"] == name and r["system"] == system
                                and r.get("shake") == shake]) for system in SYSTEMS]
            if any(c != "-" for c in cells):
                print(f"| {name} | {shake} | " + " | ".join(cells) + " |")


def print_statistics(results: list[dict]) -> None:
    """Fig. 23's statistics from the adaptive runs' events."""
    print("\n**Adaptation statistics** (Fig. 23's; from the runs' events)\n")
    print("| system | runs | relocations / run | relocation s | rest-length error (mm) | Alg. 2 ms (mean, p95) | "
          "nodes explored | relocations / adaptations |")
    print("|---|---|---|---|---|---|---|---|")
    for system in list(SYSTEMS)[1:]:
        runs = [r for r in results if r["system"] == system]
        if not runs:
            continue
        starts = [e for r in runs for e in r["events"] if e["kind"] == "relocation"]
        ends = [e for r in runs for e in r["events"] if e["kind"] == "relocated"]
        verdicts = [e for r in runs for e in r["events"] if e["kind"] == "stability"]
        adapt = [e for e in verdicts if e.get("verdict") in ("stiffness adaptation", "fingertip relocation")]
        reloc = [e for e in adapt if e.get("verdict") == "fingertip relocation"]
        ms = sorted(e["ms"] for e in starts if "ms" in e)
        nodes = [e["explored"] for e in starts if "explored" in e]
        p95 = ms[int(0.95 * (len(ms) - 1))] if ms else float("nan")
        print(f"| {system} | {len(runs)} | {len(starts) / len(runs):.1f} | "
              f"{statistics.fmean([e['seconds'] for e in ends]) if ends else float('nan'):.2f} | "
              f"{1e3 * statistics.fmean([e['rest_error'] for e in ends]) if ends else float('nan'):.1f} | "
              f"{statistics.fmean(ms) if ms else float('nan'):.2f}, {p95:.2f} | "
              f"{statistics.fmean(nodes) if nodes else float('nan'):.0f} | "
              f"{len(reloc)}/{len(adapt)} |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", nargs="+", default=list(OBJECTS), choices=OBJECTS)
    ap.add_argument("--systems", nargs="+", default=list(SYSTEMS), choices=list(SYSTEMS))
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--rate", type=float, default=0.01, help="kg/s of pepper poured (default 10 g/s)")
    ap.add_argument("--limit", type=float, default=0.3, help="kg: the pour stops here")
    ap.add_argument("--plan-seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--test", choices=("weight", "shake"), default="weight")
    ap.add_argument("--shakes", nargs="+", default=list(SHAKES), choices=list(SHAKES))
    ap.add_argument("--fills", nargs="+", type=float, default=list(SHAKE_FILLS), help="kg in the object (shaking)")
    ap.add_argument("--json", type=Path, help="write every run's result here")
    ap.add_argument("--from-json", type=Path, help="print (and plot) the results of an earlier --json instead of running")
    ap.add_argument("--plot", type=Path, help="draw the supported weights beside the seed's (PNG)")
    args = ap.parse_args(argv)
    base = [{"object": o, "system": s, "repeat": k, "plan_seed": args.plan_seed}
            for o in args.objects for s in args.systems for k in range(args.repeats)]
    if args.test == "weight":
        jobs = [{**j, "rate": args.rate, "limit": args.limit} for j in base]
    else:
        jobs = [{**j, "shake": d, "fill": f} for j in base for d in args.shakes for f in args.fills]
    results = []
    t0 = time.perf_counter()
    if args.from_json:
        results = json.loads(args.from_json.read_text())
        jobs = []
    with tempfile.TemporaryDirectory() as tmp, ProcessPoolExecutor(args.workers) as pool:
        for r in pool.map(run_one, [{**j, "folder": tmp} for j in jobs]):
            results.append(r)
            what = f"{r['grams']:6.1f} g" if args.test == "weight" else f"{r['shake']} {r['fill'] * 1e3:g} g: {r['accel']:.1f} m/s^2"
            print(f"  {r['object']:8s} {r['system']:9s} #{r['repeat']}: {what}  {r['status']:9s} "
                  f"({r['wall']:.0f} s)  {r['reason'][:110]}", file=sys.stderr, flush=True)
    if args.test == "weight":
        print_weights(results, args.objects)
        if args.plot:
            plot_weights(args.plot, results, args.objects)
            print(f"\nwrote {args.plot}")
    else:
        print_shaking(results, args.objects)
    print_statistics(results)
    print(f"\n{len(results)} runs in {time.perf_counter() - t0:.0f} s wall, {args.workers} workers; "
          + (f"pour {args.rate * 1e3:g} g/s from 4 s to {args.limit * 1e3:g} g" if args.test == "weight"
             else f"shaking 2 -> 8 m/s^2 over {SHAKE_RAMP:g} s, 10 cm strokes, fills {args.fills} kg"))
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
