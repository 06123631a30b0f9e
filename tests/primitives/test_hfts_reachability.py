"""The reachability table (eqs. 13-15): sampling criteria, encoding invariance, cache, lookup."""
import fcl
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from knowexec.primitives.hfts.reachability import (MIN_ADAPTABILITY, PRIORITY_TOL, TableError, adaptability,
                                                   cache_path, features, fingertip_contacts, reachability_table,
                                                   TableParams)
from knowexec.world.allegro import allegro_model

SIZE = 10_000


@pytest.fixture(scope="module")
def hand():
    return allegro_model()


@pytest.fixture(scope="module")
def table(hand, tmp_path_factory):
    return reachability_table(hand, size=SIZE, cache_dir=tmp_path_factory.mktemp("cache"), progress=False)


def test_table_holds_adaptable_self_collision_free_configurations(hand, table):
    assert table.size == SIZE
    assert np.all((table.q >= hand.q_lower - 1e-6) & (table.q <= hand.q_upper + 1e-6))
    a = adaptability(hand, table.q.astype(float))
    assert np.all(a > MIN_ADAPTABILITY)
    assert np.allclose(a, table.adaptability, atol=1e-5)
    # an independent FCL check of every tested pair on a sample of entries
    pairs = hand.self_collision_pairs()
    rng = np.random.default_rng(0)
    for row in rng.choice(SIZE, 40, replace=False):
        poses, half = hand.link_boxes(table.q[row].astype(float))
        objs = [fcl.CollisionObject(fcl.Box(*(2 * h)), fcl.Transform(p[:3, :3], p[:3, 3])) for p, h in zip(poses, half)]
        assert not any(fcl.collide(objs[i], objs[j], fcl.CollisionRequest(), fcl.CollisionResult()) for i, j in pairs)


def test_encoding_is_invariant_to_rigid_motions(hand, table):
    c, u = fingertip_contacts(hand, table.q[:50].astype(float))
    r = Rotation.random(random_state=3).as_matrix()
    moved = features(c @ r.T + np.array([0.3, -0.2, 1.0]), u @ r.T)
    assert np.allclose(moved, features(c, u), atol=1e-9)
    assert np.allclose(features(c, u), table.features[:50], atol=1e-5)


def test_lookup_returns_the_nearest_or_a_more_adaptable_near_tie(table):
    rng = np.random.default_rng(1)
    for row in rng.choice(SIZE, 30, replace=False):
        x = table.features[row].astype(float) + rng.normal(0.0, 0.01, 9)
        q, res, i = table.query(x)
        d_all = np.linalg.norm((table.features - x) * table.weights, axis=1)
        assert res == pytest.approx(d_all[i], abs=1e-6)
        assert d_all.min() - 1e-6 <= res <= d_all.min() + PRIORITY_TOL + 1e-6
        assert np.allclose(q, table.q[i])
    # an entry's own features find it (residual 0) unless a tie is more adaptable
    q, res, i = table.query(table.features[5].astype(float))
    assert res <= PRIORITY_TOL and table.adaptability[i] >= table.adaptability[5]


def test_cache_is_reused_and_keyed_by_model_and_parameters(hand, table, tmp_path, monkeypatch):
    assert table.path is not None and table.path.exists() and str(SIZE) in table.path.name
    again = reachability_table(hand, size=SIZE, cache_dir=table.path.parent, progress=False)
    assert np.array_equal(again.q, table.q)
    # another seed, another hand size, another file
    assert cache_path(hand, TableParams(size=SIZE, seed=1), tmp_path) != cache_path(hand, TableParams(size=SIZE), tmp_path)
    assert cache_path(allegro_model(0.012), TableParams(size=SIZE), tmp_path) != cache_path(hand, TableParams(size=SIZE), tmp_path)
    monkeypatch.setenv("KNOWEXEC_CACHE", str(tmp_path))
    assert cache_path(hand, TableParams(size=SIZE)).parent == tmp_path


def test_bad_size_and_broken_cache_raise_one_clear_error(hand, tmp_path):
    with pytest.raises(TableError, match="positive integer"):
        reachability_table(hand, size=0, cache_dir=tmp_path, progress=False)
    path = cache_path(hand, TableParams(size=7), tmp_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(b"not a table")
    with pytest.raises(TableError, match="delete it"):
        reachability_table(hand, size=7, cache_dir=tmp_path, progress=False)
