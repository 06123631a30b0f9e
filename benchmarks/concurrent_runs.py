"""Benchmark: N concurrent `knowexec run drawer_opening --no-plots --quiet` on one embedded
store against the same N runs one after another (each setting on a fresh store).

A run reads its task and closes the store, runs without it, and records its episode in a
short transaction, waiting (bounded, backing off) while another run holds the store's lock.
Checked: every run exits 0, and the store lists every run's episode. Printed: wall times
side by side and the speed-up (the machine's cores bound it).

    python benchmarks/concurrent_runs.py [--counts 2 4 8] [--task drawer_opening]
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Outcome:
    wall_s: float
    succeeded: int
    episodes: int


def _command(task: str, runs: Path, i: int) -> list[str]:
    return [sys.executable, "-m", "knowexec", "run", task, "--no-plots", "--quiet", "--seed", str(i),
            "--runs", str(runs)]


def _episodes(env: dict[str, str]) -> int:
    out = subprocess.run([sys.executable, "-m", "knowexec", "kb", "list", "episodes"], env=env, cwd=ROOT,
                         capture_output=True, text=True, check=True).stdout
    return int(out.splitlines()[0].split("(")[1].rstrip(")"))


def _prepare(folder: Path) -> dict[str, str]:
    """A fresh store with the shipped specs (so no run pays for the first load)."""
    env = {**os.environ, "KNOWEXEC_KB": str(folder / "kb")}
    subprocess.run([sys.executable, "-m", "knowexec", "kb", "list", "tasks"], env=env, cwd=ROOT,
                   capture_output=True, check=True)
    return env


def run_batch(task: str, n: int, concurrent: bool) -> Outcome:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        env = _prepare(folder)
        t0 = time.perf_counter()
        if concurrent:
            procs = [subprocess.Popen(_command(task, folder / "runs", i), env=env, cwd=ROOT,
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE) for i in range(n)]
            codes = [p.wait() for p in procs]
            for p in procs:
                p.stdout.close()
                p.stderr.close()
        else:
            codes = [subprocess.run(_command(task, folder / "runs", i), env=env, cwd=ROOT,
                                    capture_output=True).returncode for i in range(n)]
        wall = time.perf_counter() - t0
        return Outcome(wall, sum(c == 0 for c in codes), _episodes(env))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--counts", type=int, nargs="+", default=[2, 4, 8])
    ap.add_argument("--task", default="drawer_opening")
    args = ap.parse_args()
    print(f"{args.task}: N runs on one fresh embedded store, one after another vs all at once"
          f" ({os.cpu_count()} CPU(s))")
    head = (f"{'N':>3}  {'one after another s':>20}  {'concurrent s':>13}  {'speed-up':>8}  {'succeeded':>10}"
            f"  {'episodes':>9}")
    print(head)
    print("-" * len(head))
    ok = True
    for n in args.counts:
        seq = run_batch(args.task, n, concurrent=False)
        con = run_batch(args.task, n, concurrent=True)
        fine = seq.succeeded == con.succeeded == seq.episodes == con.episodes == n
        ok &= fine
        print(f"{n:>3}  {seq.wall_s:>20.1f}  {con.wall_s:>13.1f}  {seq.wall_s / con.wall_s:>7.2f}x"
              f"  {f'{seq.succeeded}/{con.succeeded} of {n}':>10}  {f'{seq.episodes}/{con.episodes}':>9}"
              + ("" if fine else "  <- MISSING"))
    print("(succeeded and episodes: one after another / concurrent)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
