"""Fingertip relocation: Alg. 2 of Appendix E in the HFTS (eqs. 19-20) and Appendix D's local
exploration (eqs. 7-8), on bottle1's planning cloud with a 20k-entry reachability table."""
import numpy as np
import pytest

from knowexec.primitives.hfts.planner import ObjectCollider, build_hfts, plan_grasp
from knowexec.primitives.hfts.reachability import contact_features, reachability_table
from knowexec.primitives.hfts.relocation import (RelocationError, contact_node, eq20_prune, plan_relocation,
                                                 relocate, relocation_index, rest_lengths)
from knowexec.primitives.local_exploration import (ALPHA, N_MAX, ExplorationError, exploration_step,
                                                   rest_length_gradient, rest_length_objective)
from knowexec.primitives.object_impedance import fingertip_distances
from knowexec.world.allegro import allegro_model
from knowexec.world.objects import grasp_object
from knowexec.world.point_cloud import cloud_for_planning

EPS_R, BETA = 0.005, 0.5


@pytest.fixture(scope="module")
def grasp(tmp_path_factory):
    hand = allegro_model()
    table = reachability_table(hand, size=20_000, cache_dir=tmp_path_factory.mktemp("cache"), progress=False)
    obj = grasp_object("bottle1")
    cloud = cloud_for_planning(obj, seed=0)
    h = build_hfts(cloud.points, cloud.normals, radius=hand.fingertip_radius)
    plan = plan_grasp(cloud.points, cloud.normals, hand_model=hand, table=table, seed=0, hfts=h,
                      collider=ObjectCollider(mesh=obj.mesh))
    ix = relocation_index(h, hand.fingertip_radius)
    l0 = rest_lengths(plan.contacts, plan.normals, hand.fingertip_radius)
    rng = np.random.default_rng(7)
    v = rng.normal(size=(40, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    targets = l0 + 0.02 * rng.random((40, 1)) ** (1 / 3) * v          # the seed's 0.02 m ball (Fig. 19)
    return hand, table, h, plan, ix, l0, targets


def _relocations(grasp, fingertip):
    hand, table, h, plan, ix, l0, targets = grasp
    return [relocate(h, table, hand, plan.contacts, plan.normals, t, fingertip, eps_R=EPS_R, beta=BETA, index=ix)
            for t in targets]


def test_rest_lengths_are_the_impedance_controllers(grasp):
    hand, _, _, plan, _, l0, _ = grasp
    centres = plan.contacts + hand.fingertip_radius * plan.normals
    assert np.allclose(l0, fingertip_distances(centres, centres.mean(axis=0)))
    batch = rest_lengths(np.stack([plan.contacts] * 4), np.stack([plan.normals] * 4), hand.fingertip_radius)
    assert batch.shape == (4, 3) and np.allclose(batch, l0)


def test_contact_node_holds_the_current_contacts(grasp):
    _, _, h, plan, ix, _, _ = grasp
    node = contact_node(h, plan.contacts)
    assert np.array_equal(node, contact_node(h, plan.contacts, ix))
    bottom = h.levels[-1]
    assert np.allclose(bottom.position[node], plan.contacts)          # the planned contacts are units


def test_relocated_rest_lengths_are_closer_to_the_target(grasp):
    hand, table, h, plan, ix, l0, targets = grasp
    start = np.linalg.norm(targets - l0, axis=1)
    after = []
    for t in targets:
        best = plan_relocation(h, table, hand, plan.contacts, plan.normals, t, eps_R=EPS_R, beta=BETA, index=ix).best
        after.append(np.linalg.norm(best.rest_lengths - t))
        # eq. 19 never gets worse than at the current contacts (phi_old is Alg. 2's phi*)
        assert best.value <= np.linalg.norm(l0 - t) + BETA * best.residual_old + 1e-12
    after = np.array(after)
    assert after.mean() < 0.85 * start.mean()                           # measured: 0.0150 -> 0.0126 m
    assert np.sum(after < start) >= 0.8 * len(start)


@pytest.mark.parametrize("fingertip", [0, 1])
def test_eq20_and_the_fixed_fingertips(grasp, fingertip):
    hand, table, h, plan, ix, l0, targets = grasp
    old = contact_node(h, plan.contacts, ix)
    n_accepted = 0
    for t, r in zip(targets, _relocations(grasp, fingertip)):
        for depth, tup in r.accepted:                                   # eq. 20 holds on every accepted tuple
            assert not eq20_prune(h, old, depth, np.array(tup), fingertip)
            n_accepted += 1
        # only the relocated fingertip moved: L is the one of the current contacts with it replaced
        p, n = plan.contacts.copy(), plan.normals.copy()
        p[fingertip], n[fingertip] = r.point, r.normal
        assert np.allclose(r.rest_lengths, rest_lengths(p, n, hand.fingertip_radius))
        assert np.allclose(r.value, np.linalg.norm(r.rest_lengths - t) + BETA * r.residual)
        # the new contact is a fingertip unit of the cloud
        assert np.min(np.linalg.norm(h.space.points - r.point, axis=1)) < 1e-12
    assert n_accepted > len(targets)
    # the rule itself: moving a fixed fingertip's component away from its contact is pruned
    lv = h.levels[-1]
    other = next(i for i in range(3) if i != fingertip)
    moved = old.copy()
    moved[other] = (old[other] + 1) % lv.n_nodes
    assert eq20_prune(h, old, h.n_levels - 1, moved, fingertip)
    assert not eq20_prune(h, old, 0, np.zeros(3, dtype=int), fingertip)    # the root holds every unit


def test_the_reachability_bound_is_respected(grasp):
    hand, table, h, plan, ix, _, _ = grasp
    for r in _relocations(grasp, 1):
        p, n = plan.contacts.copy(), plan.normals.copy()
        p[1], n[1] = r.point, r.normal
        assert r.residual == pytest.approx(table.residual(contact_features(p, n, hand.fingertip_radius)), abs=1e-9)
        if r.descended == 0:
            assert r.residual <= r.residual_old + EPS_R + 1e-12


def test_the_result_is_a_local_optimum_of_line_11(grasp):
    """Every eq.-20 neighbour of the final unit was evaluated: none has a lower theta*/w within the R bound."""
    hand, table, h, plan, ix, _, targets = grasp
    rad = hand.fingertip_radius
    old = contact_node(h, plan.contacts, ix)
    bottom = h.levels[-1]
    for t, r in list(zip(targets, _relocations(grasp, 0)))[:15]:
        if not r.moved or r.descended:
            continue
        j = int(np.argmin(np.linalg.norm(bottom.position - r.point, axis=1)))
        for k in range(bottom.group_start[j], bottom.group_end[j]):
            p, n = plan.contacts.copy(), plan.normals.copy()
            p[0], n[0] = bottom.position[k], bottom.normal[k]
            res = table.residual(contact_features(p, n, rad))
            if res > r.residual_old + EPS_R:
                continue
            w = min(bottom.penalty[k], bottom.penalty[old[1]], bottom.penalty[old[2]])
            theta = np.linalg.norm(rest_lengths(p, n, rad) - t) + BETA * res
            assert theta / w >= r.score - 1e-12


def test_f1_and_f2_the_lower_eq19_value_wins(grasp):
    hand, table, h, plan, ix, _, targets = grasp
    wins = set()
    for t in targets[:20]:
        ch = plan_relocation(h, table, hand, plan.contacts, plan.normals, t, index=ix, eps_R=EPS_R, beta=BETA)
        assert [c.fingertip for c in ch.candidates] == [0, 1]
        assert ch.best.value == min(c.value for c in ch.candidates)
        alone = relocate(h, table, hand, plan.contacts, plan.normals, t, ch.best.fingertip, index=ix,
                         eps_R=EPS_R, beta=BETA)
        assert alone.value == pytest.approx(ch.best.value) and np.allclose(alone.point, ch.best.point)
        wins.add(ch.best.fingertip)
    assert wins == {0, 1}                                              # both fingertips win some targets


def test_the_memo_changes_nothing(grasp):
    hand, table, h, plan, _, _, targets = grasp
    fresh = relocation_index(h, hand.fingertip_radius)
    for t in targets[:10]:
        warm = relocate(h, table, hand, plan.contacts, plan.normals, t, 1, index=fresh)
        cold = relocate(h, table, hand, plan.contacts, plan.normals, t, 1)          # builds its own index
        assert warm.value == cold.value and np.array_equal(warm.point, cold.point)
        assert warm.explored == cold.explored


def test_relocation_errors_name_the_field(grasp):
    hand, table, h, plan, ix, l0, _ = grasp
    with pytest.raises(RelocationError, match="fingertip"):
        relocate(h, table, hand, plan.contacts, plan.normals, l0, 2, index=ix)
    with pytest.raises(RelocationError, match="rest_target"):
        relocate(h, table, hand, plan.contacts, plan.normals, l0[:2], 0, index=ix)
    with pytest.raises(RelocationError, match="contacts"):
        relocate(h, table, hand, plan.contacts[:2], plan.normals, l0, 0, index=ix)
    with pytest.raises(RelocationError, match="eps_R"):
        relocate(h, table, hand, plan.contacts, plan.normals, l0, 0, index=ix, eps_R=-1.0)
    with pytest.raises(RelocationError, match="another HFTS"):
        relocate(build_hfts(h.space.points, h.space.normals), table, hand, plan.contacts, plan.normals, l0, 0,
                 index=ix)


# ----------------------------------------------------------------------------- Appendix D's local exploration
def _random_grasps(n, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        tips = rng.normal(scale=0.04, size=(3, 3))
        target = np.linalg.norm(tips - tips.mean(axis=0), axis=1) + rng.uniform(-0.02, 0.02, 3)
        normal = rng.normal(size=3)
        yield tips, normal / np.linalg.norm(normal), target


@pytest.mark.parametrize("finger", [0, 1, 2])
def test_the_gradient_of_eq8_is_the_finite_difference(finger):
    h = 1e-7
    for tips, _, target in _random_grasps(20):
        g = rest_length_gradient(tips, target, finger)
        fd = np.empty(3)
        for a in range(3):
            up, dn = tips.copy(), tips.copy()
            up[finger, a] += h
            dn[finger, a] -= h
            fd[a] = (rest_length_objective(up, target) - rest_length_objective(dn, target)) / (2 * h)
        assert np.allclose(g, fd, atol=1e-7, rtol=1e-5)


def test_a_step_lies_in_the_tangent_plane_and_lowers_J():
    assert ALPHA == 0.03 and N_MAX == 5
    for tips, normal, target in _random_grasps(50, seed=1):
        new = exploration_step(tips, 3.0 * normal, target)            # the normal is normalised
        assert abs(float((new - tips[0]) @ normal)) < 1e-12
        small = exploration_step(tips, normal, target, alpha=1e-3)
        moved = tips.copy()
        moved[0] = small
        v = rest_length_gradient(tips, target)
        vt = v - (v @ normal) * normal
        if np.linalg.norm(vt) > 1e-6:
            assert rest_length_objective(moved, target) < rest_length_objective(tips, target)
            # first order: J drops by alpha |v*|^2
            drop = rest_length_objective(tips, target) - rest_length_objective(moved, target)
            assert drop == pytest.approx(1e-3 * vt @ vt, rel=0.05)


def test_exploration_errors_name_the_field():
    tips, normal, target = next(_random_grasps(1))
    with pytest.raises(ExplorationError, match="alpha"):
        exploration_step(tips, normal, target, alpha=1.5)
    with pytest.raises(ExplorationError, match="normal"):
        exploration_step(tips, np.zeros(3), target)
    with pytest.raises(ExplorationError, match="finger"):
        rest_length_gradient(tips, target, finger=3)
    with pytest.raises(ExplorationError, match="tips"):
        rest_length_gradient(tips[:2], target)
