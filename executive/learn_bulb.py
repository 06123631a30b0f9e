"""``knowexec learn bulb_replacement``: the bulb's variable impedance from demonstrations
(Appendix C, Section IV-B, eqs. 11-14; Section V-C, Figs. 11-12), into a task the executive runs
with Algorithm 1.

Every demonstration folder (``knowexec demo record bulb_replacement``) gives the tracked bulb's
angle about the socket's axis (its yaw, unwrapped, in degrees, signed so that it grows as the
bulb goes in) and the fingertips' torque on it about that axis (the recording's tz, signed the
same way). Only the samples where the fingertips hold the bulb (a contact force over
``held_force``) are used, in their contiguous stretches (one a turn: the demonstrator regrasps);
eqs. 13-14 (``learners.variable_impedance.fit_windows``) solve every window of ``window``
samples (every ``step``), with the seed's dx_lim = 60 deg and k_lim = 100 N mm/deg, and the
completion phi of each, its bulb's mean angle from the demonstration's start to its end (the
bulb home; Fig. 11's caption: "the ratio between current rotational angle and maximal
rotational angle"). The windows of all demonstrations, those where the bulb moved
(``min_spread`` deg) and was not yet seated, give Fig. 12's two-phase model
(``fit_phase_stiffness``, a robust loss: a window a step of the demonstrator's reference cuts
through gives k far off): k flat to the break point, then linear, and Fig. 11's x_r(phi); the
upper bound the ramp rises to is Fig. 12b's, the 95th percentile of the windows past the break.

Measured (benchmarks/bulb_replacement.py, 10 demonstrations): the break point 0.79-0.855 per
demonstration where the demonstrator's was 0.75-0.84 (pooled 0.84), k_flat 0.69 of the
demonstrator's k_0 as the bulb feels it (the rolling contact's (R / (R + r))^2 = 0.465 of the
pinch line's), following it from one demonstration to the next; phi from x_r instead puts the
break at 0.98 (x_r is pushed to eq. 14's bound in the still windows).

The learned task (``task_documents``) runs Algorithm 1 (``bulb_turn``) on the knowledge base's
bulb with the learned constant stiffness k_flat before the slip and the learned upper bound
k(1) as the ramp's end, both in the bulb's own frame (``stiffness_frame: object``: the
primitive turns them into the pinch line's by the rolling contact's ratio it measures); the
model goes to ``models/phase_stiffness.json`` and is referenced by the segment.
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import yaml

from knowexec.executive.learn import LearnError, LearnOutcome, LearnRequest

WINDOW, STEP = 12, 3            # samples at 240 Hz: 50 ms windows every 12.5 ms
HELD_FORCE = 0.05               # N of contact force on the bulb for a sample to count as held
MIN_SPREAD = 0.3                # deg the bulb must move within a window to identify K
RAD = 180.0 / math.pi           # N m/deg -> N m/rad
UPPER_PERCENTILE = 95.0         # of the windows past the break point: Fig. 12b's upper bound
PHASE = "measured"              # phi of a window: its bulb's angle (Fig. 11: "the ratio between current rotational
                                # angle and maximal rotational angle"); from x_r the break lands at 0.98 (NOTES)
SEATED = 0.995                  # windows of a bulb this far in measure the seat, not the demonstrator
STALL_RATIO = 0.5               # the learned task's stall trigger (bulb_turn): half the bulbs stall inside the
                                # friction cone without a slip (benchmarks/bulb_replacement.py)


def angle_and_torque(demo) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x deg, f N m, held) of a bulb demonstration: the unwrapped yaw and tz, signed so that
    x grows toward home; held where the fingertips press on it."""
    yaw = np.unwrap(demo.data[:, 5])
    sign = 1.0 if yaw[-1] >= yaw[0] else -1.0
    x, f = sign * np.degrees(yaw), sign * demo.data[:, 11]
    held = np.linalg.norm(demo.data[:, 6:9], axis=1) > HELD_FORCE
    return x, f, held


def demo_windows(demo, *, window: int = WINDOW, step: int = STEP) -> list:
    """Eqs. 13-14 on every held stretch of one demonstration (module doc)."""
    from knowexec.learners.variable_impedance import fit_windows

    x, f, held = angle_and_torque(demo)
    if abs(x[-1] - x[0]) < 1.0:
        raise LearnError(f"demonstration {demo.name}: the bulb turned {abs(x[-1] - x[0]):.2f} deg; record one "
                         "that screws it in (`knowexec demo record bulb_replacement`)")
    edges = np.flatnonzero(np.diff(np.r_[0, held.astype(int), 0]))
    out = []
    for a, b in zip(edges[::2], edges[1::2]):
        if b - a >= window:
            out.extend(fit_windows(demo.t[a:b], x[a:b], f[a:b], window=window, step=step,
                                   x_start=x[:1], x_goal=x[-1:]))
    if not out:
        raise LearnError(f"demonstration {demo.name}: no stretch of {window} samples where the fingertips hold "
                         "the bulb; is its wrench the fingertips' on the bulb?")
    return out


def upper_bound(windows: list, model) -> float:
    """Fig. 12b's upper bound of the stiffness (N m/deg): the ``UPPER_PERCENTILE``th percentile of
    the k of every moving window past the learned break point (the seed reads 4 N mm/deg off the
    ten trials' curves), at least the hinge's k(1)."""
    late = [w.k for demo in windows for w in demo
            if w.x_spread >= MIN_SPREAD and model.phi_break <= w.phi(PHASE) and w.phi_measured < SEATED]
    return max(model.k_upper, float(np.percentile(late, UPPER_PERCENTILE)) if late else 0.0)


