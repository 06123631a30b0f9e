"""Eq. 10's workspace model of the hold segment (Appendix C, Section IV-A) is checked at
validate (what it does in the run: test_impedance_demos, the same pushes with and without it)."""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from knowexec.executive.cli import main
from knowexec.executive.learn_impedance import WORKSPACE_DIR, task_documents
from knowexec.learners.object_stiffness import fit_workspace

START, PUSHED = 3.5, 2.0                     # s: the pushes' start (world time) and length
K_T, K_R = np.array([340.0, 320.0, 600.0]), np.array([0.65, 0.62, 0.07])   # a learned glass diagonal


@pytest.fixture(scope="module")
def spec(tmp_path_factory):
    """The learned task's documents with a workspace of the spread the glass's demonstrations
    had (a Gaussian of 1.5 mm, 1.5 deg: their order), the pushes of seed 11."""
    base = tmp_path_factory.mktemp("workspace")
    rng = np.random.default_rng(0)
    samples = rng.normal(size=(4000, 6)) * np.array([1.5e-3] * 3 + [1.5] * 3)
    fit_workspace(samples, max_components=1, seed=0).save(base / WORKSPACE_DIR)
    docs = task_documents("robust_grasp_glass_ws", K_T, K_R, hold=START + PUSHED + 1.5 - 1.9, perturb_start=START,
                          perturb_end=START + PUSHED, perturb_seed=11, workspace=WORKSPACE_DIR)
    path = base / "task.yaml"
    path.write_text(yaml.safe_dump_all(docs, sort_keys=False))
    return path


def test_a_missing_or_malformed_workspace_fails_validate_naming_the_field(spec, tmp_path, capsys, monkeypatch):
    import shutil

    monkeypatch.setenv("KNOWEXEC_KB", str(tmp_path / "kb"))
    copy = tmp_path / "task.yaml"
    shutil.copy(spec, copy)
    shutil.copytree(spec.parent / WORKSPACE_DIR, tmp_path / WORKSPACE_DIR)
    assert main(["kb", "validate", str(copy)]) == 0
    capsys.readouterr()
    (tmp_path / WORKSPACE_DIR / "workspace.json").write_text("{not json")
    assert main(["kb", "validate", str(copy)]) == 2
    err = capsys.readouterr().err
    assert "model" in err and "workspace.json" in err
    (tmp_path / WORKSPACE_DIR / "gmm.txt").unlink()
    assert main(["kb", "validate", str(copy)]) == 2
    assert "modelfile" in capsys.readouterr().err
