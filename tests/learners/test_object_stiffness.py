"""Eq. 9 (relative stiffness from perturbations) and eq. 10 (the object's workspace) of
Appendix C, Section IV-A (learners.object_stiffness), on synthetic data with a known answer.

Perturbations: the object at rest (the first row, the seed's x_r) then displacements drawn
from a known 6-D Gaussian N(0, C) in the object frame (translation m, rotation deg as RPY),
turned into tracked poses p = p_r + R_r d_t, R = R_r Rpy(d_r). Eq. 9 then gives K = alpha
C^-1 up to sampling error (20000 samples: about 1-2 %)."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from knowexec.learners import object_stiffness as osf
from knowexec.transforms import rpy_to_matrix

#: The seed's glass (Section V-B): N/m and N m/deg.
GLASS = np.array([20.0, 240.0, 30.0, 1.2e-3, 6e-3, 1.2e-3])
P_REST = np.array([0.10, -0.05, 0.30])
R_REST = Rotation.from_euler("zyx", [30.0, -20.0, 10.0], degrees=True).as_matrix()


def covariance_for(k_diag: np.ndarray, alpha: float, corr: float = 0.3, seed: int = 0) -> np.ndarray:
    """C = alpha K^-1 for a K with diagonal ~k_diag and correlated (coupled) entries."""
    rng = np.random.default_rng(seed)
    a = np.eye(6) + corr * rng.uniform(-1, 1, (6, 6)) * (1 - np.eye(6))
    corrm = a @ a.T
    corrm /= np.sqrt(np.outer(np.diag(corrm), np.diag(corrm)))
    k = corrm * np.sqrt(np.outer(k_diag, k_diag))
    return alpha * np.linalg.inv(k)


def perturbation_poses(cov: np.ndarray, n: int, seed: int, p_r=P_REST, r_r=R_REST,
                       order: str = "xyzw") -> tuple[np.ndarray, np.ndarray]:
    """(n + 1, 7) poses (rest pose first) and the (n, 6) displacements drawn."""
    d = np.random.default_rng(seed).multivariate_normal(np.zeros(6), cov, size=n)
    p = p_r + d[:, :3] @ r_r.T
    r = r_r @ rpy_to_matrix(np.radians(d[:, 3:]))
    q = Rotation.from_matrix(np.concatenate([r_r[None], r])).as_quat()
    if order == "wxyz":
        q = q[:, [3, 0, 1, 2]]
    return np.hstack([np.vstack([p_r, p]), q]), d


def rel_errors(k: np.ndarray, k_true: np.ndarray) -> tuple[float, float]:
    """Largest relative error of the diagonal, and of the off-diagonals relative to sqrt(K_ii K_jj)."""
    norm = np.sqrt(np.outer(np.diag(k_true), np.diag(k_true)))
    err = np.abs(k - k_true) / norm
    return float(np.max(np.diag(err))), float(np.max(err[~np.eye(6, dtype=bool)]))


ALPHA = 20.0 * (2e-3) ** 2          # k_tx = 20 N/m for a 2 mm spread along x


# ----------------------------------------------------------------------------- eq. 9

def test_recovers_alpha_inverse_covariance() -> None:
    cov = covariance_for(GLASS, ALPHA)
    poses, _ = perturbation_poses(cov, 20000, seed=1)
    st = osf.relative_stiffness(poses, alpha=ALPHA)
    k_true = ALPHA * np.linalg.inv(cov)
    diag_err, off_err = rel_errors(st.K, k_true)
    assert diag_err < 0.10 and off_err < 0.10, (diag_err, off_err)
    assert diag_err < 0.04                                          # measured ~0.01 at N = 20000
    assert st.n_used == 20001 and st.n_dropped == 0 and st.reference_kind == "first"
    np.testing.assert_allclose(st.reference[:3], P_REST, atol=1e-12)
    assert np.allclose(st.K, st.K.T) and np.linalg.eigvalsh(st.K)[0] > 0


def test_second_moment_about_reference_not_mean() -> None:
    """An offset mean makes eq. 9's second moment larger than the covariance: K smaller."""
    cov = np.diag([4e-6, 1e-6, 2e-6, 0.5, 0.2, 0.4])
    mean = np.array([2e-3, 0, 0, 0, 0, 0])
    poses, _ = perturbation_poses(cov, 20000, seed=2)
    shifted = poses.copy()
    shifted[1:, :3] += R_REST @ mean[:3]
    st = osf.relative_stiffness(shifted)
    # second moment along tx: var + mean^2 = 4e-6 + 4e-6
    assert st.second_moment[0, 0] == pytest.approx(8e-6, rel=0.05)
    assert st.k("tx") == pytest.approx(1.0 / 8e-6, rel=0.1)


