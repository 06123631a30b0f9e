"""``knowexec learn robust_grasp_glass``: the glass's object stiffness from perturbation
demonstrations (Appendix C, Section IV-A, eqs. 9-10), into a task the executive runs.

Every demonstration folder (``knowexec demo record robust_grasp_glass``) gives the tracked
glass's poses; eq. 9 (``learners.object_stiffness``) turns each one's second moment of the
displacement about its first pose (the object's frame; rotations as RPY in degrees) into a
stiffness, the demonstrations pooled by their sample counts: that K is what the learner
reports (``models/relative_stiffness.json``, the ordering printed is its diagonal's).

**What the task deploys** (``deployed_diagonal``): the square root of eq. 9's diagonal
(``sqrt``), each block then scaled to the geometric mean of ``object_impedance``'s defaults
(400 N/m, 0.3 N m/rad; the seed sets alpha by hand), so only the *relative* stiffness (the
seed's word) is from the demonstrations. Why the root: pushes of isotropic spread on a
stiffness K give displacements of covariance ~ K^-2, so eq. 9 (K ~ covariance^-1) keeps the
ordering of directions and squares their ratios; the root gives the ratios back. Measured
(``benchmarks/robust_grasp.py``, 5 seeds x 10 events, two 6 s demonstrations): the root
survives 44/50 perturbations, eq. 9 as it is 46/50, a constant of the same block norms
(437 N/m, 0.52 N m/rad) 50/50, nothing dropped; so the root is chosen by the argument above,
not by a win. Every failure is the 10 deg criterion: twists about the glass's stem (0.025-0.035
N m) and the two strongest pushes (~2 N). The learned k_rz is the weakest rotational gain
(eq. 9: 0.015 N m/rad, its root 0.067, against the demonstrator's 0.15) because in the
demonstrations the round glass turns in the fingertips about its stem, whatever the hand's
stiffness there: eq. 9 reads the grasp's slip as compliance and the task then deploys the
least stiffness exactly where the grasp is weakest.

**Eq. 10** (``fit_demo_workspace``): a GMM of the demonstrated displacements (each about its
first pose), its 2-sigma threshold, written as ``models/workspace/`` (``gmm.txt`` in the LASA
layout, ``workspace.json``) and referenced by the hold segment as a model of modeltype
``object_workspace``: ``object_impedance`` loads it at bind time (so ``kb validate`` refuses a
missing or malformed file, naming ``model``) and stiffens along the way back near the
boundary (``workspace_gain``, 0: off).

**The task** (``task_documents``, the demonstrator's too): ``hfts_grasp`` (Alg. 1 from the
demonstrations' grasp seed, ``table_size`` 2e4 as the training grasps), then
``object_impedance`` with the deployed diagonal in the glass's frame (``stiffness_frame:
object``) while the world's second person pushes and twists it (``initial_state``), aborting
if it drops. The demonstrations plan on the cloud of seed 0, ``knowexec run``'s default
``--seed``: another ``--seed`` perceives another cloud and may plan another grasp (cloud seed 3
plans one the glass falls out of under the same pushes).
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import yaml

from knowexec.executive.learn import LearnError, LearnOutcome, LearnRequest
from knowexec.learners.object_stiffness import RelativeStiffness

TRANSLATIONAL_MEAN = 400.0       # N/m, object_impedance's default K_t
ROTATIONAL_MEAN = 0.3            # N m/rad, its default K_r
DIRECTIONS = ("k_tx", "k_ty", "k_tz", "k_rx", "k_ry", "k_rz")
GLASS = "wine_glass"
PERTURB_START = 5.0              # s of world time: the grasp (~2 s), the lift (0.5 s) and a rest first
#: The reachability table hfts_grasp plans with: the training grasps' (grasp_training.plan_training_grasp).
#: Measured: hfts_grasp's default (1e6 configurations) plans another grasp of the glass (cloud seed 0) that
#: loses all three contacts at the handover to object_impedance (0.3 s, the glass turned ~70 deg) whatever
#: the object stiffness (the demonstrator's, eq. 9's, a constant 400 N/m / 0.3 N m/rad); this one holds.
GRASP_TABLE_SIZE = 20_000
WORKSPACE_MODELTYPE = "object_workspace"     # eq. 10's model (learners.object_stiffness.Workspace)
WORKSPACE_DIR = "models/workspace"           # where learn writes it, relative to the task file
#: What the task deploys from eq. 9's K (``deployed_diagonal``).
READINGS = ("eq9", "sqrt")
DEFAULT_READING = "sqrt"


def _poses(demo) -> np.ndarray:
    from knowexec.transforms import rpy_to_matrix

    T = np.repeat(np.eye(4)[None], len(demo.t), axis=0)
    T[:, :3, :3] = rpy_to_matrix(demo.data[:, 3:6])
    T[:, :3, 3] = demo.data[:, :3]
    return T


def pooled_stiffness(demos) -> RelativeStiffness:
    """Eq. 9 over several demonstrations (alpha = 1): the inverse of their pooled second moments,
    each about its own first pose; the reference reported is the first demonstration's."""
    from knowexec.learners.object_stiffness import StiffnessError, relative_stiffness

    each = []
    for demo in demos:
        try:
            each.append(relative_stiffness(_poses(demo), reference="first"))
        except StiffnessError as exc:
            raise LearnError(f"demonstration {demo.name}: {exc}") from None
    n = sum(rs.n_used for rs in each)
    moment = sum(rs.second_moment * rs.n_used for rs in each) / n
    return RelativeStiffness(np.linalg.inv(moment), moment, 1.0, each[0].reference, "first of each", n,
                             sum(rs.n_dropped for rs in each))


