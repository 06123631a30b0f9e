"""The LASA GMM model-file parser under fuzzing (fast subset of ``benchmarks/fuzz.py``), and
the defects the fuzzing found, each as a regression test."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given

import fuzz_gmm
from fuzz_common import fast, run_case
from knowexec.knowledge.errors import SpecError
from knowexec.knowledge.gmm import read_lasa_gmm


@fast(150)
@given(fuzz_gmm.gmm_case())
def test_model_files_read_as_valid_mixtures_or_fail_cleanly(case):
    run_case(fuzz_gmm.TARGET, case)


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "m.txt"
    path.write_text(text)
    return path


def test_an_indefinite_covariance_near_the_largest_double_is_refused(tmp_path):
    # was: accepted (cov + cov.T overflowed to inf, the eigenvalues came out nan)
    path = write(tmp_path, "1\n2\n1\n0 0\n1.7e308 1.7e308\n1.7e308 -1.7e308\n")
    with pytest.raises(SpecError, match="covariance 0 is not positive semi-definite"):
        read_lasa_gmm(path)


def test_a_covariance_whose_eigenvalues_overflow_is_refused(tmp_path):
    # was: numpy.linalg.LinAlgError (Eigenvalues did not converge)
    cov = "9e+307 1.0 0.0\n1.0 1.7e+308 1e+308\n0.0 1e+308 -1.7e+308\n"
    with pytest.raises(SpecError, match="covariance 0"):
        read_lasa_gmm(write(tmp_path, "1\n3\n1\n0\n0\n0\n" + cov))


def test_a_valid_mixture_of_large_covariances_still_reads(tmp_path):
    gmm = read_lasa_gmm(write(tmp_path, "1\n2\n1\n0 0\n1e308 0\n0 1.7e308\n"))
    assert np.all(np.isfinite(gmm.covariances)) and gmm.covariances[0, 1, 1] == 1.7e308


def test_a_model_file_name_with_a_nul_is_a_user_error(tmp_path):
    # was: ValueError (embedded null byte)
    with pytest.raises(SpecError, match="cannot read"):
        read_lasa_gmm(tmp_path / "m\x00.txt")


def test_a_device_is_not_read_as_a_model_file():
    # was: read /dev/zero until memory ran out
    if not Path("/dev/zero").exists():
        pytest.skip("no /dev/zero here")
    with pytest.raises(SpecError, match="not a regular file"):
        read_lasa_gmm("/dev/zero")
