"""Fuzz target 4: the command line (``knowexec.executive.cli.main``).

Cases are argument vectors over the command grammar (``kb load|validate|list|show|query|
export|remove|record``, ``run``, ``demo record|import|plot``) with odd values: ``--kb`` paths
and URLs (``http://[::1``, ``ftp://x``, ``HTTP://LOCALHOST:1``, ...), ``--seed``, ``--rate``,
``--plugin`` files that do not load, output paths that cannot be written; the files they
name are made in the case's folder (fuzzed specs and recordings from the other targets,
valid copies of shipped specs, run folders, demonstrations). Tokens are also dropped,
repeated and shuffled. Every URL points at this machine, on ports nothing serves.
``run`` and ``demo record`` stay cheap: unknown tasks and bad arguments, and rarely one
real short run.

Each case runs in its own folder (the working directory) with ``KNOWEXEC_KB`` pointing to a
copy of a store that holds the shipped specs. The property: ``main`` returns 0, 1 or 2 (or
argparse exits 0 or 2), nothing prints a traceback, no ``*.partial`` is left, and a write
command (``kb load``, ``remove``, ``record``, ``query --update``) that fails leaves the store
as it was (``kb export --format nquads`` before and after).
"""
from __future__ import annotations

import atexit
import contextlib
import io
import json
import os
import re
import shutil
import sys
import tempfile
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from hypothesis import strategies as st

import fuzz_demos
import fuzz_spec
from fuzz_common import OK, USER_ERROR, Target, odd_strings

DIR = "@DIR@"                                  # replaced by the case's folder

SHIPPED_TASKS = ("drawer_opening", "drawer_closing", "tray_opening", "tray_opening_loaded", "tray_closing",
                 "drawer_opening_lwr", "drawer_closing_lwr", "drawer_open_close_plan")
UNKNOWN_TASKS = ("nosuch", "", " ", "-", "drawer opening", "DRAWER_OPENING", "drawer_opening\x00", "é" * 50,
                 "x" * 5000, "dough_rolling", "../drawer_opening", "task:drawer_opening", "*", "?t", "\ud800",
                 "drawer_openin", "'drawer_opening'", "drawer_opening;", "<urn:x>", "%s")

KB_LOCATIONS = (None, None, None, "kb", f"{DIR}/kb", ":memory:", "fresh", "spec.yaml", "dir", "missing/deep/kb",
                "http://[::1", "http://127.0.0.1:abc", "http://", "https://", "http://:1", "ftp://x", "FTP://X",
                "HTTP://LOCALHOST:1", "https://127.0.0.1:1/sparql", "http://[::1]:1", "http://localhost:99999",
                "http://127.0.0.1:0", "http://127.0.0.1:-1", "file:///kb", "sparql:x", "mailto:a@b",
                "http://127.0.0.1:1/?q=\x00", "http://user:pw@127.0.0.1:1", "http://127.0.0.1:1 x",
                "//127.0.0.1:1", "a\x00b", "x" * 5000, "", " ", "-", "kb\n", "é" * 100, "c:\\kb", "\ud800")

SPEC_PATHS = ("spec.yaml", "spec.yaml", "drawer.yaml", "task.yaml", "missing.yaml", "dir", "/dev/null",
              "-x.yaml", "é.yaml", "a\x00b.yaml", "x" * 300 + ".yaml", f"{DIR}/spec.yaml", "", "--", "spec.yaml/")

QUERIES = ("SELECT ?task WHERE { ?t a kx:Task ; kx:name ?task }", "SELECT * WHERE { ?s ?p ?o } LIMIT 3",
           "ASK { ?s ?p ?o }", "CONSTRUCT { ?s ?p ?o } WHERE { ?s ?p ?o } LIMIT 2", "DESCRIBE <urn:x>",
           "INSERT DATA { <urn:a> <urn:b> <urn:c> }", "DELETE WHERE { ?s kx:name ?n }", "DROP ALL",
           "CLEAR DEFAULT", "DELETE WHERE { ?s ?p ?o }", "SELECT * WHERE {", "", "   ", "PREFIX : <x> SELECT",
           'SELECT * WHERE { ?s ?p "\\ud800" }', "\x00", "SELECT * WHERE { ?s ?p ?o } LIMIT 99999999999999999999",
           "@query.rq", "@missing.rq", "@dir", "@", "-", "INSERT { ?s kx:name 3 } WHERE { ?s kx:name ?n }",
           "DELETE { ?s kx:timeout ?x } WHERE { ?s kx:timeout ?x }")

PLUGINS = ("bad.py", "raises.py", "noreg.py", "missing.py", "os", "json", "no_such_module_xyz", "", "dir",
           "knowexec.transforms", "a\x00b.py", "spec.yaml")

