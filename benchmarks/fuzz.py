"""The fuzz suite at scale (issue 8, item 5): the properties of ``tests/fuzz/`` over
``--cases`` generated cases (10,000 by default), split over the four targets (the spec
parser, the LASA GMM parser, the demonstration parsers, the command line).

Each target runs in a child process of its own, with its address space limited to what it
holds after warming up (imports, the CLI's store; the embedded store alone reserves ~450 MB
of address space) plus ``--memory-mb`` (500), and a per-case timeout (``--timeout``, 10 s:
``signal.alarm`` in the child, and ``faulthandler`` ending a child stuck in native code a
few seconds later; the parent then counts a hang and starts a new child for the rest). The
child counts, per case: ok, user error, traceback (any other exception), hang, memory
(MemoryError), partial write; and its peak RSS. The table is printed with the command; the
first few failures of each kind are written to ``--report`` (in the temporary folder).
Not a timed test.

    .venv/bin/python benchmarks/fuzz.py --cases 10000
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FUZZ = ROOT / "tests" / "fuzz"
TARGETS = {"spec": "fuzz_spec", "gmm": "fuzz_gmm", "demos": "fuzz_demos", "cli": "fuzz_cli"}
#: Share of the cases per target (the CLI's cases cost ~50x a GMM file's).
SHARES = {"spec": 0.35, "gmm": 0.25, "demos": 0.25, "cli": 0.15}
KINDS = ("ok", "user error", "traceback", "hang", "memory", "partial write")


# ----------------------------------------------------------------------------- the child

def child(target: str, cases: int, seed: int, timeout: float, memory_mb: int, out: Path) -> None:
    """Run ``cases`` cases of ``target``; one JSON line per case to ``out`` (appended)."""
    import faulthandler
    import resource
    import signal
    import traceback

    sys.path.insert(0, str(FUZZ))
    os.environ.setdefault("MPLBACKEND", "Agg")
    from hypothesis import HealthCheck, Phase, given, settings
    from hypothesis import seed as hseed

    import fuzz_common
    module = __import__(TARGETS[target])
    t = module.TARGET
    t.warm()
    with open("/proc/self/status") as f:
        vm = next(int(line.split()[1]) for line in f if line.startswith("VmSize")) * 1024
    limit = vm + memory_mb * 2 ** 20
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    class Hang(BaseException):
        pass

    def on_alarm(signum, frame):
        raise Hang()

    signal.signal(signal.SIGALRM, on_alarm)
    log = open(out, "a", encoding="utf-8")
    current = out.with_suffix(".current")

    def record(kind: str, seconds: float, case=None, detail: str = "") -> None:
        row = {"kind": kind, "s": round(seconds, 4), "rss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}
        if kind not in ("ok", "user error"):
            row["case"] = t.describe(case)[:3000]
            row["detail"] = detail[-4000:]
            known = getattr(module, "known_open", None)
            row["known"] = known(detail_exc[0]) if known and detail_exc else None
        log.write(json.dumps(row) + "\n")
        log.flush()

    detail_exc: list = []

    @hseed(seed)
    @settings(max_examples=cases, phases=[Phase.generate], database=None, deadline=None,
              suppress_health_check=list(HealthCheck))
    @given(t.cases)
    def run(case) -> None:
        current.write_text(t.describe(case)[:3000], encoding="utf-8", errors="replace")
        detail_exc.clear()
        t0 = time.perf_counter()
        faulthandler.dump_traceback_later(timeout + 5, exit=True)
        signal.setitimer(signal.ITIMER_REAL, timeout)
        try:
            result = fuzz_common.run_case(t, case)
            signal.setitimer(signal.ITIMER_REAL, 0)
            record(result, time.perf_counter() - t0)
        except Hang:
            record("hang", time.perf_counter() - t0, case, "no result after %g s" % timeout)
        except MemoryError:
            signal.setitimer(signal.ITIMER_REAL, 0)
            record("memory", time.perf_counter() - t0, case, traceback.format_exc())
        except fuzz_common.PartialWrite as exc:
            signal.setitimer(signal.ITIMER_REAL, 0)
            detail_exc.append(exc)
            record("partial write", time.perf_counter() - t0, case, str(exc))
        except BaseException as exc:             # noqa: BLE001 - every other escape is a traceback
            signal.setitimer(signal.ITIMER_REAL, 0)
            detail_exc.append(exc)
            kind = "partial write" if "a failed write changed the store" in str(exc) else "traceback"
            record(kind, time.perf_counter() - t0, case, traceback.format_exc())
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
            faulthandler.cancel_dump_traceback_later()

    run()


# ----------------------------------------------------------------------------- the parent

def run_target(target: str, cases: int, seed: int, args: argparse.Namespace, work: Path) -> dict:
    """Children until ``cases`` cases are counted (a child killed in a case counts a hang)."""
    out = work / f"{target}.jsonl"
    out.unlink(missing_ok=True)
    t0 = time.perf_counter()
    restarts = 0
    while True:
        done = sum(1 for _ in open(out)) if out.exists() else 0
        if done >= cases:
            break
        cmd = [sys.executable, __file__, "--child", target, "--cases", str(cases - done), "--seed", str(seed + restarts),
               "--timeout", str(args.timeout), "--memory-mb", str(args.memory_mb), "--out", str(out)]
        proc = subprocess.run(cmd, cwd=work, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                              errors="replace")
        after = sum(1 for _ in open(out)) if out.exists() else 0
        if proc.returncode != 0 or after == done:      # died in a case: that case hung (or crashed)
            current = out.with_suffix(".current")
            case = current.read_text(errors="replace") if current.exists() else "?"
            with open(out, "a", encoding="utf-8") as f:
                f.write(json.dumps({"kind": "hang", "s": args.timeout, "rss_kb": 0, "case": case,
                                    "detail": f"child exit {proc.returncode}: {proc.stderr[-3000:]}"}) + "\n")
        restarts += 1                                   # (or hypothesis stopped early: go on, reseeded)
        if restarts > 50:
            break
    rows = [json.loads(line) for line in open(out)]
    return {"target": target, "rows": rows, "wall": time.perf_counter() - t0}


def summarise(result: dict) -> dict:
    rows = result["rows"]
    counts = {k: sum(r["kind"] == k for r in rows) for k in KINDS}
    return {"target": result["target"], "cases": len(rows), **counts,
            "peak RSS MB": max((r["rss_kb"] for r in rows), default=0) / 1024,
            "slowest s": max((r["s"] for r in rows), default=0.0), "wall s": result["wall"]}


def table(summaries: list[dict]) -> str:
    cols = ["target", "cases", *KINDS, "peak RSS MB", "slowest s", "wall s"]
    total = {"target": "all", **{c: sum(s[c] for s in summaries) for c in ["cases", *KINDS, "wall s"]},
             "peak RSS MB": max(s["peak RSS MB"] for s in summaries), "slowest s": max(s["slowest s"] for s in summaries)}
    rows = summaries + [total]
    fmt = lambda v: f"{v:.1f}" if isinstance(v, float) else str(v)  # noqa: E731
    widths = [max(len(c), *(len(fmt(r[c])) for r in rows)) for c in cols]
    lines = ["  ".join(c.rjust(w) for c, w in zip(cols, widths))]
    lines += ["  ".join(fmt(r[c]).rjust(w) for c, w in zip(cols, widths)) for r in rows]
    return "\n".join(lines)


def report(results: list[dict], path: Path, first: int = 5) -> list[str]:
    """The failures, grouped by their last line; returns one line per group for the screen."""
    groups: dict[tuple[str, str, str], list[dict]] = {}
    for res in results:
        for r in res["rows"]:
            if r["kind"] in ("ok", "user error"):
                continue
            last = (r.get("detail") or "").strip().splitlines()[-1:] or ["?"]
            groups.setdefault((res["target"], r["kind"], last[0][:200]), []).append(r)
    lines, text = [], []
    for (target, kind, last), rows in sorted(groups.items(), key=lambda kv: -len(kv[1])):
        known = rows[0].get("known")
        lines.append(f"  {len(rows):5d} x {target} {kind}: {last}" + (f"\n          known, reported: {known}" if known else ""))
        text.append(f"=== {len(rows)} x {target} {kind}: {last}\n")
        for r in rows[:first]:
            text.append(f"--- case:\n{r.get('case')}\n--- detail:\n{r.get('detail')}\n")
    path.write_text("\n".join(text) or "no failures\n", encoding="utf-8", errors="replace")
    return lines


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--cases", type=int, default=10_000, help="generated cases in all (split over the targets)")
    p.add_argument("--targets", default=",".join(TARGETS), help="comma-separated: spec,gmm,demos,cli")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--timeout", type=float, default=10.0, help="per case (s)")
    p.add_argument("--memory-mb", type=int, default=500, help="per child, above its warm-up address space")
    p.add_argument("--jobs", type=int, default=2, help="targets run at once")
    p.add_argument("--report", type=Path, default=Path(tempfile.gettempdir()) / "knowexec-fuzz-report.txt",
                   help="where the failures go (default: the temporary folder)")
    p.add_argument("--child", help=argparse.SUPPRESS)
    p.add_argument("--out", type=Path, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child:
        child(args.child, args.cases, args.seed, args.timeout, args.memory_mb, args.out)
        return 0

    from concurrent.futures import ThreadPoolExecutor

    targets = [t for t in args.targets.split(",") if t]
    total_share = sum(SHARES[t] for t in targets)
    counts = {t: max(1, round(args.cases * SHARES[t] / total_share)) for t in targets}
    counts[targets[0]] += args.cases - sum(counts.values())
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="knowexec-fuzz-") as d:
        work = Path(d)
        with ThreadPoolExecutor(args.jobs) as pool:
            futures = [pool.submit(run_target, t, counts[t], args.seed, args, work) for t in
                       sorted(targets, key=lambda t: -counts[t] * (50 if t == "cli" else 1))]
            results = sorted((f.result() for f in futures), key=lambda r: targets.index(r["target"]))
        summaries = [summarise(r) for r in results]
        groups = report(results, args.report)
    shown = " ".join(["benchmarks/fuzz.py", *(argv if argv is not None else sys.argv[1:])])
    print(f"command: .venv/bin/python {shown}")
    print(f"per case: timeout {args.timeout:g} s, memory {args.memory_mb} MB above the warmed-up child; "
          f"seed {args.seed}; {time.perf_counter() - t0:.0f} s in all")
    print(table(summaries))
    print(f"failures ({args.report}):" if groups else "failures: none")
    print("\n".join(groups))
    bad = [r for res in results for r in res["rows"] if r["kind"] not in ("ok", "user error")]
    unknown = [r for r in bad if not r.get("known")]
    print(f"{len(bad)} failing case(s), {len(bad) - len(unknown)} of them defects already reported "
          f"(tests/fuzz/fuzz_cli.py KNOWN_OPEN), {len(unknown)} new")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
