"""The bulb replacement (Appendix C, Section V-C), measured: the learned K(phi) against the
demonstrator's and Fig. 12, and Algorithm 1 with the learned stiffness against a constant one.

1. **Learning** (skipped with ``--learned DIR``): ``--demos`` demonstrations recorded by the
   same function ``knowexec demo record bulb_replacement`` calls, learned by the one ``knowexec
   learn bulb_replacement`` calls. Per demonstration: its own Fig. 12 fit (eqs. 13-14, the
   hinge) beside the demonstrator's schedule, the latter also in the bulb's frame (the rolling
   contact's (R / (R + r))^2 = 0.465 for the 30 mm globe and 14 mm fingertips: what the bulb
   sees of a pinch-line stiffness). ``--figure PATH`` draws the ten curves (Fig. 12b).
2. **Trials**: ``--trials`` bulbs, each its own (seeded: the running and seat torques x U(0.85,
   1.15), the break phase 0.8 + N(0, 0.02); ``--turns`` out), run by the learned task through
   ``run_task`` with ``--set``-style overrides for the other conditions:
   *learned* (Algorithm 1 as learned: k_0 before the slip, ramped to the learned upper bound
   after it), *constant k_0* (``rotational_stiffness_max = k_0``: no stiffness ramp; the grasp
   gain still ramps), *constant upper bound* (``--conditions``). A bulb is **in** when it
   ends within ``--home-tolerance`` turns of its seat (default 0.02 turn = 7.2 deg, 0.07 mm of
   thread; the world's own ``home`` is 0.01 rad). The slip's phi is the true phi when the
   primitive's first ``slip`` event came.

Measured (2026-12-23, 10 demonstrations, 20 bulbs 0.5 turns out, 85 min on 2 cores shared
with other runs): learned K(phi) flat 0.064 N m/rad to phi 0.84, upper bound 0.374; **in: learned 10/20, constant k_0
0/20**. The ten the learned task screwed in are exactly the ten whose turns slipped (phi_slip
0.80-0.85, median 0.83): a slip, then the four ramped turns, home within 0.005 turn. In the
other ten no fingertip slipped: the weak k_0 stalls the pinch against the rising thread
(phi 0.82-0.87) inside the friction cone, Algorithm 1 never ramps and gives up after
``max_turns`` (the failure said). With k held at k_0 the same ten slip at the same phi
(the runs are the same until then) and the ramped grasp gain alone turns none of them home
(final phi 0.80-0.87). **With the stall trigger** (``bulb_turn``'s ``stall_ratio`` 0.5, what
the learned task now writes; the same learned task and bulbs, ``--learned``): **20/20 in**,
final phi 0.991-0.999, 18.9 turns and 32.6 s simulated on average (the stalled bulbs start the
ramp at phi ~0.85; bulb 3: stall at 0.846, home 0.999).

    python benchmarks/bulb_replacement.py --demos 10 --trials 20 --workers 2 --figure fig12.png
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from collections.abc import Iterable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from multiprocessing import get_context
from pathlib import Path

import numpy as np

ROLLING = (0.030 / 0.044) ** 2        # (R / (R + r))^2: a pinch-line stiffness as the bulb feels it


def learn(n: int, seed: int, out: Path, demos: Path | None = None) -> tuple[Path, list[dict]]:
    """Record ``n`` demonstrations (or take the folder ``demos``) and learn; (the learned folder,
    per-demonstration rows)."""
    from knowexec.executive.bulb_demos import record_bulb_demos
    from knowexec.executive.demos import DemoRequest, read_teacher_truth
    from knowexec.executive.learn import LearnRequest
    from knowexec.executive.learn_bulb import MIN_SPREAD, PHASE, SEATED, demo_windows, learn_bulb_replacement
    from knowexec.knowledge.demos import read_demonstration
    from knowexec.learners.variable_impedance import fit_phase_stiffness

    say = lambda m: print(m, file=sys.stderr, flush=True)                       # noqa: E731
    if demos is None:
        demos = out / "demos"
        record_bulb_demos(DemoRequest("bulb_replacement", n, demos, seed=seed, say=say))
    learned = out / "learned"
    outcome = learn_bulb_replacement(LearnRequest(demos=demos, out=learned, task_name="bulb_replacement",
                                                  seed=seed, plots=True, say=say))
    for line in outcome.summary:
        print(f"- {line}")
    rows = []
    for folder in sorted(demos.glob("demo_*")):
        truth = read_teacher_truth(folder)
        windows = [w for w in demo_windows(read_demonstration(folder)) if w.phi_measured < SEATED]
        model = fit_phase_stiffness([windows], min_spread=MIN_SPREAD, loss="soft_l1", phase=PHASE)
        rows.append({"demo": folder.name, "true phi_b": truth["break_point"], "learned phi_b": model.phi_break,
                     "true k_0 (VF)": truth["stiffness"], "true k_0 (bulb)": truth["stiffness"] * ROLLING,
                     "learned k_flat": model.k_flat * 180 / math.pi,
                     "true k(1) (bulb)": truth["stiffness_home"] * ROLLING,
                     "learned k(1)": model.k_upper * 180 / math.pi, "model": model})
    return learned, rows


def trial(args: tuple) -> dict:
    """One bulb, one condition, through ``run_task`` (a worker process)."""
    learned, condition, overrides, seed, turns = args
    from knowexec.executive.overrides import apply_overrides, parse_override
    from knowexec.executive.runner import RunOptions, run_task
    from knowexec.executive.vocabulary import default_vocabulary
    from knowexec.knowledge.loader import load_spec_file

    vocab = default_vocabulary()
    (task,) = load_spec_file(Path(learned) / "bulb_replacement.yaml", vocab)
    (bulb,) = load_spec_file(Path(__file__).resolve().parents[1] / "knowledge" / "shipped" / "hand" / "bulb.yaml",
                             vocab)
    rng = np.random.default_rng(seed)
    thread = dict(bulb.extra.get("thread", {}))
    thread.update(start_turns=turns, friction_torque=0.02 * rng.uniform(0.85, 1.15),
                  seat_torque=float(thread.get("seat_torque", 0.15)) * rng.uniform(0.85, 1.15),
                  break_phase=float(np.clip(0.8 + 0.02 * rng.standard_normal(), 0.7, 0.9)))
    bulb = replace(bulb, extra={**bulb.extra, "thread": thread})
    task = apply_overrides(task, [parse_override(o) for o in overrides])
    wall0 = time.perf_counter()
    result = run_task(task, {"bulb": bulb}, RunOptions(seed=seed))
    col = result.trace.series()
    slips = [e for e in result.trace.events if e.kind == "slip"]
    phi_slip = math.nan
    if slips:
        phi_slip = float(np.interp(slips[0].t, col["t"], col["true_bulb_phi"]))
    ramps = [e for e in result.trace.events if e.kind == "stiffness"]       # what started the ramp: slip or stall
    phi_ramp = float(np.interp(ramps[0].t, col["t"], col["true_bulb_phi"])) if ramps else math.nan
    cause = ramps[0].data.get("cause", "slip") if ramps else "none"
    out = result.outcome
    return {"condition": condition, "seed": seed, "status": result.status, "phi": float(out["phi"]),
            "turns_left": float(out["turns_left"]), "phi_slip": phi_slip, "phi_ramp": phi_ramp,
            "ramp_cause": cause, "turns": float(col["turn"][-1]),
            "sim_s": result.sim_time, "wall_s": time.perf_counter() - wall0}


def table(rows: list[dict], cols: list[str]) -> str:
    def cell(v):
        return f"{v:.3f}" if isinstance(v, float) else str(v)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(cell(r[c]) for c in cols) + " |" for r in rows]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--demos", type=int, default=10, help="demonstrations to record and learn from (default 10)")
    ap.add_argument("--learned", type=Path, default=None, help="use this learned folder instead of recording")
    ap.add_argument("--from-demos", type=Path, default=None, help="learn from these demonstrations instead of recording")
    ap.add_argument("--trials", type=int, default=20, help="bulbs per condition (default 20)")
    ap.add_argument("--turns", type=float, default=0.5, help="turns out each trial's bulb starts (default 0.5)")
    ap.add_argument("--home-tolerance", type=float, default=0.02, help="turns from the seat that count as in")
    ap.add_argument("--conditions", nargs="+", default=["learned, slip only", "learned, stall trigger", "constant k_0"],
                    choices=["learned, slip only", "learned, stall trigger", "constant k_0", "constant upper bound"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--figure", type=Path, default=None, help="Fig. 12b: every demonstration's learned K(phi)")
    ap.add_argument("--json", type=Path, default=None, help="write every row here")
    args = ap.parse_args(argv)

    work = Path(tempfile.mkdtemp(prefix="bulb_bench_"))      # kept: rerun the trials with --learned WORK/learned
    rows: list[dict] = []
    if args.learned is None:
        learned, rows = learn(args.demos, args.seed, work, args.from_demos)
        print("\n## Learned K(phi) per demonstration (N m/rad; the demonstrator's in the bulb's frame too)\n")
        print(table(rows, ["demo", "true phi_b", "learned phi_b", "true k_0 (VF)", "true k_0 (bulb)",
                           "learned k_flat", "true k(1) (bulb)", "learned k(1)"]))
        if args.figure:
            plot_fig12(rows, args.figure)
            print(f"\nwrote {args.figure}")
        print(f"\nthe demonstrations and the learned task are kept in {work} (trials again: --learned "
              f"{work / 'learned'})")
    else:
        learned = args.learned
    import yaml
    spec = next(iter(yaml.safe_load_all((Path(learned) / "bulb_replacement.yaml").read_text())))
    params = spec["segments"][0]["parameters"]
    k0, kmax = params["rotational_stiffness"], params["rotational_stiffness_max"]
    print(f"\nlearned task: k_0 {k0:.4f}, upper bound {kmax:.4f} N m/rad (the bulb's frame)")
    from knowexec.executive.learn_bulb import STALL_RATIO

    every = {"learned, slip only": ("stall_ratio=0",),                       # Algorithm 1 as the seed writes it
             "learned, stall trigger": (f"stall_ratio={STALL_RATIO}",),      # what the learned task now runs
             "constant k_0": (f"rotational_stiffness_max={k0}", "stall_ratio=0"),
             "constant upper bound": (f"rotational_stiffness={kmax}", "stall_ratio=0")}
    conditions = {name: every[name] for name in args.conditions}
    jobs = [(str(learned), name, ov, args.seed + i, args.turns) for name, ov in conditions.items()
            for i in range(args.trials)]
    def progress(done: Iterable[dict]) -> list[dict]:
        out = []
        for r in done:
            out.append(r)
            print(f"[{len(out)}/{len(jobs)}] {r['condition']}, bulb {r['seed']}: phi {r['phi']:.3f} after "
                  f"{r['turns']:.0f} turns, slip at phi {r['phi_slip']:.3f} ({r['wall_s']:.0f} s)",
                  file=sys.stderr, flush=True)
        return out

    if args.workers > 1:
        with ProcessPoolExecutor(args.workers, mp_context=get_context("spawn")) as pool:
            results = progress(pool.map(trial, jobs))
    else:
        results = progress(trial(j) for j in jobs)
    print(f"\n## Algorithm 1 on {args.trials} bulbs ({args.turns:g} turns out; in = within "
          f"{args.home_tolerance:g} turn of the seat)\n")
    summary = []
    for name in conditions:
        rs = [r for r in results if r["condition"] == name]
        slip = np.array([r["phi_slip"] for r in rs])
        summary.append({"condition": name, "in": f"{sum(r['turns_left'] <= args.home_tolerance for r in rs)}/{len(rs)}",
                        "mean final phi": float(np.mean([r["phi"] for r in rs])),
                        "slip phi (median)": float(np.nanmedian(slip)) if np.isfinite(slip).any() else math.nan,
                        "slipped": f"{int(np.isfinite(slip).sum())}/{len(rs)}",
                        "ramp started by slip / stall": f"{sum(r['ramp_cause'] == 'slip' for r in rs)} / "
                                                        f"{sum(r['ramp_cause'] == 'stall' for r in rs)}",
                        "ramp phi (median)": float(np.nanmedian([r["phi_ramp"] for r in rs]))
                        if any(np.isfinite(r["phi_ramp"]) for r in rs) else math.nan,
                        "mean turns": float(np.mean([r["turns"] for r in rs])),
                        "mean sim s": float(np.mean([r["sim_s"] for r in rs]))})
    print(table(summary, list(summary[0])))
    print("\nseed: slip (the break point) at phi 0.8; the bulb screwed in with the learned stiffness")
    if args.json:
        args.json.write_text(json.dumps({"demos": [{k: v for k, v in r.items() if k != "model"} for r in rows],
                                         "trials": results}, indent=1, default=float))
    return 0


def plot_fig12(rows: list[dict], path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid = np.linspace(0.0, 1.0, 201)
    fig, ax = plt.subplots(figsize=(6, 4))
    for r in rows:
        ax.plot(grid, r["model"].stiffness(grid) * 1e3, lw=1)
    ax.axvline(0.8, color="k", ls=":", lw=1, label="seed's break point 0.8")
    ax.set(xlabel="phi", ylabel="k (N mm/deg, the bulb's frame)",
           title=f"Fig. 12b: the learned stiffness of {len(rows)} demonstrations")
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
