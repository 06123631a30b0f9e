"""Benchmark: the seed's Chapter 1 / Appendix A observations, next to what our runs show.

The seed reports its KUKA experiments as figures and sentences, not tables; this puts
each claim beside the measurement on the shipped tasks (Case I, Appendix A gains, no
retuning), over several sensor-noise seeds:

1. Tray opening: the force builds up until the friction transition, then the tray starts
   to move suddenly (Figures 1.5, 1.8).
2. The mass estimate of the tray loaded with 2.5 kg of paper is less than 1 kg above the
   empty tray's, "where we would have expected a change of 2.5 kg" (Appendix A §1.6).
3. Closing the tray needs a higher force at the end, to push it home (Figures 1.5, 1.9).
4. The drawer's mass estimates are consistent between opening and closing (Figures
   1.10, 1.11), under loads 5 kg apart.

    python benchmarks/seed_chapter1.py [--seeds 5]
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

from knowexec.executive.runner import RunOptions, run_task
from knowexec.knowledge.loader import load_spec_file
from knowexec.executive.vocabulary import default_vocabulary

VOCAB = default_vocabulary()

SHIPPED = Path(__file__).resolve().parents[1] / "knowledge" / "shipped" / "drawer"


def run(task_name: str, object_name: str, seed: int, load: float | None = None):
    (task,) = load_spec_file(SHIPPED / f"{task_name}.yaml", VOCAB)
    (obj,) = load_spec_file(SHIPPED / f"{object_name}.yaml", VOCAB)
    if load is not None:
        obj = dataclasses.replace(obj, load=load)
    result = run_task(task, {object_name: obj}, RunOptions(seed=seed))
    names, data = result.trace.table()
    return result, {n: data[:, i] for i, n in enumerate(names)}


def breakaway(col) -> tuple[float, float, float, float]:
    """When the slide first moves (true speed > 0.1 mm/s), the force acting on it then
    (after the Delay block), the peak speed in the 50 ms that follow, and the breakaway
    friction at rest (static friction plus the closing contact at q = 0)."""
    t, f, v = col["t"], col["true_applied_force"], col["true_v"]
    i = int(np.argmax(np.abs(v) > 1e-4))
    window = (t >= t[i]) & (t <= t[i] + 0.05)
    return float(t[i]), float(f[i]), float(np.max(np.abs(v[window]))), float(col["true_friction_level"][0])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    args = ap.parse_args(argv)
    seeds = range(args.seeds)

    print("1. tray opening: the force builds up, then the tray starts to move suddenly")
    print(f"{'tray':<8} {'breakaway s':>11} {'force at breakaway N':>20} {'breakaway friction N':>20} {'peak speed 50 ms after':>22}")
    for task, obj in (("tray_opening", "printer_tray"), ("tray_opening_loaded", "printer_tray_loaded")):
        rows = [breakaway(run(task, obj, s)[1]) for s in seeds]
        t, u, v, level = np.mean(rows, axis=0)
        print(f"{'loaded' if 'loaded' in task else 'empty':<8} {t:11.3f} {u:20.1f} {level:20.1f} "
              f"{v:18.3f} m/s")
    print("   seed: the transition comes around second 3 on the real tray; the force rises to it first")
    print()

    print("2. mass estimate m^ after opening, empty vs loaded tray (2.5 kg of paper)")
    m = {}
    for task, obj in (("tray_opening", "printer_tray"), ("tray_opening_loaded", "printer_tray_loaded")):
        results = [run(task, obj, s)[0] for s in seeds]
        m[task] = (np.mean([r.segments[-1].final_internals["m_hat"] for r in results]), results[0].world.moving_mass)
    (m_e, true_e), (m_l, true_l) = m["tray_opening"], m["tray_opening_loaded"]
    print(f"   m^ empty {m_e:.2f} kg (true moving mass {true_e:.2f}), loaded {m_l:.2f} kg (true {true_l:.2f}): "
          f"difference {m_l - m_e:.2f} kg for a true {true_l - true_e:.2f} kg")
    print("   seed: 'less than a kilogram more than for the unloaded system, where we would have "
          "expected a change of 2.5 kg'")
    print()

    print("3. closing the tray: the force needed at the end, pushing it home")
    ends, mids = [], []
    for s in seeds:
        _, col = run("tray_closing", "printer_tray", s)
        q, u = col["true_q"], np.abs(col["u"])
        moving = (q > 0.02) & (q < 0.08)
        home = q < 0.01
        mids.append(np.median(u[moving]))
        ends.append(np.max(u[home]))
    print(f"   median |u| while sliding (2-8 cm): {np.mean(mids):.1f} N; peak |u| in the last centimetre: "
          f"{np.mean(ends):.1f} N ({np.mean(ends) / np.mean(mids):.1f}x)")
    print("   seed: 'at the end it is necessary to exert a higher force to push the tray back into the printer'")
    print()

    print("4. drawer: m^ after opening vs after closing, loads 5 kg apart")
    print(f"{'load kg':>7} {'m^ opening':>10} {'m^ closing':>10} {'true moving mass':>16}")
    for load in (0.0, 5.0):
        opened = [run("drawer_opening", "drawer", s, load)[0] for s in seeds]
        closed = [run("drawer_closing", "drawer", s, load)[0] for s in seeds]
        mo = np.mean([r.segments[-1].final_internals["m_hat"] for r in opened])
        mc = np.mean([r.segments[-1].final_internals["m_hat"] for r in closed])
        print(f"{load:7.1f} {mo:10.2f} {mc:10.2f} {opened[0].world.moving_mass:16.2f}")
    print("   seed: 'the mass estimation seems more consistent because opening and closing interactions are similar'")
    return 0


if __name__ == "__main__":
    sys.exit(main())
