"""The reachability lookup table T (Appendix E, Sec. III-D-2/3, eqs. 13-14 and A, Sec. VI-A).

Offline, hand configurations are rejection-sampled uniformly within the joint limits and
kept if (a) the hand does not collide with itself (python-fcl on the link boxes, the
pairs ``HandModel.self_collision_pairs`` names; a vectorised bounding-sphere test first
spares FCL the pairs that are far apart) and (b) their adaptability A exceeds
0.02. Each kept configuration is stored with the affine-invariant encoding m_g of its
three fingertip contacts; a k-d tree over the encodings answers eq. 14,
``T: contacts -> (joint_g*, R)`` with the residual ``R = |m_g - m_g*|`` (eq. 13).

Choices where the seed is not explicit:

* **The fingertip contact.** A fingertip touches between its pad and its tip: the
  contact direction (the force it applies) is link 3's +x axis (the side the finger curls
  towards) turned ``PAD_ANGLE`` = 45 deg towards its +z (the tip). With the pad's +x
  alone (0 deg) the table paired contacts with fingers lying along the surface: 0 of 16
  grasps on a cylinder were collision free, 4 of 16 at 45 deg (60 and 75 deg: no better).
  The object side matches it with the fingertip centre at ``p + r n`` and the force ``-n``
  (n the outward normal).
* **The encoding m_g.** The seed's m_g has 6 numbers for 3 contacts; we keep the
  triangle's 3 side lengths (fingertip centres) and give each contact's force direction
  two angles to the triangle: its component along the triangle's normal (elevation,
  signed by the finger order index -> middle -> thumb) and its cosine to the direction
  from the contact to the triangle's centroid (does it push inwards). 9 numbers, the
  angles weighted by ``ANGLE_SCALE`` metres, so R is in metres. (The 6-number variant,
  elevations only, cannot tell a pad facing into the triangle from one facing out.) The
  cache stores the unweighted features; the weights apply when the k-d tree is built.
  All of it is invariant to a rigid motion of the contacts (hence "affine invariant":
  the palm pose is found afterwards, ``hand_pose_for_contacts``).
* **Adaptability A** (printed unnumbered just before eq. 15):
  ``A = sum_f sqrt(det(Jt_f Jt_f^T))``, Jt_f the two rows of finger f's positional
  Jacobian along the contact's tangent plane (normal = the contact direction above),
  m^2 / rad. Only ~5 % of uniform samples pass the seed's A > 0.02 with this hand model.
* **In the search** R is the distance to the nearest entry (k = 1); the prioritised
  lookup below gives the hand configuration for the final contacts.
* **Prioritised lookup.** ``query`` takes the k = 8 nearest encodings; among those within
  ``PRIORITY_TOL`` (2 mm) of the nearest it returns the most adaptable (the seed's Fig. 6:
  the same contacts, several hands, the most adaptable wins).

Cache: the table is built once and stored as ``.npz`` in ``cache_dir`` (argument), else
``$KNOWEXEC_CACHE``, else ``platformdirs.user_cache_dir("knowexec")``; the file name holds
a hash of the hand model's numbers and every build parameter, so a stale table is never
loaded.
"""
from __future__ import annotations

import hashlib
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import math

import fcl
import numba
import numpy as np
import platformdirs
from scipy.spatial import cKDTree

#: Encoding format version (part of the cache file's hash).
ENCODING_VERSION = 3
#: Metres per unit of an angle term in the encoding.
ANGLE_SCALE = 0.02
#: Adaptability threshold of the table (seed, Sec. VI-A).
MIN_ADAPTABILITY = 0.02
#: Prioritised lookup: candidates within this much of the nearest residual compete on adaptability.
PRIORITY_TOL = 0.002
#: Nearest neighbours the prioritised lookup looks at.
PRIORITY_K = 8
#: The fingertip touches between its pad and its tip: the contact direction is link 3's +x
#: turned this far (rad) towards +z (a fingertip, not a finger lying along the surface).
PAD_ANGLE = float(np.radians(45.0))
#: Environment variable that overrides the cache directory.
CACHE_ENV = "KNOWEXEC_CACHE"


class TableError(ValueError):
    """A reachability table that cannot be built or read (bad size, unreadable cache file)."""


