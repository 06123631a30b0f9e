"""The grasp-stability estimator of Appendix D, Section II (learners.grasp_stability).

Synthetic grasps (no simulation sweep yet): 4 objects x 5 weights of Table I, three
fingertips with friction mu = 0.5 and a 1 cm indentation. A grasp is stable when the
normal forces f_j = K_j * depth hold the weight: stable grasps take K = 1.3 K_min (the
friction-cone minimum) ramped by up to 25% (as the seed's data collection); unstable
ones have K = 0.2-0.7 K_min, or K for the nominal weight while carrying 2-4 times it.
Tactile S_j (19) = f_j P_object,j + (weight / 3) Q_j + noise: a per-object normal-force
electrode pattern and a shear pattern; slipping (unstable) grasps add vibration noise of
0.3 x the load. The spreads of the stable clusters grow with the weight (the ramp as
W^2, the rest-length jitter as W^3, the tactile noise as W^3), so the components' volumes
differ widely, as eq. 3's interval assumes (the seed's a = -708.4, b = -35.3)."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from knowexec.learners import grasp_stability as gs

WEIGHTS_G = np.array([[16, 38, 50, 66, 80], [10, 26, 52, 68, 88],
                      [34, 56, 76, 99, 121], [10, 49, 98, 135, 155]], dtype=float)
MU, DEPTH = 0.5, 0.01


def synthetic_grasps(n_stable: int, n_unstable: int, seed: int):
    """(K, L, S, labels) of the structure in the module doc; labels 1 = stable."""
    rng = np.random.default_rng(seed)
    fixed = np.random.default_rng(1234)                     # the objects and sensor: fixed
    weights = WEIGHTS_G * 1e-3 * 9.81
    rest = 0.04 + 0.02 * fixed.random((4, 3))
    p_normal = fixed.normal(0.0, 1.0, (4, 3, 19))
    q_shear = fixed.normal(0.0, 1.0, (3, 19))

    def draw(n: int, stable: bool):
        o, w = rng.integers(0, 4, n), rng.integers(0, 5, n)
        weight = weights[o, w]
        k_min = weight / (3 * MU * DEPTH)                   # 3 mu K depth = weight
        heavy = np.zeros(n, bool) if stable else rng.random(n) < 0.5
        load = np.where(heavy, weight * rng.uniform(2.0, 4.0, n), weight)
        r = load / weights.max()
        ramp = 1 + rng.uniform(0.0, 0.25, n) * (1 + 0.1 * rng.standard_normal(n)) * r ** 2
        scale = 1.3 * ramp if stable else np.where(heavy, 1.3 * ramp, rng.uniform(0.2, 0.7, n))
        K = (k_min * scale)[:, None] * (1 + 0.05 * rng.standard_normal((n, 3)))
        L = rest[o] + 0.003 * (r ** 3)[:, None] * rng.standard_normal((n, 3))
        t = np.repeat((load / 3)[:, None], 3, axis=1)
        S = ((K * DEPTH)[..., None] * p_normal[o] + t[..., None] * q_shear[None]).reshape(n, 57)
        sd = 0.05 * (t * r[:, None] ** 2) + (0.0 if stable else 0.3) * t
        return K, L, S + np.repeat(sd, 19, axis=1) * rng.standard_normal((n, 57))

    parts = [draw(n_stable, True), draw(n_unstable, False)]
    K, L, S = (np.vstack([a[i] for a in parts]) for i in range(3))
    return K, L, S, np.r_[np.ones(n_stable, int), np.zeros(n_unstable, int)]


@pytest.fixture(scope="module")
def fitted():
    K, L, S, y = synthetic_grasps(2000, 0, seed=0)
    model = gs.fit_stability(K, L, S, y, max_components=12, seed=0)
    Kv, Lv, Sv, yv = synthetic_grasps(600, 600, seed=1)
    choice = gs.choose_threshold(model, model.features(Kv, Lv, Sv), yv)
    return model.with_threshold(choice.threshold), choice, (K, L, S)


def test_the_gmm_tells_stable_from_unstable_on_held_out_grasps(fitted, tmp_path):
    model, choice, (K, L, S) = fitted
    assert model.dim == 14 and model.n_pca == 8
    a, b = gs.likelihood_bounds(model)
    assert choice.bounds == (a, b) and a <= choice.threshold <= b
    Kt, Lt, St, yt = synthetic_grasps(600, 600, seed=2)
    Xt = model.features(Kt, Lt, St)
    stable = model.is_stable(Xt)
    tpr, fpr = stable[yt == 1].mean(), stable[yt == 0].mean()
    assert tpr > 0.8 and fpr < 0.2, (tpr, fpr)
    # the comparison: the one-class SVM (nu = 0.1, gamma = "scale") on the same features
    svm = gs.fit_one_class_svm(model.features(K, L, S))
    score = svm.decision_function(Xt)
    s_tpr, s_fpr = (score[yt == 1] > 0).mean(), (score[yt == 0] > 0).mean()
    assert s_tpr > 0.7 and s_fpr < 0.3, (s_tpr, s_fpr)
    roc_svm = gs.roc_curve_points(score, yt)
    roc_gmm = gs.roc_curve_points(model.log_likelihood(Xt), yt)
    out = gs.plot_roc(tmp_path / "roc.png", {"GMM": roc_gmm, "one-class SVM": roc_svm},
                      chosen={"GMM": (fpr, tpr), "SVM": (s_fpr, s_tpr)})
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_bounds_are_the_component_densities_at_two_sigma(fitted):
    model = fitted[0]
    g = model.gmm
    lik = []
    for mean, cov in zip(g.means, g.covariances):
        x = mean + np.linalg.cholesky(cov) @ (2.0 * np.eye(model.dim)[0])   # Mahalanobis 2
        lik.append(multivariate_normal(mean, cov).logpdf(x))
    assert np.allclose(gs.likelihood_bounds(model), (min(lik), max(lik)), atol=1e-8)


def test_log_likelihood_is_the_mixture_density(fitted):
    model = fitted[0]
    g = model.gmm
    X = model.features(*synthetic_grasps(20, 20, seed=3)[:3])
    with np.errstate(divide="ignore"):
        ref = np.log(sum(p * multivariate_normal(m, c).pdf(X) for p, m, c in zip(g.priors, g.means, g.covariances)))
    finite = np.isfinite(ref)             # scipy's density underflows far away; ours is log-domain
    assert finite.sum() >= 20
    assert np.allclose(model.log_likelihood(X)[finite], ref[finite], rtol=1e-9, atol=1e-8)


def test_the_threshold_maximises_tpr_minus_fpr_within_the_bounds(fitted):
    choice = fitted[1]
    roc = choice.roc
    assert np.all((roc.thresholds >= choice.bounds[0]) & (roc.thresholds <= choice.bounds[1]))
    assert choice.tpr - choice.fpr == pytest.approx(np.max(roc.tpr - roc.fpr))
    strict = gs.choose_threshold(fitted[0], *_val(fitted[0]), max_fpr=0.0)
    assert strict.fpr == 0.0 and strict.threshold >= choice.bounds[0]


def _val(model):
    K, L, S, y = synthetic_grasps(300, 300, seed=1)
    return model.features(K, L, S), y


def test_roc_points_by_hand():
    roc = gs.roc_curve_points([0.1, 0.4, 0.35, 0.8], [0, 0, 1, 1], thresholds=[0.0, 0.3, 0.38, 0.5, 0.9])
    assert roc.tpr.tolist() == [1.0, 1.0, 0.5, 0.5, 0.0]
    assert roc.fpr.tolist() == [1.0, 0.5, 0.5, 0.0, 0.0]


def test_the_gate_of_eq_4(fitted):
    model = fitted[0]
    g = model.gmm
    q_dims = np.arange(3, model.dim)
    centres = g.means[:, q_dims]
    f = gs.mahalanobis_to_components(model, centres)
    assert np.allclose(np.diag(f), 0.0, atol=1e-12) and gs.likely_enough(model, centres).all()
    # a query at Mahalanobis distance sqrt(2 c) from component 0 has f_0 = c (eq. 4's 1/2)
    chol = np.linalg.cholesky(g.covariances[0][np.ix_(q_dims, q_dims)])
    u = np.ones(q_dims.size) / np.sqrt(q_dims.size)
    for c in (1.5, 2.5):
        q = centres[0] + chol @ u * np.sqrt(2.0 * c)
        assert gs.mahalanobis_to_components(model, q[None])[0, 0] == pytest.approx(c, rel=1e-9)
    # the full features are accepted too (K ignored), and far queries fail the gate
    X = np.hstack([np.full((1, 3), 50.0), centres[:1] + 10.0])
    assert not gs.likely_enough(model, X)[0]


def test_gmr_gives_the_stable_stiffness_back(fitted):
    model = fitted[0]
    K, L, S, _ = synthetic_grasps(400, 0, seed=4)
    K_hat = gs.predict_stiffness(model, L, S)
    rel = np.abs(K_hat - K) / K
    assert np.median(rel) < 0.05 and np.percentile(rel, 90) < 0.15, (np.median(rel), np.percentile(rel, 90))
    # the gate (f_i < 2, i.e. squared Mahalanobis < 4 in the 11 dims of q): held-out stable
    # grasps lie near the components, unstable ones far (measured: median min f 3.5 / 577;
    # 25% / 0% pass: a chi-square(11) sample is rarely within 2 sigma)
    Kt, Lt, St, yt = synthetic_grasps(300, 300, seed=2)
    X = model.features(Kt, Lt, St)
    f_min = gs.mahalanobis_to_components(model, X).min(axis=1)
    gate = gs.likely_enough(model, X)
    assert np.median(f_min[yt == 1]) < 5.0 and np.median(f_min[yt == 0]) > 50.0
    assert gate[yt == 1].mean() > 0.15 and gate[yt == 0].mean() < 0.05


def test_save_and_load_round_trip(fitted, tmp_path):
    import dataclasses

    model = dataclasses.replace(fitted[0], fall_loglik=-123.25)
    back = gs.load(gs.save(model, tmp_path / "stability"))
    X = model.features(*synthetic_grasps(50, 50, seed=5)[:3])
    assert back.threshold == model.threshold and back.fall_loglik == -123.25
    assert np.allclose(back.log_likelihood(X), model.log_likelihood(X), rtol=0, atol=1e-12)
    for name in ("pca_mean", "pca_components"):
        assert np.max(np.abs(getattr(back, name) - getattr(model, name))) <= 1e-12
    assert np.max(np.abs(back.gmm.covariances - model.gmm.covariances)) <= 1e-12
    assert np.max(np.abs(back.x_norm.scale - model.x_norm.scale)) <= 1e-12


def test_same_seed_same_model_and_only_stable_rows_are_fitted():
    K, L, S, y = synthetic_grasps(300, 100, seed=6)
    m1 = gs.fit_stability(K, L, S, y, max_components=3, seed=7)
    m2 = gs.fit_stability(K, L, S, y, max_components=3, seed=7)
    m3 = gs.fit_stability(K[y == 1], L[y == 1], S[y == 1], max_components=3, seed=7)
    assert m1.gmm == m2.gmm == m3.gmm
    assert np.array_equal(m1.pca_components, m2.pca_components)
    # normalisation: the stable training features are zero mean within [-1, 1]
    X = m1.features(K[y == 1], L[y == 1], S[y == 1])
    assert np.allclose(X.mean(axis=0), 0.0, atol=1e-12) and np.allclose(np.abs(X).max(axis=0), 1.0)


def test_errors_name_the_field():
    K, L, S, y = synthetic_grasps(100, 0, seed=8)
    with pytest.raises(gs.StabilityError, match="S must be an"):
        gs.fit_stability(K, L, S[:, :50], seed=0)
    with pytest.raises(gs.StabilityError, match="labels"):
        gs.fit_stability(K, L, S, np.full(100, 2), seed=0)
    model = gs.fit_stability(K, L, S, max_components=2, seed=0)
    with pytest.raises(gs.StabilityError, match="threshold"):
        model.is_stable(model.features(K, L, S))
    with pytest.raises(gs.StabilityError, match="stability.json"):
        gs.load("/nonexistent/stability")


def test_the_svm_grid_search_picks_the_best_validation_point(fitted):
    model, _, (K, L, S) = fitted
    Xv, yv = _val(model)
    svm, nu, gamma, tpr, fpr = gs.select_one_class_svm(model.features(K, L, S)[:800], Xv, yv,
                                                       nus=(0.05, 0.2), gammas=(0.1, 10.0))
    assert (nu, gamma) in {(0.05, 0.1), (0.05, 10.0), (0.2, 0.1), (0.2, 10.0)}
    ok = svm.decision_function(Xv) > 0
    assert (ok[yv == 1].mean(), ok[yv == 0].mean()) == (tpr, fpr)
    for n in (0.05, 0.2):
        for g in (0.1, 10.0):
            o = gs.fit_one_class_svm(model.features(K, L, S)[:800], nu=n, gamma=g).decision_function(Xv) > 0
            assert o[yv == 1].mean() - o[yv == 0].mean() <= tpr - fpr


def test_cross_validated_roc_band(tmp_path):
    K, L, S, y = synthetic_grasps(400, 200, seed=9)
    band = gs.cross_validated_roc(K, L, S, y, folds=3, n_points=21, seed=0, max_components=3)
    assert band.fpr.shape == band.tpr_mean.shape == band.tpr_std.shape == (21,)
    assert np.all(np.diff(band.tpr_mean) >= -1e-12) and band.tpr_mean[-1] == 1.0
    assert band.tpr_mean[4] > 0.8                      # FPR 0.2: the synthetic classes separate
    assert np.all(band.tpr_std >= 0.0) and np.all(band.tpr_std <= 0.5)
    out = gs.plot_roc(tmp_path / "band.png", {}, bands={"GMM": band})
    assert out.stat().st_size > 1000
