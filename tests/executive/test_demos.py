"""Recording demonstrations from the simulated teacher and importing a user's own (the CLI too)."""
import json
import math

import numpy as np
import pytest

from knowexec.executive.cli import main
from knowexec.executive.demos import (
    TEACHER_TRUTH,
    DemoSetupError,
    read_teacher_truth,
    record_demonstrations,
)
from knowexec.knowledge.demos import (CHANNELS, list_demonstrations, read_demonstration,
                                     read_ground_truth)
from knowexec.knowledge.demos.format import ORIENTATION, ORIENTATION_V1, orientation_on_branch
from knowexec.knowledge.loader import load_spec_file
from knowexec.world.teacher import TeacherParams
from knowexec.executive.vocabulary import default_vocabulary

VOCAB = default_vocabulary()

ONE_ROLL = TeacherParams(max_rolls=1)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("demos")
    results = record_demonstrations("dough_rolling", 1, out, seed=7, teacher=ONE_ROLL)
    return out, results


def test_a_recorded_demonstration_reads_back_in_the_open_format(recorded):
    out, (result,) = recorded
    assert list_demonstrations(out) == [result.folder]
    demo = read_demonstration(result.folder, load_images=True)
    assert demo.data.shape[1] == len(CHANNELS) == 12
    assert demo.rate_hz == 100.0
    assert [(im.roll, im.label) for im in demo.images] == [(1, "begin"), (1, "end")]
    assert demo.images[0].pixels.ndim == 3
    meta = demo.metadata
    assert meta["source"] == "simulated teacher" and meta["seed"] == 7 and meta["task"] == "dough_rolling"
    assert np.asarray(meta["camera"]["homography"]).shape == (3, 3)
    assert abs(result.volume_drift) < 1e-9


def test_the_ground_truth_is_kept_apart(recorded):
    _, (result,) = recorded
    labels = read_ground_truth(result.folder)
    assert [lab.phase for lab in labels] == ["reach", "roll", "back"]
    assert (result.folder / "ground_truth" / "labels.csv").is_file()
    assert "labels" not in read_demonstration(result.folder).metadata


def test_the_teachers_rolling_axis_is_ground_truth_only(recorded):
    """The learner must find the rolling axis from the demonstrations alone: it is in
    ground_truth/teacher.json, and nowhere in what a learner reads."""
    _, (result,) = recorded
    truth = read_teacher_truth(result.folder)
    assert truth["roll_axis"] == 2 and truth["teacher"]["roll_axis"] == 2 and truth["seed"] == 7
    assert (result.folder / TEACHER_TRUTH).is_file()
    meta_text = (result.folder / "metadata.json").read_text()
    assert "roll_axis" not in meta_text and "axis" not in meta_text
    assert (result.folder / "recording.csv").read_text().splitlines()[0] == \
        "t,x,y,z,roll,pitch,yaw,fx,fy,fz,tx,ty,tz"
    sensor = read_demonstration(result.folder).metadata["world"]["ft_sensor"]
    assert sensor["ft_force_std"] == 0.1 and sensor["ft_force_drift"] > 0.0


def test_the_orientation_is_on_the_formats_branch_and_version_1_folders_read_onto_it(recorded, tmp_path):
    import shutil

    _, (result,) = recorded
    demo = read_demonstration(result.folder)
    meta = json.loads((result.folder / "metadata.json").read_text())
    assert meta["version"] == 2 and meta["orientation"] == ORIENTATION
    roll, yaw = demo.channel("roll"), demo.channel("yaw")
    assert -math.pi / 2 <= roll[0] < 1.5 * math.pi and -math.pi / 2 <= yaw[0] < 1.5 * math.pi
    assert np.all(np.abs(roll - math.pi) < 0.35)                     # tool down: roll ~ pi, never -pi
    # a version-1 folder of the same recording on the old branch (roll, yaw ~ -pi) reads the same
    old = tmp_path / "v1"
    shutil.copytree(result.folder, old)
    meta.update(version=1, orientation=ORIENTATION_V1)
    (old / "metadata.json").write_text(json.dumps(meta))
    lines = (old / "recording.csv").read_text().splitlines()
    rows = [[float(v) for v in line.split(",")] for line in lines[1:]]
    for row in rows:
        row[4] -= 2 * math.pi
        row[6] -= 2 * math.pi
    (old / "recording.csv").write_text("\n".join([lines[0]] + [",".join(repr(v) for v in r) for r in rows]) + "\n")
    np.testing.assert_allclose(read_demonstration(old).orientations, demo.orientations, atol=1e-12)
    # the branch's rule: whole turns only, idempotent, bit-exact on the branch
    a = np.array([[-3.1, 0.1, -3.0], [-3.2, 0.1, 3.3]])
    b = orientation_on_branch(a)
    np.testing.assert_allclose(b - a, [[2 * math.pi, 0, 2 * math.pi]] * 2)
    assert np.array_equal(orientation_on_branch(b), b)


