"""LASA-layout GMM files: read, write, and every kind of parse error."""
from __future__ import annotations

import numpy as np
import pytest

from kb_helpers import tiny_gmm
from knowexec.knowledge.errors import SpecError
from knowexec.knowledge.gmm import read_lasa_gmm, write_lasa_gmm


def test_write_read_round_trip_is_exact(tmp_path):
    g = tiny_gmm(3, 5, seed=1)
    write_lasa_gmm(tmp_path / "m.gmm", g)
    back = read_lasa_gmm(tmp_path / "m.gmm")
    assert back == g and back.n_components == 3 and back.dim == 5


def test_layout_means_are_d_rows_of_k_columns(tmp_path):
    # K=2, D=2: priors, then row x (both components), row y, then two 2x2 blocks
    (tmp_path / "m.txt").write_text("2.000000\n2\n\n0.25 0.75\n\n1 2\n3 4\n\n1 0\n0 1\n\n2 0.5\n0.5 1\n")
    g = read_lasa_gmm(tmp_path / "m.txt")
    assert g.priors.tolist() == [0.25, 0.75]
    assert g.means.tolist() == [[1, 3], [2, 4]]
    assert g.covariances[1].tolist() == [[2, 0.5], [0.5, 1]]


@pytest.mark.parametrize("text, words, line", [
    ("", "too short", 1),
    ("2\n", "too short", 1),
    ("2.5\n2\n", "positive whole number", 1),
    ("1\nx\n", "positive whole number", 2),
    ("1\n1\n1\n0\n", "expected 5 numbers", None),
    ("1\n1\n1\n0\n1\n7\n", "expected 5 numbers", 6),
    ("1\n1\n1\nabc\n1\n", "expected a number, got 'abc'", 4),
    ("2\n1\n0.5 0.6\n0 0\n1\n1\n", "priors sum to 1.1", 3),
    ("2\n1\n-0.5 1.5\n0 0\n1\n1\n", "negative", 3),
    ("1\n2\n1\n0\n0\n1 0.5\n0.4 1\n", "not symmetric", 6),
    ("1\n2\n1\n0\n0\n1 2\n2 1\n", "not positive semi-definite", 6),
    ("1\n1\n1\n0\nnan\n", "finite", 5),
])
def test_parse_errors_name_file_and_problem(tmp_path, text, words, line):
    p = tmp_path / "bad.gmm"
    p.write_text(text)
    with pytest.raises(SpecError) as e:
        read_lasa_gmm(p)
    assert "bad.gmm" in str(e.value) and words in str(e.value)
    assert e.value.line == line


def test_missing_file(tmp_path):
    with pytest.raises(SpecError, match="file not found"):
        read_lasa_gmm(tmp_path / "nope.gmm")


def test_rounding_to_six_decimals_still_parses(tmp_path):
    g = tiny_gmm(4, 8, seed=3)
    rows = [f"{g.n_components:.6f}", str(g.dim), "\t".join(f"{x:.6f}" for x in g.priors)]
    rows += ["\t".join(f"{x:.6f}" for x in g.means[:, j]) for j in range(g.dim)]
    rows += ["\t".join(f"{x:.6f}" for x in r) for c in g.covariances for r in c]
    (tmp_path / "r.gmm").write_text("\n".join(rows))
    back = read_lasa_gmm(tmp_path / "r.gmm")
    assert np.allclose(back.covariances, g.covariances, atol=1e-6)
