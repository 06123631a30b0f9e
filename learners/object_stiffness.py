"""Object-level stiffness for robust grasping, learned from perturbations (Appendix C,
Section IV-A, eqs. 9-10): the relative stiffness of a held object and its workspace.

**Displacements** (``displacements``): tracked object poses (N, 7) = position (m) + unit
quaternion (``quaternion="xyzw"``, the tracker's rows without their time; ``"wxyz"`` is the
demonstration format's order) or (N, 4, 4); a row with a NaN is a tracker dropout, skipped
and counted. Each pose is expressed in the OBJECT frame of the reference x_r = (p_r, R_r):
translation ``R_r^T (p - p_r)`` (m) and the rotation ``R_r^T R`` as roll, pitch, yaw
(``knowexec.transforms``: ``R = Rz(yaw) Ry(pitch) Rx(roll)``) in DEGREES (the seed's units,
N/m and N m/deg). x_r is by default the FIRST valid pose (the seed: "the object initial
(and desired) position and orientation"); ``reference="median"`` takes the per-axis median
position and the first pose turned by the per-axis median of the rotation vectors relative
to it (a robust centre for small perturbations); or pass ``x_r`` itself.

**Eq. 9** (``relative_stiffness``): ``K = alpha {1/N sum (x_i - x_r)(x_i - x_r)^T}^-1``,
the second moment about x_r (not the covariance about the mean), the full 6x6;
``RelativeStiffness`` holds it with its diagonal (k_tx, k_ty, k_tz, k_rx, k_ry, k_rz), the
eigen-decomposition (``principal``: per block, because the full K mixes m and deg and its
eigenvectors depend on those units), ``ordering()`` in the seed's notation (a ~ b when the
larger is within ``approx`` = 25 % of the smaller; the "~" groups are written in axis order,
as the seed writes "k_rx ~ k_rz"), ``scale_to(direction, value)`` (the seed sets alpha by
hand: k_tx = 20 N/m for the glass) and ``scale_blocks`` (one alpha for the translations and
one for the rotations, ``K' = S K S`` with ``S = diag(sqrt(a_t) I, sqrt(a_r) I)``: the seed's
glass values k_tx = 20 N/m and k_rx = 1.2e-3 N m/deg are set independently). Fewer than
``min_samples`` (50) valid poses or a singular second moment (no motion along some
direction) is refused, naming the direction.

**Eq. 10** (``fit_workspace`` -> ``Workspace``): a GMM (``learners.gmm.fit_gmm``: EM, BIC over
1..max_components, seeded) of the demonstrated poses as the same 6-D displacements about a
reference, each dimension scaled by its standard deviation; ``L_thresh`` the log-likelihood
that 95.45 % of the training samples exceed (the seed's "2 standard deviations");
``inside(x)``, ``log_likelihood(x)``, ``gradient(x)``. **Stiffening near the boundary**: the
ramp ``s`` goes from 0 at or above ``L_inner`` (the training samples' median
log-likelihood: "deep inside" is the better half of the demonstrations) to 1 at and beyond
``L_thresh``, as the smoothstep ``s = 3u^2 - 2u^3`` of ``u = (L_inner - L) / (L_inner -
L_thresh)`` clipped to [0, 1] (C1, flat at both ends). ``stiffening(x, K, gain)`` adds
stiffness only along the log-likelihood's gradient g (the direction that moves the pose back
in), measured in the workspace's scaled coordinates z = (x - c) / s so that m and deg mix by
the demonstrations' own spreads: ``K_z' = K_z + gain s k_g g g^T`` with ``K_z = S K S``,
``g`` the unit gradient in z and ``k_g = g^T K_z g`` the stiffness already along g (so
``gain = 1`` doubles it at the boundary; across g nothing changes); back in the
displacement space ``K' = K + gain s k_g (S^-1 g)(S^-1 g)^T``, symmetric and PSD when K is.
``stiffening_uniform`` is the seed's alternative, raising alpha: ``K' = (1 + gain s) K``.

**Files**: ``RelativeStiffness.to_json/from_json`` (exact doubles); ``Workspace.save/load``:
``gmm.txt`` in the LASA layout (``knowledge.gmm.write_lasa_gmm``, the scaled coordinates)
beside ``workspace.json`` (centre, scale, thresholds, reference).

Measured (tests/learners/test_object_stiffness.py, 20000 samples of a known correlated 6-D
Gaussian, 5 seeds): K within 1.0-2.3 % of alpha C^-1 on the diagonal, off-diagonals within
1.1-1.7 % of sqrt(K_ii K_jj); the glass, cup and screwdriver orderings of Figs. 6-9
recovered; a two-lobed workspace (4000 samples, BIC picks 2 components) keeps 95.48 % of its
training samples and 94.8-94.9 % of fresh ones inside.
"""
from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from knowexec.knowledge.errors import SpecError
from knowexec.knowledge.gmm import GaussianMixtureFile, read_lasa_gmm, write_lasa_gmm
from knowexec.learners.gmm import FitError, fit_gmm
from knowexec.transforms import RIGID_TOL, matrix_to_rpy

