"""Fingertip space (eqs. 1-2), hierarchy (eqs. 3-8) and product graph (eqs. 9-12) invariants."""
import numpy as np
import pytest
import trimesh

from knowexec.primitives.hfts.fingertip_space import CloudError, fingertip_space
from knowexec.primitives.hfts.graph import neighbours, random_child, random_neighbour, random_node, tuple_penalty
from knowexec.primitives.hfts.hierarchy import (HierarchyError, build_hierarchy, capacitated_labels,
                                                planned_levels)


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


def test_planned_levels_match_the_seeds_5_to_6_for_its_unit_counts():
    # Fig. 14: 2273-3207 units in 5-6 levels (root and bottom included); 20 * 4^(L-3) leaves of 10 units
    assert [planned_levels(n) for n in (1, 10, 11, 200, 201, 800, 801, 2273, 3200, 3201, 4500, 12800, 12801)] == \
        [1, 2, 3, 3, 4, 4, 5, 5, 5, 6, 6, 6, 7]


def test_tree_is_balanced_every_branch_ends_by_the_planned_depth(cylinder_hfts):
    # under eq. 8: "we can guarantee a balanced partitioning tree"; a depth-d node holds at most 10 * 4^(L-2-d)
    h = cylinder_hfts
    assert 2000 <= h.n_units <= 3200
    assert h.n_levels == planned_levels(h.n_units) == 5
    for d in range(1, h.n_levels - 1):
        size = h.levels[d].end - h.levels[d].start
        assert size.max() <= 10 * 4 ** (h.n_levels - 2 - d)
    assert np.all(h.levels[-2].end - h.levels[-2].start <= 10)   # the last partitions are leaves (<= 10 units)


def test_deep_levels_have_real_neighbour_groups(cylinder_hfts):
    # eq. 4 with h = 4: a node's group is its grandparent's descendants at its level; Alg. 1 searches there
    h = cylinder_hfts
    for d in (h.n_levels - 2, h.n_levels - 1):
        g = h.levels[d].group_end - h.levels[d].group_start
        assert np.median(g) >= 12


def test_capacitated_labels_nearest_when_room_and_capacity_when_not():
    rng = np.random.default_rng(3)
    x, c = rng.random((200, 3)), rng.random((4, 3))
    dist = np.linalg.norm(x[:, None] - c[None], axis=2)
    assert np.array_equal(capacitated_labels(dist, 200), np.argmin(dist, axis=1))
    near = np.argmin(dist, axis=1)
    assert np.bincount(near, minlength=4).max() > 60
    lab = capacitated_labels(dist, 60)
    assert np.bincount(lab, minlength=4).max() == 60
    moved = np.flatnonzero(lab != near)
    assert moved.size > 0
    for i in moved:     # it left its nearest centre only because that one was full of units closer to it
        c0 = near[i]
        assert np.count_nonzero(lab == c0) == 60
        assert np.all(dist[lab == c0, c0] <= dist[i, c0])
    with pytest.raises(HierarchyError, match="do not fit"):
        capacitated_labels(dist, 49)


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
