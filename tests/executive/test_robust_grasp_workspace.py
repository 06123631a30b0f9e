"""Eq. 10 in the run (Appendix C, Section IV-A): the hold segment's workspace model is checked
at validate, and with it the glass is pushed less far outside the 2-sigma workspace than
without it (the same pushes, the same seed, ``--set 2:workspace_gain=0``)."""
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


def _run(path, *overrides: str):
    from knowexec.executive.overrides import apply_overrides, parse_override
    from knowexec.executive.runner import SUCCEEDED, RunOptions, run_task
    from knowexec.executive.vocabulary import default_vocabulary
    from knowexec.knowledge.loader import load_spec_file

    obj, task = load_spec_file(path, default_vocabulary())
    task = apply_overrides(task, [parse_override(o) for o in overrides])
    result = run_task(task, {obj.object: obj}, RunOptions(seed=3, world_options={"cloud_seed": 0}))   # the grasp: cloud 0
    assert result.status == SUCCEEDED, result.reason
    col = result.trace.series()
    d = np.column_stack([np.asarray(col[c], dtype=float) for c in
                         ("obj_dx", "obj_dy", "obj_dz", "obj_droll", "obj_dpitch", "obj_dyaw")])
    d = d[np.isfinite(d).all(axis=1)] * np.array([1e-3] * 3 + [1.0] * 3)        # m, deg
    return d, np.asarray(col["workspace_s"], dtype=float)


def test_with_the_workspace_the_glass_is_pushed_less_far_outside_it(spec):
    from knowexec.learners.object_stiffness import Workspace

    ws = Workspace.load(spec.parent / WORKSPACE_DIR)
    with_ws, s_on = _run(spec)
    without, s_off = _run(spec, "2:workspace_gain=0")
    assert np.nanmax(s_on) == pytest.approx(1.0) and np.nanmax(s_off) == pytest.approx(1.0)   # both reach it
    # how far outside: the log-likelihood's deficit below the 2-sigma threshold, summed over the samples
    deficit = [np.clip(ws.log_threshold - ws.log_likelihood(d), 0.0, None) for d in (with_ws, without)]
    print("deficit with, without:", [float(x.sum()) for x in deficit], "outside:", [float(np.mean(x > 0)) for x in deficit])
    assert deficit[0].sum() < 0.9 * deficit[1].sum(), [float(x.sum()) for x in deficit]
