"""Benchmark: the adaptive force controller (Case I, Case II) against PD-only on the drawer.

Loads 0, 2.5 and 5 kg x three friction levels (static above Coulomb) x three controllers,
all with the shipped gains (Appendix A: Gamma = 100 I, omega_m = 300, omega = 20, K2 = 5),
no retuning. Each run goes through the executive (``run_task``) on the shipped
``drawer_opening`` task, with its stop replaced by a fixed duration so every controller
gets the same time, and reports: reached (final error within the segment threshold),
final error, settling time (last entry into the threshold band), peak force, the final
m^ and theta^, and the stiction bound F_static / K that explains a residual error.

    python benchmarks/drawer_controllers.py [--duration 6] [--seed 0] [--plot out.png]
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from executive.runner import RunOptions, run_task  # noqa: E402
from knowledge.loader import load_spec_file  # noqa: E402
from knowledge.spec import Condition, FrictionSpec  # noqa: E402

SHIPPED = Path(__file__).resolve().parents[1] / "knowledge" / "shipped" / "drawer"
LOADS = (0.0, 2.5, 5.0)
FRICTION = {  # static > Coulomb everywhere: the stiction transition of Figure 1.8
    "light": FrictionSpec(static=5.0, coulomb=3.0, viscous=1.0, stribeck_velocity=0.01),
    "medium": FrictionSpec(static=10.0, coulomb=6.0, viscous=3.0, stribeck_velocity=0.01),
    "heavy": FrictionSpec(static=20.0, coulomb=12.0, viscous=6.0, stribeck_velocity=0.01),
}
CONTROLLERS = {"Case I": "I", "Case II": "II", "PD only": "pd"}


def scenario(load: float, friction: FrictionSpec, case: str, duration: float):
    """The shipped drawer_opening task and drawer with this load, friction and controller."""
    (task,) = load_spec_file(SHIPPED / "drawer_opening.yaml")
    (drawer,) = load_spec_file(SHIPPED / "drawer.yaml")
    drawer = dataclasses.replace(drawer, load=load, friction=friction)
    seg = task.segments[0]
    seg = dataclasses.replace(seg, stop=Condition("elapsed", {"seconds": duration}), abort=None,
                              timeout=duration + 1.0, parameters={**seg.parameters, "case": case})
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
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--plot", type=Path, help="write a PNG of final errors vs the stiction bound")
    args = ap.parse_args(argv)

    rows = []
    total = len(LOADS) * len(FRICTION) * len(CONTROLLERS)
    for load in LOADS:
        for fname, friction in FRICTION.items():
            for cname, case in CONTROLLERS.items():
                task, objects = scenario(load, friction, case, args.duration)
                seg = task.segments[0]
                result = run_task(task, objects, RunOptions(seed=args.seed, write=False, plots=False))
                m = measure(result, goal=float(seg.attractor[0, 3]), threshold=seg.threshold)
                m.update(load=load, friction=fname, controller=cname,
                         reached=abs(m["final_error_mm"]) <= 1e3 * seg.threshold,
                         bound_mm=1e3 * friction.static / m["K"])
                rows.append(m)
                print(f"[{len(rows):2d}/{total}] load {load} kg, {fname} friction, {cname}: "
                      f"error {m['final_error_mm']:+.2f} mm", file=sys.stderr)

    header = (f"{'load':>5} {'friction':>8} {'controller':>10} {'reached':>7} {'err mm':>8} {'F_s/K mm':>8} "
              f"{'settle s':>8} {'peak N':>7} {'m^ kg':>6}  theta^ [coulomb, viscous, drag, sqrt]")
    print(header)
    print("-" * len(header))
    for r in rows:
        theta = ", ".join(f"{v:6.2f}" for v in r["theta"])
        settle = "never" if np.isnan(r["settling_s"]) else f"{r['settling_s']:.2f}"
        print(f"{r['load']:5.1f} {r['friction']:>8} {r['controller']:>10} {'yes' if r['reached'] else 'NO':>7} "
              f"{r['final_error_mm']:+8.2f} {r['bound_mm']:8.2f} {settle:>8} {r['peak_force_N']:7.1f} "
              f"{r['m_hat']:6.2f}  [{theta}]")

    print()
    print("side by side: |final error| (mm), adaptive vs PD only")
    print(f"{'load':>5} {'friction':>8} {'Case I':>8} {'Case II':>8} {'PD only':>8}  adaptive <= PD?")
    ok_all, reached_all = True, True
    for load in LOADS:
        for fname in FRICTION:
            e = {r["controller"]: abs(r["final_error_mm"]) for r in rows
                 if r["load"] == load and r["friction"] == fname}
            ok = e["Case I"] <= e["PD only"] + 1e-6 and e["Case II"] <= e["PD only"] + 1e-6
            ok_all &= ok
            reached_all &= all(r["reached"] for r in rows if r["load"] == load and r["friction"] == fname
                               and r["controller"] != "PD only")
            print(f"{load:5.1f} {fname:>8} {e['Case I']:8.2f} {e['Case II']:8.2f} {e['PD only']:8.2f}  "
                  f"{'yes' if ok else 'NO'}")
    print()
    print(f"adaptive controller reached the goal in every case: {'yes' if reached_all else 'NO'}")
    print(f"adaptive final error never larger than PD only's: {'yes' if ok_all else 'NO'}")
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
        errs = [abs(r["final_error_mm"]) for r in rows if r["controller"] == cname]
        ax.bar(x + (k - 1) * 0.27, errs, 0.27, label=cname)
    bounds = [r["bound_mm"] for r in rows if r["controller"] == "PD only"]
    ax.plot(x, bounds, "k_", markersize=18, label="F_static / K (PD)")
    ax.set_xticks(x, labels, rotation=45, ha="right", fontsize=8)
    ax.set_ylabel("|final error| (mm)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    sys.exit(main())
