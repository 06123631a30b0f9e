"""The robust glass grasp end to end (Appendix C, Section V-B): a perturbation demonstration
recorded as ``knowexec demo record robust_grasp_glass`` records it, ``knowexec learn
robust_grasp_glass``, and the learned task run through ``run_task`` under perturbations the
demonstration never saw: the glass is held, on the grasp the demonstration held."""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from knowexec.executive.cli import main
from knowexec.executive.demos import DemoRequest
from knowexec.executive.impedance_demos import PerturbationDemoParams, record_perturbation_demos

START = 3.5          # s of world time the pushes start (the grasp ~2 s, the lift 0.5 s, 1 s of rest)
PUSHED = 2.0         # s of pushes and twists, in the demonstration and in the run
RUN_SEED = 6         # the run's second person: a 1.5 N push, then a 0.039 N m twist (chosen for the two kinds)


@pytest.fixture(scope="module")
def learned(tmp_path_factory):
    base = tmp_path_factory.mktemp("robust_grasp")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("KNOWEXEC_KB", str(base / "kb"))
        record_perturbation_demos(DemoRequest(task="robust_grasp_glass", n=1, out=base / "demos", seed=0),
                                  PerturbationDemoParams(seconds=PUSHED, perturb_start=START))
        assert main(["learn", "robust_grasp_glass", "--demos", str(base / "demos"), "--out", str(base / "learned"),
                     "--quiet"]) == 0
    return base


def _shortened(learned, seed: int) -> tuple:
    """The learned task with its second person from START for PUSHED s (seed ``seed``)."""
    from knowexec.executive.vocabulary import default_vocabulary
    from knowexec.knowledge.loader import load_spec_file

    obj, task = yaml.safe_load_all((learned / "learned" / "robust_grasp_glass.yaml").read_text())
    task["initial_state"]["wine_glass"].update(perturb_start=START, perturb_end=START + PUSHED, perturb_seed=seed)
    hold = task["segments"][1]
    hold["stop"] = {"elapsed": {"seconds": START + PUSHED + 1.5 - 1.9}}
    hold["parameters"]["workspace_reference_after"] = START - 2.5
    path = learned / "learned" / f"short_{seed}.yaml"
    path.write_text(yaml.safe_dump_all([obj, task], sort_keys=False))
    spec_obj, spec = load_spec_file(path, default_vocabulary())
    return spec_obj, spec


def test_the_learned_task_holds_the_glass_through_new_perturbations_on_the_demonstrated_grasp(learned):
    from knowexec.executive.runner import SUCCEEDED, RunOptions, run_task
    from knowexec.knowledge.demos import read_demonstration

    obj, task = _shortened(learned, seed=RUN_SEED)           # pushes the demonstration (seed 0) never had
    result = run_task(task, {"wine_glass": obj}, RunOptions(seed=0))
    assert result.status == SUCCEEDED, result.reason
    outcome = result.world.outcome()
    assert result.world.truth()["object_z"] > 0.03          # lifted, still in the hand
    touching, _ = result.world.fingertip_contacts()
    assert touching.all(), outcome
    col = result.trace.series()
    demo = read_demonstration(learned / "demos" / "demo_001")
    q = np.asarray(col["grasp_quality"], dtype=float)
    assert q[np.isfinite(q)][-1] == pytest.approx(demo.metadata["world"]["grasp"]["quality"], rel=1e-9)  # the same grasp
    events = result.world.params.perturbation.events
    assert [e.kind for e in events] == ["force", "torque"]
    d = np.column_stack([np.asarray(col[c], dtype=float) for c in ("obj_dx", "obj_dy", "obj_dz")])
    t = np.asarray(col["true_t"], dtype=float)
    end = np.searchsorted(t, events[-1].end + 1.0) if events[-1].end + 1.0 < t[-1] else len(t) - 1
    assert np.linalg.norm(d[end]) < 15.0                    # mm: back near where the pushes found it
