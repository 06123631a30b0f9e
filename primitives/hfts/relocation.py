"""Fingertip relocation in the HFTS: Alg. 2 of Appendix E (Sec. V-A, eqs. 19-20).

When the grasp has left the stability model, one fingertip (F1, index, or F2, middle; never
the thumb) is moved so that the grasp's rest lengths approach the desired ones L* (the rest
lengths of the nearest Gaussian, the caller's business). ``relocate`` is Alg. 2 for one
fingertip f_o, ``plan_relocation`` runs it for F1 and F2 and keeps the lower eq. 19 value.

* **Rest lengths** (``rest_lengths``): as the object-level impedance controller measures them
  (``primitives/object_impedance.py``): L_i = |c_i - mean(c)|, c_i = p_i + r n_i the fingertip
  sphere's centre (contact point p_i, outward normal n_i, r = the model's fingertip radius).
* **The search space.** A node of the product graph is a tuple of m = 3 nodes of one level
  (``graph.py``). Eq. 20 prunes every tuple whose component i != f_o does not contain the old
  contact of fingertip i (read component-wise: phi_old^(i) is a subset of phi_new^(i)). Among
  the neighbours of a tuple that respects eq. 20 (same level: every component to a hop-h
  neighbour, itself included; up: every component to its parent; down: to a child; eq. 11),
  those that pass eq. 20 are exactly the tuples whose fixed components are the old contacts'
  ancestors at that level (an ancestor is its own 0-hop neighbour, the parent of the level-d
  ancestor is the level-(d-1) ancestor, one child is the level-(d+1) ancestor). The flood fill
  therefore enumerates those directly (no tuple that eq. 20 would prune is generated) and moves
  only f_o's component: a single-variable search, as the seed says. ``eq20_prune`` is the rule
  itself (on unit sets); the tests check it on every accepted tuple.
* **Fixed fingertips at their exact points.** In L and in R the fixed fingertips are at their
  current contacts (points and normals given), not at their ancestors' means; the relocated one
  is at its node's mean point and normal (eq. 3). R_o (Alg. 2, line 1) is R of the current
  contacts. The tuple penalty w (eq. 10) is the literal one: the smallest eq. 3 penalty of the
  tuple's three nodes (the fixed ones' ancestors at that level). Dividing theta* by w (line 11)
  makes a risky tuple (w -> 0.5) costlier, the intent of eq. 10.
* **The flood fill** (lines 3-15): FIFO queue, started with the neighbours of phi_old (its
  bottom-level group and its parent; the fringe goes up to the root and down to the units); a tuple is evaluated once (a tuple that lost against
  phi* once loses against every later phi*, which only improves: skipping it changes nothing);
  a popped tuple is "explored". Lines 6-11 are evaluated lazily and exactly: the acceptance
  test needs |L - L*| / w < best first (cheap, no table lookup), and then the nearest table
  entry within min(R_o + eps_R, (best w - |L - L*|) / beta), one bounded k-d query; a tuple
  that fails either is rejected, as Alg. 2 rejects it (pruned or not better, it pushes nothing).
* **The result is a fingertip unit.** The seed says the search ends at the bottom level; ours
  does not always (a coarse node's mean can beat its descendants'). If phi* is not at the
  bottom, it is followed down to the bottom by its best child (lowest theta*/w among the
  children not pruned by the R bound, the lowest theta*/w if all are), so the returned point is
  a fingertip unit on the cloud with its own normal. ``Relocation.descended`` counts the levels.

``RelocationIndex`` (``relocation_index(h, radius)``, ~1 ms) holds what does not change while a
grasp is held: the levels flattened into global node arrays, every node's fingertip centre,
the k-d tree of the units (``contact_node``), and a memo of R per grasp: R of a candidate
depends only on the fixed fingertips' contacts (not on L*), so calls for the same grasp reuse
it (exact keys by default; ``reuse_within`` m lets contacts that moved less than that share a
memo, R then being that of the memo's contacts). Build the index once per HFTS and pass it as
``index=``; without it every call builds one and starts with an empty memo. The residual
queries (a 9-D k-d tree over 10^6 entries, 50-300 us each) are nearly all of a call's time.

Defaults, measured (the six test objects of Fig. 13, their planned grasps, the 10^6 table, 200
targets in the 0.02 m ball per object, /tmp sweep of benchmarks/relocation.py's path; mean
|L - L*| (mm), mean and 95th percentile of R - R_o (mm)):

    beta | eps_R   0.002               0.005               0.01
    0.0            12.03  0.16 / 1.69  11.35  1.00 / 4.82  11.19  1.39 / 6.44
    0.5            12.25 -0.60 / 1.62  11.68 -0.05 / 4.18  11.48  0.16 / 5.89
    1.0            12.74 -1.23 / 0.81  12.33 -0.94 / 2.73  12.22 -0.84 / 3.48
    2.0            13.49 -1.75 / 0.45  13.39 -1.70 / 0.45  13.39 -1.70 / 0.45

* ``BETA`` = 0.5 (R and |L - L*| both in metres): the relocated grasps are on average as
  reachable as the planned ones (R - R_o = -0.05 mm) for 0.3 mm more residual than beta = 0,
  which lets R grow by 1 mm on average; beta >= 1 buys reachability with 0.7-1.7 mm of residual.
* ``EPS_R`` = 0.005 m: the fringe may not go more than 5 mm of R beyond the current grasp's
  (R_o is 11-16 mm for the planned grasps; the planner's reach tolerance is 4 mm); 2 mm costs
  0.6 mm of residual, 10 mm gains 0.2 mm and lets R grow by up to 6 mm.

Measured (``.venv/bin/python benchmarks/relocation.py``, 1000 targets per object, 2 shared
cores): mean residual |L - L*| 11.0-12.3 mm from 14.9 mm at the start (Appendix D's local
exploration: 14.4-15.5 mm; the best any one fingertip unit gives F1 or F2, reachability
ignored: 5.4-6.9 mm: Alg. 2 is a local search, the fringe rarely climbs because a parent's
mean seldom beats its best child). One ``plan_relocation`` call (F1 then F2): 0.56-0.87 ms
mean, 95th percentile 0.73-2.30 ms with the grasp's memo warm; 3.0-15.3 ms mean with an empty
memo (contacts never seen, every R a k-d query); the seed's Fig. 23: 19.4-38.6 ms. Tuples
explored: 17-41 per fingertip (the seed: 138-279); the printed Alg. 2, which generates every
product-graph neighbour and lets eq. 20 prune it, would pop 2.9e3-2.9e5.
"""
from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field

