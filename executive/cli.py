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

from knowexec import __version__
from knowexec.knowledge.errors import KnowledgeError, SpecError

EXIT_OK, EXIT_TASK_FAILED, EXIT_USAGE = 0, 1, 2

_KB_HELP = ("knowledge base: a folder for the embedded Oxigraph store, ':memory:', or the URL of a "
            "SPARQL 1.1 endpoint (e.g. http://127.0.0.1:7878); default $KNOWEXEC_KB or the user data dir")


def _seed(text: str) -> int:
    """A seed: a whole number >= 0 (numpy's generators take no negative seed)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"a seed is a whole number >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"a seed is a whole number >= 0, got {value}")
    return value


def _undecodable(argv: Sequence[str]) -> str | None:
    """The first argument holding a byte that is not UTF-8 (Python keeps it as a surrogate)."""
    for arg in argv:
        if any("\ud800" <= c <= "\udfff" for c in arg):
            return arg.encode("utf-8", "surrogateescape").decode("utf-8", "replace")
    return None


def _parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--kb", metavar="PATH|URL", default=argparse.SUPPRESS, help=_KB_HELP)
    common.add_argument("--plugin", metavar="MODULE|FILE.py", action="append", default=argparse.SUPPRESS,
                        help="a plugin adding condition kinds, primitives, scenes or robots (its "
                             "register(vocabulary)); repeatable; also $KNOWEXEC_PLUGINS (comma-separated)")

    p = argparse.ArgumentParser(
        prog="knowexec", parents=[common],
        description="A knowledge-base-centred task executive for compliant manipulation "
                    "learned from demonstration.",
        epilog="examples:\n  knowexec run drawer_opening\n  knowexec kb list tasks\n"
               "  knowexec kb show tray_opening_loaded\n  knowexec kb load my_task.yaml",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"knowexec {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True)

    kb = sub.add_parser("kb", parents=[common], help="load, validate, list, show, query and export the knowledge base",
                        description="Work with the knowledge base of task, segment and object specs, models and runs.")
    kbs = kb.add_subparsers(dest="kb_command", metavar="KB_COMMAND", required=True)

    c = kbs.add_parser("load", parents=[common], help="validate YAML spec files and load them (one named graph per file)",
                       description="Validate every file first; if one is bad nothing is loaded. Reloading a "
                                   "file replaces what it loaded before.")
    c.add_argument("paths", nargs="*", type=Path, metavar="PATH", help="YAML task, segment or object spec files")
    c.add_argument("--shipped", action="store_true",
                   help="(re)load the specs shipped with knowexec, also those you removed or edited")
    c.add_argument("--allow-outside", action="store_true",
                   help="let spec files reference segment and model files outside their folder")

    c = kbs.add_parser("remove", parents=[common],
                       help="take tasks, objects or segments out of the knowledge base",
                       description="Remove specs by name and list what goes (kind, name, triples, graph, "
                                   "source). NAME is a task or an object (task:NAME / object:NAME when both "
                                   "exist), or a segment loaded on its own as FILE#ID (segment:ID). Only the "
                                   "spec's own triples go; a graph left with no spec is dropped. A removed "
                                   "shipped spec stays out until `knowexec kb load --shipped`.")
    c.add_argument("names", nargs="*", metavar="NAME", help="what to remove")
    c.add_argument("--source", action="append", default=[], metavar="FILE",
                   help="also remove everything FILE loaded (or the graph with this IRI); repeatable")
    c.add_argument("--dry-run", action="store_true", help="list what would be removed and change nothing")

    c = kbs.add_parser("record", parents=[common], help="record a run folder as an episode",
                       description="Record the run in RUN_FOLDER (its summary.json) as an episode: for a run "
                                   "whose episode could not be recorded when it ended.")
    c.add_argument("folder", type=Path, metavar="RUN_FOLDER")

    c = kbs.add_parser("validate", parents=[common], help="check YAML spec files without loading them",
                       description="Check files as `kb load` would, loading nothing: the format, and the "
                                   "preflight (objects known in the files or the knowledge base, the world "
                                   "builds, every segment binds, every condition compiles). Lists every "
                                   "problem with its file, line and field.")
    c.add_argument("paths", nargs="+", type=Path, metavar="PATH")
    c.add_argument("--allow-outside", action="store_true",
                   help="let specs reference segment and model files outside their folder")

    c = kbs.add_parser("list", parents=[common], help="list tasks, segments, objects, models or episodes")
    c.add_argument("what", nargs="?", default="all",
                   choices=["all", "tasks", "segments", "objects", "models", "episodes"])

    c = kbs.add_parser("show", parents=[common], help="show a task: its plan and its spec as YAML")
    c.add_argument("task", metavar="TASK")

    c = kbs.add_parser("query", parents=[common], help="run a SPARQL query, or (--update) a SPARQL update",
                       description="Run a SPARQL SELECT/ASK/CONSTRUCT/DESCRIBE query, or with --update a SPARQL "
                                   "update (INSERT/DELETE ...) that is undone unless every task and object "
                                   "still reads back. SPARQL may be given inline, as @FILE, or as - to read it "
                                   "from standard input. Prefixes kx:, soma:, dul:, rdf:, rdfs:, xsd: are "
                                   "predeclared.")
    c.add_argument("sparql", metavar="SPARQL")
    c.add_argument("--format", choices=["table", "json", "csv"], default="table")
    c.add_argument("--update", action="store_true", help="run a SPARQL update (edits the specs; checked)")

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
    r.add_argument("--seed", type=_seed, default=0, help="seed of every random process (sensor noise, ...)")
    r.add_argument("--runs", type=Path, default=Path("runs"), help="where run folders go (default ./runs)")
    r.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    r.add_argument("--quiet", action="store_true", help="no live progress")
    r.add_argument("--set", action="append", default=[], metavar="[ID:]KEY=VALUE", dest="overrides",
                   help="set a segment parameter for this run only (every segment, or segment ID): "
                        "--set controller=ekf, --set 1:lqr.reference=current_state; VALUE is YAML; repeatable")

    c = sub.add_parser("learn", parents=[common], help="learn a task from demonstrations into the knowledge base",
                       description="Learn from the demonstration folders in --demos (docs/demonstrations.md) with "
                                   "LEARNER, write the segment- and task-level specs and their model files to --out, "
                                   "and load them into the knowledge base (a task named --name). Progress goes to "
                                   "stderr; the learned sequence, constraints, phases and stop metric are printed.")
    c.add_argument("learner", metavar="LEARNER", help="what to learn (dough_rolling)")
    c.add_argument("--demos", type=Path, default=None, help="the folder of demonstration folders (default ./demos/LEARNER)")
    c.add_argument("--name", default=None, metavar="TASK", help="the learned task's name (default: LEARNER)")
    c.add_argument("--out", type=Path, default=None, help="where the learned specs and models go (default ./learned/TASK)")
    c.add_argument("--seed", type=_seed, default=0, help="seed of every random process of the learning")
    c.add_argument("--segmentation", choices=("bphmm", "labels"), default="bphmm",
                   help="how the demonstrations are cut into primitives: the BP-HMM (default, the seed's), or "
                        "their labelled phases (ground_truth/labels.csv: reach, roll, back)")
    c.add_argument("--iterations", type=int, default=None, metavar="N", help="BP-HMM sampler iterations per chain")
    c.add_argument("--chains", type=int, default=None, metavar="N", help="BP-HMM chains (run in parallel processes)")
    c.add_argument("--plots", action="store_true", help="also write the figures (seed Figures 2.5-2.12) to OUT/plots")
    c.add_argument("--overwrite", action="store_true", help="replace --out if it holds an earlier learned task")
    c.add_argument("--quiet", action="store_true", help="no progress lines")

    d = sub.add_parser("demo", parents=[common], help="record demonstrations from the simulated teacher, or import your own",
                       description="Demonstrations in the open format of docs/demonstrations.md: a folder per "
                                   "demonstration with recording.csv (t and the twelve variables x y z roll pitch "
                                   "yaw fx fy fz tx ty tz), images/ (PNG) and metadata.json.")
    ds = d.add_subparsers(dest="demo_command", metavar="DEMO_COMMAND", required=True)
    c = ds.add_parser("record", parents=[common], help="record demonstrations of TASK by the simulated teacher",
                      description="The simulated teacher demonstrates TASK kinesthetically in the DART world "
                                  "(the dough from the knowledge base's object spec 'dough'). Each demonstration "
                                  "goes to OUT/demo_NNN with plots/recording.png (cf. seed Figure 2.3) and "
                                  "plots/dough_evolution.png (Figure 2.1); the teacher's own phase labels go "
                                  "to ground_truth/, apart from what learners read.")
    c.add_argument("task", metavar="TASK", help="the task to demonstrate (dough_rolling, robust_grasp_glass, "
                                                "bulb_replacement)")
    c.add_argument("--n", type=int, default=3, help="how many demonstrations (default 3)")
    c.add_argument("--out", type=Path, default=None, help="where they go (default ./demos/TASK)")
    c.add_argument("--seed", type=_seed, default=0, help="demonstration i uses seed SEED+i (dough, teacher, sensors)")
    c.add_argument("--target-area", type=float, default=None, metavar="M2",
                   help="the teacher stops when the dough is this large (default 0.045 m^2, the seed's)")
    c.add_argument("--max-rolls", type=int, default=None, help="the teacher gives up after this many rolls (default 16)")
    c.add_argument("--roll-axis", type=int, choices=(1, 2), default=None,
                   help="the dough's principal direction the teacher rolls along (default 2, the seed's); "
                        "kept in ground_truth/teacher.json, not in what learners read")
    c.add_argument("--seconds", type=float, default=None, metavar="S",
                   help="robust_grasp_glass: how long each demonstration perturbs the held glass (default 20)")
    c.add_argument("--turns", type=float, default=None, metavar="T",
                   help="bulb_replacement: how many turns out of its socket the bulb starts (default: the "
                        "knowledge base's bulb, 1)")
    c.add_argument("--overwrite", action="store_true", help="replace demonstration folders that exist")
    c.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    c.add_argument("--quiet", action="store_true", help="no progress lines")
    c = ds.add_parser("import", parents=[common], help="read and check a recording of your own robot",
                      description="PATH is a demonstration folder or a CSV with named columns (t/time and the "
                                  "twelve variables, units in brackets or after an underscore, e.g. 'x [mm]', "
                                  "'roll_deg'; quaternion columns qw qx qy qz are converted). It is checked and "
                                  "summarised; with --out it is written in the open format.")
    c.add_argument("path", type=Path, metavar="PATH")
    c.add_argument("--out", type=Path, default=None, help="write it as a demonstration folder here")
    c.add_argument("--rate", type=float, default=None, help="recording rate (Hz): checked against the time "
                   "stamps, or used to make them if the file has no time column")
    c.add_argument("--overwrite", action="store_true", help="replace --out if it is a demonstration folder")
    c = ds.add_parser("plot", parents=[common], help="plot a demonstration folder (Figures 2.3 and 2.1)")
    c.add_argument("folder", type=Path, metavar="FOLDER")
    g = sub.add_parser("grasp", parents=[common], help="plan fingertip grasps for the three-finger hand (Chapter 3)")
    gs = g.add_subparsers(dest="grasp_command", metavar="GRASP_COMMAND", required=True)
    c = gs.add_parser("plan", parents=[common], help="plan a grasp on an object in the HFTS (Appendix E, Alg. 1)",
                      description="OBJECT_OR_MESH: a rigid object of the knowledge base, a shipped object (bottle1, "
                                  "bottle2, jug, rivella, milk, spray, cola_can, food_box, box, cup) or a mesh file "
                                  "(STL, OBJ, PLY). Prints the contacts, the hand configuration, Q, the residual and "
                                  "the time, and draws the grasp (cf. Figure 13). The hand's reachability table is "
                                  "built on first use (about 2 minutes for 10^6 configurations) and cached.")
    c.add_argument("ref", metavar="OBJECT_OR_MESH")
    c.add_argument("--partial", action="store_true", help="plan on one depth-camera view instead of the whole surface")
    c.add_argument("--seed", type=_seed, default=0, help="the cloud's and Alg. 1's seed (run k: SEED+k)")
    c.add_argument("--runs", type=int, default=10, help="runs of Alg. 1 until a stable, collision-free grasp (default 10)")
    c.add_argument("--iterations", type=int, default=100, help="Alg. 1's maxIter (default 100)")
    c.add_argument("--table-size", type=int, default=1_000_000, help="hand configurations in the reachability table")
    c.add_argument("--mass", type=float, default=None, help="a mesh file's empty mass (kg)")
    c.add_argument("--scale", type=float, default=1.0, help="a mesh file's units in metres (0.001 for mm)")
    c.add_argument("--execute", action="store_true", help="try the grasp in DART: collision free, holds when lifted")
    c.add_argument("--picture", type=Path, default=None, help="where the picture goes (default grasp_NAME.png)")
    c.add_argument("--no-picture", action="store_true", help="no picture")
    c = gs.add_parser("train", parents=[common], help="record the grasp-stability data in simulation and fit the "
                      "estimator (Appendix D, Section IV)",
                      description="Sweeps the training objects (cola_can, food_box, box, cup) at Table I's weights: "
                                  "positive trials at the minimal stiffness found by simulation, K ramped to 125 % "
                                  "with 10 % noise, rest lengths varied; negative trials with K cut or pepper "
                                  "added; labels from the simulation (slip, drop). Then the seed's split, PCA 57 -> 8, "
                                  "the GMM with m by BIC, te from the ROC; writes DIR/dataset.npz, "
                                  "DIR/grasp_stability/ (gmm.txt, stability.json), DIR/roc.png and prints a report.")
    c.add_argument("--config", choices=("small", "shipped", "seed"), default="shipped",
                   help="the sweep to start from: small (seconds, one object), shipped (the shipped model's, "
                        "~15 min on 2 cores, the default) or seed (the seed's 4 x 5 x 5 x 25 s)")
    c.add_argument("--trials", type=int, default=None, help="positive trials per object weight")
    c.add_argument("--duration", type=float, default=None, help="seconds recorded per positive trial")
    c.add_argument("--negatives", type=int, default=None, help="negative trials per object weight")
    c.add_argument("--negative-duration", type=float, default=None, help="at most this many seconds per negative trial")
    c.add_argument("--objects", nargs="+", default=None, help="training objects (default all four)")
    c.add_argument("--workers", type=int, default=None, help="local processes (default: up to 2)")
    c.add_argument("--dask", default=None, metavar="ADDR", help="run the trials on the Dask scheduler at ADDR")
    c.add_argument("--seed", type=_seed, default=0, help="the sweep's seed (every trial's comes from it) and the split's")
    c.add_argument("--table-size", type=int, default=None, help="reachability table for planning the grasps")
    c.add_argument("--dataset", type=Path, nargs="+", default=None,
                   help="fit on these dataset.npz (joined) instead of sweeping")
    c.add_argument("--max-fit", type=int, default=20000, help="fit the GMM to at most this many samples (random)")
    c.add_argument("--bounds", choices=("eq3", "all"), default="eq3",
                   help="te among eq. 3's [a, b] (default) or any log-likelihood")
    c.add_argument("--fit-on", choices=("split", "all"), default="split",
                   help="fit the GMM on the seed's training split (default) or on every stable sample "
                        "(the model to use on other objects; its ROC is then optimistic)")
    c.add_argument("--out", type=Path, default=Path("grasp_training"), help="output folder (default grasp_training)")
    c.add_argument("--quiet", action="store_true", help="no progress lines")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    from knowexec.executive.errors import SetupError

    argv = sys.argv[1:] if argv is None else list(argv)
    bad = _undecodable(argv)
    if bad is not None:
        print(f"knowexec: error: the argument {bad!r} holds bytes that are not UTF-8 text; names, paths and "
              "queries are UTF-8", file=sys.stderr)
        return EXIT_USAGE
    args = _parser().parse_args(argv)
    try:
        return _dispatch(args)
    except (SpecError, KnowledgeError, SetupError) as exc:
        print(f"knowexec: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # e.g. `knowexec kb export | head`
        return EXIT_OK
    except OSError as exc:   # a path the user gave that the system refuses (too long, no permission, ...)
        where = f": {exc.filename}" if exc.filename else ""
        shown = where if len(where) < 120 else where[:60] + "..." + where[-40:]
        print(f"knowexec: error: {exc.strerror or exc}{shown}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:  # outside a run's control loop (which halts cleanly by itself)
        print("knowexec: interrupted", file=sys.stderr)
        return EXIT_TASK_FAILED


def _vocabulary(args: argparse.Namespace):
    """The built-in vocabulary with the plugins of $KNOWEXEC_PLUGINS and --plugin."""
    import os

    from knowexec.executive.vocabulary import default_vocabulary, plugins_from_env

    if not hasattr(args, "vocabulary"):
        args.vocabulary = default_vocabulary([*plugins_from_env(dict(os.environ)), *getattr(args, "plugin", [])])
    return args.vocabulary


#: How long a command waits for another process to release the embedded store (s). One that
#: writes waits the longer; one that reads then reads the store as it is.
LOCK_WAIT_WRITE = 30.0
LOCK_WAIT_READ = 10.0
_KB_WRITES = ("load", "remove", "record")


def _open_kb(args: argparse.Namespace, *, lock_wait: float = LOCK_WAIT_READ, if_locked: str = "read",
             sync_shipped: bool = True):
    """The knowledge base of ``--kb``, which runs the preflight on every load and update;
    with ``sync_shipped`` the shipped specs brought up to date first (one line on stderr if
    that changed any)."""
    from knowexec.executive.preflight import preflight_for
    from knowexec.knowledge.store import KnowledgeBase

    vocabulary = _vocabulary(args)
    kb = KnowledgeBase.open(getattr(args, "kb", None), vocabulary, preflight_for(vocabulary),
                            lock_wait=lock_wait, if_locked=if_locked)
    if sync_shipped:
        try:
            message = kb.ensure_shipped().message()
        except BaseException:
            kb.close()
            raise
        if message:
            print(message, file=sys.stderr)
    return kb


def _kb_flag(args: argparse.Namespace) -> str:
    """``--kb LOCATION `` as the user gave it (empty without --kb), for commands we suggest."""
    import shlex

    return f"--kb {shlex.quote(str(args.kb))} " if getattr(args, "kb", None) is not None else ""


def _dispatch(args: argparse.Namespace) -> int:
    if args.command == "run":
        return _run(args)
    if args.command == "demo":
        return _DEMO_COMMANDS[args.demo_command](args)
    if args.command == "learn":
        return _learn(args)
    if args.command == "grasp":
        return _grasp_train(args) if args.grasp_command == "train" else _grasp_plan(args)
    writes = args.kb_command in _KB_WRITES or getattr(args, "update", False)
    kb = _open_kb(args, lock_wait=LOCK_WAIT_WRITE if writes else LOCK_WAIT_READ)
    try:
        return _KB_COMMANDS[args.kb_command](kb, args)
    finally:
        kb.close()


def _kb_validate(kb, args) -> int:
    for report in kb.validate(args.paths, allow_outside=args.allow_outside):
        specs = [f"task {t}" for t in report.tasks] + [f"segment {s:g}" for s in report.segments] + \
                [f"object {o}" for o in report.objects]
        print(f"{report.path}: ok ({', '.join(specs) or 'nothing'})")
    return EXIT_OK


def _kb_load(kb, args) -> int:
    if not args.paths and not args.shipped:
        print("knowexec: error: kb load needs PATH... or --shipped", file=sys.stderr)
        return EXIT_USAGE
    if args.paths and args.shipped:
        kb.validate(args.paths, allow_outside=args.allow_outside)   # a bad file: nothing written at all
    reports = list(kb.load_shipped()) if args.shipped else []
    if args.paths:
        reports += kb.load(args.paths, allow_outside=args.allow_outside)
    for rep in reports:
        print(rep)
    return EXIT_OK


def _kb_remove(kb, args) -> int:
    if not args.names and not args.source:
        print("knowexec: error: kb remove needs NAME... or --source FILE", file=sys.stderr)
        return EXIT_USAGE
    removals = kb.remove(args.names, sources=args.source, dry_run=args.dry_run)
    rows = [{"kind": r.kind, "name": r.name, "triples": r.triples,
             "graph": f"{r.graph}" + (" (dropped)" if r.graph_dropped else ""), "source": r.source}
            for r in removals]
    print(f"{'would remove' if args.dry_run else 'removed'} {len(rows)} spec(s):")
    print(_table(rows))
    if args.dry_run:
        print("(dry run: nothing was changed)")
    return EXIT_OK


def _kb_record(kb, args) -> int:
    from datetime import timedelta

    folder = args.folder.expanduser().resolve()
    summary = _run_summary(folder)
    existing = kb.episode_of_run(folder)
    if existing is not None:
        raise KnowledgeError(f"the run {folder} is already recorded as the episode {existing}",
                             hint="`knowexec kb list episodes` lists the recorded runs")
    ended = _run_folder_time(folder)
    wall = summary.get("wall_time_s") or 0.0
    if isinstance(wall, bool) or not isinstance(wall, (int, float)) or not 0.0 <= wall < 1e9:
        raise KnowledgeError(f"{folder / 'summary.json'}: wall_time_s should be a duration in seconds, got {wall!r}",
                             hint="is this a knowexec run folder? `knowexec run` writes summary.json")
    started = ended - timedelta(seconds=float(wall))
    episode = kb.record_episode(task=summary["task"], outcome=summary["status"], started=started, ended=ended,
                                run_dir=folder, summary=summary)
    print(f"recorded {folder} as the episode {episode}")
    return EXIT_OK


def _run_summary(folder: Path) -> dict:
    import json

    path = folder / "summary.json"
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise KnowledgeError(f"{folder} is not a run folder: cannot read {path.name} ({exc})",
                             hint="give a folder that `knowexec run` wrote (runs/TASK-TIME/)") from None
    if not isinstance(summary, dict) or not isinstance(summary.get("task"), str) \
            or not isinstance(summary.get("status"), str):
        raise KnowledgeError(f"{path} names no task and status",
                             hint="give a folder that `knowexec run` wrote (runs/TASK-TIME/)")
    return summary


def _run_folder_time(folder: Path) -> datetime:
    """When the run folder was written: the time in its name (TASK-YYYYmmddTHHMMSSffffffZ),
    else its summary's modification time."""
    try:
        return datetime.strptime(folder.name.rsplit("-", 1)[-1], "%Y%m%dT%H%M%S%fZ").replace(tzinfo=timezone.utc)
    except ValueError:
        return datetime.fromtimestamp((folder / "summary.json").stat().st_mtime, tz=timezone.utc)