@pytest.mark.parametrize("name, k_diag, expected", [
    ("glass", GLASS, ("k_tx < k_tz < k_ty", "k_rx ~ k_rz < k_ry")),                  # Fig. 6
    ("cup", np.array([20.0, 200.0, 22.0, 1e-3, 8e-3, 3e-3]),
     ("k_tx ~ k_tz < k_ty", "k_rx < k_rz < k_ry")),                                    # Fig. 7
    ("screwdriver_side", np.array([30.0, 300.0, 33.0, 2e-3, 9e-3, 2.2e-3]),
     ("k_tx ~ k_tz < k_ty", "k_rx ~ k_rz < k_ry")),                                    # Fig. 8
    ("screwdriver_top", np.array([30.0, 300.0, 34.0, 4e-3, 1e-3, 4.3e-3]),
     ("k_tx ~ k_tz < k_ty", "k_ry < k_rx ~ k_rz")),                                    # Fig. 9
])
def test_orderings_of_figs_6_to_9(name: str, k_diag: np.ndarray, expected: tuple[str, str]) -> None:
    cov = covariance_for(k_diag, ALPHA, corr=0.0)
    poses, _ = perturbation_poses(cov, 20000, seed=3)
    st = osf.relative_stiffness(poses)
    assert st.ordering() == expected, (name, st.diagonal)


def test_ordering_tolerance() -> None:
    st = osf.RelativeStiffness(np.diag([10.0, 12.0, 13.0, 1.0, 1.3, 2.0]), np.eye(6), 1.0,
                               np.r_[0, 0, 0, 0, 0, 0, 1.0], "first", 100, 0)
    assert st.ordering() == ("k_tx ~ k_ty < k_tz", "k_rx < k_ry < k_rz")       # 13 / 10 > 1.25
    assert st.ordering(approx=0.15) == ("k_tx < k_ty ~ k_tz", "k_rx < k_ry < k_rz")
    assert st.ordering(approx=0.35) == ("k_tx ~ k_ty ~ k_tz", "k_rx ~ k_ry < k_rz")


def test_scale_to_the_seed_glass_values() -> None:
    cov = covariance_for(GLASS, ALPHA, corr=0.0)
    poses, _ = perturbation_poses(cov, 20000, seed=4)
    st = osf.relative_stiffness(poses, alpha=3.0).scale_to("k_tx", 20.0)
    assert st.k("tx") == pytest.approx(20.0, rel=1e-12)
    assert st.alpha == pytest.approx(ALPHA, rel=0.05)
    np.testing.assert_allclose(st.diagonal, GLASS, rtol=0.1)
    # one alpha per block: the rotations set independently
    cov2 = cov.copy()
    cov2[3:, 3:] *= 4.0                                            # rotations 2x wider: 4x softer
    st2 = osf.relative_stiffness(perturbation_poses(cov2, 20000, seed=4)[0])
    assert st2.scale_to("tx", 20.0).k("rx") == pytest.approx(GLASS[3] / 4, rel=0.1)
    both = st2.scale_blocks(("tx", 20.0), ("rx", 1.2e-3))
    np.testing.assert_allclose(both.diagonal, GLASS, rtol=0.1)
    assert np.linalg.eigvalsh(both.K)[0] > 0
    with pytest.raises(osf.StiffnessError, match="direction must be one of"):
        st.scale_to("yaw", 1.0)
    with pytest.raises(osf.StiffnessError, match="positive"):
        st.scale_to("tx", -1.0)