import numba
import numpy as np
from scipy.spatial import cKDTree

from knowexec.primitives.hfts.hierarchy import HFTS
from knowexec.primitives.hfts.reachability import ReachabilityTable, contact_features_one

#: Weight beta of the reachability residual in eq. 19 (both in metres; module doc).
BETA = 0.5
#: Tolerance eps_R (m) of Alg. 2's reachability pruning (line 6; module doc).
EPS_R = 0.005
#: The fingertips Alg. 2 may relocate: F1 (index) and F2 (middle); the thumb F3 stays.
RELOCATABLE = (0, 1)
#: Grasps (fixed-contact pairs) whose residuals an index memoises before it forgets them all.
MEMO_GRASPS = 64
N_TIPS = 3


class RelocationError(ValueError):
    """Inputs Alg. 2 cannot work with (shapes, fingertip index, parameters)."""


# ----------------------------------------------------------------------------- rest lengths
def rest_lengths(contacts: np.ndarray, normals: np.ndarray, radius: float) -> np.ndarray:
    """(..., 3) rest lengths L_i = |c_i - mean(c)| of contact triples (..., 3, 3), c_i = p_i + r n_i
    (the impedance controller's fingertip sphere centres and virtual-frame origin)."""
    c = np.asarray(contacts, dtype=float) + float(radius) * np.asarray(normals, dtype=float)
    return np.linalg.norm(c - c.mean(axis=-2, keepdims=True), axis=-1)


