"""Section IV-B of Appendix D on a sweep's dataset (``executive.grasp_training``): the seed's
split, the GMM fitted with m by BIC, te from the test data's ROC, the negatives' shares, the
log-likelihood at which objects began to fall, and the report ``knowexec grasp train`` and
``benchmarks/grasp_stability.py`` print.

Measured on the shipped sweep (80 trials, 22,886 samples): on the seed's split the GMM (m = 16
by BIC) has TPR 21 % / FPR 16 % (te over all log-likelihoods; eq. 3's [a, b] = [16.5, 25.5]
admits no useful te); in 5-fold cross-validation on the training weights TPR 99 % at FPR 5 %:
the held-out cup (its own planned grasp) scores 0.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .grasp_training import Dataset, TrainingError, records_by_trial

#: Section IV-B: the first three objects give one weight each to the test set; the cup all of its.
ALL_TEST_OBJECTS = ("cup",)
SEED_RESULTS = {"gmm_tpr": 0.8227, "gmm_fpr": 0.1501, "svm_tpr": 0.8466, "svm_fpr": 0.2972,
                "misclassified": 0.0870, "stiffness": 0.3370, "exploration": 0.5760, "fall_loglik": -130.0}


@dataclass(frozen=True)
class Split:
    """Sample indices: ``train`` the stable samples of positive trials at the training weights;
    ``test`` the stable samples of positive trials at the test weights and every unstable sample
    (the seed: "all the negative datapoints are also used for testing"). The stable samples of
    negative trials (before their slip) are in neither. ``test_weights``: object -> weights."""

    train: np.ndarray
    test: np.ndarray
    test_weights: dict


def seed_split(data: Dataset, seed: int = 0, require_train: bool = True) -> Split:
    """Section IV-B's split: for each object but the cup one weight drawn at random is test data;
    the cup is all test data; all unstable samples are test data."""
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x5917]))
    obj, weight = data.sample_object(), data.sample_weight()
    test_cell = np.zeros(data.n, dtype=bool)
    chosen: dict[str, list[float]] = {}
    for name in sorted(set(data.trial_object.tolist()), key=lambda o: list(data.trial_object).index(o)):
        ws = sorted(set(data.trial_weight[data.trial_object == name].tolist()))
        pick = ws if name in ALL_TEST_OBJECTS else [ws[int(rng.integers(len(ws)))]]
        chosen[name] = pick
        test_cell |= (obj == name) & np.isin(weight, pick)
    positive_trial = data.sample_kind() == "positive"
    stable = data.labels == 1
    train = np.flatnonzero(stable & positive_trial & ~test_cell)
    test = np.flatnonzero((stable & positive_trial & test_cell) | ~stable)
    if train.size == 0 and require_train:
        raise TrainingError("the split left no training data: the sweep needs some object other than the cup "
                            "with two or more weights (or fit on all of it: --fit-on all)")
    return Split(train, test, chosen)


@dataclass(frozen=True)
class TrainingResult:
    """The fitted, thresholded model and how it did on the split's test data."""

    model: Any                    # learners.grasp_stability.StabilityModel, with threshold and fall_loglik
    choice: Any                   # its ThresholdChoice (te, TPR, FPR on the test data, eq. 3's bounds)
    split: Split
    m: int                        # components chosen by BIC
    negatives: dict               # shares of the test's unstable samples: misclassified, stiffness, exploration
    fall_loglik: float | None
    n_fit: int                    # training samples the GMM was fitted to (a random subset if capped)
    roc: Any                      # the test data's whole ROC (every log-likelihood a threshold)
    test_loglik: np.ndarray       # log p(X | Omega) of the split's test samples
    seconds: float


def _subset(idx: np.ndarray, cap: int | None, rng: np.random.Generator) -> np.ndarray:
    return idx if cap is None or idx.size <= cap else np.sort(rng.choice(idx, cap, replace=False))


def fall_log_likelihood(model: Any, data: Dataset) -> float | None:
    """The log-likelihood at which objects start to fall (the seed's "-130"): the median over
    the negative trials of log p(X | Omega) at their first unstable sample. None without any."""
    at = []
    for row, idx in records_by_trial(data):
        if data.trial_kind[row] != "negative":
            continue
        bad = idx[data.labels[idx] == 0]
        if bad.size:
            i = bad[np.argmin(data.t[bad])]
            at.append(i)
    if not at:
        return None
    at = np.array(at)
    return float(np.median(model.log_likelihood(model.features(data.K[at], data.L[at], data.S[at]))))


