"""The learned grasp-stability estimator of Appendix D, Section II (issue 11, item 4).

A grasp is ``X = (K, L, S)``: the grasp stiffness K (3) and rest lengths L (3) of the
object-level impedance controller and the tactile reading S (57 = 3 fingertips x 19).

* Normalisation: "all the data are normalized to zero mean with range [-1, 1]": each
  column minus its training mean, divided by its largest absolute deviation (so the
  training data lie in [-1, 1]); first on the 57 raw channels, then on X after the PCA.
* PCA (scikit-learn) of the 57 normalised channels to ``n_pca`` = 8: X has 3 + 3 + 8 = 14
  dimensions.
* One-class: the GMM (eq. 1-2) is fitted on the stable examples only, the number of
  components by BIC (``learners.gmm.bic_scores``, scikit-learn's ``GaussianMixture``).
* Stable iff ``log p(X | Omega) > te`` (eq. 1, log-likelihood as the seed uses it), with
  ``te`` chosen on the ROC among thresholds in ``[a, b]`` of eq. 3:
  ``log Lik_2sigma(i) = -d/2 log(2 pi) - 1/2 log|Sigma_i| - 2``, a = min_i, b = max_i.
  Rule: the largest TPR - FPR (Youden), or with ``max_fpr`` the largest TPR whose FPR is
  at most ``max_fpr`` (the seed: "false positives should be avoided at all costs").
* Comparison: scikit-learn's ``OneClassSVM`` (RBF kernel; nu = 0.1, gamma = "scale" by
  default), scored by its ``decision_function`` (stable iff > 0).
* The gate of eq. 4-5 (``f_i = 1/2 (q - mu_q,i)^T Sigma_q,i^-1 (q - mu_q,i)``, q = (L, S),
  the seed's factor 1/2 kept; likely enough iff some f_i < 2) and GMR of K given (L, S)
  (eq. 6, ``learners.gmr.GMR``).
* Files: the GMM in the LASA text layout (``knowledge.gmm.write_lasa_gmm``, exact doubles)
  plus ``stability.json`` (normalisations, PCA, threshold, and ``fall_loglik``: the
  log-likelihood at which held objects start to fall, measured on negative trials by
  ``executive.grasp_training``; None when not measured).

A note on eq. 3: under a fitted component the squared Mahalanobis distance of its samples
averages d = 14 (EM), so a sample's log-density is about ``log Lik_2sigma(i) + log pi_i - 5``;
thresholds in [a, b] therefore reject most samples of the broadest component. The interval
works when, as in the seed (a = -708.4, b = -35.3), the components' volumes differ widely
and the broad ones carry few examples.
"""
from __future__ import annotations

import dataclasses
import json
import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from knowexec.knowledge.gmm import GaussianMixtureFile, read_lasa_gmm, write_lasa_gmm
from knowexec.learners.gmm import FitError, bic_scores
from knowexec.learners.gmr import GMR

#: Tactile channels per fingertip (BioTac electrodes) and fingertips of the grasp.
CHANNELS_PER_FINGERTIP = 19
N_FINGERTIPS = 3
#: Eq. 4-5: a query is likely enough if f_i < GATE_DISTANCE for some component.
GATE_DISTANCE = 2.0
GMM_FILE, META_FILE = "gmm.txt", "stability.json"
FORMAT = "knowexec.grasp_stability/1"


class StabilityError(FitError):
    """Grasp data or model files the estimator cannot use (names what and the fix)."""


@dataclass(frozen=True)
class Normaliser:
    """Zero mean, range [-1, 1] on the data it was fitted to: ``(x - mean) / scale``."""

    mean: np.ndarray
    scale: np.ndarray

    @staticmethod
    def fit(x: np.ndarray) -> Normaliser:
        mean = x.mean(axis=0)
        scale = np.abs(x - mean).max(axis=0)
        scale = np.where(scale > 0.0, scale, 1.0)          # a constant column stays at 0
        return Normaliser(mean, scale)

    def apply(self, x: np.ndarray) -> np.ndarray:
        return (x - self.mean) / self.scale

    def invert(self, z: np.ndarray) -> np.ndarray:
        return z * self.scale + self.mean


