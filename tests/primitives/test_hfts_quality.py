"""The epsilon metric: Q <= 0 without force closure, > 0 with it, fast path == qhull."""
import numpy as np
import pytest

from knowexec.primitives.hfts.quality import QualityInputError, epsilon_qhull, epsilon_quality


def _ring(radius=0.03, heights=(0.0, 0.0, 0.0), tilt=0.0):
    a = np.array([0.0, 2 * np.pi / 3, 4 * np.pi / 3])
    p = np.stack([radius * np.cos(a), radius * np.sin(a), np.asarray(heights)], axis=1)
    n = np.stack([np.cos(a), np.sin(a), np.full(3, tilt)], axis=1)       # outward
    return p, n / np.linalg.norm(n, axis=1)[:, None]


def test_three_contacts_120_degrees_round_a_cylinder_are_force_closure():
    p, n = _ring()
    q = epsilon_quality(p, n, mu=0.5)
    assert q > 0.01
    assert q == pytest.approx(epsilon_qhull(p, n, mu=0.5), abs=1e-9)


def test_contacts_on_one_face_with_parallel_normals_are_not_force_closure():
    p = np.array([[0.0, 0.0, 0.0], [0.03, 0.0, 0.0], [0.0, 0.03, 0.0]])
    n = np.tile([0.0, 0.0, 1.0], (3, 1))
    assert epsilon_quality(p, n) <= 0.0
    assert epsilon_qhull(p, n) <= 0.0


def test_without_friction_three_contacts_cannot_be_force_closure():
    p, n = _ring()
    assert epsilon_quality(p, n, mu=1e-6) <= 1e-6


def test_two_fingers_on_one_point_are_not_force_closure():
    p, n = _ring()
    p[1], n[1] = p[0], n[0]
    assert epsilon_quality(p, n) <= 0.0


def test_fast_path_agrees_with_qhull_over_random_grasps():
    rng = np.random.default_rng(7)
    axes = np.array([0.03, 0.04, 0.08])
    n_pos = 0
    for _ in range(600):
        v = rng.normal(size=(3, 3))
        v /= np.linalg.norm(v, axis=1)[:, None]
        p = v * axes
        n = v / axes ** 2
        n /= np.linalg.norm(n, axis=1)[:, None]
        n += 0.3 * rng.normal(size=(3, 3))
        n /= np.linalg.norm(n, axis=1)[:, None]
        fast = epsilon_quality(p, n, centre=np.zeros(3), length=0.08)
        ref = epsilon_qhull(p, n, centre=np.zeros(3), length=0.08)
        assert (fast > 0.0) == (ref > 0.0)
        if ref > 0.0:
            n_pos += 1
            assert fast == pytest.approx(ref, abs=1e-9)
    assert n_pos >= 20            # the sample holds force-closure grasps to compare values on


def test_fast_path_agrees_with_qhull_on_ring_grasps_of_every_tilt():
    for tilt in np.linspace(-0.6, 0.6, 13):
        for mu in (0.2, 0.5, 0.9):
            p, n = _ring(heights=(0.0, 0.01, -0.005), tilt=tilt)
            fast, ref = epsilon_quality(p, n, mu=mu), epsilon_qhull(p, n, mu=mu)
            assert (fast > 0.0) == (ref > 0.0)
            if ref > 0.0:
                assert fast == pytest.approx(ref, abs=1e-9)


def test_bad_contacts_raise_one_clear_error():
    with pytest.raises(QualityInputError, match=r"\(m, 3\)"):
        epsilon_quality(np.zeros((3, 2)), np.zeros((3, 2)))
    with pytest.raises(QualityInputError, match="nonzero"):
        epsilon_quality(np.ones((3, 3)), np.zeros((3, 3)))
