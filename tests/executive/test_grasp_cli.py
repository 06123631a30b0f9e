"""`knowexec grasp plan`: a shipped object, a user's mesh file and a knowledge-base object plan
(contacts, configuration, Q > 0, a picture), the grasp holds when tried in DART, and every
mistake is one line with exit 2."""
from __future__ import annotations

import pytest
import trimesh

from knowexec.executive.cli import main

SMALL = ("--table-size", "20000")


@pytest.fixture(autouse=True)
def shared_cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("KNOWEXEC_CACHE", str(tmp_path_factory.getbasetemp() / "hfts-cache"))


def cli(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def test_a_shipped_object_plans_executes_and_is_drawn(capsys, tmp_path):
    picture = tmp_path / "spray.png"
    code, out, err = cli(capsys, "--kb", tmp_path / "kb", "grasp", "plan", "spray", *SMALL, "--execute",
                         "--picture", picture)
    assert code == 0, err
    assert "object spray (knowledge base)" in out and "(force closure)" in out and "collision free" in out
    assert out.count("  index ") + out.count("  middle ") + out.count("  thumb ") == 3
    assert "in DART: collision free" in out and "fingertips touch once closed, lifted" in out
    assert picture.stat().st_size > 20_000 and f"wrote {picture}" in out


def test_a_mesh_file_plans(capsys, tmp_path):
    mesh = tmp_path / "carton.stl"
    trimesh.creation.box((0.065, 0.065, 0.16)).apply_translation((0, 0, 0.08)).export(mesh)
    code, out, err = cli(capsys, "--kb", tmp_path / "kb", "grasp", "plan", mesh, *SMALL, "--mass", "0.1",
                         "--no-picture")
    assert code == 0, err
    assert f"object carton ({mesh})" in out and "(force closure)" in out


def test_an_object_of_the_knowledge_base_plans_with_its_own_mesh(capsys, tmp_path):
    spec = tmp_path / "can.yaml"
    spec.write_text("object: my_can\nkind: rigid\nmesh: cola_can\nload: 0.1\n", encoding="utf-8")
    assert cli(capsys, "--kb", tmp_path / "kb", "kb", "load", spec)[0] == 0
    code, out, err = cli(capsys, "--kb", tmp_path / "kb", "grasp", "plan", "my_can", *SMALL, "--no-picture")
    assert code == 0, err
    assert "object my_can (knowledge base)" in out and "(force closure)" in out


@pytest.mark.parametrize("args, words", [
    (("teapot",), "no shipped object"),
    (("broken.stl",), "broken.stl"),
    (("big.stl",), "scale"),
    (("spray", "--runs", "0"), "--runs"),
])
def test_mistakes_are_one_line_and_exit_2(capsys, tmp_path, args, words):
    (tmp_path / "broken.stl").write_bytes(b"solid nothing\nendsolid\n")
    trimesh.creation.box((60.0, 60.0, 150.0)).export(tmp_path / "big.stl")
    args = [str(tmp_path / a) if a.endswith(".stl") else a for a in args]
    code, out, err = cli(capsys, "--kb", tmp_path / "kb", "grasp", "plan", *args, *SMALL, "--no-picture")
    assert code == 2 and words in err and "Traceback" not in err
    assert len(err.strip().splitlines()) <= 2
