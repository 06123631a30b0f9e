"""Alg. 1 on a cylinder: it improves its objective, and its grasps hold (force closure,
collision free, fingertips on the contacts)."""
import numpy as np
import pytest
import trimesh

from knowexec.primitives.hfts.planner import ObjectCollider, PlanningError, build_hfts, plan_grasp
from knowexec.primitives.hfts.quality import epsilon_qhull
from knowexec.primitives.hfts.reachability import reachability_table
from knowexec.world.allegro import allegro_model

RADIUS, HEIGHT = 0.035, 0.16


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    hand = allegro_model()
    table = reachability_table(hand, size=20_000, cache_dir=tmp_path_factory.mktemp("cache"), progress=False)
    mesh = trimesh.creation.cylinder(radius=RADIUS, height=HEIGHT, sections=64)
    p, f = trimesh.sample.sample_surface_even(mesh, 2500, seed=0)
    n = mesh.face_normals[f]
    return hand, table, mesh, p, n, build_hfts(p, n), ObjectCollider(mesh=mesh)


def test_alg1_improves_its_objective(setup):
    hand, table, mesh, p, n, h, col = setup
    plans = [plan_grasp(p, n, hand_model=hand, table=table, seed=s, hfts=h, collider=col, max_iter=40)
             for s in range(10)]
    improved = sum(pl.objective > pl.initial_objective for pl in plans)
    assert improved >= 8
    assert all(pl.iterations == 40 * (h.n_levels - 1) for pl in plans)


def test_a_planned_grasp_on_a_cylinder_holds(setup):
    hand, table, mesh, p, n, h, col = setup
    plans = []
    for s in range(100, 115):                       # "runs to a stable, collision-free grasp"
        plans.append(plan_grasp(p, n, hand_model=hand, table=table, seed=s, hfts=h, collider=col))
        if plans[-1].success:
            break
    plan = plans[-1]
    assert plan.success
    # force closure by the reference computation at the contacts (units of the cloud)
    assert epsilon_qhull(plan.contacts, plan.normals, centre=h.centre, length=h.size) == pytest.approx(plan.quality)
    assert plan.quality > 0.0
    # the contacts are cloud points; the fingertips sit on them, pushed out by r
    assert all(np.any(np.all(np.isclose(c, p), axis=1)) for c in plan.contacts)
    tips = hand.fingertip_positions(plan.q) @ plan.palm_pose[:3, :3].T + plan.palm_pose[:3, 3]
    assert np.allclose(tips, plan.contacts + hand.fingertip_radius * plan.normals, atol=0.004)
    # no link box inside the cylinder: points on every box (corners, edges, faces) stay outside
    poses, half = hand.link_boxes(plan.q)
    grid = np.array([[i, j, k] for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)], dtype=float)
    for pose, hh in zip(plan.palm_pose @ poses, half):
        pts = (grid * hh) @ pose[:3, :3].T + pose[:3, 3]
        inside = (np.hypot(pts[:, 0], pts[:, 1]) < RADIUS) & (np.abs(pts[:, 2]) < HEIGHT / 2)
        assert not inside.any()
    assert np.all((plan.q >= hand.q_lower) & (plan.q <= hand.q_upper))


def test_the_stop_condition_ends_each_level_early(setup):
    hand, table, mesh, p, n, h, col = setup
    plan = plan_grasp(p, n, hand_model=hand, table=table, seed=0, hfts=h, collider=col, stop=lambda s: True)
    assert plan.iterations == h.n_levels - 1


def test_planning_from_the_cloud_alone(setup):
    hand, table, mesh, p, n, h, col = setup
    plan = plan_grasp(p, n, hand_model=hand, table=table, seed=3, max_iter=10)
    assert plan.contacts.shape == (3, 3) and plan.q.shape == (12,)
    with pytest.raises(PlanningError, match="max_iter"):
        plan_grasp(p, n, hand_model=hand, table=table, seed=3, hfts=h, max_iter=-1)
    with pytest.raises(PlanningError, match="final_candidates"):
        plan_grasp(p, n, hand_model=hand, table=table, seed=3, hfts=h, final_candidates=0)


def test_more_final_candidates_find_more_holding_grasps(setup):
    """Alg. 1's own result is tried first and the search is the same, so every run that
    succeeds with one final candidate succeeds with more; on a cylinder more do (measured with
    this 20k-entry table: 7 -> 9 of these 20 seeds; with the 1M-entry table and maxIter 100 the
    gain is larger, benchmarks/hfts_fig14.py)."""
    hand, table, mesh, p, n, h, col = setup
    seeds = range(200, 220)
    one = [plan_grasp(p, n, hand_model=hand, table=table, seed=s, hfts=h, collider=col, max_iter=40,
                      final_candidates=1, max_refinements=None) for s in seeds]
    many = [plan_grasp(p, n, hand_model=hand, table=table, seed=s, hfts=h, collider=col, max_iter=40,
                       final_candidates=8, max_refinements=10) for s in seeds]
    assert all(b.success for a, b in zip(one, many) if a.success)
    assert sum(b.success for b in many) >= sum(a.success for a in one) + 2
    for plan in many:
        if plan.success:        # the reported contacts are the chosen tuple's: Q recomputed there
            assert epsilon_qhull(plan.contacts, plan.normals, centre=h.centre, length=h.size) == \
                pytest.approx(plan.quality)
            assert not col.collides(hand, plan.q, plan.palm_pose)
    assert all(pl.iterations == 40 * (h.n_levels - 1) for pl in many)
