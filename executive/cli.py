"""The ``knowexec`` command line: the knowledge base (``kb ...``) and running tasks (``run``).

Exit codes: 0 ok, 1 the task failed (or timed out, or was halted), 2 a usage or input error.
Errors a user can cause print one line naming the file, field or task and the fix.
"""
from __future__ import annotations

import argparse
import sys
from datetime import datetime, timezone
from pathlib import Path
from typing import Sequence

from knowledge.errors import KnowledgeError, SpecError

EXIT_OK, EXIT_TASK_FAILED, EXIT_USAGE = 0, 1, 2

_KB_HELP = ("knowledge base: a folder for the embedded Oxigraph store, ':memory:', or the URL of a "
            "SPARQL 1.1 endpoint (e.g. http://127.0.0.1:7878); default $KNOWEXEC_KB or the user data dir")


def _parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--kb", metavar="PATH|URL", default=argparse.SUPPRESS, help=_KB_HELP)

    p = argparse.ArgumentParser(
        prog="knowexec", parents=[common],
        description="A knowledge-base-centred task executive for compliant manipulation "
                    "learned from demonstration.",
        epilog="examples:\n  knowexec run drawer_opening\n  knowexec kb list tasks\n"
               "  knowexec kb show tray_opening_loaded\n  knowexec kb load my_task.yaml",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True)

    kb = sub.add_parser("kb", parents=[common], help="load, validate, list, show, query and export the knowledge base",
                        description="Work with the knowledge base of task, segment and object specs, models and runs.")
    kbs = kb.add_subparsers(dest="kb_command", metavar="KB_COMMAND", required=True)

    c = kbs.add_parser("load", parents=[common], help="validate YAML spec files and load them (one named graph per file)",
                       description="Validate every file first; if one is bad nothing is loaded. Reloading a "
                                   "file replaces what it loaded before.")
    c.add_argument("paths", nargs="*", type=Path, metavar="PATH", help="YAML task, segment or object spec files")
    c.add_argument("--shipped", action="store_true", help="(re)load the specs shipped with knowexec")

    c = kbs.add_parser("validate", parents=[common], help="check YAML spec files without loading them")
    c.add_argument("paths", nargs="+", type=Path, metavar="PATH")

    c = kbs.add_parser("list", parents=[common], help="list tasks, segments, objects, models or episodes")
    c.add_argument("what", nargs="?", default="all",
                   choices=["all", "tasks", "segments", "objects", "models", "episodes"])

    c = kbs.add_parser("show", parents=[common], help="show a task: its plan and its spec as YAML")
    c.add_argument("task", metavar="TASK")

    c = kbs.add_parser("query", parents=[common], help="run a SPARQL query",
                       description="Run a SPARQL SELECT/ASK/CONSTRUCT query. SPARQL may be given inline, "
                                   "as @FILE, or as - to read it from standard input. Prefixes kx:, soma:, "
                                   "dul:, rdf:, rdfs:, xsd: are predeclared.")
    c.add_argument("sparql", metavar="SPARQL")
    c.add_argument("--format", choices=["table", "json", "csv"], default="table")

    c = kbs.add_parser("export", parents=[common], help="export the whole knowledge base",
                       description="Export every graph: turtle merges the triples of all graphs; trig and "
                                   "nquads keep each graph's name (one graph per loaded file, episodes).")
    c.add_argument("--format", choices=["turtle", "trig", "nquads"], default="turtle")
    c.add_argument("-o", "--output", type=Path, help="write to this file instead of standard output")

    r = sub.add_parser("run", parents=[common], help="run a named task in the simulated world",
                       description="Run TASK from the knowledge base: sequence its segments, poll stop "
                                   "conditions, write a run folder (trace.csv, events.jsonl, summary.json, "
                                   "plots/) and record the run as an episode.")
    r.add_argument("task", metavar="TASK")
    r.add_argument("--seed", type=int, default=0, help="seed of every random process (sensor noise, ...)")
    r.add_argument("--runs", type=Path, default=Path("runs"), help="where run folders go (default ./runs)")
    r.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    r.add_argument("--quiet", action="store_true", help="no live progress")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return _dispatch(args)
    except (SpecError, KnowledgeError) as exc:
        print(f"knowexec: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # e.g. `knowexec kb export | head`
        return EXIT_OK
    except KeyboardInterrupt:  # outside a run's control loop (which halts cleanly by itself)
        print("knowexec: interrupted", file=sys.stderr)
        return EXIT_TASK_FAILED


def _open_kb(args: argparse.Namespace):
    from knowledge.store import KnowledgeBase

    kb = KnowledgeBase.open(getattr(args, "kb", None))
    kb.ensure_shipped()
    return kb


def _dispatch(args: argparse.Namespace) -> int:
    if args.command == "run":
        return _run(args)
    if args.kb_command == "validate":
        from knowledge.loader import load_spec_file

        for path in args.paths:
            specs = load_spec_file(path)
            print(f"{path}: ok ({', '.join(_describe(s) for s in specs)})")
        return EXIT_OK
    kb = _open_kb(args)
    try:
        return _KB_COMMANDS[args.kb_command](kb, args)
    finally:
        kb.close()


def _describe(spec) -> str:
    from knowledge.spec import ObjectSpec, SegmentSpec, TaskSpec

    if isinstance(spec, TaskSpec):
        return f"task {spec.task} with {len(spec.segments)} segment(s)"
    if isinstance(spec, SegmentSpec):
        return f"segment {spec.id:g} on {spec.object}"
    if isinstance(spec, ObjectSpec):
        return f"object {spec.object} ({spec.kind})"
    return type(spec).__name__


def _kb_load(kb, args) -> int:
    if not args.paths and not args.shipped:
        print("knowexec: error: kb load needs PATH... or --shipped", file=sys.stderr)
        return EXIT_USAGE
    reports = list(kb.load_shipped()) if args.shipped else []
    if args.paths:
        reports += kb.load(args.paths)
    for rep in reports:
        print(rep)
    return EXIT_OK


def _kb_list(kb, args) -> int:
    sections = ["tasks", "segments", "objects", "models", "episodes"] if args.what == "all" else [args.what]
    for name in sections:
        rows = kb.episodes() if name == "episodes" else getattr(kb, name)()
        print(f"{name} ({len(rows)})")
        print(_table(rows) if rows else "  (none)")
    return EXIT_OK


def _kb_show(kb, args) -> int:
    from executive.plan import plan_tree
    from knowledge.loader import dump_spec_yaml

    task = kb.task(args.task)
    print(plan_tree(task))
    print()
    print(dump_spec_yaml(task), end="")
    return EXIT_OK


def _kb_query(kb, args) -> int:
    text = args.sparql
    if text == "-":
        text = sys.stdin.read()
    elif text.startswith("@"):
        path = Path(text[1:])
        if not path.is_file():
            raise KnowledgeError(f"query file {path} does not exist")
        text = path.read_text()
    result = kb.query(text)
    print({"table": result.to_table, "json": result.to_json, "csv": result.to_csv}[args.format]())
    return EXIT_OK


def _kb_export(kb, args) -> int:
    text = kb.export(args.format)
    if args.output:
        partial = args.output.with_name(args.output.name + ".partial")
        partial.write_text(text)
        partial.replace(args.output)
        print(f"wrote {args.output}", file=sys.stderr)
    else:
        sys.stdout.write(text)
    return EXIT_OK


_KB_COMMANDS = {"load": _kb_load, "list": _kb_list, "show": _kb_show, "query": _kb_query, "export": _kb_export}


def _table(rows: list[dict]) -> str:
    cols = list(dict.fromkeys(k for r in rows for k in r))
    cells = [["-" if r.get(c) is None else str(r[c]) for c in cols] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(cols)]
    lines = ["  " + "  ".join(c.ljust(w) for c, w in zip(cols, widths))]
    lines += ["  " + "  ".join(v.ljust(w) for v, w in zip(row, widths)) for row in cells]
    return "\n".join(lines)


def _run(args: argparse.Namespace) -> int:
    from executive.progress import Progress
    from executive.errors import SetupError
    from executive.runner import SUCCEEDED, RunOptions, run_task, write_run_folder

    kb = _open_kb(args)
    try:
        task = kb.task(args.task)
        objects = {name: kb.object(name) for name in dict.fromkeys([*task.name, *(s.object for s in task.segments)])}
        options = RunOptions(seed=args.seed, progress=Progress(enabled=not args.quiet))
        started = datetime.now(timezone.utc)
        try:
            result = run_task(task, objects, options)
        except SetupError as exc:
            print(f"knowexec: error: {exc}", file=sys.stderr)
            return EXIT_USAGE
        folder = write_run_folder(result, args.runs, plots=not args.no_plots)
        ended = datetime.now(timezone.utc)
        episode = kb.record_episode(task=task.task, outcome=result.status, started=started, ended=ended,
                                    run_dir=folder.resolve(), summary=result.summary())
        print(f"{task.task}: {result.status} — {result.reason}")
        print(f"  simulated {result.sim_time:.2f} s in {result.wall_time:.2f} s "
              f"({result.real_time_factor:.0f}x real time), {result.ticks} ticks")
        print(f"  run folder: {folder}")
        print(f"  episode: {episode}")
        return EXIT_OK if result.status == SUCCEEDED else EXIT_TASK_FAILED
    finally:
        kb.close()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
