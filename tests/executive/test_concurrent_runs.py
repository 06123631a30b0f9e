"""Two `knowexec run`s at once on one embedded store: both succeed, both episodes recorded.

A run reads its task and closes the store, runs, then records its episode in a short
transaction (waiting for the lock if another process holds it)."""
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_two_concurrent_runs_on_one_embedded_store_both_record_their_episode(tmp_path):
    env = {**os.environ, "KNOWEXEC_KB": str(tmp_path / "kb")}
    command = [sys.executable, "-m", "knowexec", "run", "drawer_opening", "--no-plots", "--quiet"]
    procs = [subprocess.Popen([*command, "--seed", str(i), "--runs", str(tmp_path / f"runs{i}")], env=env, cwd=ROOT,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for i in range(2)]
    results = [p.communicate(timeout=300) for p in procs]
    for proc, (out, err) in zip(procs, results):
        assert proc.returncode == 0, out + err
        assert "drawer_opening: succeeded" in out and "episode: https://" in out, out + err
        assert "in use" not in err and "not recorded" not in err, err
    listed = subprocess.run([sys.executable, "-m", "knowexec", "kb", "list", "episodes"], env=env, cwd=ROOT,
                            capture_output=True, text=True, check=True).stdout
    assert listed.splitlines()[0] == "episodes (2)"
    for i in range(2):
        (folder,) = (tmp_path / f"runs{i}").iterdir()
        assert folder.name in listed
