"""The robust glass grasp (Appendix C, Sections IV-A and V-B): a demonstration of the held glass
under perturbation recorded by ``knowexec demo record robust_grasp_glass``, learned by ``knowexec
learn robust_grasp_glass``, and the learned task run through ``run_task`` under perturbations the
demonstration never saw: the glass is held, on the grasp the demonstration held. One recording
serves every test (a demonstration is as slow as a run)."""
from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from knowexec.executive.cli import main
from knowexec.knowledge.demos import read_demonstration


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("glass")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("KNOWEXEC_KB", str(out / "kb"))                # never the user's store
        code = main(["demo", "record", "robust_grasp_glass", "--n", "1", "--seconds", "3", "--out", str(out),
                     "--quiet", "--seed", "1"])
    assert code == 0
    return out / "demo_001"


@pytest.fixture(scope="module")
def learned(recorded, tmp_path_factory):
    """``knowexec learn robust_grasp_glass`` on the recording: (its folder, what it printed)."""
    import contextlib
    import io

    out = tmp_path_factory.mktemp("glass_learned")
    printed = io.StringIO()
    with pytest.MonkeyPatch.context() as mp, contextlib.redirect_stdout(printed):
        mp.setenv("KNOWEXEC_KB", str(out / "kb"))
        code = main(["learn", "robust_grasp_glass", "--demos", str(recorded.parent), "--out", str(out / "task")])
    assert code == 0
    return out / "task", printed.getvalue()


def test_the_glass_is_tracked_at_240_hz_in_the_open_format(recorded):
    demo = read_demonstration(recorded)
    assert demo.rate_hz == 240.0
    assert np.median(np.diff(demo.t)) == pytest.approx(1 / 240, rel=0.05)
    assert 3.0 * 240 * 0.9 < len(demo.t) <= 3.0 * 240 + 1       # a few samples lost to the tracker
    assert demo.metadata["world"]["object"] == "wine_glass" and not demo.metadata["world"]["dropped"]
    spread = demo.data[:, :3].std(axis=0)
    assert spread.max() > 2e-4                                   # the pushes move it ...
    assert np.ptp(demo.data[:, :3], axis=0).max() < 0.03         # ... and the hand keeps it


def test_the_fingertips_carry_the_glass_and_the_truth_is_kept_apart(recorded):
    demo = read_demonstration(recorded)
    fz = demo.data[:, 8]
    assert np.median(fz) == pytest.approx(0.150 * 9.81, rel=0.2)  # the fingertips hold its weight
    truth = json.loads((recorded / "ground_truth" / "teacher.json").read_text())
    assert truth["object_stiffness"] == [250.0, 900.0, 400.0] and truth["events"]
    assert "900" not in (recorded / "metadata.json").read_text()     # the demonstrator's stiffness is not in it


def test_options_of_another_demonstrator_are_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("KNOWEXEC_KB", str(tmp_path / "kb"))
    assert main(["demo", "record", "robust_grasp_glass", "--max-rolls", "2", "--out", str(tmp_path / "a")]) == 2
    assert "--max-rolls" in capsys.readouterr().err
    assert main(["demo", "record", "dough_rolling", "--seconds", "2", "--out", str(tmp_path / "b")]) == 2
    assert "--seconds" in capsys.readouterr().err
    assert main(["demo", "record", "robust_grasp_glass", "--seconds", "-1", "--out", str(tmp_path / "c")]) == 2
    assert not (tmp_path / "a").exists() and not (tmp_path / "c").exists()