def train_stability(data: Dataset, *, seed: int = 0, max_components: int = 16, bounds: str = "eq3",
                    max_fpr: float | None = None, max_fit: int | None = 20_000, fit_on: str = "split") -> TrainingResult:
    """Section IV-B on a sweep's dataset: the seed's split, the GMM fitted on the training
    samples (at most ``max_fit`` of them, drawn at random) with m by BIC, te chosen on the test
    data's ROC (``bounds`` "eq3": within eq. 3's [a, b]; "all": any log-likelihood), the
    negatives' shares (misclassified stable / likely enough for stiffness adaptation, eqs. 4-5 /
    exploration) and ``fall_loglik`` kept in the model. ``fit_on`` "all": the GMM is fitted on
    every stable sample of the positive trials (the model to deploy on other objects); te is
    still chosen on the split's test data, which then overlaps the fit (an optimistic ROC)."""
    from knowexec.learners import grasp_stability as gs

    t0 = time.perf_counter()
    if bounds not in ("eq3", "all"):
        raise TrainingError(f"bounds must be 'eq3' or 'all', got {bounds!r}")
    if fit_on not in ("split", "all"):
        raise TrainingError(f"fit_on must be 'split' or 'all', got {fit_on!r}")
    split = seed_split(data, seed, require_train=fit_on == "split")
    rng = np.random.default_rng(seed)
    pool = split.train if fit_on == "split" else np.flatnonzero((data.labels == 1)
                                                                 & (data.sample_kind() == "positive"))
    fit = _subset(pool, max_fit, rng)
    model = gs.fit_stability(data.K[fit], data.L[fit], data.S[fit], max_components=max_components, seed=seed)
    test = split.test
    X = model.features(data.K[test], data.L[test], data.S[test])
    y = data.labels[test]
    if not (y == 1).any() or not (y == 0).any():
        raise TrainingError("the test data needs stable and unstable samples: run negative trials "
                            "(negatives > 0) and more than one weight")
    ll = model.log_likelihood(X)
    chosen_bounds = None if bounds == "eq3" else (float(ll.min()) - 1.0, float(ll.max()) + 1.0)
    choice = gs.choose_threshold(model, X, y, bounds=chosen_bounds, max_fpr=max_fpr)
    model = model.with_threshold(choice.threshold)
    neg = X[y == 0]
    stable = model.is_stable(neg)
    gate = gs.likely_enough(model, neg)
    shares = {"misclassified": float(stable.mean()), "stiffness": float((~stable & gate).mean()),
              "exploration": float((~stable & ~gate).mean())}
    fall = fall_log_likelihood(model, data)
    model = replace(model, fall_loglik=fall)
    return TrainingResult(model, choice, split, model.gmm.n_components, shares, fall, int(fit.size),
                          gs.roc_curve_points(ll, y), ll, time.perf_counter() - t0)


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100.0 * x:.2f} %"


def report_lines(data: Dataset, result: TrainingResult) -> list[str]:
    """The printed report of ``knowexec grasp train`` (markdown tables)."""
    pos = data.trial_kind == "positive"
    slipped = np.isfinite(data.trial_slip)
    kmin = data.info.get("minimal_stiffness", {})
    out = [f"dataset: {data.trial_kind.size} trials ({int(pos.sum())} positive, {int((~pos).sum())} negative), "
           f"{data.n} samples: {int(data.labels.sum())} stable, {int((data.labels == 0).sum())} unstable; "
           f"{int((pos & slipped).sum())} positive trial(s) slipped, {int((~pos & slipped).sum())} of "
           f"{int((~pos).sum())} negative trials did",
           "minimal stiffness (N/m): " + ", ".join(f"{k.split('@')[0]} {float(k.split('@')[1]) * 1e3:.0f} g "
                                                    f"{'-' if v is None else f'{v:.0f}'}" for k, v in kmin.items())]
    sp = result.split
    y = data.labels[sp.test]
    out.append("split: test weights " + "; ".join(f"{o} {', '.join(f'{w * 1e3:.0f}' for w in ws)} g"
                                                  for o, ws in sp.test_weights.items())
               + f"; train {sp.train.size} stable samples (GMM fitted to {result.n_fit}), test "
               f"{int((y == 1).sum())} stable + {int((y == 0).sum())} unstable")
    from knowexec.learners.grasp_stability import likelihood_bounds

    c = result.choice
    a, b = likelihood_bounds(result.model)
    within = "within eq. 3's [a, b]" if c.bounds == (a, b) else "over every test log-likelihood"
    out += [f"GMM: m = {result.m} by BIC; eq. 3's [a, b] = [{a:.1f}, {b:.1f}] (seed [-708.4, -35.30]); "
            f"te = {c.threshold:.2f} ({c.rule}, {within})", "",
            "| | TPR | FPR |", "|---|---|---|",
            f"| GMM (here) | {_pct(c.tpr)} | {_pct(c.fpr)} |",
            f"| GMM (seed) | {_pct(SEED_RESULTS['gmm_tpr'])} | {_pct(SEED_RESULTS['gmm_fpr'])} |", "",
            "| negatives | misclassified stable | stiffness adaptation | exploration |", "|---|---|---|---|",
            f"| here | {_pct(result.negatives['misclassified'])} | {_pct(result.negatives['stiffness'])} | "
            f"{_pct(result.negatives['exploration'])} |",
            f"| seed | {_pct(SEED_RESULTS['misclassified'])} | {_pct(SEED_RESULTS['stiffness'])} | "
            f"{_pct(SEED_RESULTS['exploration'])} |", "",
            "fall_loglik (median log-likelihood at a negative trial's slip): "
            + ("-" if result.fall_loglik is None else f"{result.fall_loglik:.1f}") + " (seed: about -130)"]
    return out