def _kb_list(kb, args) -> int:
    sections = ["tasks", "segments", "objects", "models", "episodes"] if args.what == "all" else [args.what]
    for name in sections:
        rows = kb.episodes() if name == "episodes" else getattr(kb, name)()
        print(f"{name} ({len(rows)})")
        print(_table(rows) if rows else "  (none)")
        if name == "tasks":
            _print_demonstrable({r["task"] for r in rows})
    return EXIT_OK


def _print_demonstrable(tasks: set[str]) -> None:
    """Tasks a simulated teacher can demonstrate that are no task spec (yet): say how to start."""
    from knowexec.executive.demos import DEMONSTRATORS

    for task in sorted(set(DEMONSTRATORS) - tasks):
        print(f"  ({task}: no task spec yet; record demonstrations of it with `knowexec demo record {task}`, "
              "from which it is learned)")


def _kb_show(kb, args) -> int:
    from knowexec.executive.tree import build_tree, render
    from knowexec.knowledge.dump import dump_spec_yaml

    task = kb.task(args.task)
    print(render(build_tree(task), task))
    print()
    print(dump_spec_yaml(task), end="")
    return EXIT_OK


def _kb_query(kb, args) -> int:
    from knowexec.knowledge.sparql import is_update

    text = _sparql_text(args.sparql)
    if args.update:
        try:
            print(kb.update(text))
        except SpecError as exc:
            print(f"knowexec: error: the update was undone (the knowledge base is as it was): {exc}", file=sys.stderr)
            return EXIT_USAGE
        return EXIT_OK
    if is_update(text):
        raise KnowledgeError("this is a SPARQL update, and `kb query` runs queries only",
                             hint="run it with `knowexec kb query --update ...` (undone unless every spec"
                                  " still reads back)")
    result = kb.query(text)
    print({"table": result.to_table, "json": result.to_json, "csv": result.to_csv}[args.format]())
    return EXIT_OK


