"""Every CLI command, its output and its exit code (0 ok, 1 task failed, 2 usage/input error)."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

from knowexec.executive.cli import main

SHIPPED = Path(__file__).resolve().parents[2] / "knowledge" / "shipped" / "drawer"


@pytest.fixture
def kb(tmp_path, monkeypatch):
    """A fresh embedded store in a temporary folder (never the user's data dir)."""
    location = tmp_path / "kb"
    monkeypatch.setenv("KNOWEXEC_KB", str(location))
    monkeypatch.chdir(tmp_path)
    return location


def cli(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def custom_task(folder: Path, name: str = "short_open", past: float = 0.03, **segment) -> Path:
    text = (SHIPPED / "drawer_opening.yaml").read_text().replace("task: drawer_opening", f"task: {name}")
    text = text.replace("stop: {all: [{attractor_reached: {}}, {speed_below: {value: 0.005, for: 0.2}}]}",
                        f"stop: {{position_past: {{axis: x, value: {past}, object: drawer}}}}")
    for key, value in segment.items():
        text = text.replace(f"  {key}: ", f"  {key}: {value}  # was: ", 1)
    path = folder / f"{name}.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("args", [[], ["kb"], ["kb", "load"], ["kb", "validate"], ["kb", "list"], ["kb", "show"],
                                  ["kb", "query"], ["kb", "export"], ["run"]])
def test_help_everywhere(args, capsys):
    with pytest.raises(SystemExit) as exc:
        main([*args, "--help"])
    assert exc.value.code == 0
    assert "usage: knowexec" in capsys.readouterr().out


def test_usage_error_exits_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["kb", "frobnicate"])
    assert exc.value.code == 2


def test_fresh_store_gets_the_shipped_tasks(kb, capsys):
    code, out, _ = cli(capsys, "kb", "list", "tasks")
    assert code == 0
    for task in ("drawer_opening", "drawer_closing", "tray_opening", "tray_opening_loaded"):
        assert task in out


@pytest.mark.parametrize("what", ["all", "tasks", "segments", "objects", "models", "episodes"])
def test_kb_list_sections(kb, capsys, what):
    code, out, _ = cli(capsys, "kb", "list", what)
    assert code == 0 and out.strip()


def test_kb_show_prints_the_plan_and_the_spec(kb, capsys):
    code, out, _ = cli(capsys, "kb", "show", "tray_opening_loaded")
    assert code == 0
    assert "[once] tray_opening_loaded" in out and "open_drawer on printer_tray_loaded" in out
    assert "task: tray_opening_loaded" in out and "threshold: 0.01" in out


def test_kb_show_unknown_task_names_the_known_ones(kb, capsys):
    code, _, err = cli(capsys, "kb", "show", "drawer_opneing")
    assert code == 2
    assert "drawer_opneing" in err and "drawer_opening" in err and "Traceback" not in err


def test_kb_validate_good_and_bad(kb, tmp_path, capsys):
    code, out, _ = cli(capsys, "kb", "validate", str(SHIPPED / "drawer.yaml"))
    assert code == 0 and "ok" in out
    bad = tmp_path / "bad.yaml"
    bad.write_text((SHIPPED / "drawer.yaml").read_text().replace("travel: 0.35", "travel: far"))
    code, _, err = cli(capsys, "kb", "validate", str(bad))
    assert code == 2
    assert "bad.yaml:10" in err and "travel" in err and "positive" in err


def test_kb_load_then_reload_replaces_and_a_bad_file_loads_nothing(kb, tmp_path, capsys):
    path = custom_task(tmp_path)
    code, out, _ = cli(capsys, "kb", "load", str(path))
    assert code == 0 and "short_open" in out
    code, out, _ = cli(capsys, "kb", "load", str(path))  # again: replaces, no duplicate
    assert code == 0
    code, out, _ = cli(capsys, "kb", "list", "tasks")
    assert [line.split()[0] for line in out.splitlines()].count("short_open") == 1
    before = cli(capsys, "kb", "export", "--format", "nquads")[1]
    bad = tmp_path / "broken.yaml"
    bad.write_text("task: broken\nname: [drawer]\nsequence: [1]\nsegments: []\nbogus: 1\n")
    good_too = custom_task(tmp_path, name="other_open")
    code, _, err = cli(capsys, "kb", "load", str(good_too), str(bad))
    assert code == 2 and "broken.yaml" in err
    after = cli(capsys, "kb", "export", "--format", "nquads")[1]
    assert sorted(before.splitlines()) == sorted(after.splitlines())


def test_kb_query_formats_and_sources(kb, tmp_path, capsys, monkeypatch):
    sparql = "SELECT ?name WHERE { GRAPH ?g { ?t a kx:Task ; kx:name ?name } } ORDER BY ?name"
    code, out, _ = cli(capsys, "kb", "query", sparql)
    assert code == 0 and "drawer_closing" in out
    code, out, _ = cli(capsys, "kb", "query", sparql, "--format", "csv")
    assert out.splitlines()[:2] == ["name", "drawer_closing"]
    code, out, _ = cli(capsys, "kb", "query", sparql, "--format", "json")
    names = [b["name"]["value"] for b in json.loads(out)["results"]["bindings"]]
    assert names == sorted(names) and "tray_opening" in names
    qfile = tmp_path / "q.rq"
    qfile.write_text(sparql)
    assert cli(capsys, "kb", "query", f"@{qfile}", "--format", "csv")[1].splitlines()[1] == "drawer_closing"
    monkeypatch.setattr(sys, "stdin", __import__("io").StringIO(sparql))
    assert cli(capsys, "kb", "query", "-", "--format", "csv")[1].splitlines()[1] == "drawer_closing"
    code, _, err = cli(capsys, "kb", "query", "SELECT ?x WHERE { ?x ")
    assert code == 2 and "Traceback" not in err


