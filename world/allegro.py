"""The Allegro right hand with three fingers (index, middle, thumb): its kinematic model.

Pure numpy, vectorised over any leading batch of configurations (the HFTS planner calls
it on 10^5-10^6 of them). The numbers are the public ``allegro_hand_description`` URDF's
(DESIGN.md, "Published dimensions"): finger 0 (index) and finger 1 (middle) share one
chain, J0 abduction about z, J1-J3 flexion about y; the thumb is J12 (about -x, its
origin rotated by rpy (0, -1.65806, -1.5708)), J13 about z, J14, J15 about y. Each
fingertip is a sphere (r = 0.014 m, the SynTouch size of the seed) centred at the tip
offset. The palm frame is the hand's base frame; every pose here is in it.

Joint order (12, finger-major): index j0..j3, middle j0..j3, thumb j0..j3 (the URDF's
joints 0-3, 4-7, 12-15).

Collision boxes (``link_boxes``): every finger link is a box 0.0196 x 0.0275 x its
length, centred half way along the link's z axis (the URDF's collision boxes), but the
distal link's box stops where the fingertip sphere begins (tip offset - r: 0.0127 m
for the fingers, 0.0283 m for the thumb at r = 0.014; the box's corners, 16.9 mm off
its axis, would otherwise stand out of the 14 mm sphere all round and touch first); the
thumb's first link (J12 -> J13) is the URDF's 0.0358 x 0.034 x 0.0455 box at
(-0.0179, 0.009, 0.0145) (its length is not along z, so DESIGN.md's rule does not give
it); the palm box 0.0408 x 0.1130 x 0.095 at (-0.0093, 0, -0.0475). Order (L = 13):
index links 0-3, middle links 0-3, thumb links 0-3, palm.

``self_collision_pairs`` lists the box pairs a self-collision check tests and
``self_collision`` runs the check on a whole batch (separating axes, numpy).

``hand_pose_for_contacts`` is the issue's "hand pose from the affine transform between
contacts and fingertips": the rigid transform (Kabsch) that best maps the fingertip
centres at ``q`` onto the contacts pushed out along their normals by the fingertip radius;
``squeeze_configuration`` the joint target that closes a planned grasp.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from knowexec.transforms import best_fit_transform, rpy_to_matrix

FINGERS: tuple[str, ...] = ("index", "middle", "thumb")

#: Finger link box cross-section (x, y), m (URDF collision boxes).
LINK_WIDTH = (0.0196, 0.0275)
#: Palm collision box: full extents and centre in the palm frame (URDF).
PALM_BOX_SIZE = (0.0408, 0.1130, 0.095)
PALM_BOX_CENTRE = (-0.0093, 0.0, -0.0475)
#: The thumb's first link box (J12 -> J13): full extents and centre in its link frame (URDF).
THUMB_BASE_BOX_SIZE = (0.0358, 0.034, 0.0455)
THUMB_BASE_BOX_CENTRE = (-0.0179, 0.009, 0.0145)


class HandModelError(ValueError):
    """A configuration or contact set the hand model cannot take (wrong shape, bad values)."""


def _origin(xyz: tuple[float, float, float], rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = rpy_to_matrix(np.asarray(rpy, dtype=float))   # URDF rpy: Rz(y) Ry(p) Rx(r)
    t[:3, 3] = xyz
    return t


@dataclass(frozen=True)
class FingerChain:
    """One finger: four revolute joints in series and the fingertip.

    ``joint_origins[j]`` is joint j's frame in its parent link's frame (palm for j = 0)
    before the joint turns; the joint turns about ``axes[j]`` (its own frame) and the
    child link j's frame is ``joint_origins[j] @ Rot(axes[j], q_j)``. ``tip`` is the
    fingertip sphere's centre in link 3's frame. ``box_sizes[j]`` / ``box_centres[j]``:
    link j's collision box (full extents, centre in link j's frame, axes aligned).
    """

    name: str
    joint_origins: np.ndarray      # (4, 4, 4)
    axes: np.ndarray               # (4, 3) unit
    tip: np.ndarray                # (3,)
    q_lower: np.ndarray            # (4,)
    q_upper: np.ndarray            # (4,)
    box_sizes: np.ndarray          # (4, 3)
    box_centres: np.ndarray        # (4, 3)


def _box_lengths(lengths: tuple[float, ...], radius: float) -> tuple[float, ...]:
    """Link box lengths: the links' own, but the last stops where the fingertip sphere begins."""
    return (*lengths[:-1], max(lengths[-1] - radius, 0.002))


