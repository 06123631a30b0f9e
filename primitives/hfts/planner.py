"""Grasp planning in the HFTS: Alg. 1 with eq. 16's stochastic acceptance (Appendix E, Sec. III-D).

``build_hfts`` turns a cloud with outward normals into the hierarchy (eqs. 1-8);
``plan_grasp`` runs Alg. 1 on it: start at a random tuple of the first level below the
root (the 20 base partitions: the root level holds one node, so a search there has
nothing to move to), hill-climb ``max_iter`` steps per level with eq. 16's acceptance,
descend to a random child tuple, down to the fingertip units. The objective (eq. 15's
theta) is ``Q - alpha R``: the epsilon metric of the tuple's contacts and the reachability
residual from the table (the distance to its nearest entry; the prioritised lookup that also
gives the hand configuration, eq. 14, runs once, for the final contacts: only R enters theta).

Eq. 16 divides theta by the tuple's penalty. With eq. 2 as printed (a unit's value grows
to 1 away from rejected points and is 0.5 at them) a plain division would favour risky
contacts whenever theta > 0; we apply the factor in the direction the seed's prose asks
for (keep fingertips away from risky regions), for either sign of theta:
``score = theta * w if theta >= 0 else theta / w``, w the riskiest contact's value (eq. 10).

After the search, the hand: the table's configuration for the final contacts, the palm
pose from the rigid transform between its fingertip centres and the contacts pushed out by
the fingertip radius (``knowexec.world.allegro.hand_pose_for_contacts``), then a local
refinement of the joints (damped least squares per finger, alternating with the palm
fit: the seed's "local optimization of joint configuration" when R != 0). A collision
check of the hand's link boxes against the object (python-fcl against the mesh's BVH, or,
without a mesh, the cloud's points inside any box) closes the run. A run *succeeds* when
its grasp is force closure (Q > 0 at the final contacts), collision free and reached
(every fingertip centre within ``REACH_TOL`` of its target after the refinement).

Beyond the seed (``final_candidates > 1``, the default; 1 gives Alg. 1's result alone): the
deepest levels of our hierarchies have few neighbours per node (median group size 1 at the
last two levels of the jug), so Alg. 1 barely moves there and its final tuple is close to a
random descendant; its hand then collides or misses the contacts in about half the runs.
A run therefore gives a hand to Alg. 1's result first and, if that hand is not collision
free, reached and force closure, to up to ``final_candidates - 1`` other bottom-level
tuples, best eq. 16 score first: the visited tuples (any level) with Q > 0 and one random
bottom descendant of each, force-closure ones only. Every tuple costs one refinement
(Alg. 1's own result: up to ``hand_candidates``), at most ``max_refinements`` in all. This
is eq. 16's search with a colliding or unreachable final grasp treated as infeasible,
evaluated lazily in score order. The refinement's pad weight is 0.1 (was 0.3: with 0.3 the
fingertip centres of 9 of 16 final grasps on the spray bottle stayed > 4 mm off their
targets, with 0.1 none of them; collisions unchanged or fewer).
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import fcl
import numpy as np
import trimesh

from knowexec.primitives.hfts.fingertip_space import (CURVATURE_THRESHOLD, FINGERTIP_RADIUS, GAMMA,
                                                      fingertip_space)
from knowexec.primitives.hfts.graph import random_child, random_neighbour, random_node
from knowexec.primitives.hfts.hierarchy import BASE_PARTITIONS, BRANCHING, HFTS, HOP, LEAF_SIZE, build_hierarchy
from knowexec.primitives.hfts.quality import DEFAULT_EDGES, DEFAULT_MU, fast_epsilon
from knowexec.primitives.hfts.reachability import ReachabilityTable, contact_direction, contact_features_one
from knowexec.transforms import best_fit_transform, cross3
from knowexec.world.allegro import hand_pose_for_contacts

#: Weight alpha of the residual in theta = Q - alpha R (eq. 15; R in metres, Q dimensionless).
ALPHA = 4.0
#: Randomness zeta of eq. 16.
ZETA = 0.002
#: Table entries tried (refined, collision-checked) for the final contacts, nearest first.
HAND_CANDIDATES = 4
#: Bottom-level tuples given a hand per run (Alg. 1's result, then the best other visited
#: force-closure tuples; 1: Alg. 1's result alone) and the refinements all of them may use.
FINAL_CANDIDATES = 8
MAX_REFINEMENTS = 10
#: final_candidates > 1: visited tuples (per final candidate) whose bottom descendants compete.
SOURCE_FACTOR = 4
#: Refinement: the pad point's distance along the contact direction (m) and its weight
#: against the fingertip centre's.
PAD_LENGTH = 0.02
PAD_WEIGHT = 0.1
#: A fingertip centre farther than this from its target after refinement: the grasp is not reached.
REACH_TOL = 0.004


class PlanningError(ValueError):
    """Planner inputs that cannot plan (no hierarchy levels, bad parameters)."""


@dataclass(frozen=True)
class SearchState:
    """What a stop condition sees: the current grasp of Alg. 1 at one level."""

    depth: int
    nodes: tuple[int, ...]
    quality: float
    residual: float
    objective: float


@dataclass(frozen=True)
class GraspPlan:
    """A planned fingertip grasp (contacts in the cloud's frame; q in the hand's joint order)."""

    contacts: np.ndarray        # (3, 3) index, middle, thumb
    normals: np.ndarray         # (3, 3) outward unit normals at the contacts
    q: np.ndarray               # (12,) refined hand configuration
    palm_pose: np.ndarray       # (4, 4) palm frame in the cloud's frame
    quality: float              # Q at the contacts (> 0: force closure)
    residual: float             # R of the final contacts (eq. 13)
    time_s: float
    iterations: int
    collision_free: bool
    reach_error: float          # largest fingertip-centre error after refinement (m)
    objective: float            # theta = Q - alpha R of the final contacts
    initial_objective: float    # theta of Alg. 1's random start
    table_q: np.ndarray         # (12,) the table entry the refinement started from

    @property
    def force_closure(self) -> bool:
        return self.quality > 0.0

    @property
    def success(self) -> bool:
        """Stable and collision free, the criterion of Figure 14's runs."""
        return self.force_closure and self.collision_free and self.reach_error <= REACH_TOL


