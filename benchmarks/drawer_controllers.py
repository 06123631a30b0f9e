"""Benchmark: the adaptive force controller (Case I, Case II) against PD-only on the drawer.

Loads 0, 2.5 and 5 kg x three friction levels (static above Coulomb) x three controllers,
all with the shipped gains (Appendix A: Gamma = 100 I, omega_m = 300, omega = 20, K2 = 5),
no retuning. Each run goes through the executive (``run_task``) on the shipped
``drawer_opening`` task, with its stop replaced by a fixed duration so every controller
gets the same time, and reports: reached (final error within the segment threshold),
final error, settling time (last entry into the threshold band), peak force, the final
m^ and theta^, and the stiction bound F_static / K that explains a residual error.

    python benchmarks/drawer_controllers.py [--duration 6] [--seeds 5] [--plot out.png] [--figures DIR]

``--figures DIR`` also writes the counterparts of Appendix A's Figures 1.3 (Case I), 1.4
(Case II) and 1.5 (PD only): the run plots of the unloaded drawer with medium friction.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

from knowexec.executive.runner import RunOptions, run_task
from knowexec.knowledge.loader import load_spec_file
from knowexec.knowledge.spec import Condition, FrictionSpec
from knowexec.executive.vocabulary import default_vocabulary

VOCAB = default_vocabulary()

SHIPPED = Path(__file__).resolve().parents[1] / "knowledge" / "shipped" / "drawer"
LOADS = (0.0, 2.5, 5.0)
FRICTION = {  # static > Coulomb everywhere: the stiction transition of Figure 1.8
    "light": FrictionSpec(static=5.0, coulomb=3.0, viscous=1.0, stribeck_velocity=0.01),
    "medium": FrictionSpec(static=10.0, coulomb=6.0, viscous=3.0, stribeck_velocity=0.01),
    "heavy": FrictionSpec(static=20.0, coulomb=12.0, viscous=6.0, stribeck_velocity=0.01),
}
CONTROLLERS = {"Case I": "I", "Case II": "II", "PD only": "pd"}


def scenario(load: float, friction: FrictionSpec, case: str, duration: float, deadband: float = 0.0,
             adaptation_deadband: float = 0.0):
    """The shipped drawer_opening task and drawer with this load, friction and controller, run
    with the seed's law unless dead bands are asked for (the shipped task's adaptation dead
    zone is set to ``adaptation_deadband``, default 0: the seed's law)."""
    (task,) = load_spec_file(SHIPPED / "drawer_opening.yaml", VOCAB)
    (drawer,) = load_spec_file(SHIPPED / "drawer.yaml", VOCAB)
    drawer = dataclasses.replace(drawer, load=load, friction=friction)
    seg = task.segments[0]
    seg = dataclasses.replace(seg, stop=Condition("elapsed", {"seconds": duration}), abort=None,
                              timeout=duration + 1.0,
                              parameters={**seg.parameters, "case": case, "adaptation_deadband": adaptation_deadband})
    if deadband and case != "pd":
        seg = dataclasses.replace(seg, parameters={**seg.parameters, "velocity_deadband": deadband})
    return dataclasses.replace(task, segments=(seg,)), {"drawer": drawer}