#: The six directions of the displacement, translations (m) then rotations (deg).
DIRECTIONS: tuple[str, ...] = ("tx", "ty", "tz", "rx", "ry", "rz")
UNITS: tuple[str, ...] = ("N/m",) * 3 + ("N m/deg",) * 3
#: Eq. 9 needs at least this many valid poses (the seed records > 10000 at 240 Hz).
MIN_SAMPLES = 50
#: Two stiffnesses are "~" (approximately equal) when the larger is within this ratio of the smaller.
APPROX = 0.25
#: The seed's workspace threshold: 2 standard deviations, 95.45 % of the training samples inside.
COVERAGE = 0.9545
#: A unit quaternion's norm may be off 1 by this much (the tracker writes ~7 digits).
QUAT_TOL = 1e-2
#: The second moment is singular when its correlation matrix has an eigenvalue below this.
SINGULAR_EIG = 1e-9
FORMAT_STIFFNESS = "knowexec.relative_stiffness/1"
FORMAT_WORKSPACE = "knowexec.object_workspace/1"
GMM_FILE, WORKSPACE_FILE = "gmm.txt", "workspace.json"


class StiffnessError(FitError):
    """Poses, references or models eq. 9 / eq. 10 cannot use (names the problem and the fix)."""


# ----------------------------------------------------------------------------- poses

@dataclass(frozen=True, eq=False)
class Displacements:
    """The valid poses as 6-D displacements about the reference (translation m, rotation deg,
    in the reference's object frame), the reference itself and the dropouts skipped."""

    values: np.ndarray          # (N_used, 6)
    reference: np.ndarray       # (7,) position m + quaternion xyzw
    n_dropped: int


def _quat_to_matrix(q: np.ndarray, order: str, what: str) -> np.ndarray:
    if order not in ("xyzw", "wxyz"):
        raise StiffnessError(f"quaternion order must be 'xyzw' or 'wxyz', got {order!r}")
    xyzw = q if order == "xyzw" else q[..., [1, 2, 3, 0]]
    norm = np.linalg.norm(xyzw, axis=-1)
    bad = np.flatnonzero(np.abs(norm - 1.0) > QUAT_TOL)
    if bad.size:
        raise StiffnessError(f"{what} row {int(bad[0])}: quaternion norm {norm[bad[0]]:.4g} is not 1; "
                             f"give unit quaternions ({order}) or check the column order")
    return Rotation.from_quat(xyzw / norm[..., None]).as_matrix()


