"""Benchmark: the dough-rolling world with the arm, and recording demonstrations (issue 3).

Side by side in one run:
1. **Real-time factor at 1 kHz** (target >= 2x): the LWR in the dough-table world rolling
   the pin across the dough under the Cartesian impedance controller (35 N down, 8 cm
   along y), and the same world hand-guided by the simulated teacher. The impedance loop's
   time per tick is split into the DART step, the dough's press (plastic flow and force),
   the arm's state and the controller.
2. **Recording 3 demonstrations** of ~3 rolls each with the simulated teacher, as
   ``knowexec demo record dough_rolling --n 3`` does (written to a temporary folder,
   plots included): wall time (target < 60 s), rolls, areas.
3. **Dough volume drift** over each full demonstration (target < 0.5 %).

    python benchmarks/dough_world.py [--seconds 6] [--n 3] [--seed 0]
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from knowexec.executive.demos import record_demonstrations
from knowexec.primitives.cartesian_impedance import CartesianImpedance, ImpedanceGains
from knowexec.world.dough_table import pin_pose
from knowexec.world.interface import Command
from knowexec.world.scenes import build_scene
from knowexec.world.teacher import Teacher, TeacherParams


def impedance_rolling(seconds: float, seed: int) -> dict[str, float]:
    """The pin pressed and rolled under Cartesian impedance; time split per tick."""
    world = build_scene("dough_table", seed=seed)
    x, y = world.params.dough_xy
    top = world.dough.max_height()
    ctrl = CartesianImpedance(ImpedanceGains(translational=(1500.0, 1500.0, 0.0), rotational=100.0))
    axis = np.array([1.0, 0.0])
    ctrl.set_target(pin_pose(np.array([x, y - 0.04, top + 0.05]), axis))
    ticks = int(seconds / world.dt)
    press_ticks = ticks // 4
    dough = world.dough
    press_time = 0.0
    original_press = dough.press

    def timed_press(*a, **k):
        nonlocal press_time
        t = time.perf_counter()
        out = original_press(*a, **k)
        press_time += time.perf_counter() - t
        return out

    dough.press = timed_press           # instrument this one world only
    t_state = t_ctrl = 0.0
    wall0 = time.perf_counter()
    for k in range(ticks):
        t0 = time.perf_counter()
        obs = world.observe()
        t1 = time.perf_counter()
        if k >= press_ticks:
            ctrl.set_feedforward(np.array([0.0, 0.0, -35.0, 0.0, 0.0, 0.0]))
            s = min(1.0, (k - press_ticks) / (ticks - press_ticks))
            ctrl.set_target(pin_pose(np.array([x, y - 0.04 + 0.08 * s, top + 0.05]), axis))
        tau = ctrl.torques(obs.arm)
        t2 = time.perf_counter()
        world.step(Command(joint_torques=tau))
        t_state += t1 - t0
        t_ctrl += t2 - t1
    wall = time.perf_counter() - wall0
    return {"sim": ticks * world.dt, "wall": wall, "ticks": ticks, "press": press_time,
            "state": t_state, "ctrl": t_ctrl, "step": wall - press_time - t_state - t_ctrl}


def teacher_one_roll(seed: int) -> tuple[float, float]:
    world = build_scene("dough_table", seed=seed)
    t0 = time.perf_counter()
    Teacher(TeacherParams(max_rolls=1), seed=seed).demonstrate(world)
    return world.t, time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=6.0, help="simulated seconds of the impedance loop")
    ap.add_argument("--n", type=int, default=3, help="demonstrations to record")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    r = impedance_rolling(args.seconds, args.seed)
    sim_t, wall_t = teacher_one_roll(args.seed)
    us = 1e6 / r["ticks"]
    print("1. The dough world with the arm at 1 kHz (target: real-time factor >= 2x)\n")
    print("| loop | simulated s | wall s | real-time factor |")
    print("|---|---|---|---|")
    print(f"| Cartesian impedance rolling the pin | {r['sim']:.1f} | {r['wall']:.2f} | {r['sim'] / r['wall']:.1f}x |")
    print(f"| hand-guided by the teacher (one roll) | {sim_t:.1f} | {wall_t:.2f} | {sim_t / wall_t:.1f}x |")
    print(f"\nper tick of the impedance loop: {us * r['wall']:.0f} us = DART step {us * r['step']:.0f} + "
          f"dough press {us * r['press']:.0f} + arm state {us * r['state']:.0f} + controller {us * r['ctrl']:.0f}")

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        results = record_demonstrations("dough_rolling", args.n, Path(tmp), seed=args.seed)
        total = time.perf_counter() - t0
    print(f"\n2. Recording {args.n} demonstrations (target < 60 s) and 3. volume drift (target < 0.5 %)\n")
    print("| demonstration | rolls | areas after each roll (cm²) | target reached | simulated s | wall s | volume drift |")
    print("|---|---|---|---|---|---|---|")
    for res in results:
        areas = ", ".join(f"{a * 1e4:.0f}" for a in res.areas)
        print(f"| {res.folder.name} | {res.rolls} | {areas} | {'yes' if res.reached_target else 'NO'} | "
              f"{res.sim_time:.1f} | {res.wall_time:.1f} | {100 * res.volume_drift:+.1e} % |")
    sim = sum(res.sim_time for res in results)
    print(f"\nall {args.n}: {total:.1f} s wall for {sim:.1f} s simulated ({sim / total:.1f}x real time), "
          f"{sum(res.rolls for res in results)} rolls; worst volume drift "
          f"{100 * max(abs(res.volume_drift) for res in results):.1e} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