def build_hfts(points: np.ndarray, normals: np.ndarray, *, radius: float = FINGERTIP_RADIUS,
               curvature_threshold: float = CURVATURE_THRESHOLD, gamma: float = GAMMA,
               base_partitions: int = BASE_PARTITIONS, branching: int = BRANCHING,
               leaf_size: int = LEAF_SIZE, hop: int = HOP) -> HFTS:
    """The HFTS of a cloud with outward normals (eqs. 1-8): ``.levels``, ``.n_units``, ``.n_nodes``."""
    space = fingertip_space(points, normals, radius=radius, curvature_threshold=curvature_threshold, gamma=gamma)
    return build_hierarchy(space, base_partitions=base_partitions, branching=branching,
                           leaf_size=leaf_size, hop=hop)


# ------------------------------------------------------------------ the hand against the object
class ObjectCollider:
    """The object for the final collision check: an FCL BVH of its mesh, or its cloud."""

    def __init__(self, mesh: trimesh.Trimesh | None = None, points: np.ndarray | None = None) -> None:
        if mesh is None and points is None:
            raise PlanningError("an ObjectCollider needs the object's mesh or its cloud points")
        self.points = None if points is None else np.asarray(points, dtype=float)
        self.obj = None
        if mesh is not None:
            bvh = fcl.BVHModel()
            bvh.beginModel(len(mesh.vertices), len(mesh.faces))
            bvh.addSubModel(np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=np.int32))
            bvh.endModel()
            self.obj = fcl.CollisionObject(bvh, fcl.Transform())

    def collides(self, hand_model, q: np.ndarray, palm_pose: np.ndarray) -> bool:
        """Does any link box (fingers and palm; the fingertip spheres are the contacts) hit the object?"""
        poses, half = hand_model.link_boxes(q)
        world = palm_pose @ poses
        if self.obj is not None:
            req = fcl.CollisionRequest()
            for k in range(world.shape[0]):
                box = fcl.CollisionObject(fcl.Box(*(2.0 * half[k])), fcl.Transform(world[k, :3, :3], world[k, :3, 3]))
                if fcl.collide(box, self.obj, req, fcl.CollisionResult()):
                    return True
            return False
        local = np.einsum("kji,nkj->nki", world[:, :3, :3], self.points[:, None, :] - world[None, :, :3, 3])
        return bool(np.any(np.all(np.abs(local) < half[None], axis=2)))