#: Run folders for ``kb record``: a summary that reads, and summaries that do not.
SUMMARIES = {"run_ok": {"task": "drawer_opening", "status": "succeeded", "wall_time_s": 1.5},
             "run_text_time": {"task": "drawer_opening", "status": "succeeded", "wall_time_s": "abc"},
             "run_list_time": {"task": "drawer_opening", "status": "failed", "wall_time_s": [1]},
             "run_huge_time": {"task": "drawer_opening", "status": "failed", "wall_time_s": 1e308},
             "run_no_task": {"status": "succeeded"}, "run-20991231T235959000000Z": {"task": "t", "status": "s"},
             "run-2024": {"task": "\ud800", "status": "s"}}


@dataclass(frozen=True)
class CliCase:
    argv: tuple[str, ...]
    spec: tuple[str, bytes]                    # spec.yaml: a fuzzed spec (fuzz_spec)
    recording: bytes                           # rec.csv: a fuzzed recording (fuzz_demos)
    stdin: str


def paths(choices: tuple[str, ...], lo: int = 1, hi: int = 3) -> st.SearchStrategy[list[str]]:
    return st.lists(st.sampled_from(choices), min_size=lo, max_size=hi)


def flags(*names: str) -> st.SearchStrategy[list[str]]:
    return st.lists(st.sampled_from(names), unique=True, max_size=len(names))


def option(name: str, values: st.SearchStrategy[str]) -> st.SearchStrategy[list[str]]:
    """``[]`` or ``[name, value]``."""
    return st.one_of(st.just([]), values.map(lambda v: [name, v]))


@st.composite
def kb_command(draw) -> list[str]:
    what = draw(st.sampled_from(("load", "validate", "list", "show", "query", "export", "remove", "record")))
    if what == "load":
        return ["load", *draw(paths(SPEC_PATHS, 0)), *draw(flags("--shipped", "--allow-outside"))]
    if what == "validate":
        return ["validate", *draw(paths(SPEC_PATHS, 0))]
    if what == "list":
        return ["list", *draw(st.lists(st.sampled_from(("all", "tasks", "segments", "objects", "models",
                                                         "episodes", "bogus", "", "TASKS")), max_size=1))]
    if what == "show":
        return ["show", draw(st.sampled_from(SHIPPED_TASKS + UNKNOWN_TASKS + ("--help",)))]
    if what == "query":
        sparql = draw(st.one_of(st.sampled_from(QUERIES), odd_strings()))
        return ["query", sparql, *draw(option("--format", st.sampled_from(("table", "json", "csv", "xml", "")))),
                *draw(flags("--update"))]
    if what == "export":
        return ["export", *draw(option("--format", st.sampled_from(("turtle", "trig", "nquads", "xml", "")))),
                *draw(option("-o", st.sampled_from(("out.nq", "missing/dir/x.nq", "dir", "", "a\x00b", "x" * 300,
                                                    f"{DIR}/out.ttl", "spec.yaml"))))]
    if what == "remove":
        names = st.sampled_from(SHIPPED_TASKS + ("task:drawer_opening", "object:drawer", "segment:1", "drawer.yaml#1",
                                                 "nosuch", "", "*", "object:", "task:é", "printer_tray"))
        return ["remove", *draw(st.lists(names, max_size=3)),
                *draw(option("--source", st.sampled_from(("drawer.yaml", "missing.yaml", "urn:x", f"{DIR}/kb")))),
                *draw(flags("--dry-run"))]
    return ["record", draw(st.sampled_from((*SUMMARIES, "missing", "spec.yaml", "dir", "")))]


def seeds() -> st.SearchStrategy[str]:
    return st.one_of(st.integers().map(str), st.sampled_from(("-1", "abc", "1e3", "", "0x10", "9" * 5000, "٣")))


@st.composite
def run_command(draw) -> list[str]:
    """Mostly unknown tasks; one real run of a shipped task now and then."""
    task = draw(st.sampled_from(UNKNOWN_TASKS * 3 + ("drawer_opening",)))
    return ["run", task, *draw(option("--seed", seeds())),
            *draw(option("--runs", st.sampled_from(("runs", "missing/deep/runs", "spec.yaml", "", f"{DIR}/r")))),
            "--no-plots", *draw(flags("--quiet"))]


@st.composite
def demo_record_command(draw) -> list[str]:
    """Never a real recording: an unknown task, or dough_rolling with an argument that fails
    before the teacher starts."""
    task = draw(st.sampled_from(UNKNOWN_TASKS[:6] + ("dough_rolling",)))
    argv = ["record", task]
    cheap_failure = draw(st.sampled_from((["--n", "0"], ["--n", "-3"], ["--max-rolls", "0"], ["--max-rolls", "-1"],
                                          ["--target-area", "nan"], ["--target-area", "-1"], ["--target-area", "0"],
                                          ["--out", "demos_clash"], ["--n", "abc"])))
    extra = draw(st.lists(st.sampled_from((["--seed", "-1"], ["--seed", "abc"], ["--quiet"], ["--no-plots"],
                                           ["--n", "0"], ["--target-area", "inf"])), max_size=2))
    return argv + [tok for part in extra for tok in part] + cheap_failure


