"""Benchmark: segmentation of recorded dough-rolling demonstrations against the teacher's
labels (issue 9): the BP-HMM on the twelve recorded variables (the seed's Section 2.2,
through ``fit_bphmm`` with the CLI's defaults), side by side with hmmlearn's GaussianHMM
given the true number of primitives (3) and a GaussianMixture per sample (3 components),
both on the BP-HMM's own preprocessing (block means, per-dimension scaling).

Reported per method: matched accuracy and Hamming distance (one-to-one matching, unmatched
labels are errors), purity (many-to-one: each state read as its most frequent phase), NMI,
segment-boundary precision/recall/F1 within ``--tolerance`` s,
each phase's recall under the matching (is reach, roll, back recovered?), the number of
states used, and the time.

    python benchmarks/segmentation.py [--demos DIR] [--n 3] [--seed 0]
                                      [--iterations N] [--chains C] [--tolerance 0.5]

Without ``--demos`` it records ``--n`` demonstrations of the simulated teacher first
(``knowexec demo record dough_rolling``). Needs the bench extra (hmmlearn).
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from knowexec.knowledge.demos.folder import list_demonstrations, read_demonstration, read_ground_truth
from knowexec.learners.bphmm import BPHMMConfig, fit_bphmm
from knowexec.learners.metrics import boundary_f1, matched_hamming, nmi

PHASES = ("reach", "roll", "back")


def load(root: Path) -> tuple[list[np.ndarray], list[np.ndarray], float]:
    """The twelve channels and the teacher's per-sample phase (0 reach, 1 roll, 2 back)."""
    X, Y, rate = [], [], None
    for folder in list_demonstrations(root):
        d = read_demonstration(folder)
        labels = np.full(d.n_samples, -1)
        for g in read_ground_truth(folder):
            labels[(d.t >= g.t_start) & (d.t < g.t_end)] = PHASES.index(g.phase)
        for i in range(labels.size):            # a sample past the last label: the last phase
            if labels[i] < 0:
                labels[i] = labels[i - 1] if i else 0
        X.append(d.data)
        Y.append(labels)
        rate = d.rate_hz
    if not X:
        raise SystemExit(f"no demonstrations under {root}")
    return X, Y, float(rate)


