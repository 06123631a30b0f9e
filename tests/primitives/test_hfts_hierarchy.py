"""Fingertip space (eqs. 1-2), hierarchy (eqs. 3-8) and product graph (eqs. 9-12) invariants."""
import numpy as np
import pytest
import trimesh

from knowexec.primitives.hfts.fingertip_space import CloudError, fingertip_space
from knowexec.primitives.hfts.graph import neighbours, random_child, random_neighbour, random_node, tuple_penalty
from knowexec.primitives.hfts.hierarchy import build_hierarchy


def _cloud(mesh, n=2500, seed=0):
    p, f = trimesh.sample.sample_surface_even(mesh, n, seed=seed)
    return p, mesh.face_normals[f]


@pytest.fixture(scope="module")
def cylinder_hfts():
    p, n = _cloud(trimesh.creation.cylinder(radius=0.035, height=0.2, sections=64))
    return build_hierarchy(fingertip_space(p, n))


def test_curvature_filter_rejects_box_edges_and_keeps_faces():
    box = trimesh.creation.box((0.08, 0.08, 0.08))
    p, n = _cloud(box, 4000)
    fs = fingertip_space(p, n)
    rejected = p[fs.rejected]
    # every rejected point lies within a fingertip radius of an edge (two coordinates near the faces)
    near_face = np.sum(np.abs(np.abs(rejected) - 0.04) < 0.014, axis=1)
    assert fs.rejected.size > 0 and np.all(near_face >= 2)
    # a face centre region is kept
    centre = np.sum(np.abs(fs.points) < 0.015, axis=1) >= 2
    assert np.count_nonzero(centre) > 20


def test_penalties_are_the_logistic_of_the_distance_to_rejected_points():
    p, n = _cloud(trimesh.creation.box((0.08, 0.08, 0.08)), 3000)
    fs = fingertip_space(p, n, gamma=150.0)
    d = np.min(np.linalg.norm(fs.points[:, None] - p[fs.rejected][None], axis=2), axis=1)
    assert np.allclose(fs.penalties, 1.0 / (1.0 + np.exp(-150.0 * d)))
    assert fs.penalties.min() >= 0.5


def test_every_unit_in_exactly_one_node_per_level(cylinder_hfts):
    h = cylinder_hfts
    for lv in h.levels:
        cover = np.zeros(h.n_units, dtype=int)
        for s, e in zip(lv.start, lv.end):
            cover[h.order[s:e]] += 1
        assert np.all(cover == 1)
    assert np.all(h.levels[-1].end - h.levels[-1].start == 1)     # the bottom level is the units


def test_branching_20_then_4_and_leaf_size(cylinder_hfts):
    h = cylinder_hfts
    assert h.levels[0].n_nodes == 1 and h.levels[1].n_nodes == 20
    for d, lv in enumerate(h.levels[:-1]):
        n_child = lv.child_end - lv.child_start
        size = lv.end - lv.start
        split = size > 10
        if d >= 1:
            assert np.all(n_child[split] == 4)
        # a partition of <= 10 units is extended as its single units
        assert np.all(n_child[~split] == size[~split])
        nxt = h.levels[d + 1]
        for j in range(lv.n_nodes):
            kids = range(lv.child_start[j], lv.child_end[j])
            assert all(nxt.parent[k] == j for k in kids)
            assert sum(nxt.end[k] - nxt.start[k] for k in kids) == size[j]


def test_node_penalty_position_normal_are_means(cylinder_hfts):
    h = cylinder_hfts
    for lv in h.levels[:4]:
        for j in range(lv.n_nodes):
            u = h.order[lv.start[j]:lv.end[j]]
            assert lv.penalty[j] == pytest.approx(np.mean(h.space.penalties[u]))          # eq. 3
            assert np.allclose(lv.position[j], h.space.points[u].mean(axis=0))
            m = h.space.normals[u].mean(axis=0)
            assert np.allclose(lv.normal[j], m / np.linalg.norm(m))


def _hops(h, d, a, b):
    up = 0
    while a != b:
        a, b = h.levels[d].parent[a], h.levels[d].parent[b]
        d -= 1
        up += 1
    return 2 * up


def test_edges_within_h_hops(cylinder_hfts):
    h = cylinder_hfts
    rng = np.random.default_rng(0)
    for d in range(1, h.n_levels):
        lv = h.levels[d]
        for j in rng.integers(0, lv.n_nodes, 30):
            nb = np.arange(lv.group_start[j], lv.group_end[j])
            assert j in nb
            assert all(_hops(h, d, j, k) <= 4 for k in nb)
            others = rng.integers(0, lv.n_nodes, 50)
            outside = others[(others < lv.group_start[j]) | (others >= lv.group_end[j])]
            assert all(_hops(h, d, j, k) > 4 for k in outside)


def test_product_graph_moves_stay_on_edges(cylinder_hfts):
    h = cylinder_hfts
    rng = np.random.default_rng(1)
    d = 3
    g = random_node(h, d, rng)
    lv = h.levels[d]
    for _ in range(50):
        nb = random_neighbour(h, d, g, rng)
        assert np.all((nb >= lv.group_start[g]) & (nb < lv.group_end[g]))
        g = nb
    kid = random_child(h, d, g, rng)
    assert np.all(h.levels[d + 1].parent[kid] == g)
    n_nb = sum(1 for _ in neighbours(h, 1, np.array([0, 1, 2])))
    assert n_nb == 20 ** 3 - 1
    assert tuple_penalty(h, d, g) == pytest.approx(lv.penalty[g].min())


def test_bad_cloud_raises_one_clear_error():
    with pytest.raises(CloudError, match=r"\(n, 3\)"):
        fingertip_space(np.zeros((10, 2)), np.zeros((10, 2)))
    with pytest.raises(CloudError, match="finite"):
        fingertip_space(np.full((10, 3), np.nan), np.ones((10, 3)))