def _sparql_text(arg: str) -> str:
    """The SPARQL of ``kb query``: inline, ``@FILE`` or ``-`` (standard input)."""
    if arg == "-":
        return sys.stdin.read()
    if not arg.startswith("@"):
        return arg
    path = Path(arg[1:])
    if not path.is_file():
        raise KnowledgeError(f"query file {path} does not exist")
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise KnowledgeError(f"cannot read the query file {path}: {exc}") from None


def _kb_export(kb, args) -> int:
    out = args.output
    if out is None:
        sys.stdout.write(kb.export(args.format))
        return EXIT_OK
    if out.is_dir():
        raise KnowledgeError(f"cannot write the export to {out}: it is a folder", hint="give a file name with -o")
    if not out.parent.is_dir():
        raise KnowledgeError(f"cannot write the export to {out}: the folder {out.parent} does not exist",
                             hint=f"create it first (mkdir -p {out.parent}) or choose another -o")
    text = kb.export(args.format)
    partial = out.with_name(out.name + ".partial")
    try:
        partial.write_text(text, encoding="utf-8")
        partial.replace(out)
    except OSError as exc:
        partial.unlink(missing_ok=True)
        raise KnowledgeError(f"cannot write the export to {out}: {exc.strerror or exc}") from None
    print(f"wrote {out}", file=sys.stderr)
    return EXIT_OK