# ----------------------------------------------------------------------------- the index
@dataclass(frozen=True)
class RelocationIndex:
    """An HFTS's levels as global node arrays (node g of depth d is ``offset[d] + j``)."""

    h: HFTS
    radius: float
    offset: np.ndarray          # (n_levels + 1,) first global index of each level
    depth: np.ndarray           # (N,) level of each node
    parent: np.ndarray          # (N,) global parent (-1 at the root)
    child_start: np.ndarray     # (N,) global children [start, end)
    child_end: np.ndarray
    group_start: np.ndarray     # (N,) global same-level neighbours [start, end) (eq. 4)
    group_end: np.ndarray
    position: np.ndarray        # (N, 3) node means (eq. 3)
    normal: np.ndarray          # (N, 3)
    centre: np.ndarray          # (N, 3) position + radius * normal: the fingertip centre at the node
    penalty: np.ndarray         # (N,) eq. 3
    unit_start: np.ndarray      # (N,) the node's units: h.order[unit_start:unit_end]
    unit_end: np.ndarray
    leaf_of_unit: np.ndarray    # (n_units,) the bottom-level global node of each unit
    unit_tree: cKDTree          # over the units' positions
    residuals: list = field(default_factory=list, compare=False, repr=False)   # R memos per grasp (module doc)
    current: dict = field(default_factory=dict, compare=False, repr=False)     # R_o per contact triple

    @property
    def n_nodes(self) -> int:
        return int(self.depth.shape[0])

    @property
    def bottom(self) -> int:
        return int(self.offset.shape[0] - 2)

    def ancestors(self, leaf: int) -> np.ndarray:
        """(n_levels,) the global ancestors of a bottom node, root first, the leaf last."""
        out = np.empty(self.bottom + 1, dtype=np.int64)
        g = int(leaf)
        for d in range(self.bottom, -1, -1):
            out[d] = g
            g = int(self.parent[g])
        return out


def relocation_index(h: HFTS, radius: float) -> RelocationIndex:
    """Everything Alg. 2 needs that does not change while the grasp is held (module doc)."""
    if not (math.isfinite(radius) and radius > 0.0):
        raise RelocationError(f"radius must be the fingertip radius in m (> 0), got {radius}")
    sizes = np.array([lv.n_nodes for lv in h.levels])
    offset = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    cat = np.concatenate
    depth = cat([np.full(n, d, dtype=np.int64) for d, n in enumerate(sizes)])
    parent = cat([np.where(lv.parent >= 0, lv.parent + offset[max(d - 1, 0)], -1) for d, lv in enumerate(h.levels)])
    nxt = [offset[min(d + 1, len(sizes))] for d in range(len(sizes))]
    child_start = cat([lv.child_start + nxt[d] for d, lv in enumerate(h.levels)])
    child_end = cat([lv.child_end + nxt[d] for d, lv in enumerate(h.levels)])
    group_start = cat([lv.group_start + offset[d] for d, lv in enumerate(h.levels)])
    group_end = cat([lv.group_end + offset[d] for d, lv in enumerate(h.levels)])
    position = cat([lv.position for lv in h.levels])
    normal = cat([lv.normal for lv in h.levels])
    bottom = h.levels[-1]
    leaf_of_unit = np.empty(h.n_units, dtype=np.int64)
    leaf_of_unit[h.order[bottom.start]] = offset[-2] + np.arange(bottom.n_nodes)
    return RelocationIndex(
        h=h, radius=float(radius), offset=offset, depth=depth, parent=parent.astype(np.int64),
        child_start=child_start.astype(np.int64), child_end=child_end.astype(np.int64),
        group_start=group_start.astype(np.int64), group_end=group_end.astype(np.int64),
        position=position, normal=normal, centre=position + radius * normal,
        penalty=cat([lv.penalty for lv in h.levels]),
        unit_start=cat([lv.start for lv in h.levels]).astype(np.int64),
        unit_end=cat([lv.end for lv in h.levels]).astype(np.int64),
        leaf_of_unit=leaf_of_unit, unit_tree=cKDTree(h.space.points))