def _finger(name: str, base_xyz: tuple[float, float, float], base_roll: float, radius: float) -> FingerChain:
    """Fingers 0-2 of the URDF: one chain, different base offsets (DESIGN.md)."""
    lengths = (0.0164, 0.054, 0.0384, 0.0267)          # J0->J1, J1->J2, J2->J3, J3->tip
    origins = np.stack([_origin(base_xyz, (base_roll, 0.0, 0.0)),
                        _origin((0.0, 0.0, lengths[0])),
                        _origin((0.0, 0.0, lengths[1])),
                        _origin((0.0, 0.0, lengths[2]))])
    axes = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
    boxes = _box_lengths(lengths, radius)
    sizes = np.array([[*LINK_WIDTH, ln] for ln in boxes])
    centres = np.array([[0.0, 0.0, ln / 2.0] for ln in boxes])
    return FingerChain(name, origins, axes, np.array([0.0, 0.0, lengths[3]]),
                       np.array([-0.47, -0.196, -0.174, -0.227]),
                       np.array([0.47, 1.61, 1.709, 1.618]), sizes, centres)


def _thumb(radius: float) -> FingerChain:
    lengths = (0.0177, 0.0514, 0.0423)                  # J13->J14, J14->J15, J15->tip
    origins = np.stack([_origin((-0.0182, 0.019333, -0.045987), (0.0, -1.65806, -1.5708)),
                        _origin((-0.027, 0.005, 0.0399)),
                        _origin((0.0, 0.0, lengths[0])),
                        _origin((0.0, 0.0, lengths[1]))])
    axes = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
    boxes = _box_lengths(lengths, radius)
    sizes = np.array([THUMB_BASE_BOX_SIZE, *([*LINK_WIDTH, ln] for ln in boxes)])
    centres = np.array([THUMB_BASE_BOX_CENTRE, *([0.0, 0.0, ln / 2.0] for ln in boxes)])
    return FingerChain("thumb", origins, axes, np.array([0.0, 0.0, lengths[2]]),
                       np.array([0.263, -0.105, -0.189, -0.162]),
                       np.array([1.396, 1.163, 1.644, 1.719]), sizes, centres)


_Columns = list[np.ndarray]   # a batch of rotations as its three columns, each (N, 3)


def _turn_columns(cols: _Columns, axis: np.ndarray, q: np.ndarray) -> _Columns:
    """``R @ Rot(axis, q)`` for R given by its columns and a signed coordinate axis: two columns mix."""
    k = int(np.argmax(np.abs(axis)))
    qs = q * np.sign(axis[k])
    c, s = np.cos(qs)[:, None], np.sin(qs)[:, None]
    a, b = (k + 1) % 3, (k + 2) % 3                  # Rot_k: e_a -> c e_a + s e_b, e_b -> -s e_a + c e_b
    out = list(cols)
    out[a] = c * cols[a] + s * cols[b]
    out[b] = c * cols[b] - s * cols[a]
    return out


def _times(cols: _Columns, m: np.ndarray) -> _Columns:
    """``R @ m`` for a constant 3x3 ``m``: new column k is sum_j col_j m[j, k]."""
    return [cols[0] * m[0, k] + cols[1] * m[1, k] + cols[2] * m[2, k] for k in range(3)]