_KB_COMMANDS = {"validate": _kb_validate, "load": _kb_load, "remove": _kb_remove, "record": _kb_record, "list": _kb_list,
                "show": _kb_show, "query": _kb_query, "export": _kb_export}


def _table(rows: list[dict]) -> str:
    cols = list(dict.fromkeys(k for r in rows for k in r))
    cells = [["-" if r.get(c) is None else str(r[c]) for c in cols] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(cols)]
    lines = ["  " + "  ".join(c.ljust(w) for c, w in zip(cols, widths))]
    lines += ["  " + "  ".join(v.ljust(w) for v, w in zip(row, widths)) for row in cells]
    return "\n".join(lines)


def _run(args: argparse.Namespace) -> int:
    """Read the task and its objects (the store is closed again at once), run it, write the
    run folder, then record the episode in a short transaction: other runs on the same
    embedded store go on meanwhile."""
    from knowexec.executive.progress import Progress
    from knowexec.executive.errors import SetupError
    from knowexec.executive.runner import SUCCEEDED, RunOptions, run_task, write_run_folder
    from knowexec.knowledge.spec import objects_of

    from knowexec.executive.overrides import apply_overrides, parse_override

    with _open_kb(args) as kb:
        task = kb.task(args.task)
        objects, _ = objects_of(task, kb.object)
    options = RunOptions(seed=args.seed, progress=Progress(enabled=not args.quiet))
    started = datetime.now(timezone.utc)
    try:
        task = apply_overrides(task, [parse_override(text) for text in args.overrides])
        result = run_task(task, objects, options, vocabulary=_vocabulary(args))
    except SetupError as exc:
        print(f"knowexec: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    folder = write_run_folder(result, args.runs, plots=not args.no_plots)
    ended = datetime.now(timezone.utc)
    episode = _record_episode(args, task.task, result, started, ended, folder)
    print(f"{task.task}: {result.status} — {result.reason}")
    if result.outcome.get("text"):
        print(f"  {result.outcome['text']}")
    print(f"  simulated {result.sim_time:.2f} s in {result.wall_time:.2f} s "
          f"({result.real_time_factor:.2g}x real time), {result.ticks} ticks")
    print(f"  run folder: {folder}")
    print(f"  episode: {episode or 'not recorded'}")
    return EXIT_OK if result.status == SUCCEEDED else EXIT_TASK_FAILED


def _record_episode(args: argparse.Namespace, task: str, result, started: datetime, ended: datetime,
                    folder: Path) -> str | None:
    """Record the run's episode, waiting up to LOCK_WAIT_WRITE for the store; None (and a
    line saying how to record it later) if that does not work out."""
    try:
        with _open_kb(args, lock_wait=LOCK_WAIT_WRITE, if_locked="error", sync_shipped=False) as kb:
            return str(kb.record_episode(task=task, outcome=result.status, started=started, ended=ended,
                                         run_dir=folder.resolve(), summary=result.summary()))
    except KnowledgeError as exc:
        print(f"knowexec: the episode was not recorded ({exc.message}); the run folder is complete:"
              f" record it later with `knowexec kb record {_kb_flag(args)}{folder}`", file=sys.stderr)
        return None


def _learn(args: argparse.Namespace) -> int:
    """Learn, write the files, then load them (a bad result loads nothing: the preflight runs)."""
    import re

    from knowexec.executive.learn import LearnRequest

    vocabulary = _vocabulary(args)
    learner = vocabulary.learners.get(args.learner)
    if learner is None:
        print(f"knowexec: error: no learner {args.learner!r}; known: {', '.join(sorted(vocabulary.learners))}",
              file=sys.stderr)
        return EXIT_USAGE
    name = args.name or args.learner
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_.-]*", name):
        print(f"knowexec: error: --name {name!r}: a task name is letters, digits, _ . - (no spaces)", file=sys.stderr)
        return EXIT_USAGE
    options: dict = {"segmentation": args.segmentation}
    for flag, key, low in (("iterations", "n_iter", 1), ("chains", "n_chains", 1)):
        value = getattr(args, flag)
        if value is not None:
            if value < low:
                print(f"knowexec: error: --{flag} must be at least {low}, got {value}", file=sys.stderr)
                return EXIT_USAGE
            options.setdefault("bphmm", {})[key] = value
    say = (lambda m: None) if args.quiet else (lambda m: print(m, file=sys.stderr, flush=True))
    out = args.out or Path("learned") / name
    if out.exists() and not args.overwrite:
        print(f"knowexec: error: {out} already exists; pass --overwrite to replace it, or choose another --out",
              file=sys.stderr)
        return EXIT_USAGE
    import os
    import shutil

    from knowexec.knowledge.folders import replaced_folder

    staged = out.parent / f".{out.name}.learning-{os.getpid()}"     # learned, checked, then moved into place
    shutil.rmtree(staged, ignore_errors=True)
    request = LearnRequest(demos=args.demos or Path("demos") / args.learner, out=staged, task_name=name,
                           seed=args.seed, plots=args.plots, overwrite=True, say=say, options=options)
    try:
        outcome = learner.learn(request)
        with _open_kb(args, lock_wait=LOCK_WAIT_WRITE) as kb:
            with replaced_folder(staged, out):           # back to the earlier folder if the load fails
                reports = kb.load([out / outcome.task_file.relative_to(staged)])   # with the preflight
    finally:
        shutil.rmtree(staged, ignore_errors=True)
    outcome.plots = [out / p.relative_to(staged) for p in outcome.plots]
    outcome.summary = [line.replace(str(staged), str(out)) for line in outcome.summary]
    request.out = out
    for line in outcome.summary:
        print(line)
    for rep in reports:
        print(rep)
    for path in outcome.plots:
        print(f"wrote {path}")
    stages = ", ".join(f"{k} {v:.1f} s" for k, v in outcome.timings.items())
    print(f"learned {name} into {request.out} ({stages}); run it: knowexec {_kb_flag(args)}run {name}")
    return EXIT_OK