def refine_configuration(hand_model, q: np.ndarray, points: np.ndarray, normals: np.ndarray,
                         iterations: int = 20, damping: float = 0.01, pad_length: float | None = None,
                         pad_weight: float | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """Joints and palm pose that put the fingertip centres at ``points + r normals`` with the
    pads facing the surface (the seed's local refinement when R != 0).

    Starts from ``hand_pose_for_contacts`` (fingertip centres only), then alternates a
    weighted palm fit of the centres *and* of a point ``pad_length`` along each pad
    direction (onto ``-normal``) with one damped least-squares step per finger on the
    same six residuals. Returns (q, palm_pose, largest remaining fingertip-centre error, m).
    """
    pad_length = PAD_LENGTH if pad_length is None else pad_length
    pad_weight = PAD_WEIGHT if pad_weight is None else pad_weight
    rows = np.hstack([points, normals])
    target = points + hand_model.fingertip_radius * normals
    dst = np.vstack([target, target - pad_length * normals])
    wts = np.array([1.0, 1.0, 1.0, pad_weight, pad_weight, pad_weight])
    q = hand_model.clip(np.asarray(q, dtype=float))
    pose = hand_pose_for_contacts(hand_model, q, rows)
    lam2 = damping ** 2
    chain_axes = [np.asarray(ch.axes, dtype=float) for ch in hand_model.chains]
    for _ in range(iterations):
        frames = hand_model.link_frames(q)                      # (3, 5, 4, 4): links 0-3, tip
        c, u = frames[:, 4, :3, 3], contact_direction(frames[:, 4])
        pose = best_fit_transform(np.vstack([c, c + pad_length * u]), dst, wts)
        tgt = (target - pose[:3, 3]) @ pose[:3, :3]             # into the palm frame
        pad = -normals @ pose[:3, :3]
        for f in range(3):
            axes = np.einsum("jab,jb->ja", frames[f, :4, :3, :3], chain_axes[f])    # joint axes, palm frame
            jp = cross3(axes, c[f] - frames[f, :4, :3, 3]).T                      # d(centre)/dq
            jd = pad_length * cross3(axes, u[f]).T                                # d(pad point - centre)/dq
            jm = np.vstack([jp, np.sqrt(pad_weight) * jd])
            e = np.concatenate([tgt[f] - c[f], np.sqrt(pad_weight) * pad_length * (pad[f] - u[f])])
            q[4 * f:4 * f + 4] += jm.T @ np.linalg.solve(jm @ jm.T + lam2 * np.eye(6), e)
        q = hand_model.clip(q)
        if np.max(np.abs(tgt - c)) < 1e-4:
            break
    frames = hand_model.link_frames(q)
    c, u = frames[:, 4, :3, 3], contact_direction(frames[:, 4])
    pose = best_fit_transform(np.vstack([c, c + pad_length * u]), dst, wts)
    tips = c @ pose[:3, :3].T + pose[:3, 3]
    return q, pose, float(np.max(np.linalg.norm(tips - target, axis=1)))


# ------------------------------------------------------------------ Alg. 1
@dataclass(frozen=True)
class _Eval:
    quality: float
    residual: float
    theta: float
    score: float


class _Objective:
    """theta (eq. 15) and eq. 16's penalised score of tuples, memoised per (level, tuple)."""

    def __init__(self, h: HFTS, table: ReachabilityTable, radius: float, mu: float, n_edges: int, alpha: float):
        self.h, self.table, self.radius = h, table, radius
        self.mu, self.n_edges, self.alpha = mu, n_edges, alpha
        self.memo: dict[tuple[int, tuple[int, ...]], _Eval] = {}

    def __call__(self, depth: int, node: np.ndarray) -> _Eval:
        key = (depth, tuple(int(j) for j in node))
        hit = self.memo.get(key)
        if hit is not None:
            return hit
        lv = self.h.levels[depth]
        p, n = lv.position[node], lv.normal[node]
        quality = fast_epsilon(p, n, self.mu, self.n_edges, self.h.centre, self.h.size)
        residual = self.table.residual(contact_features_one(p, n, self.radius))
        theta = quality - self.alpha * residual
        w = float(np.min(lv.penalty[node]))                                  # eq. 10
        score = theta * w if theta >= 0.0 else theta / w
        out = _Eval(quality, residual, theta, score)
        self.memo[key] = out
        return out


def _accept(old: float, new: float, zeta: float) -> float:
    """Eq. 16: the probability of switching from a grasp with score ``old`` to ``new``."""
    x = (old - new) / zeta
    return 0.0 if x > 700.0 else 1.0 / (1.0 + math.exp(x))


def plan_grasp(cloud_points: np.ndarray, cloud_normals: np.ndarray, *, hand_model, table: ReachabilityTable,
               seed: int | np.random.Generator, max_iter: int = 100,
               stop: Callable[[SearchState], bool] | None = None, hfts: HFTS | None = None,
               collider: ObjectCollider | None = None, object_mesh: trimesh.Trimesh | None = None,
               mu: float = DEFAULT_MU, n_edges: int = DEFAULT_EDGES, alpha: float = ALPHA,
               zeta: float = ZETA, hand_candidates: int = HAND_CANDIDATES,
               final_candidates: int = FINAL_CANDIDATES, max_refinements: int | None = MAX_REFINEMENTS) -> GraspPlan:
    """Alg. 1 on the cloud's HFTS (``hfts`` if given: build it once, plan many times).

    The collision check uses ``collider`` if given, else ``object_mesh``, else the cloud.
    ``stop(state)`` ends the search on the current level early (None: never, as in Fig. 14).
    The hand for the final contacts: up to ``hand_candidates`` table entries (the
    prioritised one, then the nearest) are refined and checked; the first that reaches the
    contacts collision free is kept, else the next of up to ``final_candidates`` bottom-level
    tuples (module docstring) gets its prioritised entry, at most ``max_refinements``
    refinements in all (None: ``hand_candidates`` per tuple); if none holds, Alg. 1's own
    result with its prioritised entry is returned.
    """
    t0 = time.perf_counter()
    if int(max_iter) != max_iter or max_iter < 0:
        raise PlanningError(f"max_iter must be an integer >= 0 (got {max_iter})")
    if int(final_candidates) != final_candidates or final_candidates < 1:
        raise PlanningError(f"final_candidates must be an integer >= 1 (got {final_candidates})")
    if not (zeta > 0.0 and alpha >= 0.0):
        raise PlanningError(f"zeta must be > 0 and alpha >= 0 (got zeta={zeta}, alpha={alpha})")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    h = hfts if hfts is not None else build_hfts(cloud_points, cloud_normals, radius=hand_model.fingertip_radius)
    objective = _Objective(h, table, hand_model.fingertip_radius, mu, n_edges, alpha)
    first = 1 if h.n_levels > 1 else 0
    iterations = 0
    g = None
    initial = None
    for depth in range(first, h.n_levels):
        g = random_node(h, depth, rng) if g is None else random_child(h, depth - 1, g, rng)   # lines 3, 9
        ev = objective(depth, g)
        if initial is None:
            initial = ev.theta
        for _ in range(max_iter):                                                          # lines 14-26
            cand = random_neighbour(h, depth, g, rng)
            ce = objective(depth, cand)
            iterations += 1
            if _accept(ev.score, ce.score, zeta) >= rng.random():
                g, ev = cand, ce
            if stop is not None and stop(SearchState(depth, tuple(int(j) for j in g), ev.quality,
                                                     ev.residual, ev.theta)):
                break
    bottom = h.n_levels - 1
    if collider is None:
        collider = ObjectCollider(mesh=object_mesh) if object_mesh is not None else \
            ObjectCollider(points=np.asarray(cloud_points, dtype=float))
    # the final level's tuples to give a hand: Alg. 1's result first, then (final_candidates > 1)
    # the best other force-closure tuples of the bottom level among the visited tuples (any
    # level) and one random bottom descendant each (the deepest levels of the hierarchy have
    # few neighbours, so Alg. 1 barely moves there), best score first
    own = tuple(int(j) for j in g)
    tuples = [own]
    if final_candidates > 1:
        sources = sorted(((ev.score, key) for key, ev in objective.memo.items() if ev.quality > 0.0),
                         reverse=True)[:SOURCE_FACTOR * final_candidates]
        pool: dict[tuple[int, ...], float] = {}
        for _, (depth, t) in sources:
            node = np.asarray(t, dtype=np.int64)
            for d in range(depth, bottom):
                node = random_child(h, d, node, rng)
            key = tuple(int(j) for j in node)
            ev = objective(bottom, node)
            if key != own and ev.quality > 0.0:
                pool[key] = ev.score
        tuples += sorted(pool, key=pool.get, reverse=True)[:final_candidates - 1]
    budget = hand_candidates * len(tuples) if max_refinements is None else max(max_refinements, 1)
    chosen = None
    for t in tuples:
        node = np.asarray(t, dtype=np.int64)
        ev = objective(bottom, node)
        if chosen is not None and budget <= 0:
            break
        if chosen is not None and ev.quality <= 0.0:
            continue
        units = h.order[h.levels[bottom].start[node]]
        points, normals = h.space.points[units], h.space.normals[units]
        # Alg. 1's result: hand_candidates entries; the others (and a result that is not force
        # closure, then only a fallback): the prioritised entry
        hands = hand_candidates if chosen is None and (ev.quality > 0.0 or len(tuples) == 1) else 1
        hand, budget = _hand_for_contacts(hand_model, table, collider, points, normals, hands, budget)
        if chosen is None:
            chosen = (ev, points, normals, hand)          # Alg. 1's own result: the fallback
        if ev.quality > 0.0 and hand[3] and hand[2] <= REACH_TOL:
            chosen = (ev, points, normals, hand)
            break
    final, points, normals, (q, pose, reach, free, q0) = chosen
    return GraspPlan(contacts=points, normals=normals, q=q, palm_pose=pose, quality=final.quality,
                     residual=final.residual, time_s=time.perf_counter() - t0, iterations=iterations,
                     collision_free=free, reach_error=reach, objective=final.theta,
                     initial_objective=float(initial), table_q=q0)


def _hand_for_contacts(hand_model, table: ReachabilityTable, collider: ObjectCollider, points: np.ndarray,
                       normals: np.ndarray, hand_candidates: int, budget: int):
    """The hand for three contacts: the prioritised table entry (eq. 14's joint_g*) first, then
    the next nearest entries, each refined (one unit of ``budget`` each, at least one); the
    first that reaches the contacts without touching the object wins, else the prioritised one.
    Returns ((q, palm_pose, reach_error, collision_free, table_q), budget left)."""
    feats = contact_features_one(points, normals, hand_model.fingertip_radius)
    q_star, _, row_star = table.query(feats)
    rows, _ = table.candidates(feats, hand_candidates)
    starts = [q_star] + [table.q[r].astype(float) for r in rows if r != row_star]
    best = None
    for q0 in starts[:max(1, hand_candidates)]:
        if best is not None and budget <= 0:
            break
        q, pose, reach = refine_configuration(hand_model, q0, points, normals)
        budget -= 1
        free = not collider.collides(hand_model, q, pose)
        if best is None:
            best = (q, pose, reach, free, q0)
        if free and reach <= REACH_TOL:
            best = (q, pose, reach, free, q0)
            break
    return best, budget
