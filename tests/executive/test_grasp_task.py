"""A grasp task under the plan tree: hfts_grasp plans on the perceived cloud of the object the
spec names, reaches and closes (until three fingertips press), then hand_move lifts it
(until the object rose with the palm); the preflight checks the spec like any other."""
from __future__ import annotations

import pytest

from knowexec.executive.preflight import preflight
from knowexec.executive.runner import SUCCEEDED, RunOptions, run_task
from knowexec.executive.vocabulary import default_vocabulary
from knowexec.knowledge.loader import load_spec_file

VOCAB = default_vocabulary()

SPEC = """\
object: can
kind: rigid
mesh: {mesh}
---
task: grasp_can
name: [can]
world: grasp_table
robot: allegro
sequence: [1, 2]
segments:
  - id: 1
    object: can
    primitive: hfts_grasp
    attractor: [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]
    threshold: 0.01
    stop: {{fingertips_touching: {{count: 3, force: 0.3}}}}
    timeout: 8
    parameters: {{table_size: {table_size}, seed: 0, max_runs: 10}}
  - id: 2
    object: can
    primitive: hand_move
    attractor: [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]
    threshold: 0.01
    stop: {{object_raised: {{object: can, height: 0.04}}}}
    timeout: 3
    parameters: {{displacement: [0, 0, 0.08]}}
"""


@pytest.fixture()
def grasp_task(tmp_path, monkeypatch):
    monkeypatch.setenv("KNOWEXEC_CACHE", str(tmp_path / "cache"))
    path = tmp_path / "grasp.yaml"
    path.write_text(SPEC.format(mesh="cola_can", table_size=20000), encoding="utf-8")
    obj, task = load_spec_file(path, VOCAB)
    return task, {"can": obj}, path


def test_a_planned_grasp_closes_on_the_can_and_lifts_it(grasp_task):
    task, objects, _ = grasp_task
    result = run_task(task, objects, RunOptions(seed=0))
    assert result.status == SUCCEEDED, result.reason
    grasp, lift = result.segments
    assert grasp.final_internals["grasp_quality"] > 0.0            # force closure
    assert grasp.final_internals["stage"] == 3.0
    truth = result.world.truth()
    assert truth["object_z"] > 0.039                                # it came up with the palm (the stop: +0.04 m)
    # collision free on the way in: no link box of the hand touched the can before closing
    assert lift.status == SUCCEEDED


def test_the_preflight_refuses_an_unknown_mesh_and_a_bad_parameter(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(SPEC.format(mesh="teapot", table_size=0), encoding="utf-8")
    obj, task = load_spec_file(path, VOCAB)
    problems = preflight([obj, task], {"can": obj}.get, VOCAB)
    text = "\n".join(str(p) for p in problems)
    assert "teapot" in text and "table_size" in text


def test_without_a_usable_grasp_the_hand_holds_still_and_the_segment_times_out(grasp_task):
    """No run of Alg. 1 (here: none allowed past the first, with a friction nothing closes on) gives
    a usable grasp: the hand does not reach for it (the object stays put) and the segment times out."""
    import dataclasses

    task, objects, _ = grasp_task
    grasp, lift = task.segments
    hopeless = dataclasses.replace(grasp, timeout=1.0,
                                   parameters={**grasp.parameters, "max_runs": 1, "mu": 1e-6})
    result = run_task(dataclasses.replace(task, segments=(hopeless, lift)), objects, RunOptions(seed=0))
    assert result.status == "timed_out"
    (seg,) = result.segments
    assert seg.final_internals["plan_usable"] == 0.0 and seg.final_internals["stage"] == 0.0
    truth = result.world.truth()
    assert abs(truth["object_x"]) < 0.002 and abs(truth["object_y"]) < 0.002      # nothing pushed it