@dataclass(frozen=True)
class TableParams:
    """What a table is built from (all of it goes into the cache file's hash)."""

    size: int = 1_000_000
    seed: int = 0
    min_adaptability: float = MIN_ADAPTABILITY
    batch: int = 20_000


# ------------------------------------------------------------------ contact geometry
def tangent_basis(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents (..., 3) orthogonal to unit vectors ``u`` (..., 3)."""
    e = np.zeros_like(u)
    k = np.argmin(np.abs(u), axis=-1)
    np.put_along_axis(e, k[..., None], 1.0, axis=-1)
    t1 = np.cross(u, e)
    t1 /= np.linalg.norm(t1, axis=-1, keepdims=True)
    return t1, np.cross(u, t1)


def contact_direction(frames: np.ndarray) -> np.ndarray:
    """The pad's contact direction (..., 3) of fingertip frames (..., 4, 4): link 3's +x
    (the side the finger curls towards) turned ``PAD_ANGLE`` towards its +z (the tip)."""
    return np.cos(PAD_ANGLE) * frames[..., :3, 0] + np.sin(PAD_ANGLE) * frames[..., :3, 2]


def fingertip_contacts(hand_model, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fingertip centres (..., 3, 3) and contact (force) directions (..., 3, 3) at ``q``."""
    frames = hand_model.fingertip_frames(q)
    return frames[..., :3, 3], contact_direction(frames)


def adaptability(hand_model, q: np.ndarray) -> np.ndarray:
    """A (Sec. III-D-3): sum over fingers of sqrt(det(Jt Jt^T)), Jt the tangential rows of J_f."""
    _, u = fingertip_contacts(hand_model, q)
    jac = hand_model.fingertip_jacobians(q)                     # (..., 3, 3, 4)
    t1, t2 = tangent_basis(u)
    a = np.einsum("...fi,...fij->...fj", t1, jac)               # (..., 3, 4)
    b = np.einsum("...fi,...fij->...fj", t2, jac)
    aa, bb, ab = (a * a).sum(-1), (b * b).sum(-1), (a * b).sum(-1)
    return np.sqrt(np.clip(aa * bb - ab * ab, 0.0, None)).sum(-1)


def features(centres: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Unweighted m_g (..., 9) of three contacts: fingertip centres (..., 3, 3), force
    directions (..., 3, 3): 3 sides (m), 3 elevations, 3 inward cosines."""
    p0, p1, p2 = centres[..., 0, :], centres[..., 1, :], centres[..., 2, :]
    sides = np.stack([np.linalg.norm(p1 - p0, axis=-1), np.linalg.norm(p2 - p1, axis=-1),
                      np.linalg.norm(p0 - p2, axis=-1)], axis=-1)
    z = np.cross(p1 - p0, p2 - p0)
    z /= np.maximum(np.linalg.norm(z, axis=-1, keepdims=True), 1e-12)
    elev = np.einsum("...fi,...i->...f", directions, z)
    to_c = centres.mean(axis=-2, keepdims=True) - centres
    to_c /= np.maximum(np.linalg.norm(to_c, axis=-1, keepdims=True), 1e-12)
    inward = np.einsum("...fi,...fi->...f", directions, to_c)
    return np.concatenate([sides, elev, inward], axis=-1)


def feature_weights(angle_scale: float = ANGLE_SCALE) -> np.ndarray:
    """(9,) weights of the features in m_g: 1 for the sides, ``angle_scale`` m for the angles."""
    return np.array([1.0, 1.0, 1.0] + [angle_scale] * 6)


def contact_features(points: np.ndarray, normals: np.ndarray, radius: float) -> np.ndarray:
    """Features of object contacts (points, outward normals): centres ``p + r n``, forces ``-n``."""
    return features(points + radius * normals, -normals)


@numba.njit(cache=True)
def contact_features_one(points: np.ndarray, normals: np.ndarray, radius: float) -> np.ndarray:
    """``contact_features`` of one (3, 3) triple, compiled (the planner's inner loop)."""
    c = points + radius * normals
    out = np.empty(9)
    for i in range(3):
        j = (i + 1) % 3
        d = c[j] - c[i]
        out[i] = math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
    a = c[1] - c[0]
    b = c[2] - c[0]
    z = np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])
    zn = max(math.sqrt(z[0] ** 2 + z[1] ** 2 + z[2] ** 2), 1e-12)
    cen = (c[0] + c[1] + c[2]) / 3.0
    for i in range(3):
        u = -normals[i]
        out[3 + i] = (u[0] * z[0] + u[1] * z[1] + u[2] * z[2]) / zn
        t = cen - c[i]
        tn = max(math.sqrt(t[0] ** 2 + t[1] ** 2 + t[2] ** 2), 1e-12)
        out[6 + i] = (u[0] * t[0] + u[1] * t[1] + u[2] * t[2]) / tn
    return out


# ------------------------------------------------------------------ self-collision
def _bounding_overlap(poses: np.ndarray, half: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """(B, P) True where two boxes' bounding spheres overlap (a collision is possible)."""
    c = poses[:, :, :3, 3]
    rad = np.linalg.norm(half, axis=1)
    d = np.linalg.norm(c[:, pairs[:, 0]] - c[:, pairs[:, 1]], axis=-1)
    return d < rad[pairs[:, 0]] + rad[pairs[:, 1]]


class _SelfCollision:
    """FCL boxes of the hand, reused across configurations."""

    def __init__(self, hand_model) -> None:
        self.pairs = hand_model.self_collision_pairs()
        _, half = hand_model.link_boxes(np.zeros(len(hand_model.joint_names)))
        self.half = half
        self.objs = [fcl.CollisionObject(fcl.Box(*(2.0 * h)), fcl.Transform()) for h in half]
        self.request = fcl.CollisionRequest()

    def free(self, poses: np.ndarray) -> np.ndarray:
        """(B,) True where no tested pair of boxes intersects."""
        cand = _bounding_overlap(poses, self.half, self.pairs)
        out = np.ones(poses.shape[0], dtype=bool)
        for b in np.flatnonzero(cand.any(axis=1)):
            pairs = self.pairs[cand[b]]
            for k in np.unique(pairs):
                self.objs[k].setTransform(fcl.Transform(poses[b, k, :3, :3], poses[b, k, :3, 3]))
            for i, j in pairs:
                if fcl.collide(self.objs[i], self.objs[j], self.request, fcl.CollisionResult()):
                    out[b] = False
                    break
        return out


# ------------------------------------------------------------------ the table
@dataclass(frozen=True)
class ReachabilityTable:
    """Eq. 14's T: hand configurations, their encodings, adaptabilities and the k-d tree."""

    q: np.ndarray               # (N, 12) float32
    features: np.ndarray        # (N, 9) float32, unweighted (``features``)
    adaptability: np.ndarray    # (N,) float32
    params: TableParams
    tree: cKDTree               # over features * weights: m_g
    weights: np.ndarray         # (9,) ``feature_weights``
    build_seconds: float = 0.0
    path: Path | None = None

    @property
    def size(self) -> int:
        return int(self.q.shape[0])

    def candidates(self, feats: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The ``k`` nearest entries (rows, residuals), nearest first."""
        d, i = self.tree.query(feats * self.weights, k=min(k, self.size))
        return np.atleast_1d(i), np.atleast_1d(d)

    def residual(self, feats: np.ndarray) -> float:
        """R (eq. 13): the distance of a contact triple's m_g to the nearest table entry."""
        d, _ = self.tree.query(feats * self.weights, k=1)
        return float(d)

    def query(self, feats: np.ndarray) -> tuple[np.ndarray, float, int]:
        """(joint_g*, R, row) for one contact triple's ``features`` (eq. 14), prioritised by adaptability."""
        k = min(PRIORITY_K, self.size)
        d, i = self.tree.query(feats * self.weights, k=k)
        d, i = np.atleast_1d(d), np.atleast_1d(i)
        near = d <= d[0] + PRIORITY_TOL
        best = int(np.argmax(np.where(near, self.adaptability[i], -np.inf)))
        return self.q[i[best]].astype(float), float(d[best]), int(i[best])


def model_fingerprint(hand_model) -> str:
    """A hash of every number of the hand model the table depends on."""
    h = hashlib.sha256()
    for a in (hand_model.q_lower, hand_model.q_upper, [hand_model.fingertip_radius],
              hand_model.palm_box_size, hand_model.palm_box_centre):
        h.update(np.asarray(a, dtype=float).tobytes())
    for ch in hand_model.chains:
        for a in (ch.joint_origins, ch.axes, ch.tip, ch.box_sizes, ch.box_centres):
            h.update(np.asarray(a, dtype=float).tobytes())
    return h.hexdigest()


def cache_path(hand_model, params: TableParams, cache_dir: str | os.PathLike | None = None) -> Path:
    """Where the table of this hand and these parameters is cached."""
    base = Path(cache_dir) if cache_dir is not None else Path(
        os.environ.get(CACHE_ENV) or platformdirs.user_cache_dir("knowexec"))
    key = hashlib.sha256(f"{model_fingerprint(hand_model)}|{params}|enc{ENCODING_VERSION}|pad{PAD_ANGLE:.6f}"
                         .encode()).hexdigest()[:16]
    return base / f"hfts_reachability_{params.size}_{key}.npz"


def _progress_printer(stream=None) -> Callable[[int, int, float], None]:
    out = stream or sys.stderr
    state = {"next": 10}

    def report(done: int, total: int, seconds: float) -> None:
        pct = 100 * done // total
        while pct >= state["next"]:
            print(f"reachability table: {state['next']:3d} % ({done}/{total} configurations, "
                  f"{seconds:.1f} s)", file=out, flush=True)
            state["next"] += 10
    return report


def build_table(hand_model, params: TableParams = TableParams(),
                progress: Callable[[int, int, float], None] | None = None,
                angle_scale: float = ANGLE_SCALE) -> ReachabilityTable:
    """Rejection-sample ``params.size`` configurations (self-collision free, A > threshold)."""
    if int(params.size) != params.size or params.size < 1:
        raise TableError(f"table size must be a positive integer (got {params.size})")
    rng = np.random.default_rng(params.seed)
    checker = _SelfCollision(hand_model)
    lo, hi = np.asarray(hand_model.q_lower), np.asarray(hand_model.q_upper)
    qs, encs, ads = [], [], []
    n = 0
    t0 = time.perf_counter()
    while n < params.size:
        q = lo + (hi - lo) * rng.random((params.batch, lo.size))
        a = adaptability(hand_model, q)
        q, a = q[a > params.min_adaptability], a[a > params.min_adaptability]
        poses, _ = hand_model.link_boxes(q)
        ok = checker.free(poses)
        q, a = q[ok], a[ok]
        q, a = q[: params.size - n], a[: params.size - n]
        c, u = fingertip_contacts(hand_model, q)
        qs.append(q.astype(np.float32))
        encs.append(features(c, u).astype(np.float32))
        ads.append(a.astype(np.float32))
        n += q.shape[0]
        if progress is not None:
            progress(n, params.size, time.perf_counter() - t0)
    q, e, a = np.concatenate(qs), np.concatenate(encs), np.concatenate(ads)
    w = feature_weights(angle_scale)
    return ReachabilityTable(q=q, features=e, adaptability=a, params=params, tree=cKDTree(e * w), weights=w,
                             build_seconds=time.perf_counter() - t0)


def reachability_table(hand_model, *, size: int = 1_000_000, seed: int = 0,
                       cache_dir: str | os.PathLike | None = None, progress: bool = True,
                       min_adaptability: float = MIN_ADAPTABILITY,
                       angle_scale: float = ANGLE_SCALE) -> ReachabilityTable:
    """The table for this hand: loaded from the cache, or built (with progress lines) and cached."""
    params = TableParams(size=int(size), seed=int(seed), min_adaptability=float(min_adaptability))
    path = cache_path(hand_model, params, cache_dir)
    if path.exists():
        try:
            with np.load(path) as z:
                q, e, a, secs = z["q"], z["features"], z["adaptability"], float(z["build_seconds"])
        except (OSError, KeyError, ValueError) as exc:
            raise TableError(f"reachability cache {path} is unreadable ({exc}); delete it to rebuild") from exc
        w = feature_weights(angle_scale)
        return ReachabilityTable(q=q, features=e, adaptability=a, params=params, tree=cKDTree(e * w), weights=w,
                                 build_seconds=secs, path=path)
    table = build_table(hand_model, params, _progress_printer() if progress else None, angle_scale)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + f".{os.getpid()}.tmp.npz")
    np.savez(tmp, q=table.q, features=table.features, adaptability=table.adaptability,
             build_seconds=np.float64(table.build_seconds))
    os.replace(tmp, path)
    return ReachabilityTable(q=table.q, features=table.features, adaptability=table.adaptability,
                             params=params, tree=table.tree, weights=table.weights,
                             build_seconds=table.build_seconds, path=path)