@dataclass(frozen=True)
class StabilityModel:
    """The fitted estimator: tactile normalisation and PCA, X normalisation, the GMM over
    the normalised X = (K, L, S_pca) and the threshold ``te`` (log-likelihood; None until
    ``choose_threshold`` / ``with_threshold``)."""

    tactile_norm: Normaliser            # the 57 raw channels
    pca_mean: np.ndarray                # (57,)
    pca_components: np.ndarray          # (n_pca, 57)
    x_norm: Normaliser                  # the (6 + n_pca) columns of X
    gmm: GaussianMixtureFile
    threshold: float | None = None
    fall_loglik: float | None = None     # log p(X | Omega) at which held objects start to fall (the seed's -130)

    @property
    def n_pca(self) -> int:
        return int(self.pca_components.shape[0])

    @property
    def dim(self) -> int:
        return self.gmm.dim

    def with_threshold(self, te: float) -> StabilityModel:
        return dataclasses.replace(self, threshold=float(te))

    def tactile_features(self, S: np.ndarray) -> np.ndarray:
        """The raw readings S (N, 57) as their first ``n_pca`` principal components."""
        s = _rows(S, N_FINGERTIPS * CHANNELS_PER_FINGERTIP, "S")
        return (self.tactile_norm.apply(s) - self.pca_mean) @ self.pca_components.T

    def features(self, K: np.ndarray, L: np.ndarray, S: np.ndarray) -> np.ndarray:
        """The normalised X = (K, L, S_pca) (N, 6 + n_pca) of raw K (N, 3), L (N, 3), S (N, 57)."""
        k, ll = _rows(K, N_FINGERTIPS, "K"), _rows(L, N_FINGERTIPS, "L")
        s = self.tactile_features(S)
        if not k.shape[0] == ll.shape[0] == s.shape[0]:
            raise StabilityError(f"K, L, S have {k.shape[0]}, {ll.shape[0]}, {s.shape[0]} rows; "
                                 "give one row per grasp in each")
        return self.x_norm.apply(np.hstack([k, ll, s]))

    def log_likelihood(self, X: np.ndarray) -> np.ndarray:
        """log p(X | Omega) (eq. 1) of normalised features X (N, d)."""
        return _log_mixture(self.gmm, _rows(X, self.dim, "X"))

    def is_stable(self, X: np.ndarray) -> np.ndarray:
        """log p(X | Omega) > te (eq. 1 with the log-likelihood threshold)."""
        if self.threshold is None:
            raise StabilityError("the model has no threshold te yet: call choose_threshold on "
                                 "validation data, then model.with_threshold(choice.threshold)")
        return self.log_likelihood(X) > self.threshold


@dataclass(frozen=True)
class RocCurve:
    """TPR and FPR of the rule ``score > t`` for each threshold t (ascending)."""

    thresholds: np.ndarray
    tpr: np.ndarray
    fpr: np.ndarray


@dataclass(frozen=True)
class ThresholdChoice:
    threshold: float
    tpr: float
    fpr: float
    bounds: tuple[float, float]
    roc: RocCurve
    rule: str


