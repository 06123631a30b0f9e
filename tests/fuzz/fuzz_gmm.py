"""Fuzz target 2: the LASA GMM model-file parser (``knowledge.gmm.read_lasa_gmm``).

The layout (``../shared/data/README.md``): K, D, the K priors, the means as D rows of K
columns, then K covariance blocks of D rows of D columns. Cases are valid mixtures written
in that layout with free whitespace (``8.000000`` for K, tabs, blank lines), then mutated
as numbers (NaN, inf, 1e308, 1e400, hex, ``1_0``, text), as counts (tokens dropped or added,
K or D changed, truncation) and as text and bytes; and wholly random text.

The property: the file reads as a mixture or raises a user error; a mixture that reads is
what the parser promises (finite numbers, priors >= 0 summing to 1, covariances symmetric
positive semi-definite: checked here independently, scaled so no step overflows).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from hypothesis import strategies as st

from fuzz_common import OK, Target, encoded, mutated_bytes, mutated_text, outcome_of

#: Number spellings that trip a parser.
ODD_NUMBERS = ("nan", "NaN", "-nan", "inf", "-inf", "Infinity", "1e308", "-1e308", "1.7976931348623157e308",
               "1e400", "-1e400", "5e-324", "1e-400", "0x10", "1_0", "0", "-0", "+1", "1.", ".5", "1e",
               "e5", "--1", "1,5", "abc", "", "٣", "１", "1\x00", "9" * 400)

#: Splices of the text layout.
SNIPPETS = ("\n", "\n\n", " ", "\t", "\r\n", "0 ", "1 ", "-1 ", "nan ", "inf ", "1e308 ", "# c\n", "\x00",
            "\ufeff", "8.000000\n", "1e9\n", "0\n", "-3\n", " ".join(["1"] * 5000) + "\n")


def layout(k: int, d: int, priors, means, covs, k_text: str, sep: str) -> str:
    """A mixture as LASA text (``k_text``: how K is written; ``sep``: between numbers)."""
    fmt = lambda row: sep.join(repr(float(x)) for x in row)  # noqa: E731
    lines = [k_text, str(d), "", fmt(priors), ""]
    lines += [fmt(means[:, j]) for j in range(d)]
    for c in range(k):
        lines.append("")
        lines += [fmt(covs[c, r]) for r in range(d)]
    return "\n".join(lines) + "\n"


@st.composite
def extreme_covariances(draw, k: int, d: int) -> np.ndarray:
    """Symmetric blocks of entries near the largest double (sums of two overflow)."""
    entries = st.sampled_from((1.7e308, -1.7e308, 1e308, -1e308, 9e307, 0.0, 1.0))
    covs = np.array([[[draw(entries) for _ in range(d)] for _ in range(d)] for _ in range(k)])
    return np.triu(covs) + np.transpose(np.triu(covs, 1), (0, 2, 1))


@st.composite
def valid_gmm_text(draw) -> str:
    """A mixture in the layout: valid, or with extreme (possibly indefinite) covariances."""
    k, d = draw(st.integers(1, 5)), draw(st.integers(1, 5))
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    scale = draw(st.sampled_from((1.0, 1e-6, 1e6, 1e150, 1e300, 2e307)))
    a = rng.normal(size=(k, d, d))
    with np.errstate(over="ignore"):              # overflows write "inf": a case of its own
        covs = (np.einsum("kij,klj->kil", a, a) + 0.1 * np.eye(d)) * scale
        means = rng.normal(size=(k, d)) * draw(st.sampled_from((1.0, 1e300)))
    if draw(st.integers(0, 3)) == 0:
        covs = draw(extreme_covariances(k, d))
    priors = rng.uniform(0.1, 1.0, k)
    priors /= priors.sum()
    k_text = draw(st.sampled_from((str(k), f"{k:.6f}", f"{k}.0", f"{k}e0", f" {k} ")))
    return layout(k, d, priors, means, covs, k_text, draw(st.sampled_from((" ", "\t", "  ", " \t "))))


@st.composite
def renumbered(draw, text: str) -> str:
    """A few numbers replaced by odd ones (or by extreme values), K or D included."""
    tokens = text.split(" ")
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(tokens) - 1))
        tokens[i] = draw(st.one_of(st.sampled_from(ODD_NUMBERS), st.floats().map(repr),
                                   st.integers(-10, 10 ** 6).map(str)))
    return " ".join(tokens)


@st.composite
def recounted(draw, text: str) -> str:
    """Wrong counts: tokens dropped, doubled, or K/D changed."""
    lines = text.split("\n")
    how = draw(st.sampled_from(("k", "d", "drop", "add")))
    if how in ("k", "d"):
        lines[0 if how == "k" else 1] = str(draw(st.integers(-2, 10 ** 9)))
    elif how == "drop":
        del lines[draw(st.integers(0, len(lines) - 1))]
    else:
        lines.insert(draw(st.integers(0, len(lines))), draw(st.sampled_from(("1", "0 0", "1 2 3"))))
    return "\n".join(lines)


@st.composite
def gmm_case(draw) -> bytes:
    kind = draw(st.sampled_from(("valid", "numbers", "counts", "text", "random")))
    if kind == "random":
        return draw(st.one_of(st.binary(max_size=300),
                              st.text(alphabet="0123456789.-+eE naif\n\t", max_size=300).map(encoded)))
    text = draw(valid_gmm_text())
    if kind == "numbers":
        text = draw(renumbered(text))
    elif kind == "counts":
        text = draw(recounted(text))
    elif kind == "text":
        text = draw(mutated_text(text, SNIPPETS))
    data = encoded(text)
    if draw(st.integers(0, 5)) == 0:
        data = draw(mutated_bytes(data))
    return data


def is_valid_mixture(gmm) -> bool:
    """The parser's promise, checked independently: shapes, finite, priors, covariances
    symmetric and PSD (each scaled to a largest entry of 1, so nothing overflows)."""
    from knowexec.knowledge.gmm import PRIOR_SUM_TOL, PSD_ATOL_PER_DIM, PSD_RTOL, SYM_ATOL, SYM_RTOL

    k, d = gmm.priors.shape[0], gmm.means.shape[1]
    if gmm.means.shape != (k, d) or gmm.covariances.shape != (k, d, d):
        return False
    if not all(np.all(np.isfinite(a)) for a in (gmm.priors, gmm.means, gmm.covariances)):
        return False
    if np.any(gmm.priors < 0) or abs(float(np.sum(gmm.priors / k)) * k - 1.0) > PRIOR_SUM_TOL + 1e-12:
        return False
    for cov in gmm.covariances:                 # the documented tolerances, divided by the scale s
        s = float(np.max(np.abs(cov)))
        if s == 0:
            continue
        c = cov / s
        if np.max(np.abs(c - c.T)) > SYM_ATOL / s + SYM_RTOL + 1e-12:
            return False
        eig = np.linalg.eigvalsh(0.5 * (c + c.T))
        if eig.min() < -(PSD_ATOL_PER_DIM * d / s + PSD_RTOL * np.max(np.abs(eig)) + 1e-12):
            return False
    return True


def check(case: bytes, folder: Path) -> str:
    from knowexec.knowledge.gmm import read_lasa_gmm

    path = folder / "model.txt"
    path.write_bytes(case)
    read: list = []
    result = outcome_of(lambda: read.append(read_lasa_gmm(path)))
    if result == OK:
        assert is_valid_mixture(read[0]), f"accepted an invalid mixture: {read[0]}"
    return result


def describe(case: bytes) -> str:
    return f"{len(case)} bytes: {case[:1500]!r}"


def warm() -> None:
    import knowexec.knowledge.gmm  # noqa: F401


TARGET = Target("gmm", gmm_case(), check, describe, warm)