def _grasp_plan(args: argparse.Namespace) -> int:
    from knowexec.executive.grasping import GraspRequest, plan_for

    for flag, value in (("runs", args.runs), ("iterations", args.iterations), ("table-size", args.table_size)):
        if value < 1:
            print(f"knowexec: error: --{flag} must be at least 1, got {value}", file=sys.stderr)
            return EXIT_USAGE
    with _open_kb(args) as kb:
        def lookup(name: str):
            try:
                return kb.object(name)
            except KnowledgeError:
                return None
        request = GraspRequest(args.ref, partial=args.partial, seed=args.seed, max_runs=args.runs,
                               max_iter=args.iterations, table_size=args.table_size, mass=args.mass,
                               scale=args.scale, execute=args.execute)
        name = Path(args.ref).stem if Path(args.ref).suffix else args.ref
        picture = None if args.no_picture else (args.picture or Path(f"grasp_{name}.png"))
        from dataclasses import replace
        report = plan_for(replace(request, picture=picture), lookup)
    for line in report.lines():
        print(line)
    if report.picture is not None:
        print(f"wrote {report.picture}")
    return EXIT_OK if report.found.usable else EXIT_TASK_FAILED


def _grasp_train(args: argparse.Namespace) -> int:
    from knowexec.executive import grasp_fit as gf
    from knowexec.executive import grasp_training as gt
    from knowexec.learners import grasp_stability as gs

    for flag in ("trials", "negatives", "workers", "table_size", "max_fit"):
        value = getattr(args, flag)
        if value is not None and value < (0 if flag in ("trials", "negatives") else 1):
            print(f"knowexec: error: --{flag.replace('_', '-')} must be at least "
                  f"{0 if flag in ('trials', 'negatives') else 1}, got {value}", file=sys.stderr)
            return EXIT_USAGE
    for flag in ("duration", "negative_duration"):
        value = getattr(args, flag)
        if value is not None and not value > 0:
            print(f"knowexec: error: --{flag.replace('_', '-')} must be > 0 s, got {value}", file=sys.stderr)
            return EXIT_USAGE
    say = (lambda m: None) if args.quiet else (lambda m: print(m, file=sys.stderr, flush=True))
    out = args.out
    if args.dataset is not None:
        data = gt.Dataset.concatenate([gt.Dataset.load(p) for p in args.dataset])
    else:
        preset = {"small": gt.small_config, "shipped": gt.shipped_config, "seed": gt.seed_config}[args.config]
        config = gt.with_overrides(preset(args.seed), trials=args.trials, duration=args.duration,
                                   negatives=args.negatives, negative_duration=args.negative_duration,
                                   table_size=args.table_size)
        if args.objects is not None:
            config = gt.with_objects(config, tuple(args.objects))
        data = gt.sweep(config, workers=args.workers, dask=args.dask, progress=say,
                        cache_dir=gt.default_cache_dir())
        print(f"wrote {data.save(out / 'dataset.npz')}")
    try:
        result = gf.train_stability(data, seed=args.seed, bounds=args.bounds, max_fit=args.max_fit,
                                    fit_on=args.fit_on)
    except gs.StabilityError as exc:
        print(f"knowexec: error: fitting the estimator: {exc}", file=sys.stderr)
        return EXIT_USAGE
    model_dir = gs.save(result.model, out / "grasp_stability")
    print(f"wrote {model_dir}")
    from knowexec.learners.grasp_stability import plot_roc
    c = result.choice
    roc = plot_roc(out / "roc.png", {"GMM (test data)": result.roc}, chosen={"te": (c.fpr, c.tpr)},
                   title=f"ROC of the stability estimator (m = {result.m})")
    print(f"wrote {roc}")
    for line in gf.report_lines(data, result):
        print(line)
    return EXIT_OK


