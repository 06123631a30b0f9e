"""Benchmark: the drawer tasks held at their goal, with and without the adaptation dead zone.

Issue 7: with the seed's law (``adaptation_deadband: 0``) the velocity noise at rest drives
the friction estimate theta^_0 down and the command dithers ever harder; the shipped tasks
suspend the adaptation while the slide is at rest and meant to be (5 mm/s). Each shipped
drawer task runs through ``run_task`` (the CLI's path) with its stop changed to "hold
HOLD s", side by side: seed law vs shipped. Reported after the tick where the shipped stop
would have held: the largest command, the drawer's largest excursion from where it stopped,
theta^_0 at the end, and the sensed speed's noise at rest (its standard deviation). The
largest command is given twice: as the controller asked for it (``u``) and as the robot got
it (after the safety envelope's saturation at the shipped ``limits``).

    python benchmarks/hold_at_goal.py [--hold 60] [--seed 0]
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

from knowexec.executive.runner import RunOptions, run_task
from knowexec.executive.vocabulary import default_vocabulary
from knowexec.knowledge.loader import load_spec_file
from knowexec.knowledge.spec import Condition

SHIPPED = Path(__file__).resolve().parents[1] / "knowledge" / "shipped" / "drawer"
TASKS = ("drawer_opening", "drawer_closing", "drawer_opening_lwr", "drawer_closing_lwr")


def held(task, seconds: float, deadband: float):
    seg = task.segments[0]
    seg = dataclasses.replace(seg, stop=Condition("elapsed", {"seconds": seconds}), timeout=seconds + 5.0,
                              parameters={**seg.parameters, "adaptation_deadband": deadband})
    return dataclasses.replace(task, segments=(seg,))


def measure(result, seg) -> dict[str, float]:
    names, data = result.trace.table()
    c = {n: data[:, i] for i, n in enumerate(names)}
    q, v = c["true_q"], c["vel_x"]
    ok = (np.abs(q - seg.attractor[0, 3]) <= seg.threshold) & (np.abs(v) < 0.005)
    run, first = 0, None
    for i, flag in enumerate(ok):
        run = run + 1 if flag else 0
        if run >= 200:
            first = i
            break
    if first is None:
        return {"stopped at s": float("nan")}
    cmd = np.linalg.norm(np.c_[c["cmd_x"], c["cmd_y"], c["cmd_z"]], axis=1)
    return {"stopped at s": float(c["t"][first]), "max |u| asked N": float(np.abs(c["u"][first:]).max()),
            "max |cmd| sent N": float(cmd[first:].max()),
            "max drift mm": 1e3 * float(np.abs(q[first:] - q[first]).max()),
            "theta_0 end N": float(c["theta_0"][-1]), "speed noise mm/s": 1e3 * float(np.std(v[first:]))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hold", type=float, default=60.0, help="seconds held (default 60)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    vocab = default_vocabulary()
    (drawer,) = load_spec_file(SHIPPED / "drawer.yaml", vocab)
    cols = ("status", "stopped at s", "max |u| asked N", "max |cmd| sent N", "max drift mm", "theta_0 end N",
            "speed noise mm/s")
    print(f"{args.hold:g} s at the goal, seed {args.seed}; after the tick the shipped stop would have held")
    print(f"{'task':<20} {'adaptation':<22}" + "".join(f"{c:>17}" for c in cols))
    for name in TASKS:
        (task,) = load_spec_file(SHIPPED / f"{name}.yaml", vocab)
        shipped_band = task.segments[0].parameters.get("adaptation_deadband", 0.0)
        for label, band in (("seed law (no dead zone)", 0.0), (f"dead zone {shipped_band * 1e3:g} mm/s", shipped_band)):
            result = run_task(held(task, args.hold, band), {"drawer": drawer}, RunOptions(seed=args.seed),
                              vocabulary=vocab)
            m = {"status": result.status, **measure(result, task.segments[0])}
            cells = [f"{m[c]:>17}" if isinstance(m.get(c), str) else f"{m.get(c, float('nan')):>17.2f}"
                     for c in cols]
            print(f"{name:<20} {label:<22}" + "".join(cells), flush=True)
    print("safety_stop: the envelope ended the run (a force above the task's limit for longer than its 'for'); "
          "failed: the segment's abort (the arm tasks: sensed or commanded force norm > 150 N)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