def test_principal_directions() -> None:
    """A translational K rotated by 30 deg about z: its eigenvectors are the rotated axes."""
    q = Rotation.from_euler("z", 30, degrees=True).as_matrix()
    kt = q @ np.diag([10.0, 100.0, 40.0]) @ q.T
    k = np.zeros((6, 6))
    k[:3, :3], k[3:, 3:] = kt, np.diag([1e-3, 2e-3, 3e-3])
    cov = np.linalg.inv(k)
    st = osf.relative_stiffness(perturbation_poses(cov, 20000, seed=5)[0])
    w, v = st.principal("translation")
    np.testing.assert_allclose(w, [10.0, 40.0, 100.0], rtol=0.05)
    assert abs(v[:, 0] @ q[:, 0]) > 0.99 and abs(v[:, 2] @ q[:, 1]) > 0.99
    w6, _ = st.principal("full")
    assert w6.shape == (6,)


def test_reference_frame_rotation() -> None:
    """The same perturbations seen from another world frame give the same K (the object
    frame is what counts); the object frame itself rotated by Q gives T^T K T."""
    cov = covariance_for(GLASS, ALPHA)
    poses, _ = perturbation_poses(cov, 20000, seed=6)
    st = osf.relative_stiffness(poses)
    # world frame moved: p' = W p + t, R' = W R
    w = Rotation.from_euler("xyz", [50, -70, 120], degrees=True).as_matrix()
    moved = poses.copy()
    moved[:, :3] = poses[:, :3] @ w.T + np.array([1.0, 2.0, -0.5])
    moved[:, 3:] = (Rotation.from_matrix(w) * Rotation.from_quat(poses[:, 3:])).as_quat()
    np.testing.assert_allclose(osf.relative_stiffness(moved).K, st.K, rtol=1e-6, atol=1e-9 * np.max(st.K))
    # object frame turned by Q: R' = R Q; displacements d' = T^T d
    q = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    turned = poses.copy()
    turned[:, 3:] = (Rotation.from_quat(poses[:, 3:]) * Rotation.from_matrix(q)).as_quat()
    t = np.kron(np.eye(2), q)
    expected = t.T @ st.K @ t
    diag_err, off_err = rel_errors(osf.relative_stiffness(turned).K, expected)
    assert diag_err < 0.05 and off_err < 0.05, (diag_err, off_err)
    # about 90 deg about z: x and y swap
    assert osf.relative_stiffness(turned).k("tx") == pytest.approx(st.k("ty"), rel=0.05)


def test_inputs_4x4_wxyz_median_and_explicit_reference() -> None:
    cov = covariance_for(GLASS, ALPHA)
    poses, _ = perturbation_poses(cov, 5000, seed=7)
    st = osf.relative_stiffness(poses)
    mats = np.zeros((poses.shape[0], 4, 4))
    mats[:, :3, :3] = Rotation.from_quat(poses[:, 3:]).as_matrix()
    mats[:, :3, 3], mats[:, 3, 3] = poses[:, :3], 1.0
    np.testing.assert_allclose(osf.relative_stiffness(mats).K, st.K, rtol=1e-8)
    wxyz, _ = perturbation_poses(cov, 5000, seed=7, order="wxyz")
    np.testing.assert_allclose(osf.relative_stiffness(wxyz, quaternion="wxyz").K, st.K, rtol=1e-8)
    np.testing.assert_allclose(osf.relative_stiffness(poses[1:], x_r=poses[0]).K, st.K, rtol=0.01)
    med = osf.relative_stiffness(poses[1:], reference="median")      # rest pose not recorded
    assert med.reference_kind == "median"
    diag_err, _ = rel_errors(med.K, st.K)
    assert diag_err < 0.05
    # without the rest pose the first sample is a perturbed one; the median is nearer the truth
    first = osf.relative_stiffness(poses[1:])
    assert np.linalg.norm(med.reference[:3] - P_REST) < 0.2 * np.linalg.norm(first.reference[:3] - P_REST)