@st.composite
def demo_command(draw) -> list[str]:
    what = draw(st.sampled_from(("record", "import", "import", "plot")))
    if what == "record":
        return ["demo", *draw(demo_record_command())]
    if what == "import":
        return ["demo", "import", draw(st.sampled_from(("rec.csv", "rec.csv", "demo_001", "missing.csv", "dir",
                                                         "/dev/null", "spec.yaml"))),
                *draw(option("--out", st.sampled_from(("out", "demo_001", "spec.yaml", "missing/deep/out", "",
                                                       "dir")))),
                *draw(option("--rate", st.sampled_from(("100", "nan", "inf", "-1", "0", "1e400", "abc")))),
                *draw(flags("--overwrite"))]
    folder = draw(st.sampled_from(("missing", "spec.yaml", "dir", "rec.csv", "", "demo_001")))
    return ["demo", "plot", folder]


@st.composite
def argv(draw) -> list[str]:
    """A command, with --kb/--plugin placed before it, after its group or at the end;
    sometimes shuffled or cut (tokens dropped, repeated)."""
    group = draw(st.sampled_from(("kb", "kb", "kb", "run", "demo")))
    words = (["kb", *draw(kb_command())] if group == "kb" else draw(run_command()) if group == "run"
             else draw(demo_command()))
    extra: list[str] = []
    kb = draw(st.sampled_from(KB_LOCATIONS))
    if kb is not None:
        extra += ["--kb", kb]
    if draw(st.integers(0, 9)) == 0:
        extra += ["--plugin", draw(st.sampled_from(PLUGINS))]
    at = draw(st.sampled_from((0, 1, len(words))))
    words = words[:at] + extra + words[at:]
    noise = draw(st.integers(0, 9))
    if noise == 0 and words:
        del words[draw(st.integers(0, len(words) - 1))]
    elif noise == 1:
        words.insert(draw(st.integers(0, len(words))),
                     draw(st.one_of(st.sampled_from(("--bogus", "-x", "--", "--kb", "--version", "-h", "kb", "run",
                                                     "--seed=1", "--kb=:memory:")), odd_strings())))
    elif noise == 2:
        words = draw(st.permutations(words))
    return list(words)


_SURROGATE = re.compile("[\ud800-\udfff]")


def as_argv(token: str) -> str:
    """What a command line can carry: no NUL (C strings end there), and bytes that are not
    UTF-8 as Python decodes them (surrogate escapes U+DC80..U+DCFF)."""
    return _SURROGATE.sub("\udcff", token.replace("\x00", ""))


@st.composite
def cli_case(draw) -> CliCase:
    return CliCase(tuple(as_argv(a) for a in draw(argv())), draw(fuzz_spec.cases()), draw(fuzz_demos.csv_case()).data,
                   draw(st.sampled_from(("", "SELECT * WHERE { ?s ?p ?o } LIMIT 1", "\x00", "INSERT DATA {")))) 


# ----------------------------------------------------------------------------- known defects

#: Defects found and not yet fixed, each (what, pattern of the failure): the fast tests let a
#: case that hits one pass, ``benchmarks/fuzz.py`` counts and names them. The six this fuzzing
#: found in the CLI and the store (non-UTF-8 arguments, over-long paths, ``kb record`` of a bad
#: summary, negative seeds, grey images in ``demo plot``, ``kb load --shipped`` with a bad
#: path) are fixed, each with a regression test in tests/executive/test_cli.py or test_demos.py.
KNOWN_OPEN: tuple[tuple[str, re.Pattern[str]], ...] = ()   # all six found by fuzzing are fixed


def known_open(exc: BaseException) -> str | None:
    """Which of ``KNOWN_OPEN`` this failure is (None: a new one)."""
    text = f"{type(exc).__name__}: {exc}"
    return next((what for what, pattern in KNOWN_OPEN if pattern.search(text)), None)


# ----------------------------------------------------------------------------- running a case

def _call(args: list[str], stdin: str = "") -> tuple[int, str, str]:
    """``main(args)`` in this process: (exit code, stdout, stderr). argparse's exits are
    exit codes; any other exception propagates."""
    from knowexec.executive.cli import main

    out, err = io.StringIO(), io.StringIO()
    old_stdin = sys.stdin
    sys.stdin = io.StringIO(stdin)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main(args)
            except SystemExit as exc:
                code = exc.code
                assert code in (0, 2), f"SystemExit({code!r})"
    finally:
        sys.stdin = old_stdin
    return code, out.getvalue(), err.getvalue()


