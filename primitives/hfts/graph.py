"""The HFTS product graph for m contacts (Appendix E, Sec. III-C, eqs. 9-12), never built.

A grasp node of level d is a tuple of m nodes of level d of G_Phi, one per fingertip
(eq. 9; here every fingertip has the same fingertip space, as in the seed). Two tuples are
adjacent when every component pair is an edge of G_Phi (eq. 11): in the same level, each
component moves to one of its hop-h neighbours (itself included: 0 hops); across levels,
each component goes to one of its children. The graph is not materialised: nodes are
index arrays, neighbours are drawn (``random_neighbour``, ``random_child``) or generated
lazily (``neighbours``).

Eq. 10 (the tuple's penalty) takes the max of the contacts' penalties "to avoid the risk
of having any contact at a risky location". With eq. 2 as printed, a unit's value is
*higher* the *safer* it is (-> 1 far from rejected points, 0.5 at them), so the intent is
the riskiest contact's value: ``tuple_penalty`` returns the minimum over the contacts.
"""
from __future__ import annotations

import itertools
from collections.abc import Iterator

import numpy as np

from knowexec.primitives.hfts.hierarchy import HFTS

#: Contacts of the grasp: thumb + 2 fingers (index, middle, thumb: the hand's order).
N_CONTACTS = 3


def random_node(h: HFTS, depth: int, rng: np.random.Generator, m: int = N_CONTACTS) -> np.ndarray:
    """A uniformly random tuple of level ``depth`` (Alg. 1, line 3)."""
    return rng.integers(0, h.levels[depth].n_nodes, size=m)


def random_neighbour(h: HFTS, depth: int, node: np.ndarray, rng: np.random.Generator, tries: int = 8) -> np.ndarray:
    """A random same-level neighbour of a tuple (eq. 11, Alg. 1 line 16): every component
    drawn uniformly from its hop-h neighbourhood; a draw equal to ``node`` is redrawn
    (``tries`` times; a tuple without other neighbours returns itself)."""
    lv = h.levels[depth]
    lo, hi = lv.group_start[node], lv.group_end[node]
    for _ in range(tries):
        cand = lo + (rng.random(node.shape[0]) * (hi - lo)).astype(np.int64)
        if not np.array_equal(cand, node):
            return cand
    return node.copy()


def random_child(h: HFTS, depth: int, node: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A random child tuple (level ``depth + 1``) of a tuple (Alg. 1, line 9)."""
    lv = h.levels[depth]
    lo, hi = lv.child_start[node], lv.child_end[node]
    if np.any(hi <= lo):
        raise ValueError(f"level {depth} is the bottom of the hierarchy: its nodes have no children")
    return lo + (rng.random(node.shape[0]) * (hi - lo)).astype(np.int64)


def neighbours(h: HFTS, depth: int, node: np.ndarray) -> Iterator[tuple[int, ...]]:
    """Every same-level neighbour of a tuple (eq. 12's edges), lazily, ``node`` excluded."""
    lv = h.levels[depth]
    ranges = [range(int(lv.group_start[j]), int(lv.group_end[j])) for j in node]
    own = tuple(int(j) for j in node)
    for t in itertools.product(*ranges):
        if t != own:
            yield t


def children(h: HFTS, depth: int, node: np.ndarray) -> Iterator[tuple[int, ...]]:
    """Every child tuple of a tuple, lazily."""
    lv = h.levels[depth]
    yield from itertools.product(*[range(int(lv.child_start[j]), int(lv.child_end[j])) for j in node])


def tuple_penalty(h: HFTS, depth: int, node: np.ndarray) -> float:
    """Eq. 10's tuple penalty (the riskiest contact's eq. 3 value; see the module docstring)."""
    return float(np.min(h.levels[depth].penalty[node]))


def tuple_contacts(h: HFTS, depth: int, node: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions and outward unit normals (m, 3) of a tuple's contacts (the nodes' p and n)."""
    lv = h.levels[depth]
    return lv.position[node], lv.normal[node]
