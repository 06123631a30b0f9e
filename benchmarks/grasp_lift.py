"""The hand's whole grasp under the plan tree, on each test object of Figure 13: the
``hfts_grasp`` segment plans on the perceived cloud (until force closure, collision free and
clear of the table), reaches and closes until three fingertips press; ``hand_move`` lifts the
palm 8 cm until the object rose 4 cm. The same task spec and ``run_task`` as
``knowexec run grasp_spray`` (only the object differs). Printed: per object and seed, the
outcome, the plan's Q and runs, planning time, and how far the object came up.

    python benchmarks/grasp_lift.py                      # six objects, seeds 0-2, the full table
    python benchmarks/grasp_lift.py --table-size 20000   # a small table (built in ~2 s)
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from knowexec.executive.runner import RunOptions, run_task
from knowexec.executive.vocabulary import default_vocabulary
from knowexec.knowledge.loader import load_spec_file

OBJECTS = ("bottle1", "bottle2", "jug", "rivella", "milk", "spray")
SHIPPED = Path(__file__).resolve().parents[1] / "knowledge" / "shipped" / "hand" / "grasp_spray.yaml"


def task_for(name: str, seed: int, table_size: int, folder: Path):
    """The shipped grasp_spray task with another object, seed and table size."""
    text = SHIPPED.read_text(encoding="utf-8").replace("spray", name)
    text = text.replace("parameters: {seed: 0, max_runs: 10}",
                        f"parameters: {{seed: {seed}, max_runs: 10, table_size: {table_size}}}")
    path = folder / f"grasp_{name}.yaml"
    path.write_text(f"object: {name}\nkind: rigid\nmesh: {name}\n---\n" + text, encoding="utf-8")
    return load_spec_file(path, default_vocabulary())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", nargs="+", default=list(OBJECTS))
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--table-size", type=int, default=1_000_000)
    args = ap.parse_args(argv)
    print("| object | seed | outcome | Q | runs | plan s | object rose (mm) |")
    print("|---|---|---|---|---|---|---|")
    lifted = total = 0
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.objects:
            for seed in range(args.seeds):
                obj, task = task_for(name, seed, args.table_size, Path(tmp))
                r = run_task(task, {name: obj}, RunOptions(seed=seed))
                plan = r.segments[0].final_internals if r.segments else {}
                rose = r.world.truth()["object_z"] - obj.pose[2, 3]
                total += 1
                lifted += r.status == "succeeded"
                print(f"| {name} | {seed} | {r.status} | {plan.get('grasp_quality', float('nan')):.3f} | "
                      f"{plan.get('plan_runs', float('nan')):.0f} | {plan.get('plan_time', float('nan')):.2f} | "
                      f"{rose * 1e3:.0f} |", flush=True)
    print(f"\nlifted {lifted} of {total}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