def _export(kb: Path) -> list[str]:
    code, out, err = _call(["--kb", str(kb), "kb", "export", "--format", "nquads"])
    assert code == 0, err
    return sorted(out.splitlines())


_BASE = Path(tempfile.mkdtemp(prefix="fuzz-cli-store-"))
atexit.register(shutil.rmtree, _BASE, True)


@cache
def pristine() -> tuple[Path, tuple[str, ...]]:
    """A store holding the shipped specs (made once), and its export."""
    kb = _BASE / "kb"
    code, _, err = _call(["--kb", str(kb), "kb", "list"])
    assert code == 0, err
    return kb, tuple(_export(kb))


def _make_files(case: CliCase, folder: Path) -> None:
    fuzz_spec.write_case(case.spec, folder, "spec.yaml")
    shipped = fuzz_spec.SHIPPED / "drawer"
    # valid specs of new names (a name the store holds from another file is refused)
    (folder / "drawer.yaml").write_text((shipped / "drawer.yaml").read_text(encoding="utf-8")
                                        .replace("object: drawer", "object: my_drawer"), encoding="utf-8")
    (folder / "task.yaml").write_text((shipped / "drawer_opening.yaml").read_text(encoding="utf-8")
                                      .replace("task: drawer_opening", "task: my_opening"), encoding="utf-8")
    (folder / "rec.csv").write_bytes(case.recording)
    (folder / "query.rq").write_text("SELECT * WHERE { ?s ?p ?o } LIMIT 2\n", encoding="utf-8")
    (folder / "bad.py").write_text("def register(:\n", encoding="utf-8")
    (folder / "raises.py").write_text("raise RuntimeError('boom')\n", encoding="utf-8")
    (folder / "noreg.py").write_text("X = 1\n", encoding="utf-8")
    (folder / "dir").mkdir()
    (folder / "demos_clash" / "demo_001").mkdir(parents=True)
    for name, data in fuzz_demos.base_files().items():
        (folder / "demo_001" / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / "demo_001" / name).write_bytes(data)
    for name, summary in SUMMARIES.items():
        (folder / name).mkdir()
        (folder / name / "summary.json").write_text(json.dumps(summary), encoding="utf-8", errors="surrogatepass")


def _is_write(args: tuple[str, ...]) -> bool:
    return "kb" in args and any(w in args for w in ("load", "remove", "record", "--update"))


@contextlib.contextmanager
def _inside(folder: Path):
    """The case's folder as working directory and home; its store as $KNOWEXEC_KB."""
    saved = {k: os.environ.get(k) for k in ("KNOWEXEC_KB", "KNOWEXEC_PLUGINS", "HOME", "XDG_DATA_HOME")}
    cwd = os.getcwd()
    os.environ.update(KNOWEXEC_KB=str(folder / "kb"), HOME=str(folder / "home"),
                      XDG_DATA_HOME=str(folder / "home" / "data"))
    os.environ.pop("KNOWEXEC_PLUGINS", None)
    os.chdir(folder)
    try:
        yield
    finally:
        os.chdir(cwd)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def check(case: CliCase, folder: Path) -> str:
    kb, before = pristine()
    shutil.copytree(kb, folder / "kb")
    _make_files(case, folder)
    args = [a.replace(DIR, str(folder)) for a in case.argv]
    with _inside(folder):
        code, _, err = _call(args, case.stdin)
    assert "Traceback" not in err, err
    assert code in (0, 1, 2), f"exit code {code!r}"
    if code != 0 and _is_write(case.argv):
        after = tuple(_export(folder / "kb"))
        assert after == before, "a failed write changed the store" + (
            " (kb load --shipped)" if "--shipped" in case.argv else "") + _difference(before, after)
    return OK if code == 0 else USER_ERROR


def _difference(before: tuple[str, ...], after: tuple[str, ...]) -> str:
    gone, new = sorted(set(before) - set(after)), sorted(set(after) - set(before))
    return f": {len(gone)} quad(s) gone, {len(new)} new, e.g. -{gone[:2]} +{new[:2]}"


def describe(case: CliCase) -> str:
    return (f"knowexec {' '.join(map(repr, case.argv))}\n  spec.yaml: {fuzz_spec.describe(case.spec)[:600]}\n"
            f"  rec.csv: {case.recording[:300]!r}\n  stdin: {case.stdin!r}")


def warm() -> None:
    pristine()
    fuzz_demos.base_files()
    fuzz_spec.warm()


TARGET = Target("cli", cli_case(), check, describe, warm)