def _demo_record(args: argparse.Namespace) -> int:
    from knowexec.executive.demos import DEMONSTRATORS, DemoRequest, record
    from knowexec.executive.errors import SetupError

    out = args.out or Path("demos") / args.task
    demonstrator = DEMONSTRATORS.get(args.task)
    with _open_kb(args) as kb:            # read the demonstrator's object, then leave the store to others
        name = demonstrator.object if demonstrator else None
        obj = kb.object(name) if name and name in {o["object"] for o in kb.objects()} else None
    say = (lambda m: None) if args.quiet else (lambda m: print(m, file=sys.stderr, flush=True))
    options = {"target_area": args.target_area, "max_rolls": args.max_rolls, "roll_axis": args.roll_axis,
               "seconds": args.seconds, "turns": args.turns}
    request = DemoRequest(args.task, args.n, out, seed=args.seed, obj=obj, plots=not args.no_plots,
                          overwrite=args.overwrite, say=say, vocabulary=_vocabulary(args), options=options)
    try:
        results = record(request)
    except SetupError as exc:
        print(f"knowexec: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    print(_table([r.row for r in results]))
    warnings = [r for r in results if r.warning]
    for r in warnings:
        print(f"{r.folder}: {r.warning}", file=sys.stderr)
    return EXIT_OK


def _demo_import(args: argparse.Namespace) -> int:
    from knowexec.knowledge.demos import import_recording, write_demonstration

    demo = import_recording(args.path, rate_hz=args.rate)
    print(f"{args.path}: ok, {demo.n_samples} samples over {demo.duration:.2f} s at {demo.rate_hz:g} Hz, "
          f"{len(demo.images)} image(s)")
    for name, values, unit in (("position", demo.positions, "m"), ("force", demo.forces, "N")):
        lo, hi = values.min(axis=0), values.max(axis=0)
        print(f"  {name} range ({unit}): " + ", ".join(f"{a} [{l:.3g}, {h:.3g}]" for a, l, h in zip("xyz", lo, hi)))
    if args.out:
        write_demonstration(args.out, demo, overwrite=args.overwrite)
        print(f"  wrote {args.out}")
    return EXIT_OK


def _demo_plot(args: argparse.Namespace) -> int:
    from knowexec.executive.demos import plot_demonstration
    from knowexec.knowledge.demos import read_demonstration

    demo = read_demonstration(args.folder, load_images=True)
    for path in plot_demonstration(args.folder, demo):
        print(f"wrote {path}")
    return EXIT_OK


_DEMO_COMMANDS = {"record": _demo_record, "import": _demo_import, "plot": _demo_plot}


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