def test_dropouts_skipped_and_counted() -> None:
    cov = covariance_for(GLASS, ALPHA)
    poses, _ = perturbation_poses(cov, 5000, seed=8)
    holey = poses.copy()
    drop = np.random.default_rng(0).choice(np.arange(1, len(poses)), 200, replace=False)
    holey[drop] = np.nan
    st = osf.relative_stiffness(holey)
    assert st.n_dropped == 200 and st.n_used == len(poses) - 200
    np.testing.assert_allclose(st.K, osf.relative_stiffness(np.delete(poses, drop, axis=0)).K, rtol=1e-12)
    holey[0] = np.nan                                   # the rest pose lost: the first valid one
    assert osf.relative_stiffness(holey).n_dropped == 201


def test_degenerate_input_refused() -> None:
    cov = covariance_for(GLASS, ALPHA)
    poses, _ = perturbation_poses(cov, 5000, seed=9)
    with pytest.raises(osf.StiffnessError, match="at least 50: record a longer"):
        osf.relative_stiffness(poses[:30])
    few = poses.copy()
    few[40:] = np.nan
    with pytest.raises(osf.StiffnessError, match=r"only 40 valid poses \(4961 dropouts\)"):
        osf.relative_stiffness(few)
    flat = cov.copy()
    flat[5, :] = flat[:, 5] = 0.0
    with pytest.raises(osf.StiffnessError, match="no motion along rz"):
        osf.relative_stiffness(perturbation_poses(flat, 2000, seed=1)[0])
    locked, _ = perturbation_poses(np.diag([1e-6, 1e-6, 1e-6, 1, 1, 1]), 2000, seed=1)
    locked[:, 1] = P_REST[1] + (locked[:, 0] - P_REST[0]) * 2.0      # y follows x
    locked[:, 2] = P_REST[2]
    with pytest.raises(osf.StiffnessError, match="singular"):
        osf.relative_stiffness(locked)
    with pytest.raises(osf.StiffnessError, match=r"rows\[:, 1:\]"):
        osf.relative_stiffness(np.hstack([np.arange(len(poses))[:, None], poses]))
    with pytest.raises(osf.StiffnessError, match="quaternion norm"):
        osf.relative_stiffness(np.hstack([poses[:, :3], 2 * poses[:, 3:]]))
    with pytest.raises(osf.StiffnessError, match="alpha"):
        osf.relative_stiffness(poses, alpha=0.0)
    with pytest.raises(osf.StiffnessError, match="reference must be"):
        osf.relative_stiffness(poses, reference="mean")


def test_json_round_trip() -> None:
    st = osf.relative_stiffness(perturbation_poses(covariance_for(GLASS, ALPHA), 2000, seed=10)[0])
    st = st.scale_to("tx", 20.0)
    back = osf.RelativeStiffness.from_json(st.to_json())
    assert np.array_equal(back.K, st.K) and np.array_equal(back.reference, st.reference)
    assert (back.alpha, back.n_used, back.n_dropped, back.reference_kind) == (st.alpha, st.n_used, st.n_dropped, "first")
    with pytest.raises(osf.StiffnessError, match="format"):
        osf.RelativeStiffness.from_json('{"format": "other"}')
    with pytest.raises(osf.StiffnessError, match="cannot be read"):
        osf.RelativeStiffness.from_json("{not json")


# ----------------------------------------------------------------------------- eq. 10

SCALE = np.array([5e-3, 5e-3, 8e-3, 6.0, 6.0, 10.0])         # m and deg


def workspace_samples(n: int, seed: int) -> np.ndarray:
    """A two-lobed workspace (a GMM of two correlated Gaussians) in displacement units."""
    rng = np.random.default_rng(seed)
    a = np.random.default_rng(100).normal(size=(2, 6, 6)) * 0.4 + np.eye(6)
    covs = np.einsum("kij,klj->kil", a, a)
    means = np.array([[-1.5, 0, 0, 0, 0.5, 0], [1.5, 0.5, 0, 0, -0.5, 0]])
    lobe = rng.random(n) < 0.6
    z = np.where(lobe[:, None], rng.multivariate_normal(means[0], covs[0], n),
                 rng.multivariate_normal(means[1], covs[1], n))
    return z * SCALE