def _check_index(index: RelocationIndex | None, h: HFTS, radius: float) -> RelocationIndex:
    if index is None:
        return relocation_index(h, radius)
    if index.h is not h:
        raise RelocationError("index was built for another HFTS; build it with relocation_index(h, radius)")
    if abs(index.radius - radius) > 1e-12:
        raise RelocationError(f"index was built for fingertip radius {index.radius}, the hand's is {radius}")
    return index


def _triple(name: str, a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.shape != (N_TIPS, 3) or not np.isfinite(a).all():
        raise RelocationError(f"{name} must be a finite (3, 3) array (index, middle, thumb rows), got shape {a.shape}")
    return a


def contact_node(h: HFTS, contacts: np.ndarray, index: RelocationIndex | None = None) -> np.ndarray:
    """(3,) the bottom-level tuple phi_old holding the current contacts: each contact's nearest
    unit's leaf (local indices of the bottom level, like ``graph.py``'s tuples)."""
    p = _triple("contacts", contacts)
    tree = index.unit_tree if index is not None else cKDTree(h.space.points)
    _, units = tree.query(p)
    if index is not None:
        return index.leaf_of_unit[units] - index.offset[-2]
    bottom = h.levels[-1]
    leaf = np.empty(h.n_units, dtype=np.int64)
    leaf[h.order[bottom.start]] = np.arange(bottom.n_nodes)
    return leaf[units]


def eq20_prune(h: HFTS, old: np.ndarray, depth: int, new: np.ndarray, fingertip: int) -> bool:
    """Eq. 20: True when some fingertip i != f_o has its old contact (bottom tuple ``old``) outside
    component i of the tuple ``new`` of level ``depth`` (component-wise subset)."""
    bottom = h.levels[-1]
    lv = h.levels[depth]
    for i in range(len(old)):
        if i == fingertip:
            continue
        unit = h.order[bottom.start[old[i]]]
        if unit not in set(h.order[lv.start[new[i]]:lv.end[new[i]]].tolist()):
            return True
    return False


# ----------------------------------------------------------------------------- Alg. 2
@dataclass(frozen=True)
class Relocation:
    """Alg. 2's answer for one fingertip (object / cloud frame)."""

    fingertip: int              # 0 F1 index, 1 F2 middle
    point: np.ndarray           # (3,) the new contact p_hat (a fingertip unit; the current contact if none is better)
    normal: np.ndarray          # (3,) its outward normal
    value: float                # eq. 19: |L - L*| + beta R at the returned contacts
    score: float                # value / w (Alg. 2 line 11's criterion)
    rest_lengths: np.ndarray    # (3,) L at the returned contacts (the others unchanged)
    residual: float             # R (eq. 13) at the returned contacts
    residual_old: float         # R_o
    moved: bool                 # False: no tuple beat phi_old; point is the current contact
    depth: int                  # level of phi* when the flood fill ended
    descended: int              # levels phi* was followed down to reach a unit
    explored: int               # tuples popped from the queue (eq. 20's survivors: all we generate)
    literal_pops: int           # pops of the printed Alg. 2, eq. 20's pruned tuples and repeats included
    accepted: tuple[tuple[int, tuple[int, ...]], ...]   # every (level, tuple) that became phi*
    seconds: float


def _rest3(c: np.ndarray) -> np.ndarray:
    return np.linalg.norm(c - c.mean(axis=0), axis=1)


@numba.njit(cache=True)
def _rest_gap(centres: np.ndarray, fo: int, node_centre: np.ndarray, target: np.ndarray) -> float:
    """|L - L*| with fingertip ``fo``'s sphere centre moved to ``node_centre`` (eq. 19's first term)."""
    m = np.empty(3)
    for a in range(3):
        m[a] = (centres[0, a] + centres[1, a] + centres[2, a] - centres[fo, a] + node_centre[a]) / 3.0
    s = 0.0
    for i in range(3):
        c = node_centre if i == fo else centres[i]
        dx, dy, dz = c[0] - m[0], c[1] - m[1], c[2] - m[2]
        e = math.sqrt(dx * dx + dy * dy + dz * dz) - target[i]
        s += e * e
    return math.sqrt(s)


def _residual_memo(ix: RelocationIndex, table: ReachabilityTable, fo: int, p: np.ndarray, n: np.ndarray,
                   reuse_within: float) -> dict:
    """The memo of R for fingertip ``fo``'s candidates with the other two at ``p``, ``n``: the one
    of a grasp whose fixed contacts are all within ``reuse_within`` m (0: identical) of these, or a new one."""
    fixed = [i for i in range(N_TIPS) if i != fo]
    pf, nf = p[fixed], n[fixed]
    for memo in ix.residuals:
        if memo["table"] is table and memo["fo"] == fo:
            if reuse_within == 0.0:
                if np.array_equal(memo["p"], pf) and np.array_equal(memo["n"], nf):
                    return memo
            elif np.max(np.linalg.norm(memo["p"] - pf, axis=1)) <= reuse_within \
                    and np.max(np.linalg.norm(memo["n"] - nf, axis=1)) <= reuse_within / ix.radius:
                return memo
    if len(ix.residuals) >= MEMO_GRASPS:
        ix.residuals.pop(0)
    memo = {"table": table, "fo": fo, "p": pf.copy(), "n": nf.copy()}
    ix.residuals.append(memo)
    return memo


def current_residual(table: ReachabilityTable, contacts: np.ndarray, normals: np.ndarray, radius: float) -> float:
    """R (eq. 13) of a contact triple: Alg. 2's R_o for the current contacts."""
    feats = contact_features_one(_triple("contacts", contacts), _triple("normals", normals), float(radius))
    return float(table.tree.query(feats * table.weights, k=1)[0])


def relocate(h: HFTS, table: ReachabilityTable, hand_model, contacts: np.ndarray, normals: np.ndarray,
             rest_target: np.ndarray, fingertip: int, *, eps_R: float = EPS_R, beta: float = BETA,
             index: RelocationIndex | None = None, reuse_within: float = 0.0,
             residual_old: float | None = None) -> Relocation:
    """Alg. 2: where to move fingertip ``fingertip`` (0 F1, 1 F2) so that the rest lengths approach
    ``rest_target`` (3,), the other two staying at their current ``contacts`` (3, 3, object frame,
    the HFTS's), ``normals`` (3, 3) outward. See the module doc; ``index``: ``relocation_index``;
    ``reuse_within``: reuse the residual memo of fixed contacts this close (m; 0: identical only);
    ``residual_old``: R of the current contacts if known (``plan_relocation`` computes it once)."""
    t0 = time.perf_counter()
    radius = float(hand_model.fingertip_radius)
    ix = _check_index(index, h, radius)
    p_now, n_now = _triple("contacts", contacts), _triple("normals", normals)
    target = np.asarray(rest_target, dtype=float)
    if target.shape != (N_TIPS,) or not np.isfinite(target).all():
        raise RelocationError(f"rest_target must be 3 finite rest lengths (m), got {rest_target!r}")
    if fingertip not in RELOCATABLE:
        raise RelocationError(f"fingertip must be 0 (F1, index) or 1 (F2, middle), got {fingertip!r}; the thumb stays")
    if not (math.isfinite(eps_R) and eps_R >= 0.0):
        raise RelocationError(f"eps_R must be a finite residual tolerance >= 0 m, got {eps_R}")
    if not (math.isfinite(beta) and beta >= 0.0):
        raise RelocationError(f"beta must be a finite weight >= 0, got {beta}")
    if not (math.isfinite(reuse_within) and reuse_within >= 0.0):
        raise RelocationError(f"reuse_within must be a finite distance >= 0 m (0: exact contacts), got {reuse_within}")
    fo = int(fingertip)
    fixed = [i for i in range(N_TIPS) if i != fo]

    # phi_old and its ancestors (the fixed components of every tuple eq. 20 lets through)
    _, units = ix.unit_tree.query(p_now)
    leaves = ix.leaf_of_unit[units]
    anc = np.stack([ix.ancestors(g) for g in leaves])                # (3, n_levels) global
    pen_fixed = ix.penalty[anc[fixed]].min(axis=0)                    # (n_levels,) the fixed components' w
    gsize = ix.group_end - ix.group_start
    csize = ix.child_end - ix.child_start
    weights, tree = table.weights, table.tree
    memo = _residual_memo(ix, table, fo, p_now, n_now, reuse_within)
    centres = p_now + radius * n_now
    pts, nrm = p_now.copy(), n_now.copy()

    def residual(g: int, bound: float) -> float:
        """R of the tuple with fo at node g if it is < bound, else inf (memoised per grasp)."""
        hit = memo.get(g)
        if hit is not None:
            r, exact = hit
            if exact:
                return r if r < bound else math.inf
            if r >= bound:                                            # known: R >= r >= bound
                return math.inf
        pts[fo], nrm[fo] = ix.position[g], ix.normal[g]
        r, _ = tree.query(contact_features_one(pts, nrm, radius) * weights, k=1, distance_upper_bound=bound)
        r = float(r)
        memo[g] = (r, True) if math.isfinite(r) else (max(bound, hit[0] if hit else 0.0), False)
        return r

    # Alg. 2 line 1: R_o of the current contacts; phi* = phi_old (the current contacts, exactly)
    if residual_old is None:
        key = p_now[fo].tobytes() + n_now[fo].tobytes()
        residual_old = memo.get(key)
        if residual_old is None:
            residual_old = memo[key] = current_residual(table, p_now, n_now, radius)
    r_o = float(residual_old)
    bound_r = r_o + eps_R
    l_old = _rest3(centres)
    best_theta = float(np.linalg.norm(l_old - target)) + beta * r_o     # eq. 19
    best_score = best_theta / float(ix.penalty[leaves].min())           # eq. 10 of phi_old
    best_g, best_r = -1, r_o
    accepted: list[tuple[int, tuple[int, ...]]] = []

    leaf_fo = int(leaves[fo])
    seen = {leaf_fo}
    queue: deque[int] = deque()
    literal = 0                                   # pops of the printed Alg. 2 (eq. 20's prunes included)

    def push_neighbours(g: int) -> int:           # eq. 11, restricted to eq. 20's survivors (module doc)
        d = int(ix.depth[g])
        new = []
        for k in range(int(ix.group_start[g]), int(ix.group_end[g])):
            if k not in seen:
                new.append(k)
        par = int(ix.parent[g])
        if par >= 0 and par not in seen:
            new.append(par)
        for k in range(int(ix.child_start[g]), int(ix.child_end[g])):
            if k not in seen:
                new.append(k)
        seen.update(new)
        queue.extend(new)
        comps = anc[:, d].copy()
        comps[fo] = g
        return int(np.prod(gsize[comps]) - 1 + (par >= 0) + np.prod(csize[comps]))

    literal += push_neighbours(leaf_fo)                               # line 3
    explored = 0
    while queue:                                                      # lines 4-15
        g = queue.popleft()
        explored += 1
        d = int(ix.depth[g])
        w = float(min(ix.penalty[g], pen_fixed[d]))                   # eq. 10
        dl = _rest_gap(centres, fo, ix.centre[g], target)
        if dl / w >= best_score:                                      # line 11 fails whatever R is
            continue
        bound = bound_r if beta == 0.0 else min(bound_r, (best_score * w - dl) / beta)
        r = residual(g, bound)
        if not math.isfinite(r):                                      # line 6 (R > R_o + eps_R) or line 11
            continue
        theta = dl + beta * r                                         # eq. 19
        if theta / w < best_score:                                    # line 11
            best_theta, best_score, best_g, best_r = theta, theta / w, g, r
            tup = anc[:, d] - ix.offset[d]
            tup[fo] = g - ix.offset[d]
            accepted.append((d, tuple(int(x) for x in tup)))
            literal += push_neighbours(g)                             # line 13

    end_depth = int(ix.depth[best_g]) if best_g >= 0 else ix.bottom
    descended = 0
    g = best_g
    while g >= 0 and int(ix.depth[g]) < ix.bottom:                    # to a fingertip unit (module doc)
        d = int(ix.depth[g]) + 1
        cand = []
        for k in range(int(ix.child_start[g]), int(ix.child_end[g])):
            w = float(min(ix.penalty[k], pen_fixed[d]))
            r_full = residual(k, math.inf)
            theta = _rest_gap(centres, fo, ix.centre[k], target) + beta * r_full
            cand.append((r_full > bound_r, theta / w, theta, r_full, k))
        _, best_score, best_theta, best_r, g = min(cand)
        descended += 1

    if best_g < 0:
        point, normal, rl = p_now[fo].copy(), n_now[fo].copy(), l_old
    else:
        c = centres.copy()
        c[fo] = ix.centre[g]
        point, normal, rl = ix.position[g].copy(), ix.normal[g].copy(), _rest3(c)
    return Relocation(fingertip=fo, point=point, normal=normal, value=float(best_theta), score=float(best_score),
                      rest_lengths=rl, residual=float(best_r), residual_old=r_o, moved=best_g >= 0,
                      depth=end_depth, descended=descended, explored=explored, literal_pops=literal,
                      accepted=tuple(accepted), seconds=time.perf_counter() - t0)


@dataclass(frozen=True)
class RelocationChoice:
    """``plan_relocation``'s answer: the winner and every fingertip's result."""

    best: Relocation                        # the lowest eq. 19 value (ties: the lower fingertip index)
    candidates: tuple[Relocation, ...]      # in the order of ``fingertips``
    seconds: float                          # both searches, one after the other


def plan_relocation(h: HFTS, table: ReachabilityTable, hand_model, contacts: np.ndarray, normals: np.ndarray,
                    rest_target: np.ndarray, *, fingertips: tuple[int, ...] = RELOCATABLE, eps_R: float = EPS_R,
                    beta: float = BETA, index: RelocationIndex | None = None,
                    reuse_within: float = 0.0) -> RelocationChoice:
    """Alg. 2 for each of ``fingertips`` (F1 and F2 "in parallel": here one after the other);
    the one with the lower eq. 19 value wins (Appendix E, Sec. V-A)."""
    t0 = time.perf_counter()
    if not fingertips or any(f not in RELOCATABLE for f in fingertips):
        raise RelocationError(f"fingertips must be a non-empty subset of (0, 1) (F1, F2), got {fingertips!r}")
    ix = _check_index(index, h, float(hand_model.fingertip_radius))
    key = (id(table), np.asarray(contacts, dtype=float).tobytes(), np.asarray(normals, dtype=float).tobytes())
    hit = ix.current.get(key)
    if hit is not None and hit[0] is table:
        r_o = hit[1]
    else:
        if len(ix.current) >= MEMO_GRASPS:
            ix.current.clear()
        r_o = current_residual(table, contacts, normals, ix.radius)
        ix.current[key] = (table, r_o)
    out = tuple(relocate(h, table, hand_model, contacts, normals, rest_target, f, eps_R=eps_R, beta=beta, index=ix,
                         reuse_within=reuse_within, residual_old=r_o)
                for f in fingertips)
    best = min(out, key=lambda r: (r.value, r.fingertip))
    return RelocationChoice(best=best, candidates=out, seconds=time.perf_counter() - t0)
