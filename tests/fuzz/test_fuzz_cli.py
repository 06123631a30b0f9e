"""The command line under fuzzing (fast subset of ``benchmarks/fuzz.py``): exit codes 0, 1, 2,
no traceback, no partial write, a failed write leaves the store as it was."""
from __future__ import annotations

from hypothesis import given

import fuzz_cli
from fuzz_common import OK, USER_ERROR, fast, run_case


@fast(40)
@given(fuzz_cli.cli_case())
def test_command_lines_exit_cleanly(case):
    try:
        run_case(fuzz_cli.TARGET, case)
    except Exception as exc:         # a defect reported and owned elsewhere passes; a new one fails
        if fuzz_cli.known_open(exc) is None:
            raise


def case(*argv: str) -> fuzz_cli.CliCase:
    return fuzz_cli.CliCase(argv, ("knowledge/shipped/drawer/drawer.yaml", b"object: [\n"), b"t\n", "")


def test_a_bad_spec_exits_2_and_leaves_the_store_as_it_was(tmp_path):
    assert run_case(fuzz_cli.TARGET, case("kb", "load", "spec.yaml")) == USER_ERROR


def test_a_device_given_as_a_spec_exits_2(tmp_path):
    assert fuzz_cli.check(case("kb", "validate", "/dev/zero"), tmp_path) == USER_ERROR


def test_a_good_spec_loads(tmp_path):
    assert fuzz_cli.check(case("kb", "load", "drawer.yaml"), tmp_path) == OK


def test_no_defect_is_let_pass_any_more():
    """The six the fuzzing found are fixed: no failure is excused as a known one."""
    assert fuzz_cli.KNOWN_OPEN == ()
    assert fuzz_cli.known_open(UnicodeEncodeError("utf-8", "\udcff", 0, 1, "surrogates not allowed")) is None
    assert fuzz_cli.known_open(AssertionError("a failed write changed the store (kb load --shipped)")) is None