@pytest.fixture(scope="module")
def workspace() -> osf.Workspace:
    return osf.fit_workspace(workspace_samples(4000, seed=1), seed=0, max_components=4)


def deepest(ws: osf.Workspace) -> np.ndarray:
    train = workspace_samples(4000, seed=1)
    return train[int(np.argmax(ws.log_likelihood(train)))]


def _on_boundary(ws: osf.Workspace, direction: np.ndarray) -> np.ndarray:
    """The point where the line from the deepest training sample along ``direction`` leaves the workspace."""
    start = deepest(ws)
    lo, hi = 0.0, 1.0
    while ws.inside(start + hi * direction)[0]:
        hi *= 2.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ws.inside(start + mid * direction)[0] else (lo, mid)
    return start + lo * direction


def test_workspace_threshold_covers_9545(workspace: osf.Workspace) -> None:
    train = workspace_samples(4000, seed=1)
    assert np.mean(workspace.inside(train)) == pytest.approx(0.9545, abs=0.001)
    fresh = workspace_samples(20000, seed=2)
    assert np.mean(workspace.inside(fresh)) == pytest.approx(0.9545, abs=0.01)
    far = workspace.center + 8 * SCALE
    assert not workspace.inside(far)[0]
    assert workspace.inside(deepest(workspace))[0]
    assert 1 <= workspace.gmm.n_components <= 4
    assert workspace.log_inner > workspace.log_threshold


def test_gradient_is_the_log_likelihood_slope(workspace: osf.Workspace) -> None:
    x = workspace_samples(5, seed=3)
    g = workspace.gradient(x)
    h = 1e-6 * SCALE
    num = np.stack([(workspace.log_likelihood(x + h * e) - workspace.log_likelihood(x - h * e)) / (2 * h[i])
                    for i, e in enumerate(np.eye(6))], axis=1)
    np.testing.assert_allclose(g, num, rtol=1e-4, atol=1e-6 * np.max(np.abs(num)))


def test_directional_stiffening(workspace: osf.Workspace) -> None:
    k = np.diag(GLASS)
    k[0, 1] = k[1, 0] = 0.3 * np.sqrt(GLASS[0] * GLASS[1])
    x = _on_boundary(workspace, np.array([1.0, 0.3, 0.2, 0.5, -0.2, 0.1]) * SCALE)
    assert workspace.ramp(x)[0] == pytest.approx(1.0, abs=1e-6)
    k2 = workspace.stiffening(x, k, gain=2.0)
    # in the workspace's scaled coordinates: along the gradient x(1 + gain), across unchanged
    g = workspace.gradient_z(x)[0]
    g /= np.linalg.norm(g)
    s = np.diag(workspace.scale)
    kz, k2z = s @ k @ s, s @ k2 @ s
    assert g @ k2z @ g == pytest.approx(3.0 * (g @ kz @ g), rel=1e-9)
    rng = np.random.default_rng(0)
    for _ in range(5):
        w = rng.normal(size=6)
        w -= (w @ g) * g
        assert w @ k2z @ w == pytest.approx(w @ kz @ w, rel=1e-9)
    assert np.allclose(k2, k2.T) and np.linalg.eigvalsh(k2)[0] >= -1e-12 * np.max(k2)
    # the direction moves the pose back in: a step along S g raises the likelihood
    step = 0.05 * workspace.scale * g
    assert workspace.log_likelihood(x + step)[0] > workspace.log_likelihood(x)[0]
    assert workspace.inside(x + step)[0] and not workspace.inside(x - step)[0]
    # the uniform alternative raises every direction by the same factor
    ku = workspace.stiffening_uniform(x, k, gain=2.0)
    np.testing.assert_allclose(ku, 3.0 * k)
    w = np.eye(6)[2] - g[2] * g
    assert (w @ s @ ku @ s @ w) > 2.9 * (w @ kz @ w)