def _apply(cols: _Columns, v: np.ndarray) -> np.ndarray:
    """``R @ v`` for a constant vector ``v``."""
    return cols[0] * v[0] + cols[1] * v[1] + cols[2] * v[2]


@dataclass(frozen=True)
class HandModel:
    """The hand's kinematics: fingertip frames, positions, Jacobians and collision boxes.

    Every method takes ``q`` of shape (..., 12) (rad, the joint order of ``joint_names``)
    and returns arrays with the same leading shape, in the palm frame.
    """

    joint_names: tuple[str, ...]
    q_lower: np.ndarray
    q_upper: np.ndarray
    fingertip_radius: float
    chains: tuple[FingerChain, ...] = field(repr=False)
    palm_box_size: np.ndarray = field(repr=False)
    palm_box_centre: np.ndarray = field(repr=False)

    # ------------------------------------------------------------------ kinematics
    def _flat(self, q: np.ndarray) -> tuple[np.ndarray, tuple[int, ...]]:
        a = np.asarray(q, dtype=float)
        if a.ndim < 1 or a.shape[-1] != len(self.joint_names):
            raise HandModelError(f"hand configuration q must have shape (..., {len(self.joint_names)}) "
                                 f"(joints {', '.join(self.joint_names[:2])}, ...), got {a.shape}")
        return a.reshape(-1, a.shape[-1]), a.shape[:-1]

    def _finger_chain(self, f: int, qf: np.ndarray, keep_links: bool) -> list[tuple[_Columns, np.ndarray]]:
        """Finger f's frames (rotation columns, origin) for (N, 12) ``qf``: links 0-3 then the
        tip if ``keep_links``, else the tip alone."""
        ch = self.chains[f]
        n = qf.shape[0]
        o0 = ch.joint_origins[0]
        cols = [np.broadcast_to(o0[:3, k], (n, 3)) for k in range(3)]
        p = np.broadcast_to(o0[:3, 3], (n, 3))
        frames = []
        for j in range(4):
            o = ch.joint_origins[j]
            if j > 0:
                p = p + _apply(cols, o[:3, 3])                    # joint j's origin
                if not np.array_equal(o[:3, :3], np.eye(3)):      # a rotated origin
                    cols = _times(cols, o[:3, :3])
            cols = _turn_columns(cols, ch.axes[j], qf[:, 4 * f + j])
            if keep_links:
                frames.append((cols, p))
        frames.append((cols, p + _apply(cols, ch.tip)))
        return frames

    def link_frames(self, q: np.ndarray) -> np.ndarray:
        """(..., 12) -> (..., 3, 5, 4, 4): per finger the frames of links 0-3 and the fingertip."""
        qf, lead = self._flat(q)
        out = np.zeros((qf.shape[0], len(self.chains), 5, 4, 4))
        for f in range(len(self.chains)):
            for j, (cols, p) in enumerate(self._finger_chain(f, qf, keep_links=True)):
                out[:, f, j, :3, :3] = np.stack(cols, axis=-1)
                out[:, f, j, :3, 3] = p
        out[..., 3, 3] = 1.0
        return out.reshape(lead + out.shape[1:])

    def fingertip_frames(self, q: np.ndarray) -> np.ndarray:
        """(..., 12) -> (..., 3, 4, 4): each fingertip's frame (link 3's axes, at the sphere centre)."""
        qf, lead = self._flat(q)
        out = np.zeros((qf.shape[0], len(self.chains), 4, 4))
        for f in range(len(self.chains)):
            cols, p = self._finger_chain(f, qf, keep_links=False)[-1]
            for k in range(3):
                out[:, f, :3, k] = cols[k]
            out[:, f, :3, 3] = p
        out[..., 3, 3] = 1.0
        return out.reshape(lead + out.shape[1:])

    def fingertip_positions(self, q: np.ndarray) -> np.ndarray:
        """(..., 12) -> (..., 3, 3): the fingertip sphere centres."""
        qf, lead = self._flat(q)
        tips = [self._finger_chain(f, qf, keep_links=False)[-1][1] for f in range(len(self.chains))]
        return np.stack(tips, axis=1).reshape(lead + (len(self.chains), 3))

    def fingertip_jacobians(self, q: np.ndarray) -> np.ndarray:
        """(..., 12) -> (..., 3, 3, 4): d(fingertip f's centre) / d(finger f's joints).

        Column j of a revolute chain: a_j x (p_tip - p_j), a_j the joint axis and p_j the
        joint origin, both in the palm frame (Murray, Li, Sastry 1994, eq. 3.55's linear part).
        """
        qf, lead = self._flat(q)
        out = np.empty((qf.shape[0], len(self.chains), 3, 4))
        for f, ch in enumerate(self.chains):
            frames = self._finger_chain(f, qf, keep_links=True)
            p_tip = frames[4][1]
            for j in range(4):
                cols, p = frames[j]
                axis = _apply(cols, ch.axes[j])                   # joint j's axis (a link-j column)
                out[:, f, :, j] = np.cross(axis, p_tip - p)
        return out.reshape(lead + out.shape[1:])

    # ------------------------------------------------------------------ collision geometry
    def link_boxes(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(..., 12) -> poses (..., 13, 4, 4) and half extents (13, 3) of every link box and the palm.

        Order: index links 0-3, middle links 0-3, thumb links 0-3, palm (``link_finger``).
        """
        qf, lead = self._flat(q)
        n = qf.shape[0]
        poses = np.zeros((n, len(self.chains) * 4 + 1, 4, 4))
        for f, ch in enumerate(self.chains):
            for j, (cols, p) in enumerate(self._finger_chain(f, qf, keep_links=True)[:4]):
                box = poses[:, 4 * f + j]
                for k in range(3):
                    box[:, :3, k] = cols[k]
                box[:, :3, 3] = p + _apply(cols, ch.box_centres[j])
        poses[:, -1, :3, :3] = np.eye(3)
        poses[:, -1, :3, 3] = self.palm_box_centre
        poses[:, :, 3, 3] = 1.0
        sizes = np.concatenate([*(ch.box_sizes for ch in self.chains), self.palm_box_size[None]])
        return poses.reshape(lead + poses.shape[1:]), sizes / 2.0

    def link_finger(self) -> np.ndarray:
        """(13,) which finger each ``link_boxes`` box belongs to (0 index, 1 middle, 2 thumb; -1 palm)."""
        return np.array([f for f in range(len(self.chains)) for _ in range(4)] + [-1])

    def link_segment(self) -> np.ndarray:
        """(13,) each box's link number within its finger (0-3; -1 palm)."""
        return np.array([j for _ in self.chains for j in range(4)] + [-1])

    def self_collision_pairs(self) -> np.ndarray:
        """(P, 2) the box pairs a self-collision check tests: boxes of different fingers, and
        the palm against the finger links that do not sit on it by design (every finger's
        link 0 sits on the palm, the thumb's links 0 and 1 in and against it)."""
        fin, seg = self.link_finger(), self.link_segment()
        i, j = np.triu_indices(len(fin), k=1)
        palm_pair = (fin[i] == -1) | (fin[j] == -1)
        other = np.maximum(fin[i], fin[j])                       # the finger a palm pair is with
        first_free = np.where(other == FINGERS.index("thumb"), 2, 1)
        keep = np.where(palm_pair, np.maximum(seg[i], seg[j]) >= first_free, fin[i] != fin[j])
        return np.stack([i[keep], j[keep]], axis=1)

    def self_collision(self, q: np.ndarray, *, chunk: int = 20_000) -> np.ndarray:
        """(..., 12) -> (...,) whether the hand collides with itself at ``q``.

        Tests, vectorised over the batch: every box pair of ``self_collision_pairs`` (the
        separating-axis test of two oriented boxes, Gottschalk, Lin, Manocha 1996, its 15
        axes), each fingertip sphere against the other fingertips and against the boxes of
        the other fingers and the palm (sphere-box: the centre's distance to the box <= r).
        Exact for these shapes (it agrees with python-fcl's box and sphere tests).
        """
        qf, lead = self._flat(q)
        out = np.empty(qf.shape[0], dtype=bool)
        for start in range(0, qf.shape[0], chunk):
            out[start:start + chunk] = self._self_collision(qf[start:start + chunk])
        return out.reshape(lead)

    def _self_collision(self, qf: np.ndarray) -> np.ndarray:
        poses, half = self.link_boxes(qf)                       # (N, L, 4, 4), (L, 3)
        rot, centre = poses[..., :3, :3], poses[..., :3, 3]
        pairs = self.self_collision_pairs()
        i, j = pairs[:, 0], pairs[:, 1]
        gap = centre[:, j] - centre[:, i]                          # (N, P, 3)
        reach = (np.linalg.norm(half[i], axis=1) + np.linalg.norm(half[j], axis=1)) ** 2
        cand, pc = np.nonzero(np.einsum("npa,npa->np", gap, gap) <= reach)   # within bounding spheres
        hit = np.zeros(qf.shape[0], dtype=bool)
        overlap = _boxes_overlap(rot[cand, i[pc]], centre[cand, i[pc]], half[i[pc]],
                                 rot[cand, j[pc]], centre[cand, j[pc]], half[j[pc]])
        hit[cand[overlap]] = True
        tips = self.fingertip_positions(qf)                    # (N, 3, 3)
        r = self.fingertip_radius
        for f, g in ((0, 1), (0, 2), (1, 2)):
            hit |= np.einsum("na,na->n", tips[:, f] - tips[:, g], tips[:, f] - tips[:, g]) <= (2 * r) ** 2
        fin = self.link_finger()
        for f in range(len(self.chains)):
            boxes = np.flatnonzero(fin != f)                    # other fingers' links and the palm
            local = np.einsum("nlba,nlb->nla", rot[:, boxes], tips[:, f, None, :] - centre[:, boxes])
            outside = np.maximum(np.abs(local) - half[boxes], 0.0)
            hit |= (np.einsum("nla,nla->nl", outside, outside) <= r * r).any(axis=1)
        return hit

    def clip(self, q: np.ndarray) -> np.ndarray:
        """``q`` clipped into the joint limits."""
        return np.clip(q, self.q_lower, self.q_upper)


def _boxes_overlap(ra: np.ndarray, ca: np.ndarray, ea: np.ndarray,
                   rb: np.ndarray, cb: np.ndarray, eb: np.ndarray) -> np.ndarray:
    """Whether oriented boxes overlap: rotations (M, 3, 3), centres (M, 3), half extents
    (M, 3) -> (M,): no separating axis among the 15 of the separating-axis theorem."""
    ea, eb = ea.T, eb.T                                                # half extents (3, M)
    r = np.einsum("kba,kbc->ack", ra, rb)                              # (3, 3, M): B's axes in A's frame
    t = np.einsum("kba,kb->ak", ra, cb - ca)                           # (3, M): B's centre in A's frame
    abs_r = np.abs(r) + 1e-12                                          # parallel edges: no false cross axis
    sep = np.any(np.abs(t) > ea + np.einsum("ijk,jk->ik", abs_r, eb), axis=0)
    t_b = np.einsum("ijk,ik->jk", r, t)
    sep |= np.any(np.abs(t_b) > eb + np.einsum("ijk,ik->jk", abs_r, ea), axis=0)
    for i in range(3):
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        for j in range(3):
            j1, j2 = (j + 1) % 3, (j + 2) % 3
            lhs = np.abs(t[i2] * r[i1, j] - t[i1] * r[i2, j])
            rhs = ea[i1] * abs_r[i2, j] + ea[i2] * abs_r[i1, j] + eb[j1] * abs_r[i, j2] + eb[j2] * abs_r[i, j1]
            sep |= lhs > rhs
    return ~sep


def allegro_model(fingertip_radius: float = 0.014) -> HandModel:
    """The Allegro right hand, index, middle and thumb (DESIGN.md's published dimensions)."""
    if not fingertip_radius > 0.0:
        raise HandModelError(f"fingertip_radius must be > 0 m (got {fingertip_radius})")
    r = float(fingertip_radius)
    chains = (_finger("index", (0.0, 0.0435, -0.001542), -0.0873, r),
              _finger("middle", (0.0, 0.0, 0.0007), 0.0, r),
              _thumb(r))
    names = tuple(f"{ch.name}_j{j}" for ch in chains for j in range(4))
    return HandModel(joint_names=names,
                     q_lower=np.concatenate([ch.q_lower for ch in chains]),
                     q_upper=np.concatenate([ch.q_upper for ch in chains]),
                     fingertip_radius=float(fingertip_radius), chains=chains,
                     palm_box_size=np.array(PALM_BOX_SIZE), palm_box_centre=np.array(PALM_BOX_CENTRE))


def hand_pose_for_contacts(model: HandModel, q: np.ndarray, contacts: np.ndarray) -> np.ndarray:
    """The palm pose (4x4, in the contacts' frame) that best puts the fingertips at ``q`` on ``contacts``.

    ``contacts``: (3, 6) rows ``[x, y, z, nx, ny, nz]`` per finger (index, middle, thumb),
    the contact point and the surface's outward normal. Each fingertip centre is meant at
    ``p + r n`` (r the fingertip radius); the result is the rigid transform T minimising
    sum |T c_f - (p_f + r n_f)|^2 over the fingertip centres c_f at ``q`` (Kabsch /
    Umeyama without scale: SVD of the cross-covariance, the determinant fixed to +1).
    """
    c = np.asarray(contacts, dtype=float)
    if c.shape != (len(FINGERS), 6) or not np.isfinite(c).all():
        raise HandModelError(f"contacts must be a finite (3, 6) array of [point, outward normal] rows "
                             f"for {', '.join(FINGERS)}; got shape {c.shape}")
    normals = c[:, 3:]
    norms = np.linalg.norm(normals, axis=1)
    if np.any(norms < 1e-9):
        raise HandModelError("contacts: every normal (columns 3-5) must be nonzero")
    target = c[:, :3] + model.fingertip_radius * normals / norms[:, None]
    tips = model.fingertip_positions(np.asarray(q, dtype=float))
    if tips.shape != (len(FINGERS), 3):
        raise HandModelError(f"q must be one configuration of shape ({len(model.joint_names)},)")
    return best_fit_transform(tips, target)


def squeeze_configuration(model: HandModel, q: np.ndarray, directions: np.ndarray, depth: float) -> np.ndarray:
    """A joint target that pushes each fingertip ``depth`` m along its ``directions`` row
    (palm frame, e.g. minus the contact normals): ``q + J_f^+ (depth d_f)`` per finger
    (one linear step of the fingertip Jacobian's pseudo-inverse), clipped into the limits.

    A position-controlled finger commanded there presses on the surface it meets first
    with about the joint stiffness times the joint error: how a planned grasp is closed.
    """
    q = np.asarray(q, dtype=float)
    d = np.asarray(directions, dtype=float)
    if q.shape != (len(model.joint_names),) or d.shape != (len(FINGERS), 3):
        raise HandModelError(f"squeeze_configuration takes q ({len(model.joint_names)},) and directions (3, 3); "
                             f"got {q.shape} and {d.shape}")
    d = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    jac = model.fingertip_jacobians(q)
    out = q.copy()
    for f in range(len(FINGERS)):
        out[4 * f:4 * f + 4] += np.linalg.pinv(jac[f]) @ (depth * d[f])
    return model.clip(out)