def preprocess(X: list[np.ndarray], down: int) -> list[np.ndarray]:
    """The BP-HMM's preprocessing (block means of ``down`` samples, pooled scaling)."""
    def block(x):
        nb = -(-x.shape[0] // down)
        pad = nb * down - x.shape[0]
        xp = np.concatenate([x, np.repeat(x[-1:], pad, axis=0)]) if pad else x
        return xp.reshape(nb, down, -1).mean(axis=1)
    B = [block(x) for x in X]
    allx = np.concatenate(B)
    sd = np.where(allx.std(0) > 0, allx.std(0), 1.0)
    return [(b - allx.mean(0)) / sd for b in B]


def upsample(states: list[np.ndarray], down: int, lengths: list[int]) -> list[np.ndarray]:
    return [np.repeat(s, down)[:n] for s, n in zip(states, lengths)]


def score(name: str, Y: list[np.ndarray], S: list[np.ndarray], tol: int, seconds: float) -> dict:
    h, mapping = matched_hamming(Y, S)
    y, s = np.concatenate(Y), np.concatenate(S)
    inverse = {t: e for e, t in mapping.items()}
    recall = {}
    for k, phase in enumerate(PHASES):
        recall[phase] = float(np.mean(s[y == k] == inverse[k])) if k in inverse else 0.0
    p, r, f = boundary_f1(Y, S, tol)
    purity = sum(np.bincount(y[s == e]).max() for e in np.unique(s)) / y.size
    return {"method": name, "accuracy": 1 - h, "hamming": h, "purity": purity, "nmi": nmi(Y, S),
            "P": p, "R": r,
            "F1": f, **recall, "states": int(np.unique(s).size), "time s": seconds}


def _supervised(P: list[np.ndarray], Yd: list[np.ndarray]):
    """A 3-state Gaussian HMM whose emissions and transitions are the labelled phases'."""
    from hmmlearn.hmm import GaussianHMM

    x, y = np.concatenate(P), np.concatenate(Yd)
    m = GaussianHMM(3, covariance_type="full", init_params="", params="")
    m.startprob_ = np.array([1.0, 0.0, 0.0])
    counts = np.full((3, 3), 1e-6)
    for labels in Yd:
        np.add.at(counts, (labels[:-1], labels[1:]), 1.0)
    m.transmat_ = counts / counts.sum(axis=1, keepdims=True)
    m.means_ = np.array([x[y == k].mean(axis=0) for k in range(3)])
    m.covars_ = np.array([np.cov(x[y == k].T) + 1e-6 * np.eye(x.shape[1]) for k in range(3)])
    return m


def _labelled_hmm(P, Y, down: int, lengths: list[int]):
    """The Gaussian-emission HMM's ceiling: the labelled phases' HMM, each demonstration decoded
    (Viterbi) by the model of the others (leave one out); and the model of all of them."""
    Yd = [y[::down][:p.shape[0]] for y, p in zip(Y, P)]
    states = []
    for k in range(len(P)):
        rest = [i for i in range(len(P)) if i != k] or [k]
        states.append(_supervised([P[i] for i in rest], [Yd[i] for i in rest]).predict(P[k]))
    return _supervised(P, Yd), upsample(states, down, lengths)


def parse_overrides(items: list[str]) -> dict:
    """``FIELD=VALUE`` pairs as BPHMMConfig fields, typed like the field's default."""
    out = {}
    for item in items:
        key, _, value = item.partition("=")
        if not hasattr(BPHMMConfig(), key):
            raise SystemExit(f"--set {item}: BPHMMConfig has no field {key!r}")
        default = getattr(BPHMMConfig(), key)
        out[key] = (value == "true" if isinstance(default, bool)
                    else int(value) if isinstance(default, int) else float(value))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--demos", type=Path)
    ap.add_argument("--n", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--iterations", type=int)
    ap.add_argument("--chains", type=int)
    ap.add_argument("--tolerance", type=float, default=0.5, help="boundary tolerance (s)")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="override a BPHMMConfig field (e.g. --set niw_scale=0.5)")
    args = ap.parse_args(argv)
    overrides = parse_overrides(args.set)
    try:
        from hmmlearn.hmm import GaussianHMM
        from sklearn.mixture import GaussianMixture
    except ImportError:
        print("needs the bench extra: pip install -e '.[bench]'", file=sys.stderr)
        return 2
    tmp = None
    root = args.demos
    if root is None:
        tmp = tempfile.TemporaryDirectory(prefix="segmentation-")
        root = Path(tmp.name) / "demos"
        print(f"recording {args.n} demonstrations (seed {args.seed}) ...", flush=True)
        subprocess.run([sys.executable, "-m", "knowexec.executive.cli", "demo", "record", "dough_rolling",
                        "--n", str(args.n), "--out", str(root), "--seed", str(args.seed)], check=True,
                       stdout=subprocess.DEVNULL)
    X, Y, rate = load(root)
    lengths = [x.shape[0] for x in X]
    tol = int(round(args.tolerance * rate))
    options = {}
    if args.iterations:
        options["n_iter"] = args.iterations
    if args.chains:
        options["n_chains"] = args.chains
    cfg = BPHMMConfig(**{**overrides, **options})
    print(f"{len(X)} demonstrations, {sum(lengths)} samples at {rate:g} Hz; BP-HMM {cfg.n_chains} chains x "
          f"{cfg.n_iter} iterations at {rate / cfg.downsample:g} Hz", flush=True)
    rows = []
    t0 = time.perf_counter()
    last = [0.0]

    def say(line: str) -> None:
        if time.perf_counter() - last[0] > 10:
            last[0] = time.perf_counter()
            print("  " + line, flush=True)

    fit = fit_bphmm(X, cfg, seed=args.seed, progress=say)
    rows.append(score(f"BP-HMM (K={fit.n_features})", Y, fit.states, tol, time.perf_counter() - t0))
    P = preprocess(X, cfg.downsample)
    t0 = time.perf_counter()
    hmm = GaussianHMM(3, covariance_type="full", n_iter=200, random_state=args.seed, min_covar=1e-4)
    hmm.fit(np.concatenate(P), [p.shape[0] for p in P])
    S = upsample([hmm.predict(p) for p in P], cfg.downsample, lengths)
    rows.append(score("GaussianHMM K=3", Y, S, tol, time.perf_counter() - t0))
    t0 = time.perf_counter()
    gmm = GaussianMixture(3, covariance_type="full", random_state=args.seed, n_init=3).fit(np.concatenate(P))
    S = upsample([gmm.predict(p) for p in P], cfg.downsample, lengths)
    rows.append(score("GaussianMixture K=3", Y, S, tol, time.perf_counter() - t0))

    sup, S = _labelled_hmm(P, Y, cfg.downsample, lengths)
    rows.append(score("HMM of the labels (LOO)", Y, S, tol, 0.0))
    ll = {"the labelled phases": sup.score(np.concatenate(P), [p.shape[0] for p in P]),
          "GaussianHMM K=3 (EM)": hmm.score(np.concatenate(P), [p.shape[0] for p in P])}

    cols = ["method", "accuracy", "hamming", "purity", "nmi", "P", "R", "F1", *PHASES, "states", "time s"]
    widths = [max(len(c), 22 if c == "method" else 7) for c in cols]
    print()
    print("  ".join(c.ljust(w) for c, w in zip(cols, widths)))
    for r in rows:
        print("  ".join((str(r[c]).ljust(w) if isinstance(r[c], (str, int)) else f"{r[c]:<{w}.3f}")
                        for c, w in zip(cols, widths)))
    print(f"\nboundary F1 within {args.tolerance:g} s ({tol} samples); phase columns: the phase's recall"
          " under the one-to-one matching (0 = no state matched to it); purity: the accuracy when every"
          " state is read as its most frequent phase (many-to-one: over-segmentation is not an error)")
    print("3-state Gaussian HMM log-likelihood of the data (higher is what an unsupervised fit prefers): "
          + ", ".join(f"{k} {v:.1f}" for k, v in ll.items()))
    print(f"BP-HMM: chain {fit.chain} kept (best log p {fit.log_prob:.1f} of {', '.join(f'{v:.1f}' for v in fit.chain_log_probs)}),"
          f" alpha {fit.alpha:.2f}, kappa {fit.kappa:.1f}, gamma {fit.gamma:.2f}")
    y, st = np.concatenate(Y), np.concatenate(fit.states)
    print("BP-HMM features against the phases (share of each feature's samples; its sample count):")
    for k in range(fit.n_features):
        m = st == k
        print(f"  feature {k}: " + "  ".join(f"{ph} {np.mean(y[m] == j):.2f}" for j, ph in enumerate(PHASES))
              + f"  ({int(m.sum())} samples)")
    print("features per demonstration (F):")
    for i, row in enumerate(fit.features.astype(int)):
        print("  " + " ".join(str(v) for v in row))
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
