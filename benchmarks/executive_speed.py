"""Benchmark: the drawer world's real-time factor and the executive's overhead per control tick.

Side by side in one run, on the shipped ``drawer_opening`` task (1 kHz control):
- bare loop: primitive.update + internals + world.step + world.observe only (controller
  and physics), the primitive bound as the executive binds it;
- executive without limits: the same task through ``run_task``, the CLI's path (the plan
  tree, stop/abort conditions, timeout, trace recording, progress checks);
- executive: the same with the task's safety envelope (the shipped ``limits:``).
The overhead is the difference to the bare loop per tick (target <= 10 us); the real-time
factor is the executive's (target >= 20x). Repeats each measurement and reports the best.

    python benchmarks/executive_speed.py [--seconds 10] [--repeats 5]
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

from knowexec.executive.binding import bind_segment
from knowexec.executive.runner import RunOptions, run_task
from knowexec.executive.worlds import build_world
from knowexec.knowledge.loader import load_spec_file
from knowexec.knowledge.spec import Condition
from knowexec.executive.vocabulary import default_vocabulary

VOCAB = default_vocabulary()

SHIPPED = Path(__file__).resolve().parents[1] / "knowledge" / "shipped" / "drawer"


def shipped(seconds: float):
    (task,) = load_spec_file(SHIPPED / "drawer_opening.yaml", VOCAB)
    (drawer,) = load_spec_file(SHIPPED / "drawer.yaml", VOCAB)
    seg = task.segments[0]
    # the shipped stop and abort stay, and are evaluated every tick; "any" with a long
    # elapsed makes every run last exactly `seconds` so the two loops do the same work
    stop = Condition("any", children=(Condition("elapsed", {"seconds": seconds}),
                                      Condition("all", children=(seg.stop, Condition("elapsed", {"seconds": 1e9})))))
    seg = dataclasses.replace(seg, stop=stop, timeout=seconds + 1.0)
    return dataclasses.replace(task, segments=(seg,)), {"drawer": drawer}


def bare_loop(task, objects, ticks: int) -> float:
    world = build_world(task, objects, VOCAB, seed=0)
    primitive = bind_segment(task, task.segments[0], objects, world, VOCAB).primitive
    obs = world.observe()
    primitive.initialise(obs)
    t0 = time.perf_counter()
    for _ in range(ticks):
        command = primitive.update(obs)
        primitive.internals()
        world.step(command)
        obs = world.observe()
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per run")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    task, objects = shipped(args.seconds)
    unlimited = dataclasses.replace(task, limits=None)
    bare, free, full, ticks = [], [], [], 0
    for _ in range(args.repeats):
        result = run_task(task, objects, RunOptions(), vocabulary=VOCAB)
        ticks = result.ticks
        full.append(result.wall_time)
        free.append(run_task(unlimited, objects, RunOptions(), vocabulary=VOCAB).wall_time)
        bare.append(bare_loop(task, objects, ticks))
    b, u, f = min(bare), min(free), min(full)
    sim = ticks * 0.001
    print(f"drawer_opening, {ticks} ticks at 1 kHz ({sim:g} s simulated), best of {args.repeats}; "
          f"limits {task.limits.describe()}")
    print(f"{'loop':<44} {'us/tick':>8} {'over bare':>10} {'real-time factor':>17}")
    for label, w in (("controller + physics (bare)", b), ("executive: plan tree, conditions, trace", u),
                     ("executive + safety envelope", f)):
        print(f"{label:<44} {1e6 * w / ticks:8.1f} {1e6 * (w - b) / ticks:10.1f} {sim / w:16.1f}x")
    print(f"executive overhead per tick: {1e6 * (f - b) / ticks:.1f} us (target <= 10 us), of which the "
          f"envelope {1e6 * (f - u) / ticks:.1f} us; real-time factor {sim / f:.1f}x (target >= 20x; "
          f"the bare loop alone {sim / b:.1f}x on this machine)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
