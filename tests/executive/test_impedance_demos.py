"""Demonstrations of the held glass under perturbation (Appendix C, Section IV-A)."""
from __future__ import annotations

import json

import numpy as np
import pytest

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


def test_learn_turns_the_demonstrations_into_a_task_with_the_glass_stiffness(recorded, tmp_path, capsys, monkeypatch):
    import yaml

    monkeypatch.setenv("KNOWEXEC_KB", str(tmp_path / "kb"))
    out = tmp_path / "learned"
    assert main(["learn", "robust_grasp_glass", "--demos", str(recorded.parent), "--out", str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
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
    import yaml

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