def task_documents(name: str, k_flat: float, k_upper: float, model_file: str) -> list[dict]:
    """The learned task spec (Algorithm 1 on the knowledge base's bulb), SI."""
    identity = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
    task = {
        "task": name, "name": ["bulb"], "world": "bulb_socket", "robot": "allegro", "sequence": [1],
        "segments": [{
            "id": 1, "object": "bulb", "primitive": "bulb_turn", "attractor": identity, "threshold": 0.01,
            "stop": {"signal_at_least": {"signal": "done", "value": 1}},
            "abort": {"signal_at_least": {"signal": "gave_up", "value": 1}},
            "timeout": 120.0,
            "model": [{"modeltype": "phase_stiffness", "modelfile": [{
                "name": model_file, "input": {"type": "Completion", "dim": ["phi"]},
                "output": {"type": "Stiffness", "dim": ["k", "x_r"]}}]}],
            "parameters": {"rotational_stiffness": round(k_flat, 5), "rotational_stiffness_max": round(k_upper, 5),
                           "stiffness_frame": "object", "grasp_stiffness": 50.0, "grasp_stiffness_step": 35.0,
                           "turn_angle": 35.0, "turn_seconds": 1.0, "initial_turn": -12.0, "max_turns": 40,
                           "stall_ratio": STALL_RATIO},
        }],
    }
    return [task]


def learn_bulb_replacement(request: LearnRequest) -> LearnOutcome:
    from knowexec.executive.learn import read_demonstrations
    from knowexec.learners.variable_impedance import ImpedanceError, fit_phase_stiffness

    t0 = time.perf_counter()
    demos = read_demonstrations(request.demos, lambda _: None, task="bulb_replacement", at_least=1, images=False)
    windows = []
    for d in demos:
        windows.append(demo_windows(d))
        request.say(f"read {d.name}: {d.n_samples} tracked poses, {len(windows[-1])} windows (eqs. 13-14)")
    try:
        model = fit_phase_stiffness([[w for w in demo if w.phi_measured < SEATED] for demo in windows],
                                    min_spread=MIN_SPREAD, seed=request.seed, loss="soft_l1", phase=PHASE)
    except ImpedanceError as exc:
        raise LearnError(f"--demos {request.demos}: {exc}") from None
    out = Path(request.out)
    (out / "models").mkdir(parents=True, exist_ok=True)
    model_path = out / "models" / "phase_stiffness.json"
    model_path.write_text(model.to_json() + "\n")
    k_flat, k_upper = model.k_flat * RAD, model.k_upper * RAD
    bound = upper_bound(windows, model) * RAD
    task_file = out / f"{request.task_name}.yaml"
    task_file.write_text("# Learned by `knowexec learn bulb_replacement` (Appendix C, eqs. 13-14, Fig. 12).\n"
                         + yaml.safe_dump_all(task_documents(request.task_name, k_flat, bound,
                                                             "models/phase_stiffness.json"), sort_keys=False))
    plots = []
    if request.plots:
        plots = [plot_phase_stiffness(windows, model, out / "plots" / "phase_stiffness.png")]
    summary = [f"eqs. 13-14 over {len(demos)} demonstration(s): {model.n_windows} windows where the bulb moved",
               f"K(phi) (the bulb's frame): flat {k_flat:.4f} N m/rad ({model.k_flat * 1e3:.3f} N mm/deg) up to "
               f"the break point phi {model.phi_break:.3f}, then rising to {k_upper:.4f} N m/rad at phi 1 "
               f"({model.k_upper / max(model.k_flat, 1e-12):.1f} x)",
               f"its upper bound (Fig. 12b: the {UPPER_PERCENTILE:g}th percentile of the windows past the break): "
               f"{bound:.4f} N m/rad ({bound / RAD * 1e3:.3f} N mm/deg), the ramp's end after the slip",
               "seed (Fig. 12): quasi constant, then rising after phi 0.8 to its upper bound 4 N mm/deg"]
    return LearnOutcome(task_file=task_file, files=[task_file, model_path, *plots], summary=summary, plots=plots,
                        timings={"eqs. 13-14 and Fig. 12": time.perf_counter() - t0})


def plot_phase_stiffness(windows: list, model, path: Path) -> Path:
    """Figs. 11-12: every window's k and x_r against phi, the learned hinge and GMR over them."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    grid = np.linspace(0.0, 1.0, 201)
    for i, demo in enumerate(windows):
        moved = [w for w in demo if w.x_spread >= MIN_SPREAD]
        a.plot([w.phi(PHASE) for w in moved], [w.k * 1e3 for w in moved], ".", ms=2, alpha=0.5,
               label="windows" if i == 0 else None)
        b.plot([w.phi(PHASE) for w in moved], [float(w.x_r[0]) for w in moved], ".", ms=2, alpha=0.5)
    a.plot(grid, model.stiffness(grid) * 1e3, "k-", lw=2, label=f"learned (break {model.phi_break:.2f})")
    ks = [w.k * 1e3 for demo in windows for w in demo if w.x_spread >= MIN_SPREAD]
    a.set_ylim(0.0, 1.3 * float(np.percentile(ks, 98)))             # a few windows cut by a step are far off
    a.set(xlabel="phi", ylabel="k (N mm/deg)", title="Fig. 12: the bulb's stiffness against completion")
    a.legend(fontsize=8)
    b.plot(grid, model.reference(grid)[:, 0], "k-", lw=2, label="GMR x_r(phi)")
    b.set(xlabel="phi", ylabel="x_r (deg)", title="Fig. 11: the reference against completion")
    b.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