def test_learn_turns_the_demonstrations_into_a_task_with_the_glass_stiffness(recorded, learned):
    out, printed = learned
    assert "translational stiffness" in printed and "loaded" in printed
    obj, task = yaml.safe_load_all((out / "robust_grasp_glass.yaml").read_text())
    assert obj["mesh"] == "wine_glass" and task["task"] == "robust_grasp_glass"
    hold = task["segments"][1]["parameters"]
    assert hold["stiffness_frame"] == "object"
    k_t, k_r = np.array(hold["object_stiffness"]), np.array(hold["object_rotational_stiffness"])
    assert np.exp(np.log(k_t).mean()) == pytest.approx(400.0, rel=1e-3)   # alpha: the controller's default's scale
    assert np.exp(np.log(k_r).mean()) == pytest.approx(0.3, rel=1e-3)
    # the gains are the square roots of eq. 9's diagonal (learn_impedance's sqrt reading), computed
    # here from the displacements with numpy alone: the inverse of their second moment about the
    # first pose, each block scaled, deg -> rad
    from knowexec.knowledge.demos import read_demonstration
    from knowexec.learners.object_stiffness import displacements
    from knowexec.transforms import rpy_to_matrix

    demo = read_demonstration(recorded)
    poses = np.repeat(np.eye(4)[None], len(demo.t), axis=0)
    poses[:, :3, :3], poses[:, :3, 3] = rpy_to_matrix(demo.data[:, 3:6]), demo.data[:, :3]
    d = displacements(poses, reference="first").values
    k = np.diag(np.linalg.inv(d.T @ d / len(d)))
    t, r = k[:3], k[3:] * 180.0 / np.pi
    np.testing.assert_allclose(k_t / k_t[0], np.sqrt(t / t[0]), rtol=1e-3)
    np.testing.assert_allclose(k_r / k_r[0], np.sqrt(r / r[0]), rtol=1e-2)
    assert (out / "models" / "relative_stiffness.json").is_file()
    # eq. 9 itself is what the learner reports, in its own file
    from knowexec.learners.object_stiffness import RelativeStiffness

    rs = RelativeStiffness.from_json((out / "models" / "relative_stiffness.json").read_text())
    np.testing.assert_allclose(np.diag(rs.K)[:3] / rs.K[0, 0], t / t[0], rtol=1e-6)
    # eq. 10's workspace is written beside it and referenced by the hold segment
    (model,) = task["segments"][1]["model"]
    assert model["modeltype"] == "object_workspace"
    assert all((out / f["name"]).is_file() for f in model["modelfile"])