def measure(result, goal: float, threshold: float) -> dict[str, float]:
    names, data = result.trace.table()
    col = {n: data[:, i] for i, n in enumerate(names)}
    t, q, u = col["t"], col["true_q"], col["u"]
    err = np.abs(q - goal)
    outside = np.nonzero(err > threshold)[0]
    if len(outside) == 0:
        settle = 0.0
    elif outside[-1] == len(t) - 1:
        settle = float("nan")
    else:
        settle = float(t[outside[-1] + 1] - t[0])
    return {
        "final_error_mm": 1e3 * float(q[-1] - goal),
        "settling_s": settle,
        "peak_force_N": float(np.max(np.abs(u))),
        "m_hat": float(col["m_hat"][-1]),
        "theta": [float(col[f"theta_{i}"][-1]) for i in range(4)],
        "K": float(col["K"][-1]),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=6.0, help="seconds each run gets (default 6)")
    ap.add_argument("--seeds", type=int, default=5, help="sensor-noise seeds per scenario (default 5)")
    ap.add_argument("--plot", type=Path, help="write a PNG of final errors vs the stiction bound")
    ap.add_argument("--figures", type=Path, help="write the Case I / Case II / PD run plots here")
    ap.add_argument("--velocity-deadband", type=float, default=0.0, metavar="M_PER_S",
                    help="adaptive cases only: a dead band on |x'| for the friction basis (not in the seed; "
                         "default 0, the seed's law)")
    ap.add_argument("--adaptation-deadband", type=float, default=0.0, metavar="M_PER_S",
                    help="adaptive cases only: no adaptation while the slide is at rest and meant to be "
                         "(the shipped tasks' 0.005; default 0, the seed's law)")
    args = ap.parse_args(argv)

    rows = []
    total = len(LOADS) * len(FRICTION) * len(CONTROLLERS)
    for load in LOADS:
        for fname, friction in FRICTION.items():
            for cname, case in CONTROLLERS.items():
                task, objects = scenario(load, friction, case, args.duration, args.velocity_deadband,
                                         args.adaptation_deadband)
                seg = task.segments[0]
                runs = []
                for seed in range(args.seeds):
                    result = run_task(task, objects, RunOptions(seed=seed))
                    runs.append(measure(result, goal=float(seg.attractor[0, 3]), threshold=seg.threshold))
                    if args.figures and seed == 0 and load == 0.0 and fname == "medium":
                        from knowexec.executive.report import plot_run
                        plot_run(result.trace, args.figures / cname.replace(" ", "_"),
                                 title=f"drawer, {cname}, load 0 kg, medium friction")
                errors = np.abs([m["final_error_mm"] for m in runs])
                bounds = np.array([1e3 * friction.static / m["K"] for m in runs])
                m = dict(runs[0], load=load, friction=fname, controller=cname,
                         mean_error_mm=float(errors.mean()), max_error_mm=float(errors.max()),
                         reached=bool(np.all(errors <= 1e3 * seg.threshold)),
                         bound_mm=float(bounds.min()), explained=bool(np.all(errors <= bounds)))
                rows.append(m)
                print(f"[{len(rows):2d}/{total}] load {load} kg, {fname} friction, {cname}: "
                      f"mean |error| {m['mean_error_mm']:.2f} mm", file=sys.stderr)

    bands = [f"velocity dead band {args.velocity_deadband:g} m/s" if args.velocity_deadband else "",
             f"adaptation dead zone {args.adaptation_deadband:g} m/s" if args.adaptation_deadband else ""]
    band = ", " + (", ".join(b for b in bands if b) or "the seed's law")
    print(f"drawer opening 10 cm{band}, {args.duration:g} s per run, {args.seeds} noise seeds per row. "
          f"reached: every seed ends within the segment threshold ({1e3 * seg.threshold:g} mm); "
          f"explained: every |error| <= F_static/K; err, settle, peak, m^, theta^ are seed 0's")
    header = (f"{'load':>5} {'friction':>8} {'controller':>10} {'reached':>7} {'mean|e|':>7} {'max|e|':>7} "
              f"{'F_s/K':>6} {'explained':>9} {'err mm':>7} {'settle s':>8} {'peak N':>6} {'m^ kg':>6}  "
              f"theta^ [coulomb, viscous, drag, sqrt]")
    print(header)
    print("-" * len(header))
    for r in rows:
        theta = ", ".join(f"{v:6.2f}" for v in r["theta"])
        settle = "never" if np.isnan(r["settling_s"]) else f"{r['settling_s']:.2f}"
        print(f"{r['load']:5.1f} {r['friction']:>8} {r['controller']:>10} {'yes' if r['reached'] else 'NO':>7} "
              f"{r['mean_error_mm']:7.2f} {r['max_error_mm']:7.2f} {r['bound_mm']:6.2f} "
              f"{'yes' if r['explained'] else 'NO':>9} {r['final_error_mm']:+7.2f} {settle:>8} "
              f"{r['peak_force_N']:6.1f} {r['m_hat']:6.2f}  [{theta}]")

    print()
    print(f"side by side: mean |final error| over {args.seeds} seeds (mm), adaptive vs PD only")
    print(f"{'load':>5} {'friction':>8} {'Case I':>8} {'Case II':>8} {'PD only':>8}  Case I <= PD?  Case II <= PD?")
    verdict = {"Case I": True, "Case II": True}
    for load in LOADS:
        for fname in FRICTION:
            e = {r["controller"]: r["mean_error_mm"] for r in rows if r["load"] == load and r["friction"] == fname}
            ok = {c: e[c] <= e["PD only"] + 1e-9 for c in verdict}
            verdict = {c: verdict[c] and ok[c] for c in verdict}
            print(f"{load:5.1f} {fname:>8} {e['Case I']:8.2f} {e['Case II']:8.2f} {e['PD only']:8.2f}  "
                  f"{'yes' if ok['Case I'] else 'NO':>12}  {'yes' if ok['Case II'] else 'NO':>13}")
    print()
    for c in verdict:
        reached = all(r["reached"] for r in rows if r["controller"] == c)
        print(f"{c}: reached the goal in every case: {'yes' if reached else 'NO'}; "
              f"mean final error never larger than PD only's: {'yes' if verdict[c] else 'NO'}")
    if args.plot:
        _plot(rows, args.plot)
        print(f"plot: {args.plot}")
    return 0


def _plot(rows, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4))
    labels = [f"{r['load']:g}kg/{r['friction']}" for r in rows if r["controller"] == "Case I"]
    x = np.arange(len(labels))
    for k, cname in enumerate(CONTROLLERS):
        errs = [r["mean_error_mm"] for r in rows if r["controller"] == cname]
        ax.bar(x + (k - 1) * 0.27, errs, 0.27, label=cname)
    bounds = [r["bound_mm"] for r in rows if r["controller"] == "PD only"]
    ax.plot(x, bounds, "k_", markersize=18, label="F_static / K (PD)")
    ax.set_xticks(x, labels, rotation=45, ha="right", fontsize=8)
    ax.set_ylabel("mean |final error| (mm)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    sys.exit(main())