# ----------------------------------------------------------------------------- helpers
def _rows(x: np.ndarray, width: int, what: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim == 1 and a.shape[0] == width:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != width:
        raise StabilityError(f"{what} must be an (N, {width}) array, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        bad = int(np.argmax(~np.all(np.isfinite(a), axis=1)))
        raise StabilityError(f"{what} row {bad} is not finite; drop or repair that sample")
    return a


def _log_gaussians(x: np.ndarray, means: np.ndarray, covs: np.ndarray) -> np.ndarray:
    """log N(x | mu_i, Sigma_i) for every row and component: (N, m)."""
    d = means.shape[1]
    chol = np.linalg.cholesky(covs)
    out = np.empty((x.shape[0], means.shape[0]))
    from scipy.linalg import solve_triangular
    for i in range(means.shape[0]):
        z = solve_triangular(chol[i], (x - means[i]).T, lower=True)
        out[:, i] = (-0.5 * d * math.log(2.0 * math.pi) - np.log(np.diag(chol[i])).sum()
                     - 0.5 * np.einsum("dn,dn->n", z, z))
    return out


def _log_mixture(gmm: GaussianMixtureFile, x: np.ndarray) -> np.ndarray:
    from scipy.special import logsumexp
    with np.errstate(divide="ignore"):
        log_pi = np.log(gmm.priors)
    return logsumexp(_log_gaussians(x, gmm.means, gmm.covariances) + log_pi, axis=1)


# ----------------------------------------------------------------------------- fitting
def fit_stability(K: np.ndarray, L: np.ndarray, S: np.ndarray, labels: np.ndarray | None = None, *,
                  n_pca: int = 8, max_components: int = 16, seed: int = 0,
                  reg_covar: float = 1e-6) -> StabilityModel:
    """The estimator of the stable grasps among (K, L, S) (N rows; ``labels`` 1 = stable,
    0 = unstable, None = all stable). Normalisations and PCA are fitted on the stable rows,
    the GMM over their normalised X with m = 1..max_components by BIC. Same seed, same model."""
    from sklearn.decomposition import PCA

    k, ll = _rows(K, N_FINGERTIPS, "K"), _rows(L, N_FINGERTIPS, "L")
    s = _rows(S, N_FINGERTIPS * CHANNELS_PER_FINGERTIP, "S")
    if not k.shape[0] == ll.shape[0] == s.shape[0]:
        raise StabilityError(f"K, L, S have {k.shape[0]}, {ll.shape[0]}, {s.shape[0]} rows; "
                             "give one row per grasp in each")
    if labels is not None:
        y = np.asarray(labels).reshape(-1)
        if y.shape[0] != k.shape[0] or not np.all(np.isin(y, (0, 1))):
            raise StabilityError(f"labels must be {k.shape[0]} values of 0 (unstable) or 1 (stable)")
        keep = y == 1
        k, ll, s = k[keep], ll[keep], s[keep]
    if not 1 <= n_pca <= s.shape[1]:
        raise StabilityError(f"n_pca must be in 1..{s.shape[1]}, got {n_pca}")
    if s.shape[0] < 2 * (n_pca + 6):
        raise StabilityError(f"{s.shape[0]} stable example(s); the fit needs at least {2 * (n_pca + 6)}")
    t_norm = Normaliser.fit(s)
    pca = PCA(n_components=n_pca, svd_solver="full", random_state=seed).fit(t_norm.apply(s))
    s_pca = (t_norm.apply(s) - pca.mean_) @ pca.components_.T
    x_raw = np.hstack([k, ll, s_pca])
    x_norm = Normaliser.fit(x_raw)
    x = x_norm.apply(x_raw)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        scores = bic_scores(x, max_components=max_components, seed=seed, reg_covar=reg_covar)
    gmm = min(scores, key=lambda sc: (sc[1], sc[0]))[2]
    return StabilityModel(t_norm, np.array(pca.mean_, dtype=float),
                          np.array(pca.components_, dtype=float), x_norm, gmm)


def likelihood_bounds(model: StabilityModel) -> tuple[float, float]:
    """(a, b) of eq. 3 in log-likelihood: min and max over the components of
    log Lik_2sigma(i) = -d/2 log(2 pi) - 1/2 log|Sigma_i| - 2."""
    d = model.dim
    _, logdet = np.linalg.slogdet(model.gmm.covariances)
    lik = -0.5 * d * math.log(2.0 * math.pi) - 0.5 * logdet - 2.0   # eq. 3
    return float(lik.min()), float(lik.max())


def roc_curve_points(scores: np.ndarray, labels: np.ndarray,
                     thresholds: np.ndarray | None = None) -> RocCurve:
    """TPR and FPR of ``score > t`` (labels 1 = stable is the positive class) for each t
    (default: every distinct score). Needs both classes."""
    sc = np.asarray(scores, dtype=float).reshape(-1)
    y = np.asarray(labels).reshape(-1)
    if sc.shape != y.shape or not np.all(np.isin(y, (0, 1))):
        raise StabilityError("scores and labels must have the same length; labels 0 or 1")
    pos, neg = np.sort(sc[y == 1]), np.sort(sc[y == 0])
    if pos.size == 0 or neg.size == 0:
        raise StabilityError("the ROC needs stable (1) and unstable (0) examples")
    t = np.unique(sc) if thresholds is None else np.sort(np.asarray(thresholds, dtype=float).reshape(-1))
    tpr = 1.0 - np.searchsorted(pos, t, side="right") / pos.size
    fpr = 1.0 - np.searchsorted(neg, t, side="right") / neg.size
    return RocCurve(t, tpr, fpr)


def choose_threshold(model: StabilityModel, X_val: np.ndarray, y_val: np.ndarray, *,
                     bounds: tuple[float, float] | None = None,
                     max_fpr: float | None = None) -> ThresholdChoice:
    """The ROC of log p(X | Omega) > te over te in ``bounds`` (default: [a, b] of eq. 3;
    the candidates are a, b and every validation log-likelihood between) and its choice:
    the largest TPR - FPR, or with ``max_fpr`` the largest TPR with FPR <= max_fpr (ties:
    the higher te)."""
    a, b = likelihood_bounds(model) if bounds is None else (float(bounds[0]), float(bounds[1]))
    if not a <= b:
        raise StabilityError(f"bounds must be (a, b) with a <= b, got ({a}, {b})")
    ll = model.log_likelihood(X_val)
    cand = np.concatenate([[a, b], ll[(ll > a) & (ll < b)]])
    roc = roc_curve_points(ll, y_val, cand)
    if max_fpr is None:
        gain, rule = roc.tpr - roc.fpr, "max TPR - FPR"
    else:
        gain = np.where(roc.fpr <= max_fpr, roc.tpr, -np.inf)
        rule = f"max TPR with FPR <= {max_fpr}"
        if not np.isfinite(gain).any():
            raise StabilityError(f"no threshold in [{a}, {b}] keeps FPR <= {max_fpr}; raise max_fpr")
    best = int(np.flatnonzero(gain == gain.max())[-1])        # ascending: last = highest te
    return ThresholdChoice(float(roc.thresholds[best]), float(roc.tpr[best]), float(roc.fpr[best]),
                           (a, b), roc, rule)


def fit_one_class_svm(X_stable: np.ndarray, *, nu: float = 0.1, gamma: float | str = "scale") -> object:
    """scikit-learn's ``OneClassSVM`` (RBF kernel) on normalised stable features; score with
    ``decision_function`` (stable iff > 0). Deterministic (libsvm, no random state)."""
    from sklearn.svm import OneClassSVM
    if not 0.0 < nu <= 1.0:
        raise StabilityError(f"nu must be in (0, 1], got {nu}")
    x = _rows(X_stable, np.asarray(X_stable).shape[-1], "X_stable")
    return OneClassSVM(kernel="rbf", nu=nu, gamma=gamma).fit(x)


def select_one_class_svm(X_stable: np.ndarray, X_val: np.ndarray, y_val: np.ndarray, *,
                         nus: tuple[float, ...] = (0.01, 0.05, 0.1, 0.2),
                         gammas: tuple[float, ...] | None = None) -> tuple[object, float, float, float, float]:
    """The seed's "multi-scale grid search" of the one-class SVM: every (nu, gamma) of the
    grid (gammas default: 4^-3 .. 4^2 times scikit-learn's "scale", 1 / (d var X)), the
    one of the largest validation TPR - FPR wins (ties: the first). Returns (svm, nu,
    gamma, TPR, FPR)."""
    x = np.asarray(X_stable, dtype=float)
    y = np.asarray(y_val).reshape(-1)
    if gammas is None:
        base = 1.0 / (x.shape[1] * x.var())
        gammas = tuple(base * 4.0 ** e for e in range(-3, 3))
    best = None
    for nu in nus:
        for gamma in gammas:
            svm = fit_one_class_svm(x, nu=nu, gamma=gamma)
            ok = svm.decision_function(X_val) > 0
            tpr, fpr = float(ok[y == 1].mean()), float(ok[y == 0].mean())
            if best is None or tpr - fpr > best[3] - best[4]:
                best = (svm, float(nu), float(gamma), tpr, fpr)
    return best


@dataclass(frozen=True)
class RocBand:
    """Figure 9's band: the mean and standard deviation over cross-validation folds of the
    TPR at each FPR of a common grid."""

    fpr: np.ndarray
    tpr_mean: np.ndarray
    tpr_std: np.ndarray


def cross_validated_roc(K: np.ndarray, L: np.ndarray, S: np.ndarray, labels: np.ndarray, *,
                        folds: int = 5, n_points: int = 101, seed: int = 0, **fit_kw) -> RocBand:
    """The GMM's ROC (log-likelihood score) over ``folds``-fold cross-validation of the
    stable examples (the seed's 5 folds): each fold is fitted on the other stable folds and
    scored on its own stable rows and all unstable rows; each fold's TPR is taken at the FPR
    grid (the best TPR with FPR <= grid value, a step ROC)."""
    y = np.asarray(labels).reshape(-1)
    k, ll = _rows(K, N_FINGERTIPS, "K"), _rows(L, N_FINGERTIPS, "L")
    s = _rows(S, N_FINGERTIPS * CHANNELS_PER_FINGERTIP, "S")
    if folds < 2:
        raise StabilityError(f"folds must be >= 2, got {folds}")
    stable, unstable = np.flatnonzero(y == 1), np.flatnonzero(y == 0)
    if unstable.size == 0 or stable.size < folds:
        raise StabilityError("cross-validation needs unstable examples and >= folds stable ones")
    parts = np.array_split(np.random.default_rng(seed).permutation(stable), folds)
    grid = np.linspace(0.0, 1.0, n_points)
    curves = []
    for f, test in enumerate(parts):
        train = np.setdiff1d(stable, test)
        model = fit_stability(k[train], ll[train], s[train], seed=seed + f, **fit_kw)
        rows = np.concatenate([test, unstable])
        roc = roc_curve_points(model.log_likelihood(model.features(k[rows], ll[rows], s[rows])), y[rows])
        ok = roc.fpr[None, :] <= grid[:, None] + 1e-12
        curves.append(np.where(ok, roc.tpr[None, :], 0.0).max(axis=1))
    c = np.array(curves)
    return RocBand(grid, c.mean(axis=0), c.std(axis=0))


# ----------------------------------------------------------------------------- adaptation
def _query_dims(model: StabilityModel) -> np.ndarray:
    return np.arange(N_FINGERTIPS, model.dim)                 # q = (L, S): all but K


def mahalanobis_to_components(model: StabilityModel, X: np.ndarray) -> np.ndarray:
    """f_i(q, Omega) (eq. 4-5) of each query to each component, (N, m). X is either the
    normalised features (N, d) (K ignored) or the queries q = (L, S_pca) (N, d - 3)."""
    x = np.asarray(X, dtype=float)
    q_dims = _query_dims(model)
    q = _rows(x, model.dim, "X")[:, q_dims] if x.shape[-1] == model.dim else _rows(x, q_dims.size, "q")
    mu = model.gmm.means[:, q_dims]
    cov = model.gmm.covariances[:, q_dims[:, None], q_dims[None, :]]
    diff = q[:, None, :] - mu[None]                                           # (N, m, dq)
    sol = np.linalg.solve(cov[None], diff[..., None])[..., 0]
    return 0.5 * np.einsum("nmd,nmd->nm", diff, sol)                          # eq. 4


def likely_enough(model: StabilityModel, X: np.ndarray) -> np.ndarray:
    """The gate: some f_i < 2 (stiffness adaptation), else local exploration."""
    return (mahalanobis_to_components(model, X) < GATE_DISTANCE).any(axis=1)


def predict_stiffness(model: StabilityModel, L: np.ndarray, S: np.ndarray) -> np.ndarray:
    """E{p(K | L, S, Omega)} (eq. 6) in raw stiffness units, (N, 3), of raw L (N, 3), S (N, 57)."""
    ll = _rows(L, N_FINGERTIPS, "L")
    s = model.tactile_features(S)
    x = model.x_norm.apply(np.hstack([np.zeros_like(ll), ll, s]))
    gmr = GMR(model.gmm, _query_dims(model).tolist(), list(range(N_FINGERTIPS)))
    k_norm = gmr.predict(x[:, _query_dims(model)])
    return k_norm * model.x_norm.scale[:N_FINGERTIPS] + model.x_norm.mean[:N_FINGERTIPS]


# ----------------------------------------------------------------------------- files
def save(model: StabilityModel, directory: str | Path) -> Path:
    """``directory/gmm.txt`` (LASA layout, exact doubles) and ``directory/stability.json``."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    write_lasa_gmm(d / GMM_FILE, model.gmm)
    meta = {"format": FORMAT, "gmm": GMM_FILE, "dims": ["K1", "K2", "K3", "L1", "L2", "L3"]
            + [f"S_pca{i + 1}" for i in range(model.n_pca)],
            "tactile_mean": model.tactile_norm.mean.tolist(), "tactile_scale": model.tactile_norm.scale.tolist(),
            "pca_mean": model.pca_mean.tolist(), "pca_components": model.pca_components.tolist(),
            "x_mean": model.x_norm.mean.tolist(), "x_scale": model.x_norm.scale.tolist(),
            "threshold": model.threshold, "fall_loglik": model.fall_loglik}
    (d / META_FILE).write_text(json.dumps(meta, indent=1))      # json writes repr: exact doubles
    return d


def load(directory: str | Path) -> StabilityModel:
    """The model ``save`` wrote to ``directory``."""
    d = Path(directory)
    try:
        meta = json.loads((d / META_FILE).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise StabilityError(f"{d / META_FILE}: cannot read the model ({exc}); save it with "
                             "grasp_stability.save") from None
    if meta.get("format") != FORMAT:
        raise StabilityError(f"{d / META_FILE}: format {meta.get('format')!r}, expected {FORMAT!r}")
    arr = {k: np.asarray(meta[k], dtype=float) for k in
           ("tactile_mean", "tactile_scale", "pca_mean", "pca_components", "x_mean", "x_scale")}
    gmm = read_lasa_gmm(d / meta["gmm"])
    if gmm.dim != arr["x_mean"].shape[0] or arr["pca_components"].shape[0] + 6 != gmm.dim:
        raise StabilityError(f"{d}: the GMM has {gmm.dim} dimensions, stability.json describes "
                             f"{arr['x_mean'].shape[0]}; save the pair again")
    te, fall = meta.get("threshold"), meta.get("fall_loglik")
    return StabilityModel(Normaliser(arr["tactile_mean"], arr["tactile_scale"]), arr["pca_mean"],
                          arr["pca_components"], Normaliser(arr["x_mean"], arr["x_scale"]), gmm,
                          None if te is None else float(te), None if fall is None else float(fall))


# ----------------------------------------------------------------------------- plot
def plot_roc(path: str | Path, curves: dict[str, RocCurve], *,
             chosen: dict[str, tuple[float, float]] | None = None,
             bands: dict[str, RocBand] | None = None, title: str = "ROC") -> Path:
    """Figure 9: TPR against FPR per named curve, cross-validation bands (mean +- std) and
    the chosen operating points marked (``chosen``: name -> (fpr, tpr)). Matplotlib, Agg."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    for name, roc in curves.items():
        order = np.lexsort((roc.tpr, roc.fpr))
        ax.plot(roc.fpr[order], roc.tpr[order], label=name)
    for name, band in (bands or {}).items():
        line, = ax.plot(band.fpr, band.tpr_mean, "--", label=f"{name} (mean of folds)")
        ax.fill_between(band.fpr, np.clip(band.tpr_mean - band.tpr_std, 0, 1),
                        np.clip(band.tpr_mean + band.tpr_std, 0, 1), color=line.get_color(), alpha=0.25)
    for name, (fpr, tpr) in (chosen or {}).items():
        ax.plot([fpr], [tpr], "o", label=f"{name}: TPR {tpr:.1%}, FPR {fpr:.1%}")
    ax.plot([0, 1], [0, 1], ":", color="grey", lw=0.8)
    ax.set(xlim=(0, 1), ylim=(0, 1.02), xlabel="false positive rate", ylabel="true positive rate", title=title)
    ax.legend(loc="lower right", fontsize=7)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
