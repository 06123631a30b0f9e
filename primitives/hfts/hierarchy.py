"""The hierarchy G_Phi of a fingertip space (Appendix E, Sec. III-B, eqs. 3-8).

Phi is partitioned top-down: the root holds every fingertip unit; the second level has
``base_partitions`` (20) partitions, every further split makes ``branching`` (4) children;
a partition of at most ``leaf_size`` (10) units is not split again, its units are
"directly extended" to the next level as single-unit nodes, which then continue one child
each until every branch has reached single units: the bottom level holds every unit as
its own node, and every level is a partition of Phi (a valid surrogate, eq. 5).

Balance ("in this way, we can guarantee a balanced partitioning tree", under eq. 8; the
seed's Fig. 14 has 5-6 levels for 2273-3207 units): the number of levels L is fixed first
(``planned_levels``): the fewest for which ``base_partitions * branching^(L-3)`` partitions
of ``leaf_size`` units hold Phi (5 levels up to 3200 units, 6 up to 12800). A node of
depth d >= 1 holds at most ``leaf_size * branching^(L-2-d)`` units (its *capacity*), so
every branch ends (<= leaf_size units) by depth L-2 and the bottom is depth L-1. Units go
to their nearest centre (L2 in R^3) while the centres' capacities allow; where a centre
would be over-full the assignment is greedy by distance (closest unit-centre pairs first,
a full centre takes no more units). With nearest-centre partitions alone a few large
branches needed 8-9 levels while the others ended early in chains of single units whose
hop-h neighbourhoods held 1-5 nodes, so Alg. 1's last levels barely searched.

Partition centres (eqs. 6-8): a Gaussian process with the thin-plate kernel
``k(r) = 2 r^3 - 3 Omega r^2 + Omega^3`` (eq. 7), Omega the partition's diameter (eq. 8),
trained on the centres chosen so far (inputs: positions; outputs: the signed distance
y = 0 on the surface and the normal), predicts every unit's variance v(y) and mean normal
m(n). A unit becomes a centre when ``v(y) > V_thresh`` or ``m(n)^T n < theta_thresh``, the
thresholds "selected online to control the number of output centres". Where the seed is
ambiguous (the order units are fed to the filter, how the thresholds move together) we
choose: one combined threshold on ``s = v(y) / k(0) * (1 + (1 - m(n)^T n) / 2)`` is lowered
until one more unit crosses it, i.e. the next centre is the argmax of s (a unit far from
the centres so far, more so where the predicted normal disagrees with its own); the first
centre is the unit nearest the partition's mean; the GP's noise variance is 1e-3 k(0).
(Taking the two criteria as a plain "or", max(v / k(0), (1 - m^T n) / 2), let the normal
term pick clusters of centres on a cylinder's side and left a few partitions with a
quarter of the units: 10 levels instead of 8 for 3456 units.) This is deterministic (no
seed). Units then go to their centres as described above.

Nodes (eq. 3): position and normal are the means over the node's units (the normal then
normalised), the penalty is the mean of the units' eq. 2 penalties.

Edges (eq. 4): nodes of one level are neighbours if their hop distance in the partition
tree is <= h (h = 4): same parent (2 hops) or same grandparent (4 hops); a node counts as
its own neighbour (0 hops). Nodes are stored level by level in depth-first order, so the
neighbours of a node are one contiguous index range of its level.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError
from scipy.spatial.distance import cdist, pdist

from knowexec.primitives.hfts.fingertip_space import FingertipSpace

BASE_PARTITIONS = 20
BRANCHING = 4
LEAF_SIZE = 10
HOP = 4
GP_NOISE = 1e-3


class HierarchyError(ValueError):
    """Parameters of the hierarchy that cannot build one."""


@dataclass(frozen=True)
class Level:
    """One level (surrogate, eq. 5) of G_Phi. Index ranges are [start, end)."""

    start: np.ndarray          # (n,) this node's units: HFTS.order[start:end]
    end: np.ndarray
    parent: np.ndarray         # (n,) node in the level above (-1 for the root)
    child_start: np.ndarray    # (n,) children in the level below (empty at the bottom)
    child_end: np.ndarray
    group_start: np.ndarray    # (n,) neighbours (hop <= h, eq. 4) in this level
    group_end: np.ndarray
    position: np.ndarray       # (n, 3) eq. 3's p: mean unit position
    normal: np.ndarray         # (n, 3) mean unit normal, normalised
    penalty: np.ndarray        # (n,) eq. 3

    @property
    def n_nodes(self) -> int:
        return int(self.start.shape[0])


@dataclass(frozen=True)
class HFTS:
    """The hierarchy of one fingertip space: ``levels[0]`` is the root, ``levels[-1]`` the units."""

    space: FingertipSpace
    order: np.ndarray           # (n_units,) a permutation: every node's units are a contiguous slice
    levels: tuple[Level, ...]
    hop: int
    centre: np.ndarray          # (3,) the units' centroid (the torque origin of Q)
    size: float                 # largest distance of a unit from the centre (Q's torque scaling)

    @property
    def n_units(self) -> int:
        return self.space.n_units

    @property
    def n_levels(self) -> int:
        return len(self.levels)

    @property
    def n_nodes(self) -> int:
        return int(sum(lv.n_nodes for lv in self.levels))

    def units(self, depth: int, node: int) -> np.ndarray:
        """The fingertip units (rows of ``space``) of one node."""
        lv = self.levels[depth]
        return self.order[lv.start[node]:lv.end[node]]


def thin_plate_kernel(r: np.ndarray, omega: float) -> np.ndarray:
    """Eq. 7: k = 2 r^3 - 3 Omega r^2 + Omega^3."""
    return 2.0 * r ** 3 - 3.0 * omega * r ** 2 + omega ** 3


def _diameter(x: np.ndarray) -> float:
    """Eq. 8: the largest distance between two of the points."""
    if x.shape[0] > 1500:
        try:
            x = x[ConvexHull(x, qhull_options="QJ").vertices]
        except QhullError:
            pass
    return float(pdist(x).max()) if x.shape[0] > 1 else 0.0


def gp_centres(x: np.ndarray, normals: np.ndarray, k: int, noise: float = GP_NOISE) -> np.ndarray:
    """Indices of ``k`` partition centres among ``x`` chosen by the GP filter (eqs. 6-8)."""
    n = x.shape[0]
    k = min(k, n)
    omega = _diameter(x)
    if omega <= 0.0:
        return np.arange(k)
    k0 = omega ** 3
    chosen = [int(np.argmin(np.linalg.norm(x - x.mean(axis=0), axis=1)))]
    ks = np.empty((n, k))
    ks[:, 0] = thin_plate_kernel(np.linalg.norm(x - x[chosen[0]], axis=1), omega)
    while len(chosen) < k:
        c = len(chosen)
        kc = ks[chosen, :c] + noise * k0 * np.eye(c)
        a = np.linalg.solve(kc, ks[:, :c].T)                       # (c, n)
        var = k0 - np.einsum("ij,ji->i", ks[:, :c], a)             # v(y)
        mean_n = a.T @ normals[chosen]                              # m(n)
        norm = np.linalg.norm(mean_n, axis=1)
        agree = np.einsum("ij,ij->i", mean_n, normals) / np.where(norm > 0.0, norm, 1.0)
        score = var / k0 * (1.0 + (1.0 - agree) / 2.0)
        score[chosen] = -np.inf
        nxt = int(np.argmax(score))
        chosen.append(nxt)
        ks[:, c] = thin_plate_kernel(np.linalg.norm(x - x[nxt], axis=1), omega)
    return np.asarray(chosen)


def _ranges_mean(values: np.ndarray, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    cs = np.concatenate([np.zeros((1,) + values.shape[1:]), np.cumsum(values, axis=0)])
    cnt = (end - start).reshape((-1,) + (1,) * (values.ndim - 1))
    return (cs[end] - cs[start]) / cnt


def planned_levels(n_units: int, base_partitions: int = BASE_PARTITIONS, branching: int = BRANCHING,
                   leaf_size: int = LEAF_SIZE) -> int:
    """The number of levels of a balanced G_Phi (root and bottom included; see the module docstring)."""
    if n_units <= 1:
        return 1
    if n_units <= leaf_size:
        return 2
    levels, held = 3, base_partitions * leaf_size
    while held < n_units:
        levels, held = levels + 1, held * branching
    return levels


def capacitated_labels(dist: np.ndarray, capacity: int) -> np.ndarray:
    """Each row (unit) to a column (centre): the nearest one while no centre holds more than
    ``capacity`` units, else greedy by distance (closest pairs first, full centres skipped)."""
    n, k = dist.shape
    if n > k * capacity:
        raise HierarchyError(f"{n} units do not fit in {k} partitions of {capacity}")
    labels = np.argmin(dist, axis=1)
    if np.bincount(labels, minlength=k).max() <= capacity:
        return labels
    labels = np.full(n, -1)
    room = np.full(k, capacity)
    left = n
    for flat in np.argsort(dist, axis=None, kind="stable"):
        i, c = divmod(int(flat), k)
        if labels[i] < 0 and room[c] > 0:
            labels[i] = c
            room[c] -= 1
            left -= 1
            if left == 0:
                break
    return labels


def build_hierarchy(space: FingertipSpace, *, base_partitions: int = BASE_PARTITIONS, branching: int = BRANCHING,
                    leaf_size: int = LEAF_SIZE, hop: int = HOP) -> HFTS:
    """G_Phi of a fingertip space (eqs. 3-8); see the module's docstring."""
    for name, v, lo in (("base_partitions", base_partitions, 2), ("branching", branching, 2),
                        ("leaf_size", leaf_size, 1), ("hop", hop, 0)):
        if int(v) != v or v < lo:
            raise HierarchyError(f"{name} must be an integer >= {lo} (got {v})")
    n = space.n_units
    n_levels = planned_levels(n, base_partitions, branching, leaf_size)
    order = np.arange(n)
    starts, ends, parents = [np.array([0])], [np.array([n])], [np.array([-1])]
    child_ranges: list[tuple[np.ndarray, np.ndarray]] = []
    depth = 0
    while np.any(ends[-1] - starts[-1] > 1):
        s_cur, e_cur = starts[-1], ends[-1]
        ns, ne, npar = [], [], []
        cs, ce = np.empty(len(s_cur), dtype=int), np.empty(len(s_cur), dtype=int)
        for j, (s, e) in enumerate(zip(s_cur, e_cur)):
            cs[j] = len(ns)
            size = e - s
            if size == 1:
                bounds = [s, e]
            elif size <= leaf_size:
                bounds = list(range(s, e + 1))                  # extended as single units
            else:
                units = order[s:e]
                k = base_partitions if depth == 0 else branching
                centres = gp_centres(space.points[units], space.normals[units], k)
                capacity = leaf_size * branching ** (n_levels - 3 - depth)     # of a child at depth + 1
                labels = capacitated_labels(cdist(space.points[units], space.points[units[centres]]), capacity)
                counts = np.bincount(labels, minlength=len(centres))
                if np.count_nonzero(counts) < 2:               # coincident points: no split possible
                    bounds = list(range(s, e + 1))
                else:
                    order[s:e] = units[np.argsort(labels, kind="stable")]
                    bounds = list(s + np.concatenate([[0], np.cumsum(counts[counts > 0])]))
            for a, b in zip(bounds[:-1], bounds[1:]):
                ns.append(a)
                ne.append(b)
                npar.append(j)
            ce[j] = len(ns)
        child_ranges.append((cs, ce))
        starts.append(np.asarray(ns))
        ends.append(np.asarray(ne))
        parents.append(np.asarray(npar))
        depth += 1
    child_ranges.append((np.zeros(len(starts[-1]), dtype=int), np.zeros(len(starts[-1]), dtype=int)))

    pts, nrm, pen = space.points[order], space.normals[order], space.penalties[order]
    levels = []
    for d in range(len(starts)):
        s, e = starts[d], ends[d]
        anc = np.arange(len(s))
        for dd in range(d, max(0, d - hop // 2), -1):           # ancestor at depth max(0, d - h/2)
            anc = parents[dd][anc]
        if d == 0:
            anc = np.zeros(1, dtype=int)
        _, first, counts = np.unique(anc, return_index=True, return_counts=True)
        g_of = np.searchsorted(np.unique(anc), anc)
        normal = _ranges_mean(nrm, s, e)
        normal /= np.maximum(np.linalg.norm(normal, axis=1), 1e-12)[:, None]
        levels.append(Level(start=s, end=e, parent=parents[d], child_start=child_ranges[d][0],
                            child_end=child_ranges[d][1], group_start=first[g_of],
                            group_end=first[g_of] + counts[g_of], position=_ranges_mean(pts, s, e),
                            normal=normal, penalty=_ranges_mean(pen, s, e)))
    centre = space.points.mean(axis=0)
    size = float(np.max(np.linalg.norm(space.points - centre, axis=1))) or 1.0
    return HFTS(space=space, order=order, levels=tuple(levels), hop=int(hop), centre=centre, size=size)
