"""The fingertip space Phi(P) of a point cloud (Appendix E, Sec. III-A, eqs. 1-2).

* Eq. 1, the curvature filter: a point is a fingertip unit if the local surface curvature
  K(N^r(p)) of its fingertip-size neighbourhood (every cloud point within r = 0.014 m, the
  SynTouch radius) is at most lambda. K is the *surface variation* of Pauly et al. (2002):
  the smallest eigenvalue of the neighbourhood's covariance over their sum (0 on a plane,
  1/3 for an isotropic blob; a fold or an edge inside the neighbourhood raises it).
  The seed says lambda is "determined empirically"; the default 0.035 keeps cylinders of
  radius >= 15 mm (K = 0.030 there, 0.007 at 30 mm) and rejects box edges and corners
  within about half a fingertip (K ~ 0.08 there).
* Eq. 2, the logistic penalty: ``w_i = 1 / (1 + exp(-gamma d_i))`` with d_i the distance
  from unit i to the closest rejected point (w = 1 when none was rejected): 0.5 on the
  rim of a risky region, -> 1 far from it. gamma = 200 / m by default (w = 0.88 one
  centimetre from an edge, 0.98 at two).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

#: Fingertip size r (m): the SynTouch sensor's radius (seed, footnote 2).
FINGERTIP_RADIUS = 0.014
#: Curvature threshold lambda of eq. 1 (surface variation, dimensionless).
CURVATURE_THRESHOLD = 0.035
#: Elasticity gamma of eq. 2 (1/m).
GAMMA = 200.0
#: Fewer neighbours than this within r and the curvature is not estimated: the point is rejected.
MIN_NEIGHBOURS = 6


class CloudError(ValueError):
    """A point cloud given to the planner is malformed (shape, non-finite values, zero normals)."""


@dataclass(frozen=True)
class FingertipSpace:
    """The fingertip units of a cloud: positions, unit outward normals, eq. 2 penalties.

    ``index`` maps each unit to its row in the input cloud; ``curvature`` is K of every
    cloud point (eq. 1); ``rejected`` the cloud rows eq. 1 rejected.
    """

    points: np.ndarray       # (n_f, 3)
    normals: np.ndarray      # (n_f, 3) unit, outward
    penalties: np.ndarray    # (n_f,) eq. 2
    index: np.ndarray        # (n_f,) rows of the cloud
    curvature: np.ndarray    # (n_p,) eq. 1's K per cloud point
    rejected: np.ndarray     # (n_r,) rows of the cloud rejected by eq. 1

    @property
    def n_units(self) -> int:
        return int(self.points.shape[0])


def check_cloud(points: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Float (n, 3) points and unit normals, or a ``CloudError`` saying what is wrong."""
    p = np.asarray(points, dtype=float)
    n = np.asarray(normals, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 3:
        raise CloudError(f"cloud points must be an (n, 3) array with n >= 3; got shape {p.shape}")
    if n.shape != p.shape:
        raise CloudError(f"cloud normals must have the points' shape {p.shape}; got {n.shape}")
    if not (np.isfinite(p).all() and np.isfinite(n).all()):
        raise CloudError("cloud points and normals must be finite (drop the NaN rows of a depth image first)")
    norms = np.linalg.norm(n, axis=1)
    if np.any(norms < 1e-9):
        raise CloudError(f"{int(np.sum(norms < 1e-9))} cloud normals are zero; every point needs an outward normal")
    return p, n / norms[:, None]


def surface_variation(points: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """K of eq. 1 for every point: lambda_min / trace of its r-neighbourhood's covariance,
    and the neighbour counts. Vectorised over all neighbourhoods (one flat pair list)."""
    tree = cKDTree(points)
    pairs = tree.query_pairs(radius, output_type="ndarray")
    n = points.shape[0]
    i = np.concatenate([pairs[:, 0], pairs[:, 1], np.arange(n)])
    j = np.concatenate([pairs[:, 1], pairs[:, 0], np.arange(n)])
    count = np.bincount(i, minlength=n).astype(float)
    q = points[j]
    s1 = np.stack([np.bincount(i, q[:, a], minlength=n) for a in range(3)], axis=1)
    outer = q[:, :, None] * q[:, None, :]
    s2 = np.stack([np.bincount(i, outer[:, a, b], minlength=n) for a in range(3) for b in range(3)], axis=1)
    mean = s1 / count[:, None]
    cov = s2.reshape(n, 3, 3) / count[:, None, None] - mean[:, :, None] * mean[:, None, :]
    ev = np.linalg.eigvalsh(cov)
    total = ev.sum(axis=1)
    k = np.where(total > 0.0, ev[:, 0] / np.where(total > 0.0, total, 1.0), 0.0)
    return np.clip(k, 0.0, None), count


def fingertip_space(points: np.ndarray, normals: np.ndarray, *, radius: float = FINGERTIP_RADIUS,
                    curvature_threshold: float = CURVATURE_THRESHOLD, gamma: float = GAMMA) -> FingertipSpace:
    """Eqs. 1-2: the fingertip units of a cloud with outward normals, and their penalties."""
    p, n = check_cloud(points, normals)
    if not radius > 0.0:
        raise CloudError(f"fingertip radius must be > 0 m (got {radius})")
    k, count = surface_variation(p, radius)
    keep = (k <= curvature_threshold) & (count >= MIN_NEIGHBOURS)           # eq. 1
    units = np.flatnonzero(keep)
    rejected = np.flatnonzero(~keep)
    if units.size == 0:
        raise CloudError(f"no fingertip units: every cloud point has curvature > {curvature_threshold} within "
                         f"r = {radius} m (or fewer than {MIN_NEIGHBOURS} neighbours); is the cloud in metres "
                         "and dense enough (several points per fingertip area)?")
    if rejected.size:
        d, _ = cKDTree(p[rejected]).query(p[units])
        w = 1.0 / (1.0 + np.exp(-gamma * d))                                    # eq. 2
    else:
        w = np.ones(units.size)
    return FingertipSpace(points=p[units], normals=n[units], penalties=w, index=units,
                          curvature=k, rejected=rejected)