def scaled_diagonal(K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The diagonal of eq. 9's K as the controller's gains: translational (N/m) and rotational
    (N m/rad; eq. 9's is per degree) each scaled to the defaults' geometric mean."""
    return _scaled(np.diag(K))


def _scaled(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t, r = d[:3], d[3:] * (180.0 / math.pi)
    return (t * TRANSLATIONAL_MEAN / float(np.exp(np.log(t).mean())),
            r * ROTATIONAL_MEAN / float(np.exp(np.log(r).mean())))


def deployed_diagonal(rs: RelativeStiffness, reading: str = DEFAULT_READING) -> tuple[np.ndarray, np.ndarray]:
    """What the learned task deploys from eq. 9's K (module doc), each block scaled to the
    defaults' geometric mean: ``eq9`` its diagonal as it is; ``sqrt`` the square root of the
    diagonal (pushes of isotropic spread on a stiffness K give displacements of covariance
    ~ K^-2, so eq. 9's ratios are the stiffness's squared and their roots are its own)."""
    if reading not in READINGS:
        raise LearnError(f"reading must be one of {', '.join(READINGS)}, got {reading!r}")
    d = np.diag(rs.K).astype(float)
    return _scaled(np.sqrt(d) if reading == "sqrt" else d)


def pooled_displacements(demos) -> np.ndarray:
    """(N, 6) every demonstration's tracked poses as displacements about its first pose (m, deg)."""
    from knowexec.learners.object_stiffness import displacements

    return np.concatenate([displacements(_poses(d), reference="first").values for d in demos])


def fit_demo_workspace(demos, seed: int = 0):
    """Eq. 10's workspace (``learners.object_stiffness.fit_workspace``) on the demonstrated
    displacements (each about its first pose), fitted in those 6-D displacements."""
    from knowexec.learners.object_stiffness import StiffnessError, fit_workspace

    try:
        return fit_workspace(pooled_displacements(demos), seed=seed)
    except StiffnessError as exc:
        raise LearnError(f"eq. 10's workspace: {exc}") from None


def task_documents(name: str, k_t: np.ndarray, k_r: np.ndarray, hold: float = 20.0, *, obj: str = GLASS,
                   perturb_start: float = PERTURB_START, perturb_end: float | None = None, perturb_seed: int = 0,
                   perturb_force: float = 2.0, perturb_torque: float = 0.04, grasp_seed: int = 0,
                   table_size: int = GRASP_TABLE_SIZE,
                   grasp_stiffness: float = 80.0, lift: float = 0.05,
                   workspace: str | None = None, workspace_gain: float | None = None) -> list[dict]:
    """The learned task spec and its object's spec (one YAML file): ``hfts_grasp`` (Alg. 1 from
    ``grasp_seed``), then ``object_impedance`` with the diagonal ``k_t``, ``k_r`` in the object's
    frame for ``hold`` s while the second person perturbs it from ``perturb_start`` to
    ``perturb_end`` (world time, s; default ``perturb_start + hold - 1``). ``workspace``: the
    folder (relative to the YAML) of eq. 10's workspace model, referenced by the hold segment
    (modeltype ``object_workspace``) with ``workspace_gain`` (None: the primitive's default).
    The demonstrator runs the same documents with its own stiffness (``impedance_demos``)."""
    def identity() -> list[list[int]]:          # a fresh list each time: no YAML anchors
        return [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]

    end = perturb_start + hold - 1.0 if perturb_end is None else perturb_end
    hold_params = {"grasp_stiffness": [float(grasp_stiffness)] * 3, "palm_displacement": [0.0, 0.0, float(lift)],
                   "object_stiffness": [round(float(v), 3) for v in k_t],
                   "object_rotational_stiffness": [round(float(v), 5) for v in k_r],
                   "stiffness_frame": "object"}
    hold_segment = {"id": 2, "object": obj, "primitive": "object_impedance", "attractor": identity(),
                    "threshold": 0.01, "stop": {"elapsed": {"seconds": float(hold)}},
                    "abort": {"object_dropped": {"object": obj, "distance": 0.03, "after": 1.0}},
                    "timeout": float(hold) + 5.0, "parameters": hold_params}
    if workspace is not None:
        # the workspace's reference: the held object's pose just before the pushes (the grasp ends ~2 s in)
        hold_params["workspace_reference_after"] = round(max(1.0, float(perturb_start) - 2.5), 3)
        if workspace_gain is not None:
            hold_params["workspace_gain"] = float(workspace_gain)
        def io() -> dict:                       # fresh each time: no YAML anchors
            return {"input": {"type": "Displacement", "dim": ["tx", "ty", "tz", "rx", "ry", "rz"]},
                    "output": {"type": "Likelihood", "dim": ["p"]}}
        hold_segment["model"] = [{"modeltype": WORKSPACE_MODELTYPE, "modelfile": [
            {"name": f"{workspace}/gmm.txt", **io()}, {"name": f"{workspace}/workspace.json", **io()}]}]
    task = {
        "task": name, "name": [obj], "world": "grasp_table", "robot": "allegro", "sequence": [1, 2],
        "initial_state": {obj: {"perturb_start": float(perturb_start), "perturb_end": float(end),
                                "perturb_force": float(perturb_force), "perturb_torque": float(perturb_torque),
                                "perturb_seed": int(perturb_seed)}},
        "segments": [
            {"id": 1, "object": obj, "primitive": "hfts_grasp", "attractor": identity(), "threshold": 0.01,
             "stop": {"all": [{"fingertips_touching": {"count": 3, "force": 0.3}}, {"elapsed": {"seconds": 2.0}}]},
             "timeout": 10, "parameters": {"seed": int(grasp_seed), "max_runs": 10, "table_size": int(table_size)}},
            hold_segment,
        ],
    }
    return [{"object": obj, "kind": "rigid", "mesh": obj}, task]


def learn_robust_grasp(request: LearnRequest) -> LearnOutcome:
    from knowexec.executive.learn import read_demonstrations

    t0 = time.perf_counter()
    demos = read_demonstrations(request.demos, request.say, task="robust_grasp_glass", at_least=1, images=False)
    demos = held_demos(demos, request.say)
    rs = pooled_stiffness(demos)
    k9_t, k9_r = scaled_diagonal(rs.K)
    k_t, k_r = deployed_diagonal(rs)
    t1 = time.perf_counter()
    ws = fit_demo_workspace(demos)
    t2 = time.perf_counter()
    out = Path(request.out)
    (out / "models").mkdir(parents=True, exist_ok=True)
    model = out / "models" / "relative_stiffness.json"          # eq. 9's, in the learners' own format
    model.write_text(rs.to_json() + "\n")
    ws_dir = ws.save(out / WORKSPACE_DIR)
    grasp = _demonstrated_grasp(demos)
    task_file = out / f"{request.task_name}.yaml"
    task_file.write_text("# Learned by `knowexec learn robust_grasp_glass` (Appendix C, eqs. 9-10): the object\n"
                         f"# stiffness is the {DEFAULT_READING} reading of eq. 9's diagonal (learn_impedance's doc).\n"
                         + yaml.safe_dump_all(task_documents(request.task_name, k_t, k_r, grasp_seed=grasp,
                                                             workspace=WORKSPACE_DIR), sort_keys=False))
    translational, rotational = rs.ordering()                    # scaling a block keeps its order
    summary = [f"eq. 9 over {len(demos)} demonstration(s), {rs.n_used} tracked poses",
               "eq. 9's translational stiffness (N/m, the glass's frame): "
               + ", ".join(f"{d} {v:.0f}" for d, v in zip(DIRECTIONS[:3], k9_t)) + f"  ({translational})",
               "eq. 9's rotational stiffness (N m/rad): "
               + ", ".join(f"{d} {v:.3f}" for d, v in zip(DIRECTIONS[3:], k9_r)) + f"  ({rotational})",
               "seed (Fig. 6, the glass): k_tx < k_tz < k_ty; k_rx ~ k_rz < k_ry",
               f"deployed ({DEFAULT_READING} of eq. 9's ratios): translational "
               + ", ".join(f"{v:.0f}" for v in k_t) + " N/m, rotational " + ", ".join(f"{v:.3f}" for v in k_r)
               + " N m/rad",
               f"eq. 10's workspace: {ws.gmm.n_components} Gaussian(s), 2-sigma threshold {ws.log_threshold:.2f} "
               f"-> {ws_dir.relative_to(out)}"]
    return LearnOutcome(task_file=task_file, files=[task_file, model, ws_dir / "gmm.txt", ws_dir / "workspace.json"],
                        summary=summary, timings={"eq. 9": t1 - t0, "eq. 10": t2 - t1})


def held_demos(demos, say=lambda _: None) -> list:
    """The demonstrations in which the hand kept the object (``metadata.world.dropped`` false):
    one that dropped it recorded the fall, not the held object's compliance. LearnError if none."""
    held = []
    for d in demos:
        if bool((d.metadata.get("world") or {}).get("dropped", False)):
            say(f"left out {d.name}: the object fell out of the hand")
        else:
            held.append(d)
    if not held:
        raise LearnError(f"every one of the {len(demos)} demonstration(s) dropped the object; record them again "
                         "(a stiffer demonstrator, or gentler pushes)")
    return held


def _demonstrated_grasp(demos) -> int:
    """The hfts_grasp seed the demonstrations held (their metadata), so the run plans the same grasp."""
    seeds = {int(((d.metadata.get("world") or {}).get("grasp") or {}).get("hfts_seed", 0)) for d in demos}
    if len(seeds) != 1:
        raise LearnError(f"the demonstrations held different grasps (hfts_grasp seeds {sorted(seeds)}); "
                         "learn from demonstrations of one grasp")
    return seeds.pop()