def _as_poses(poses: Any, quaternion: str, what: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(positions (N, 3), rotations (N, 3, 3), valid (N,) bool) of (N, 7) or (N, 4, 4) poses."""
    a = np.asarray(poses, dtype=float)
    if a.ndim == 2 and a.shape[1] == 8:
        raise StiffnessError(f"{what} has 8 columns: that looks like the tracker's rows (t, x, y, z, "
                             "qx, qy, qz, qw); pass rows[:, 1:] (the pose without its time)")
    if a.ndim == 2 and a.shape[1] == 7:
        valid = np.all(np.isfinite(a), axis=1)
        rot = np.full((a.shape[0], 3, 3), np.nan)
        if valid.any():
            rot[valid] = _quat_to_matrix(a[valid, 3:], quaternion, what)
        return a[:, :3], rot, valid
    if a.ndim == 3 and a.shape[1:] == (4, 4):
        valid = np.all(np.isfinite(a.reshape(a.shape[0], -1)), axis=1)
        r = a[valid, :3, :3]
        off = np.max(np.abs(np.einsum("nij,nkj->nik", r, r) - np.eye(3)), axis=(1, 2)) if r.size else np.zeros(0)
        det = np.linalg.det(r) if r.size else np.zeros(0)
        bad = np.flatnonzero((off > RIGID_TOL) | (np.abs(det - 1.0) > RIGID_TOL))
        if bad.size:
            row = int(np.flatnonzero(valid)[bad[0]])
            raise StiffnessError(f"{what}[{row}] is not a rigid transform (rotation off orthonormal by "
                                 f"{off[bad[0]]:.3g}, det {det[bad[0]]:.4g}); give rigid 4x4 poses")
        return a[:, :3, 3], a[:, :3, :3], valid
    raise StiffnessError(f"{what} must be (N, 7) rows of position + quaternion or (N, 4, 4) poses, "
                         f"got shape {a.shape}")


def _single_pose(x_r: Any, quaternion: str) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(x_r, dtype=float)
    if a.shape == (7,):
        a = a[None]
    elif a.shape == (4, 4):
        a = a[None]
    else:
        raise StiffnessError(f"x_r must be one pose, (7,) position + quaternion or (4, 4), got shape {a.shape}")
    p, r, valid = _as_poses(a, quaternion, "x_r")
    if not valid[0]:
        raise StiffnessError("x_r is not finite; give the reference pose or leave x_r out")
    return p[0], r[0]


def _pose_row(p: np.ndarray, r: np.ndarray) -> np.ndarray:
    return np.concatenate([p, Rotation.from_matrix(r).as_quat()])


def _relative(p: np.ndarray, r: np.ndarray, p_r: np.ndarray, r_r: np.ndarray) -> np.ndarray:
    """(N, 6): R_r^T (p - p_r) (m) and RPY of R_r^T R (deg)."""
    trans = (p - p_r) @ r_r                                   # rows: R_r^T (p - p_r)
    rel = np.einsum("ji,njk->nik", r_r, r)                    # R_r^T R
    return np.hstack([trans, np.degrees(matrix_to_rpy(rel))])


def displacements(poses: Any, *, x_r: Any = None, reference: str = "first",
                  quaternion: str = "xyzw") -> Displacements:
    """The valid rows of ``poses`` as displacements about x_r in its object frame (module doc).

    ``x_r`` (a pose, same layout) wins over ``reference`` ("first": the first valid pose;
    "median": the robust centre of the module doc)."""
    p, r, valid = _as_poses(poses, quaternion, "poses")
    n_dropped = int(np.count_nonzero(~valid))
    p, r = p[valid], r[valid]
    if p.shape[0] == 0:
        raise StiffnessError(f"poses: all {n_dropped} rows are dropouts (NaN); the tracker lost the object")
    if x_r is not None:
        p_r, r_r = _single_pose(x_r, quaternion)
    elif reference == "first":
        p_r, r_r = p[0], r[0]
    elif reference == "median":
        rv = Rotation.from_matrix(np.einsum("ji,njk->nik", r[0], r)).as_rotvec()
        p_r, r_r = np.median(p, axis=0), r[0] @ Rotation.from_rotvec(np.median(rv, axis=0)).as_matrix()
    else:
        raise StiffnessError(f"reference must be 'first' or 'median' (or give x_r), got {reference!r}")
    return Displacements(_relative(p, r, p_r, r_r), _pose_row(p_r, r_r), n_dropped)


def _direction_index(direction: str) -> int:
    name = direction[2:] if direction.startswith("k_") else direction
    if name not in DIRECTIONS:
        raise StiffnessError(f"direction must be one of {', '.join(DIRECTIONS)} (or k_tx ...), got {direction!r}")
    return DIRECTIONS.index(name)


# ----------------------------------------------------------------------------- eq. 9

@dataclass(frozen=True, eq=False)
class RelativeStiffness:
    """Eq. 9's stiffness ``K = alpha M^-1`` (6x6; rows/columns tx ty tz (N/m) rx ry rz
    (N m/deg), object frame of ``reference``) with ``M`` the displacements' second moment
    about the reference; ``reference`` (7,) position + quaternion xyzw; ``reference_kind``
    how it was chosen; ``n_used`` valid poses and ``n_dropped`` tracker dropouts."""

    K: np.ndarray
    second_moment: np.ndarray
    alpha: float
    reference: np.ndarray
    reference_kind: str
    n_used: int
    n_dropped: int

    @property
    def diagonal(self) -> np.ndarray:
        """(k_tx, k_ty, k_tz, k_rx, k_ry, k_rz)."""
        return np.diag(self.K).copy()

    def k(self, direction: str) -> float:
        """The diagonal entry of ``direction`` ("tx" ... "rz" or "k_tx" ...)."""
        i = _direction_index(direction)
        return float(self.K[i, i])

    def principal(self, block: str = "translation") -> tuple[np.ndarray, np.ndarray]:
        """Eigenvalues (ascending) and eigenvectors (columns) of K's ``block``:
        "translation" (3x3, N/m), "rotation" (3x3, N m/deg) or "full" (6x6; its eigenvectors
        depend on the units m and deg, the blocks' do not)."""
        sl = {"translation": slice(0, 3), "rotation": slice(3, 6), "full": slice(0, 6)}.get(block)
        if sl is None:
            raise StiffnessError(f"block must be 'translation', 'rotation' or 'full', got {block!r}")
        w, v = np.linalg.eigh(self.K[sl, sl])
        return w, v

    def ordering(self, approx: float = APPROX) -> tuple[str, str]:
        """The seed's notation for the translational and rotational diagonals, ascending:
        ``("k_tx < k_tz < k_ty", "k_rx ~ k_rz < k_ry")``. A value joins the group of the
        smallest value not yet placed when it is within ``approx`` of it (ratio <= 1 +
        approx); a group's names are written in axis order."""
        if not approx >= 0.0:
            raise StiffnessError(f"approx must be >= 0 (0.25 = within 25 %), got {approx}")
        return _ordering(self.diagonal[:3], DIRECTIONS[:3], approx), _ordering(self.diagonal[3:], DIRECTIONS[3:], approx)

    def scale_to(self, direction: str, value: float) -> RelativeStiffness:
        """The same stiffness with alpha chosen so that K[direction, direction] = ``value``."""
        i = _direction_index(direction)
        if not (math.isfinite(value) and value > 0):
            raise StiffnessError(f"value for k_{DIRECTIONS[i]} must be a positive number, got {value}")
        factor = value / self.K[i, i]
        return replace(self, K=self.K * factor, alpha=self.alpha * factor)

    def scale_blocks(self, translation: tuple[str, float], rotation: tuple[str, float]) -> RelativeStiffness:
        """K' = S K S with S = diag(sqrt(a_t) I3, sqrt(a_r) I3), a_t and a_r chosen so the named
        translational and rotational directions get the given values (e.g. ``("tx", 20.0),
        ("rx", 1.2e-3)``); alpha then reports a_t (the translations' factor times alpha)."""
        (dt, vt), (dr, vr) = translation, rotation
        it, ir = _direction_index(dt), _direction_index(dr)
        if it >= 3 or ir < 3:
            raise StiffnessError(f"scale_blocks needs a translational then a rotational direction, got {dt!r}, {dr!r}")
        if not (vt > 0 and vr > 0 and math.isfinite(vt) and math.isfinite(vr)):
            raise StiffnessError(f"scale_blocks values must be positive numbers, got {vt}, {vr}")
        at, ar = vt / self.K[it, it], vr / self.K[ir, ir]
        s = np.sqrt(np.array([at] * 3 + [ar] * 3))
        return replace(self, K=self.K * np.outer(s, s), alpha=self.alpha * at)

    # --------------------------------------------------------------- files
    def to_json(self) -> str:
        """A small JSON document (exact doubles); ``from_json`` reads it back."""
        return json.dumps({"format": FORMAT_STIFFNESS, "directions": list(DIRECTIONS), "units": list(UNITS),
                           "K": self.K.tolist(), "second_moment": self.second_moment.tolist(),
                           "alpha": self.alpha, "reference": {"position": self.reference[:3].tolist(),
                                                              "quaternion_xyzw": self.reference[3:].tolist(),
                                                              "kind": self.reference_kind},
                           "n_used": self.n_used, "n_dropped": self.n_dropped}, indent=1)

    @classmethod
    def from_json(cls, text: str) -> RelativeStiffness:
        try:
            d = json.loads(text)
            if d.get("format") != FORMAT_STIFFNESS:
                raise StiffnessError(f"relative stiffness JSON: format {d.get('format')!r}, expected "
                                     f"{FORMAT_STIFFNESS!r}; write it with RelativeStiffness.to_json")
            ref = d["reference"]
            out = cls(np.asarray(d["K"], dtype=float), np.asarray(d["second_moment"], dtype=float),
                      float(d["alpha"]), np.asarray(ref["position"] + ref["quaternion_xyzw"], dtype=float),
                      str(ref["kind"]), int(d["n_used"]), int(d["n_dropped"]))
        except (json.JSONDecodeError, KeyError, TypeError, AttributeError) as exc:
            raise StiffnessError(f"relative stiffness JSON cannot be read ({type(exc).__name__}: {exc}); "
                                 "write it with RelativeStiffness.to_json") from None
        if out.K.shape != (6, 6) or out.second_moment.shape != (6, 6) or out.reference.shape != (7,):
            raise StiffnessError("relative stiffness JSON: K and second_moment must be 6x6 and the "
                                 "reference 3 + 4 numbers")
        return out


def _ordering(values: np.ndarray, names: Sequence[str], approx: float) -> str:
    order = list(np.argsort(values, kind="stable"))
    groups: list[list[int]] = []
    while order:
        base = order[0]
        group = [i for i in order if values[i] <= values[base] * (1.0 + approx)]
        groups.append(sorted(group))
        order = [i for i in order if i not in group]
    return " < ".join(" ~ ".join(f"k_{names[i]}" for i in g) for g in groups)


def _check_second_moment(m: np.ndarray, n: int) -> None:
    std = np.sqrt(np.maximum(np.diag(m), 0.0))
    still = np.flatnonzero(std < 1e-12)
    if still.size:
        names = ", ".join(DIRECTIONS[i] for i in still)
        raise StiffnessError(f"the displacement's second moment is singular: no motion along {names} in "
                             f"{n} samples; perturb the object along every direction (eq. 9 inverts it)")
    corr = m / np.outer(std, std)
    w, v = np.linalg.eigh(corr)
    if w[0] < SINGULAR_EIG:
        comb = " + ".join(f"{v[i, 0]:.2f} {DIRECTIONS[i]}" for i in np.argsort(-np.abs(v[:, 0]))[:2])
        raise StiffnessError(f"the displacement's second moment is singular (correlation eigenvalue "
                             f"{w[0]:.2g}): the motions are locked together along {comb}; perturb the "
                             "object in independent directions (eq. 9 inverts it)")


def relative_stiffness(poses: Any, *, alpha: float = 1.0, x_r: Any = None, reference: str = "first",
                       quaternion: str = "xyzw", min_samples: int = MIN_SAMPLES) -> RelativeStiffness:
    """Eq. 9 on tracked poses under perturbation (module doc). ``alpha`` > 0; set it later
    with ``scale_to`` / ``scale_blocks``."""
    if not (math.isfinite(alpha) and alpha > 0):
        raise StiffnessError(f"alpha must be a positive number, got {alpha}; scale_to sets it from a value")
    disp = displacements(poses, x_r=x_r, reference=reference, quaternion=quaternion)
    d, n = disp.values, disp.values.shape[0]
    if n < min_samples:
        raise StiffnessError(f"only {n} valid poses ({disp.n_dropped} dropouts); eq. 9 needs at least "
                             f"{min_samples}: record a longer perturbation")
    m = d.T @ d / n                                             # eq. 9: about x_r, not the mean
    _check_second_moment(m, n)
    k = alpha * np.linalg.inv(m)
    k = 0.5 * (k + k.T)
    kind = "given" if x_r is not None else reference
    return RelativeStiffness(k, m, float(alpha), disp.reference, kind, n, disp.n_dropped)


# ----------------------------------------------------------------------------- eq. 10

def _smoothstep(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


@dataclass(frozen=True, eq=False)
class Workspace:
    """Eq. 10's workspace: ``gmm`` over z = (x - center) / scale of the 6-D displacements x
    (m, deg) about ``reference`` (7,: position + quaternion xyzw, or None when fitted on
    displacements); ``log_threshold`` L_thresh (``coverage`` of the training samples above
    it) and ``log_inner`` (the median: deep inside). Log-likelihoods are densities in x."""

    gmm: GaussianMixtureFile
    center: np.ndarray
    scale: np.ndarray
    log_threshold: float
    log_inner: float
    coverage: float
    reference: np.ndarray | None = None

    # --------------------------------------------------------------- queries
    def features(self, x: Any, *, quaternion: str = "xyzw") -> np.ndarray:
        """(M, 6) displacements of ``x``: (6,) / (M, 6) displacements as they are, (7,) /
        (M, 7) / (4, 4) / (M, 4, 4) poses converted about the workspace's reference."""
        a = np.asarray(x, dtype=float)
        if a.shape[-1:] == (6,) and a.ndim in (1, 2):
            return a.reshape(-1, 6)
        if self.reference is None:
            raise StiffnessError("this workspace was fitted on displacements: query it with 6-D "
                                 "displacements (m, deg), not poses")
        if a.shape in ((7,), (4, 4)):
            a = a[None]
        p, r, valid = _as_poses(a, quaternion, "x")
        if not valid.all():
            raise StiffnessError(f"x row {int(np.flatnonzero(~valid)[0])} is not finite; query valid poses")
        ref_r = Rotation.from_quat(self.reference[3:]).as_matrix()
        return _relative(p, r, self.reference[:3], ref_r)

    @cached_property
    def _precisions(self) -> tuple[np.ndarray, np.ndarray]:
        """(K, D, D) precisions and (K,) log(pi_k) - (log det Sigma_k + D log 2 pi) / 2, once
        (a controller queries the workspace every tick)."""
        g = self.gmm
        _, logdet = np.linalg.slogdet(g.covariances)
        return np.linalg.inv(g.covariances), np.log(g.priors) - 0.5 * (logdet + g.dim * math.log(2 * math.pi))

    def _components(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(M, K) log(pi_k N(z; mu_k, Sigma_k)) and (K, D, D) precisions."""
        prec, const = self._precisions
        diff = z[:, None, :] - self.gmm.means[None, :, :]                # (M, K, D)
        maha = np.einsum("mki,kij,mkj->mk", diff, prec, diff)
        return const[None] - 0.5 * maha, prec

    def _loglik_z(self, z: np.ndarray) -> np.ndarray:
        comp, _ = self._components(z)
        top = comp.max(axis=1, keepdims=True)
        return (top + np.log(np.exp(comp - top).sum(axis=1, keepdims=True)))[:, 0]

    def log_likelihood(self, x: Any, *, quaternion: str = "xyzw") -> np.ndarray:
        """(M,) log p(x) of eq. 10 (density in the displacement units m and deg)."""
        z = (self.features(x, quaternion=quaternion) - self.center) / self.scale
        return self._loglik_z(z) - float(np.sum(np.log(self.scale)))

    def inside(self, x: Any, *, quaternion: str = "xyzw") -> np.ndarray:
        """(M,) bool: p(x) >= L_thresh (eq. 10's test)."""
        return self.log_likelihood(x, quaternion=quaternion) >= self.log_threshold

    def gradient_z(self, x: Any, *, quaternion: str = "xyzw") -> np.ndarray:
        """(M, 6) gradient of log p in the scaled coordinates z (``-sum_k r_k Sigma_k^-1 (z - mu_k)``)."""
        z = (self.features(x, quaternion=quaternion) - self.center) / self.scale
        comp, prec = self._components(z)
        r = np.exp(comp - comp.max(axis=1, keepdims=True))
        r /= r.sum(axis=1, keepdims=True)
        diff = z[:, None, :] - self.gmm.means[None]
        return -np.einsum("mk,kij,mkj->mi", r, prec, diff)

    def gradient(self, x: Any, *, quaternion: str = "xyzw") -> np.ndarray:
        """(M, 6) gradient of log p with respect to the displacement (1/m, 1/deg)."""
        return self.gradient_z(x, quaternion=quaternion) / self.scale

    def ramp(self, x: Any, *, quaternion: str = "xyzw") -> np.ndarray:
        """(M,) s in [0, 1]: 0 at or above L_inner, 1 at and beyond L_thresh (smoothstep)."""
        ll = self.log_likelihood(x, quaternion=quaternion)
        return _smoothstep((self.log_inner - ll) / (self.log_inner - self.log_threshold))

    def stiffening(self, x: Any, K: Any, gain: float = 1.0, *, quaternion: str = "xyzw") -> np.ndarray:
        """K' = K + gain s k_g (S^-1 g)(S^-1 g)^T at ONE pose x (module doc): stiffer only
        along the gradient g that moves the pose back; K' == K deep inside."""
        k = self._check_k(K, gain)
        self._one(x)
        s = float(self.ramp(x, quaternion=quaternion)[0])
        if s == 0.0:
            return k.copy()
        g = self.gradient_z(x, quaternion=quaternion)[0]
        norm = float(np.linalg.norm(g))
        if norm < 1e-12:                         # a mode of the mixture: no direction to stiffen
            return k.copy()
        g /= norm
        kz = k * np.outer(self.scale, self.scale)                        # S K S
        k_g = float(g @ kz @ g)
        if k_g <= 1e-12 * max(float(np.trace(kz)), 1e-300):              # K soft along g: the mean stiffness
            k_g = float(np.trace(kz)) / 6.0
        u = g / self.scale                                               # S^-1 g
        out = k + gain * s * k_g * np.outer(u, u)
        return 0.5 * (out + out.T)

    def stiffener(self, K: Any, gain: float = 1.0):
        """``stiffening`` for a controller: K and gain checked once, then ``at(x) -> (K', s)``
        for one 6-D displacement x (m, deg) in one pass over the mixture (~20 us; the same
        numbers as ``stiffening`` and ``ramp``)."""
        k = self._check_k(K, gain)
        prec, const = self._precisions
        means, center, scale = self.gmm.means, self.center, self.scale
        kz = k * np.outer(scale, scale)
        floor, mean_k = 1e-12 * max(float(np.trace(kz)), 1e-300), float(np.trace(kz)) / 6.0
        span, inner, lognorm = self.log_inner - self.log_threshold, self.log_inner, float(np.sum(np.log(scale)))

        def at(x: np.ndarray) -> tuple[np.ndarray, float]:
            z = (np.asarray(x, dtype=float) - center) / scale
            diff = z[None, :] - means                                      # (K, D)
            pd = np.einsum("kij,kj->ki", prec, diff)
            comp = const - 0.5 * np.einsum("ki,ki->k", diff, pd)
            top = float(comp.max())
            w = np.exp(comp - top)
            ll = top + math.log(float(w.sum())) - lognorm
            u = min(1.0, max(0.0, (inner - ll) / span))
            s = u * u * (3.0 - 2.0 * u)
            if s == 0.0:
                return k, 0.0
            g = -(w[:, None] * pd).sum(axis=0) / float(w.sum())
            norm = float(np.linalg.norm(g))
            if norm < 1e-12:
                return k, s
            g /= norm
            k_g = float(g @ kz @ g)
            if k_g <= floor:
                k_g = mean_k
            v = g / scale
            return k + gain * s * k_g * np.outer(v, v), s
        return at

    def stiffening_uniform(self, x: Any, K: Any, gain: float = 1.0, *, quaternion: str = "xyzw") -> np.ndarray:
        """The seed's alternative, raising alpha: K' = (1 + gain s) K, the same in every direction."""
        k = self._check_k(K, gain)
        self._one(x)
        s = float(self.ramp(x, quaternion=quaternion)[0])
        return (1.0 + gain * s) * k

    @staticmethod
    def _one(x: Any) -> None:
        a = np.asarray(x, dtype=float)
        if a.shape not in ((6,), (7,), (4, 4), (1, 6), (1, 7), (1, 4, 4)):
            raise StiffnessError(f"stiffening takes one pose or displacement, got shape {a.shape}")

    @staticmethod
    def _check_k(K: Any, gain: float) -> np.ndarray:
        k = np.asarray(K, dtype=float)
        if k.shape != (6, 6) or not np.all(np.isfinite(k)):
            raise StiffnessError(f"K must be a finite 6x6 stiffness (tx ty tz rx ry rz), got shape {k.shape}")
        scale = max(float(np.max(np.abs(k))), 1e-300)
        if np.max(np.abs(k - k.T)) > 1e-9 * scale:
            raise StiffnessError("K must be symmetric (eq. 9 gives a symmetric K); symmetrise it first")
        w = np.linalg.eigvalsh(k)
        if w[0] < -1e-9 * max(w[-1], 0.0) or w[-1] <= 0.0:
            raise StiffnessError(f"K must be positive semi-definite and nonzero (eigenvalues {w[0]:.3g} .. "
                                 f"{w[-1]:.3g}); give the learned stiffness")
        if not (math.isfinite(gain) and gain >= 0):
            raise StiffnessError(f"gain must be >= 0 (1 doubles the stiffness at the boundary), got {gain}")
        return k

    # --------------------------------------------------------------- files
    def save(self, directory: str | Path) -> Path:
        """``directory/gmm.txt`` (LASA layout, exact doubles, scaled coordinates) and
        ``directory/workspace.json``."""
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        write_lasa_gmm(d / GMM_FILE, self.gmm)
        meta = {"format": FORMAT_WORKSPACE, "gmm": GMM_FILE, "dims": list(DIRECTIONS),
                "units": ["m"] * 3 + ["deg"] * 3, "center": self.center.tolist(), "scale": self.scale.tolist(),
                "log_threshold": self.log_threshold, "log_inner": self.log_inner, "coverage": self.coverage,
                "reference": None if self.reference is None else {
                    "position": self.reference[:3].tolist(), "quaternion_xyzw": self.reference[3:].tolist()}}
        (d / WORKSPACE_FILE).write_text(json.dumps(meta, indent=1))
        return d

    @classmethod
    def load(cls, directory: str | Path) -> Workspace:
        d = Path(directory)
        try:
            meta = json.loads((d / WORKSPACE_FILE).read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise StiffnessError(f"{d / WORKSPACE_FILE}: cannot read the workspace ({exc}); save it with "
                                 "Workspace.save") from None
        if not isinstance(meta, dict) or meta.get("format") != FORMAT_WORKSPACE:
            got = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
            raise StiffnessError(f"{d / WORKSPACE_FILE}: format {got!r}, expected {FORMAT_WORKSPACE!r}; save it "
                                 "with Workspace.save")
        try:
            gmm = read_lasa_gmm(d / meta["gmm"])
            ref = meta.get("reference")
            out = cls(gmm, np.asarray(meta["center"], dtype=float), np.asarray(meta["scale"], dtype=float),
                      float(meta["log_threshold"]), float(meta["log_inner"]), float(meta["coverage"]),
                      None if ref is None else np.asarray(ref["position"] + ref["quaternion_xyzw"], dtype=float))
        except StiffnessError:
            raise
        except (KeyError, TypeError, ValueError, OSError, SpecError) as exc:
            raise StiffnessError(f"{d}: the workspace cannot be read ({type(exc).__name__}: {exc}); save it with "
                                 "Workspace.save") from None
        if gmm.dim != 6 or out.center.shape != (6,) or out.scale.shape != (6,) or np.any(out.scale <= 0):
            raise StiffnessError(f"{d}: a workspace has a 6-D GMM and 6 centres and scales > 0 (got a {gmm.dim}-D "
                                 f"GMM, {out.center.size} centres, {out.scale.size} scales)")
        return out


def fit_workspace(samples: Any, *, x_r: Any = None, reference: str = "first", quaternion: str = "xyzw",
                  max_components: int = 6, seed: int = 0, coverage: float = COVERAGE,
                  min_samples: int = MIN_SAMPLES) -> Workspace:
    """Eq. 10 on demonstrated poses ((N, 7) / (N, 4, 4), as displacements about x_r or the
    ``reference``) or on (N, 6) displacements (m, deg) directly; NaN pose rows skipped."""
    a = np.asarray(samples, dtype=float)
    if not 0.5 <= coverage < 1.0:
        raise StiffnessError(f"coverage must be in [0.5, 1) (the seed's 2 sigma: 0.9545), got {coverage}")
    if a.ndim == 2 and a.shape[1] == 6:
        if not np.all(np.isfinite(a)):
            raise StiffnessError("workspace samples: a displacement row is not finite; drop it")
        x, ref = a, None
    else:
        disp = displacements(a, x_r=x_r, reference=reference, quaternion=quaternion)
        x, ref = disp.values, disp.reference
    if x.shape[0] < min_samples:
        raise StiffnessError(f"only {x.shape[0]} workspace samples; eq. 10 needs at least {min_samples}: "
                             "demonstrate the workspace longer")
    center, scale = x.mean(axis=0), x.std(axis=0)
    if np.any(scale < 1e-12):
        names = ", ".join(DIRECTIONS[i] for i in np.flatnonzero(scale < 1e-12))
        raise StiffnessError(f"the workspace demonstration never moves along {names}; move the object "
                             "along every direction while teaching")
    z = (x - center) / scale
    gmm = fit_gmm(z, max_components=max_components, seed=seed)
    ws = Workspace(gmm, center, scale, 0.0, 0.0, float(coverage), ref)
    ll = ws.log_likelihood(x)
    thr = float(np.quantile(ll, 1.0 - coverage, method="lower"))
    inner = float(np.median(ll))
    return replace(ws, log_threshold=thr, log_inner=inner)
