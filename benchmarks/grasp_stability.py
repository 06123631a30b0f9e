"""Appendix D, Section IV-B on a simulated sweep: the seed's split (one weight of each of the first
three objects, all of the cup and every unstable sample for testing), PCA 57 -> 8, the GMM with m by
BIC, te from the test data's ROC, the one-class SVM (RBF, multi-scale grid search) beside it, the
negatives' three shares (misclassified stable / stiffness adaptation / exploration) and Figure 9's
5-fold ROC band. The same code path as ``knowexec grasp train`` (``executive.grasp_training``,
``executive.grasp_fit``).

    python benchmarks/grasp_stability.py --dataset grasp_training/dataset.npz
    python benchmarks/grasp_stability.py --config shipped --seed 0        # sweep first (~15 min, 2 cores)
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from knowexec.executive import grasp_fit as gf
from knowexec.executive import grasp_training as gt
from knowexec.learners import grasp_stability as gs


def _pct(x: float) -> str:
    return f"{100.0 * x:.2f} %"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", type=Path, default=None, help="a dataset.npz of knowexec grasp train")
    ap.add_argument("--config", choices=("small", "shipped", "seed"), default="shipped")
    ap.add_argument("--trials", type=int, default=None)
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--seed", type=int, default=0, help="the sweep's and the split's seed")
    ap.add_argument("--max-fit", type=int, default=20000, help="GMM training samples (random subset)")
    ap.add_argument("--svm-fit", type=int, default=3000, help="one-class SVM training samples (random subset)")
    ap.add_argument("--svm-val", type=int, default=6000, help="test samples the SVM grid search scores")
    ap.add_argument("--folds", type=int, default=5, help="cross-validation folds of Figure 9's band (0: none)")
    ap.add_argument("--fold-fit", type=int, default=6000, help="stable samples the cross-validation uses")
    ap.add_argument("--bounds", choices=("eq3", "all"), default="eq3")
    ap.add_argument("--plot", type=Path, default=Path("grasp_stability_roc.png"))
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    if args.dataset is not None:
        data = gt.Dataset.load(args.dataset)
    else:
        preset = {"small": gt.small_config, "shipped": gt.shipped_config, "seed": gt.seed_config}[args.config]
        config = gt.with_overrides(preset(args.seed), trials=args.trials, duration=args.duration)
        data = gt.sweep(config, workers=args.workers, cache_dir=gt.default_cache_dir(),
                        progress=lambda m: print(m, file=sys.stderr, flush=True))
    result = gf.train_stability(data, seed=args.seed, bounds=args.bounds, max_fit=args.max_fit)
    model, split = result.model, result.split
    rng = np.random.default_rng(args.seed)
    y_test = data.labels[split.test]

    # the one-class SVM on the same features, its (nu, gamma) by the seed's grid search on test samples
    fit = np.sort(rng.choice(split.train, min(args.svm_fit, split.train.size), replace=False))
    val = np.sort(rng.choice(split.test, min(args.svm_val, split.test.size), replace=False))
    feats = lambda idx: model.features(data.K[idx], data.L[idx], data.S[idx])  # noqa: E731
    t_svm = time.perf_counter()
    svm, nu, gamma, _, _ = gs.select_one_class_svm(feats(fit), feats(val), data.labels[val])
    ok = np.concatenate([svm.decision_function(feats(chunk)) > 0 for chunk in np.array_split(split.test, 20)])
    svm_tpr, svm_fpr = float(ok[y_test == 1].mean()), float(ok[y_test == 0].mean())
    t_svm = time.perf_counter() - t_svm

    band = None
    if args.folds >= 2:
        stable = np.sort(rng.choice(split.train, min(args.fold_fit, split.train.size), replace=False))
        rows = np.concatenate([stable, split.test[y_test == 0]])
        band = gs.cross_validated_roc(data.K[rows], data.L[rows], data.S[rows], data.labels[rows],
                                      folds=args.folds, seed=args.seed)
    c = result.choice
    gs.plot_roc(args.plot, {"GMM, test data": result.roc}, bands=None if band is None else {"GMM 5-fold": band},
                chosen={"GMM te": (c.fpr, c.tpr), "one-class SVM": (svm_fpr, svm_tpr)},
                title=f"Figure 9: ROC, m = {result.m} by BIC")
    seed = gf.SEED_RESULTS
    pos = data.trial_kind == "positive"
    print(f"dataset: {data.trial_kind.size} trials ({int(pos.sum())} positive), {data.n} samples "
          f"({int(data.labels.sum())} stable, {int((data.labels == 0).sum())} unstable)")
    print("test weights: " + "; ".join(f"{o} {', '.join(f'{w * 1e3:.0f}' for w in ws)} g"
                                       for o, ws in split.test_weights.items()))
    print(f"train {split.train.size} stable (GMM fitted to {result.n_fit}, SVM to {fit.size}); test "
          f"{int((y_test == 1).sum())} stable + {int((y_test == 0).sum())} unstable\n")
    a, b = gs.likelihood_bounds(model)
    print(f"m = {result.m} by BIC (seed 16); eq. 3's [a, b] = [{a:.1f}, {b:.1f}] "
          f"(seed [-708.4, -35.30]); te = {c.threshold:.2f}; SVM nu {nu}, gamma {gamma:.3g}\n")
    print("| classifier | TPR | FPR | seed TPR | seed FPR |")
    print("|---|---|---|---|---|")
    print(f"| GMM | {_pct(c.tpr)} | {_pct(c.fpr)} | {_pct(seed['gmm_tpr'])} | {_pct(seed['gmm_fpr'])} |")
    print(f"| one-class SVM | {_pct(svm_tpr)} | {_pct(svm_fpr)} | {_pct(seed['svm_tpr'])} | {_pct(seed['svm_fpr'])} |")
    n = result.negatives
    print("\n| negatives | misclassified stable | stiffness adaptation (eqs. 4-5) | exploration |")
    print("|---|---|---|---|")
    print(f"| here | {_pct(n['misclassified'])} | {_pct(n['stiffness'])} | {_pct(n['exploration'])} |")
    print(f"| seed | {_pct(seed['misclassified'])} | {_pct(seed['stiffness'])} | {_pct(seed['exploration'])} |")
    fall = "-" if result.fall_loglik is None else f"{result.fall_loglik:.1f}"
    print(f"\nfall_loglik {fall} (seed about -130); fit {result.seconds:.0f} s, SVM {t_svm:.0f} s; "
          f"total {time.perf_counter() - t0:.0f} s; wrote {args.plot}")
    if band is not None:
        grid = (0.05, 0.1, 0.15, 0.2, 0.3)
        print("\n5-fold TPR at FPR " + ", ".join(
            f"{g:.2f}: {band.tpr_mean[np.argmin(np.abs(band.fpr - g))]:.2f} +- {band.tpr_std[np.argmin(np.abs(band.fpr - g))]:.2f}"
            for g in grid))
    return 0


if __name__ == "__main__":
    sys.exit(main())