def test_kb_export_turtle_and_nquads(kb, tmp_path, capsys):
    code, out, _ = cli(capsys, "kb", "export")
    assert code == 0 and ("kx:Task" in out or "knowexec#Task" in out)
    target = tmp_path / "kb.nq"
    code, _, _ = cli(capsys, "kb", "export", "--format", "nquads", "-o", str(target))
    assert code == 0 and target.read_text().count(" .\n") > 50
    assert not list(tmp_path.glob("*.partial"))


def test_run_succeeds_writes_the_folder_and_records_the_episode(kb, tmp_path, capsys):
    code, out, err = cli(capsys, "run", "drawer_opening", "--runs", str(tmp_path / "runs"))
    assert code == 0, out + err
    assert "drawer_opening: succeeded" in out
    (folder,) = (tmp_path / "runs").iterdir()
    assert {p.name for p in folder.iterdir()} == {"trace.csv", "events.jsonl", "summary.json", "plots"}
    assert (folder / "plots" / "overview.png").is_file()
    assert "segment 1 open_drawer succeeded" in err  # live progress goes to stderr
    code, out, _ = cli(capsys, "kb", "list", "episodes")
    assert "drawer_opening" in out and "succeeded" in out and str(folder.name) in out


def test_run_failure_exits_1(kb, tmp_path, capsys):
    path = custom_task(tmp_path, name="hasty_open", past=0.09, timeout="0.05")
    assert cli(capsys, "kb", "load", str(path))[0] == 0
    code, out, _ = cli(capsys, "run", "hasty_open", "--quiet", "--no-plots")
    assert code == 1 and "timed_out" in out
    assert "timed_out" in cli(capsys, "kb", "list", "episodes")[1]


def test_run_setup_error_exits_2(kb, tmp_path, capsys):
    path = custom_task(tmp_path, name="bad_primitive", primitive="teleport")
    assert cli(capsys, "kb", "load", str(path))[0] == 0
    code, _, err = cli(capsys, "run", "bad_primitive", "--quiet")
    assert code == 2 and "teleport" in err and "segment 1" in err
    assert not (tmp_path / "runs").exists()


def test_editing_the_spec_in_the_kb_changes_the_next_run(kb, tmp_path, capsys):
    """Stop conditions are data: reload the edited spec, no code change, a different run."""
    path = custom_task(tmp_path, name="partial_open", past=0.03)
    cli(capsys, "kb", "load", str(path))
    assert cli(capsys, "run", "partial_open", "--quiet", "--no-plots", "--runs", "a")[0] == 0
    custom_task(tmp_path, name="partial_open", past=0.07)
    cli(capsys, "kb", "load", str(path))
    assert cli(capsys, "run", "partial_open", "--quiet", "--no-plots", "--runs", "b")[0] == 0
    ends = []
    for runs in ("a", "b"):
        (folder,) = (tmp_path / runs).iterdir()
        ends.append(json.loads((folder / "summary.json").read_text())["sim_time_s"])
    assert ends[1] > ends[0] + 0.1  # opening to 7 cm takes longer than to 3 cm


def test_console_script_entry_point(kb):
    proc = subprocess.run([sys.executable, "-m", "knowexec", "kb", "list", "tasks"],
                          capture_output=True, text=True, cwd=Path(__file__).resolve().parents[2])
    assert proc.returncode == 0 and "drawer_opening" in proc.stdout


@pytest.mark.parametrize("task", ["drawer_opening", "drawer_closing", "tray_opening", "tray_opening_loaded",
                                  "tray_closing"])
def test_every_shipped_task_succeeds_on_a_fresh_store(kb, tmp_path, capsys, task):
    code, out, err = cli(capsys, "run", task, "--quiet", "--runs", str(tmp_path / "runs"))
    assert code == 0, out + err
    (folder,) = (tmp_path / "runs").iterdir()
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["status"] == "succeeded"
    assert (folder / "plots" / "overview.png").stat().st_size > 10_000


def test_sigint_halts_the_run_and_still_writes_it(kb, tmp_path):
    """A real Ctrl-C (SIGINT) to `knowexec run`: exit 1, status halted, the trace written."""
    import signal
    import time

    text = (SHIPPED / "drawer_opening.yaml").read_text().replace("task: drawer_opening", "task: long_hold")
    text = text.replace("stop: {all: [{attractor_reached: {}}, {speed_below: {value: 0.005, for: 0.2}}]}",
                        "stop: {elapsed: {seconds: 500.0}}").replace("timeout: 10.0", "timeout: 600.0")
    (tmp_path / "long_hold.yaml").write_text(text)
    env = {**__import__("os").environ, "KNOWEXEC_KB": str(kb)}
    root = Path(__file__).resolve().parents[2]
    subprocess.run([sys.executable, "-m", "knowexec", "kb", "load", str(tmp_path / "long_hold.yaml")],
                   check=True, capture_output=True, env=env, cwd=root)
    proc = subprocess.Popen([sys.executable, "-m", "knowexec", "run", "long_hold", "--no-plots",
                             "--runs", str(tmp_path / "runs")], env=env, cwd=root,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 30
    for line in proc.stderr:  # wait until the segment runs
        if "segment 1 open_drawer: until" in line or time.monotonic() > deadline:
            break
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 1, out + err
    assert "halted" in out and "Traceback" not in err
    (folder,) = (tmp_path / "runs").iterdir()
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["status"] == "halted" and summary["ticks"] > 100
    assert (folder / "trace.csv").stat().st_size > 10_000