def test_no_stiffening_deep_inside_and_a_smooth_ramp(workspace: osf.Workspace) -> None:
    train = workspace_samples(4000, seed=1)
    ll = workspace.log_likelihood(train)
    deep = train[int(np.argmax(ll))]
    k = np.diag(GLASS)
    assert np.array_equal(workspace.stiffening(deep, k, gain=5.0), k)
    assert np.array_equal(workspace.stiffening_uniform(deep, k, gain=5.0), k)
    # the ramp rises monotonically from the inner level to the boundary
    x_b = _on_boundary(workspace, np.array([0.0, 1.0, 0.0, 0.0, 0.0, 0.0]) * SCALE)
    line = deep + np.linspace(0, 1, 40)[:, None] * (x_b - deep)
    r = workspace.ramp(line)
    lls = workspace.log_likelihood(line)
    order = np.argsort(-lls)
    assert np.all(np.diff(r[order]) >= -1e-12)
    assert r[0] == 0.0 and r[-1] == pytest.approx(1.0, abs=1e-6)
    assert 0 < r[np.argmin(np.abs(lls - 0.5 * (workspace.log_inner + workspace.log_threshold)))] < 1
    with pytest.raises(osf.StiffnessError, match="positive semi-definite"):
        workspace.stiffening(x_b, -np.eye(6))
    with pytest.raises(osf.StiffnessError, match="one pose"):
        workspace.stiffening(train[:3], k)


def test_workspace_on_poses_and_files(tmp_path, workspace: osf.Workspace) -> None:
    cov = np.diag(SCALE ** 2)
    poses, d = perturbation_poses(cov, 3000, seed=11)
    ws = osf.fit_workspace(poses, seed=0, max_components=3)
    np.testing.assert_allclose(ws.log_likelihood(poses[1:50]), ws.log_likelihood(d[:49]), rtol=1e-6)
    assert ws.reference is not None
    ws.save(tmp_path / "ws")
    back = osf.Workspace.load(tmp_path / "ws")
    np.testing.assert_array_equal(back.log_likelihood(d[:100]), ws.log_likelihood(d[:100]))
    assert back.log_threshold == ws.log_threshold and np.array_equal(back.reference, ws.reference)
    assert (tmp_path / "ws" / "gmm.txt").read_text().split()[1] == "6"
    workspace.save(tmp_path / "plain")
    assert osf.Workspace.load(tmp_path / "plain").reference is None
    with pytest.raises(osf.StiffnessError, match="fitted on displacements"):
        workspace.inside(poses[:2])
    with pytest.raises(osf.StiffnessError, match="at least 50"):
        osf.fit_workspace(d[:20])
    with pytest.raises(osf.StiffnessError, match="never moves along ry"):
        osf.fit_workspace(np.column_stack([d[:, :4], np.zeros(len(d)), d[:, 5]]))


def test_the_controllers_stiffener_gives_stiffening_and_ramp(workspace: osf.Workspace) -> None:
    # the one-pass form object_impedance calls every tick: the same numbers as stiffening/ramp
    k = np.diag(GLASS)
    at = workspace.stiffener(k, gain=1.5)
    rng = np.random.default_rng(3)
    ramps = []
    for _ in range(50):
        x = workspace.center + workspace.scale * rng.normal(size=6) * rng.uniform(0.0, 2.0)
        k2, s = at(x)
        np.testing.assert_allclose(k2, workspace.stiffening(x, k, gain=1.5), rtol=1e-9, atol=1e-12 * np.max(k))
        assert s == pytest.approx(workspace.ramp(x)[0], abs=1e-12)
        ramps.append(s)
    assert min(ramps) == 0.0 and max(ramps) == pytest.approx(1.0)       # both ends of the ramp were visited
    with pytest.raises(osf.StiffnessError, match="gain"):
        workspace.stiffener(k, gain=-1.0)