def test_plots_like_figures_2_3_and_2_1_are_written(recorded):
    _, (result,) = recorded
    names = sorted(p.name for p in result.plots)
    assert names == ["dough_evolution.png", "recording.png"]
    assert all(p.stat().st_size > 20_000 for p in result.plots)


def test_the_dough_comes_from_its_object_spec(tmp_path):
    spec = tmp_path / "dough.yaml"
    spec.write_text("object: dough\nkind: dough\ninitial_radius: 0.5\n")
    (obj,) = load_spec_file(spec, VOCAB)
    with pytest.raises(DemoSetupError, match="object dough.*initial_radius"):
        record_demonstrations("dough_rolling", 1, tmp_path / "out", dough=obj, teacher=ONE_ROLL)
    assert not (tmp_path / "out").exists()                           # nothing half-written


def test_existing_folders_are_not_overwritten_silently(recorded):
    out, _ = recorded
    with pytest.raises(DemoSetupError, match="already exists.*--overwrite"):
        record_demonstrations("dough_rolling", 1, out, teacher=ONE_ROLL)


def test_cli_record_plot_and_import(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("KNOWEXEC_KB", str(tmp_path / "kb"))
    out = tmp_path / "demos"
    assert main(["demo", "record", "dough_rolling", "--n", "1", "--max-rolls", "1", "--out", str(out),
                 "--roll-axis", "1", "--no-plots", "--quiet"]) == 0
    table = capsys.readouterr().out
    assert "demo_001" in table and "rolls" in table
    folder = out / "demo_001"
    assert read_teacher_truth(folder)["roll_axis"] == 1
    assert main(["demo", "plot", str(folder)]) == 0
    assert (folder / "plots" / "recording.png").is_file()
    assert main(["demo", "import", str(folder), "--out", str(tmp_path / "copy")]) == 0
    assert read_demonstration(tmp_path / "copy").n_samples == read_demonstration(folder).n_samples


def test_cli_errors_are_one_line_with_the_fix(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("KNOWEXEC_KB", str(tmp_path / "kb"))
    assert main(["demo", "record", "pancake_flipping", "--out", str(tmp_path / "x")]) == 2
    assert ("no simulated teacher for task 'pancake_flipping'; known: bulb_replacement, dough_rolling, "
            "robust_grasp_glass") in capsys.readouterr().err
    csv = tmp_path / "mine.csv"
    csv.write_text("time,x,y,z,roll,pitch,yaw,fx,fy,fz,tx,ty\n0,0,0,0,0,0,0,0,0,0,0,0\n0.01,0,0,0,0,0,0,0,0,0,0,0\n")
    assert main(["demo", "import", str(csv)]) == 2
    err = capsys.readouterr().err
    first, hint = err.splitlines()                                   # the message, then the fix
    assert "mine.csv:1: missing column: tz" in first and "hint: name the columns" in hint
    assert "Traceback" not in err
    csv.write_text("t,x,y,z,roll,pitch,yaw,fx,fy,fz,tx,ty,tz\n0,0,0,0,0,0,0,0,0,0,0,0,0\n"
                   "0.02,0,0,0,0,0,0,0,0,0,0,0,0\n0.01,0,0,0,0,0,0,0,0,0,0,0,0\n")
    assert main(["demo", "import", str(csv)]) == 2
    err = capsys.readouterr().err
    assert "mine.csv:4" in err and "time goes backwards" in err
    assert main(["demo", "record", "dough_rolling", "--max-rolls", "0", "--out", str(tmp_path / "y")]) == 2
    assert "max-rolls" in capsys.readouterr().err
    with pytest.raises(SystemExit) as stop:                          # argparse: choices 1, 2
        main(["demo", "record", "dough_rolling", "--roll-axis", "3", "--out", str(tmp_path / "z")])
    assert stop.value.code == 2 and "--roll-axis" in capsys.readouterr().err


def test_demo_plot_takes_grey_images(recorded, tmp_path, capsys):
    """The format allows grey PNGs (a user's camera): plotting perceives the dough in them too."""
    import shutil

    from PIL import Image

    _, (result,) = recorded
    folder = tmp_path / "grey"
    shutil.copytree(result.folder, folder)
    for png in (folder / "images").glob("*.png"):
        Image.open(png).convert("L").save(png)
    assert main(["demo", "plot", str(folder)]) == 0
    assert "dough_evolution.png" in capsys.readouterr().out