def test_the_grasp_table_perturbation_is_checked_at_validate(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("KNOWEXEC_KB", str(tmp_path / "kb"))
    from knowexec.executive.learn_impedance import task_documents

    docs = task_documents("perturbed", np.array([300.0, 900.0, 400.0]), np.array([0.1, 0.3, 0.1]))
    docs[1]["initial_state"]["wine_glass"]["perturb_seed"] = 1.5
    path = tmp_path / "perturbed.yaml"
    path.write_text(yaml.safe_dump_all(docs, sort_keys=False))
    assert main(["kb", "validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert "perturb_seed" in err and "initial_state" in err
    docs[1]["initial_state"]["wine_glass"] = {"perturb_strength": 1.0}
    path.write_text(yaml.safe_dump_all(docs, sort_keys=False))
    assert main(["kb", "validate", str(path)]) == 2
    assert "perturb_force N" in capsys.readouterr().err


START = 3.5          # s of world time the run's pushes start (the grasp ~2 s, the lift 0.5 s, 1 s of rest)
PUSHED = 2.0         # s of pushes and twists in the run
RUN_SEED = 6         # the run's second person: a 1.5 N push, then a 0.039 N m twist (chosen for the two kinds)


def _short_run(folder, *overrides: str):
    """The learned task with the run's second person (from START for PUSHED s, seed RUN_SEED),
    through ``run_task`` with ``--set``-style overrides."""
    from knowexec.executive.overrides import apply_overrides, parse_override
    from knowexec.executive.runner import SUCCEEDED, RunOptions, run_task
    from knowexec.executive.vocabulary import default_vocabulary
    from knowexec.knowledge.loader import load_spec_file

    obj, task = yaml.safe_load_all((folder / "robust_grasp_glass.yaml").read_text())
    task["initial_state"]["wine_glass"].update(perturb_start=START, perturb_end=START + PUSHED, perturb_seed=RUN_SEED)
    hold = task["segments"][1]
    hold["stop"] = {"elapsed": {"seconds": START + PUSHED + 1.5 - 1.9}}
    hold["parameters"]["workspace_reference_after"] = START - 2.5
    path = folder / "short.yaml"
    path.write_text(yaml.safe_dump_all([obj, task], sort_keys=False))
    spec_obj, spec = load_spec_file(path, default_vocabulary())        # pushes the demonstration (seed 1) never had
    spec = apply_overrides(spec, [parse_override(o) for o in overrides])
    result = run_task(spec, {"wine_glass": spec_obj}, RunOptions(seed=0))
    assert result.status == SUCCEEDED, result.reason
    return result


@pytest.fixture(scope="module")
def runs(learned):
    """The learned task run as learned (eq. 10 on) and with ``--set 2:workspace_gain=0``."""
    folder, _ = learned
    return {"workspace": _short_run(folder), "no workspace": _short_run(folder, "2:workspace_gain=0")}


def test_the_learned_task_holds_the_glass_through_new_perturbations_on_the_demonstrated_grasp(recorded, runs):
    result = runs["workspace"]
    outcome = result.world.outcome()
    assert result.world.truth()["object_z"] > 0.03          # lifted, still in the hand
    touching, _ = result.world.fingertip_contacts()
    assert touching.all(), outcome
    col = result.trace.series()
    demo = read_demonstration(recorded)
    q = np.asarray(col["grasp_quality"], dtype=float)
    assert q[np.isfinite(q)][-1] == pytest.approx(demo.metadata["world"]["grasp"]["quality"], rel=1e-9)  # the same grasp
    events = result.world.params.perturbation.events
    assert [e.kind for e in events] == ["force", "torque"]
    d = np.column_stack([np.asarray(col[c], dtype=float) for c in ("obj_dx", "obj_dy", "obj_dz")])
    t = np.asarray(col["true_t"], dtype=float)
    end = np.searchsorted(t, events[-1].end + 1.0) if events[-1].end + 1.0 < t[-1] else len(t) - 1
    assert np.linalg.norm(d[end]) < 15.0                    # mm: back near where the pushes found it


def _displacements(result) -> np.ndarray:
    """The held glass's displacement from the workspace's reference per tick (m, deg)."""
    col = result.trace.series()
    d = np.column_stack([np.asarray(col[c], dtype=float) for c in
                         ("obj_dx", "obj_dy", "obj_dz", "obj_droll", "obj_dpitch", "obj_dyaw")])
    return d[np.isfinite(d).all(axis=1)] * np.array([1e-3] * 3 + [1.0] * 3)


def test_with_the_workspace_the_glass_is_pushed_less_far_outside_it(learned, runs):
    """Eq. 10 in the run: the same pushes push the glass less far outside the learned 2-sigma
    workspace with the stiffening than without it."""
    from knowexec.executive.learn_impedance import WORKSPACE_DIR
    from knowexec.learners.object_stiffness import Workspace

    folder, _ = learned
    ws = Workspace.load(folder / WORKSPACE_DIR)
    s = {k: np.asarray(r.trace.series()["workspace_s"], dtype=float) for k, r in runs.items()}
    deficit = {k: np.clip(ws.log_threshold - ws.log_likelihood(_displacements(r)), 0.0, None) for k, r in runs.items()}
    print({k: (float(v.sum()), float(np.mean(v > 0)), float(np.nanmax(s[k]))) for k, v in deficit.items()})
    assert np.nanmax(s["workspace"]) == pytest.approx(1.0)   # the pushes reach its boundary
    assert deficit["workspace"].sum() < 0.9 * deficit["no workspace"].sum()
