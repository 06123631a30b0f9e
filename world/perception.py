"""The dough as the top camera sees it (seed §2.2): (i) detect the dough on the table,
(ii) its centroid and principal components by eigendecomposition and a reference frame
for it in the robot base frame, (iii) its area.

Pipeline of :func:`detect_dough`:

1. **Table colour** = per-channel median of a ring of pixels along the border of the
   valid region (the image border, and the edge of ``roi_xy`` if given).
2. **Colour distance** of each pixel to it, in a shading-tolerant space:
   ``d^2 = |rg - rg_table|^2 + (w_Y (Y - Y_table))^2`` with ``rg = (R, G)/(R + G + B)``
   the chromaticity (independent of Lambertian shading) and ``Y`` the mean level / 255,
   down-weighted by ``w_Y = 0.5`` (shading darkens the dough's edges).
3. **Hysteresis thresholds** from the table's own spread, ``sigma = 1.4826 MAD`` and the
   median of the ring's distances: a pixel is dough if ``d > t_low`` and its
   4-connected region of such pixels holds a seed ``d > t_high``, with
   ``t_high = max(median + k sigma, min_contrast)`` (``k = contrast_sigmas``) and
   ``t_low = max(median + 3 sigma, min_contrast / 2)``. The seeds keep table noise
   out, the low level keeps the dough's dark, noisy rim in.
4. Morphological **opening** then **closing** (disks, radius 1 px by default), holes filled,
   the **largest 4-connected component** kept (``scipy.ndimage.label``).
5. **Moments on the table plane.** Each dough pixel centre ``p`` maps to the table by the
   homography ``H`` and carries its area there, ``|J(p)| = |det H| / (h3 . p)^3``, so a
   tilted camera (whose pixel grid is not square on the table) is measured right:
   ``A = sum |J|``, ``c = sum |J| x / A``, ``S = sum |J| (x - c)(x - c)^T / A``.
   ``S = V diag(l1, l2) V^T`` by ``numpy.linalg.eigh``, ``l1 >= l2``.
6. **Contour**: the crack boundary of the component (the pixel edges between dough and
   table), traced into one loop; its edge midpoints mapped to the table.

The seed computes the principal components "of the dough contour"; here they are the
area moments of the region, which the contour bounds (better defined for a
pixelated boundary). A near-circular dough has near-equal eigenvalues and its axes are
then only as meaningful as the difference (``anisotropy``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

_LUMA_WEIGHT = 0.5
_RING_PX = 6


class PerceptionError(ValueError):
    """The image shows no dough that can be measured (none, too small, or partly out of view)."""


@dataclass(frozen=True, eq=False)
class DoughPercept:
    """What the camera tells about the dough, in the robot base frame (SI units).

    ``axes[:, 0]`` is the 1st principal direction (larger eigenvalue), ``axes[:, 1]`` the
    2nd. Sign convention (eigenvectors are defined up to sign): the 1st axis has a
    non-negative world-x component (a positive y component if x is zero), and the 2nd
    is the 1st turned +90 deg about z, so ``frame`` = [axis1, axis2, z up] is a
    right-handed rigid transform with its origin at the centroid on the table.
    ``axis_reach[k] = (t_minus, t_plus)`` are the signed distances from the centroid
    along axis k to where that line leaves the contour (``t_minus < 0 < t_plus``);
    ``extent_along_axes[k] = (t_plus - t_minus) / 2`` is the half-length of that chord.
    The rolling direction of the seed (Figure 2.7) is axis 2; its attractors sit at
    :meth:`axis_end_points` ``(1)``.
    """

    mask: np.ndarray                 # (H, W) bool, the dough's pixels
    centroid: np.ndarray             # (3,) on the table, base frame (m)
    eigenvalues: np.ndarray          # (2,) of the area covariance, descending (m^2)
    axes: np.ndarray                 # (2, 2) columns: 1st, 2nd principal direction (unit)
    frame: np.ndarray                # (4, 4) dough frame in the base frame
    area: float                      # m^2
    contour: np.ndarray              # (M, 2) base-frame xy, counter-clockwise seen from above
    contour_px: np.ndarray           # (M, 2) the same points as pixels (u, v)
    extent_along_axes: np.ndarray    # (2,) half-lengths of the chords along axis 1, 2 (m)
    axis_reach: np.ndarray           # (2, 2) rows (t_minus, t_plus) per axis (m)
    table_z: float                   # height of the table plane (m)

    @property
    def anisotropy(self) -> float:
        """``1 - l2 / l1``: 0 for a disc, -> 1 for a long thin dough."""
        return float(1.0 - self.eigenvalues[1] / self.eigenvalues[0])

    def axis_end_points(self, k: int) -> np.ndarray:
        """(2, 3): where the line through the centroid along axis ``k`` (0 = 1st principal
        component, 1 = 2nd) leaves the dough, negative end first, on the table."""
        if k not in (0, 1):
            raise ValueError(f"axis index must be 0 (1st PC) or 1 (2nd PC), got {k}")
        d = np.append(self.axes[:, k], 0.0)
        return self.centroid[None, :] + self.axis_reach[k][:, None] * d[None, :]


def detect_dough(image: np.ndarray, homography: np.ndarray, table_z: float, *,
                 min_area_px: int = 200, roi_xy: tuple[float, float, float, float] | None = None,
                 contrast_sigmas: float = 8.0, min_contrast: float = 0.04,
                 open_radius_px: int = 1, close_radius_px: int = 1) -> DoughPercept:
    """Find the dough in a top-view RGB ``image`` (H, W, 3) uint8 and measure it on the table.

    ``homography`` maps pixels (u, v) to base-frame xy on the table plane ``z = table_z``
    (e.g. from :func:`world.camera.calibrate_plane_homography`). ``roi_xy`` =
    (xmin, xmax, ymin, ymax) limits the search to that part of the table (pass the table's
    bounds when its edge or the floor is in view). Raises :class:`PerceptionError` when no
    region of at least ``min_area_px`` pixels differs from the table, or when the dough
    touches the image border or the edge of ``roi_xy`` (partly out of view).
    """
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] < 3 or img.dtype != np.uint8:
        raise ValueError("detect_dough expects an (H, W, 3) uint8 RGB image, got "
                         f"shape {img.shape}, dtype {img.dtype}")
    h = np.asarray(homography, dtype=float)
    if h.shape != (3, 3):
        raise ValueError(f"homography must be 3x3, got shape {h.shape}")
    rows, cols = img.shape[:2]
    valid = _roi_mask(h, rows, cols, roi_xy)
    if not valid.any():
        raise PerceptionError(f"the region of interest {roi_xy} is not in view of the camera")

    dist, (low, high) = _colour_distance(img[..., :3], valid, contrast_sigmas, min_contrast)
    raw = _hysteresis(dist, low, high) & valid
    labels, n, (r0, c0) = _components(raw, open_radius_px, close_radius_px)
    if n == 0:
        raise PerceptionError("no dough visible: nothing on the table differs from its colour "
                              f"(threshold {high:.3f}); check the camera sees the table")
    sizes = np.bincount(labels.ravel())[1:]
    best = int(np.argmax(sizes))
    if sizes[best] < min_area_px:
        raise PerceptionError(f"no dough visible: the largest region unlike the table has "
                              f"{sizes[best]} px < min_area_px = {min_area_px}")
    sel = labels == best + 1
    br, bc = np.nonzero(sel.any(axis=1))[0], np.nonzero(sel.any(axis=0))[0]
    top, bottom, left, right = br[0] + r0, br[-1] + r0, bc[0] + c0, bc[-1] + c0
    if top == 0 or left == 0 or bottom == rows - 1 or right == cols - 1:
        raise PerceptionError("the dough touches the image border (partly out of view); "
                              "move the dough or the camera so all of it is seen (if this "
                              "is the table's edge or the floor, pass roi_xy = the table)")
    # a one-pixel frame of background around the dough: holes cannot leak out of it
    top, left = top - 1, left - 1
    crop = (slice(top, bottom + 2), slice(left, right + 2))
    blob = ndimage.binary_fill_holes(sel[top - r0:bottom + 2 - r0, left - c0:right + 2 - c0])
    if roi_xy is not None and (ndimage.binary_dilation(blob) & ~valid[crop]).any():
        raise PerceptionError(f"the dough reaches the edge of the region of interest {roi_xy} "
                              "(partly off the table or out of the region); widen roi_xy")
    mask = np.zeros((rows, cols), dtype=bool)
    mask[crop] = blob
    return _measure(mask, blob, (top, left), h, float(table_z))


# -- segmentation ---------------------------------------------------------------------------------
def _roi_mask(h: np.ndarray, rows: int, cols: int,
              roi_xy: tuple[float, float, float, float] | None) -> np.ndarray:
    """Pixels whose table point lies in ``roi_xy`` (all pixels if None)."""
    if roi_xy is None:
        return np.ones((rows, cols), dtype=bool)
    xmin, xmax, ymin, ymax = roi_xy
    u = np.arange(cols, dtype=float)[None, :]
    v = np.arange(rows, dtype=float)[:, None]
    w = h[2, 0] * u + h[2, 1] * v + h[2, 2]
    xw = h[0, 0] * u + h[0, 1] * v + h[0, 2]
    yw = h[1, 0] * u + h[1, 1] * v + h[1, 2]
    # x in [xmin, xmax] <=> xmin w <= x w <= xmax w for w > 0: no division
    return (w > 0) & (xw >= xmin * w) & (xw <= xmax * w) & (yw >= ymin * w) & (yw <= ymax * w)


def _colour_distance(rgb: np.ndarray, valid: np.ndarray, sigmas: float,
                     floor: float) -> tuple[np.ndarray, tuple[float, float]]:
    """Per-pixel distance to the table colour and the (low, high) dough thresholds
    (module docstring, steps 1-3)."""
    red, green, blue = (rgb[..., k].astype(np.float32) for k in range(3))
    total = red + green + blue + np.float32(1.0)
    r, g = red / total, green / total
    luma = total * np.float32(1.0 / (3.0 * 255.0))
    ring = _ring(valid, _RING_PX)
    ref_r, ref_g, ref_y = (float(np.median(a[ring])) for a in (r, g, luma))
    dist = np.sqrt((r - np.float32(ref_r)) ** 2 + (g - np.float32(ref_g)) ** 2
                   + (np.float32(_LUMA_WEIGHT) * (luma - np.float32(ref_y))) ** 2)
    ring_d = dist[ring]
    med = float(np.median(ring_d))
    sigma = 1.4826 * float(np.median(np.abs(ring_d - med)))     # 1.4826 MAD ~ sigma
    high = max(med + sigmas * sigma, floor)
    return dist, (min(max(med + 3.0 * sigma, floor / 2.0), high), high)


def _hysteresis(dist: np.ndarray, low: float, high: float) -> np.ndarray:
    """Pixels ``> low`` in 4-connected regions that hold a pixel ``> high``."""
    labels, n = ndimage.label(dist > low)
    if n == 0:
        return labels > 0
    seeded = np.zeros(n + 1, dtype=bool)
    seeded[labels[dist > high]] = True
    seeded[0] = False
    return seeded[labels]


def _ring(valid: np.ndarray, width: int) -> np.ndarray:
    """Valid pixels within ``width`` px of the image border or of an invalid pixel."""
    if valid.all():
        ring = np.zeros(valid.shape, dtype=bool)
        ring[:width], ring[-width:], ring[:, :width], ring[:, -width:] = True, True, True, True
        return ring
    inner = ndimage.minimum_filter(valid, size=2 * width + 1, mode="constant", cval=False)
    return valid & ~inner


def _disk(radius: int) -> np.ndarray:
    """A disk structuring element ``x^2 + y^2 <= r^2``."""
    y, x = np.mgrid[-radius:radius + 1, -radius:radius + 1]
    return x * x + y * y <= radius * radius


def _components(raw: np.ndarray, open_r: int,
                close_r: int) -> tuple[np.ndarray, int, tuple[int, int]]:
    """Opening (drops specks) then closing (fills pin-holes and nicks), then 4-connected
    labels, returned for a box of the image with its (row, column) origin.

    Done in the box around the raw components that can survive the opening (one smaller
    than the structuring element cannot), which is the same as on the full frame.
    """
    labels, n = ndimage.label(raw)
    if n == 0:
        return labels, 0, (0, 0)
    keep = np.bincount(labels.ravel())[1:] >= (_disk(open_r).sum() if open_r > 0 else 1)
    if not keep.any():
        return np.zeros((0, 0), dtype=labels.dtype), 0, (0, 0)
    objects = ndimage.find_objects(labels)
    boxes = np.array([(o[0].start, o[0].stop, o[1].start, o[1].stop)
                      for o, k in zip(objects, keep) if k])
    m = open_r + close_r + 2
    r0, c0 = max(int(boxes[:, 0].min()) - m, 0), max(int(boxes[:, 2].min()) - m, 0)
    box = (slice(r0, int(boxes[:, 1].max()) + m), slice(c0, int(boxes[:, 3].max()) + m))
    mask = raw[box]
    if open_r > 0:
        mask = ndimage.binary_opening(mask, structure=_disk(open_r))
    if close_r > 0:
        pad = close_r + 1                  # edge padding: closing keeps what touches the border
        mask = ndimage.binary_closing(np.pad(mask, pad, mode="edge"),
                                      structure=_disk(close_r))[pad:-pad, pad:-pad]
    labels, n = ndimage.label(mask)
    return labels, n, (r0, c0)


# -- measurement ----------------------------------------------------------------------------------
def _measure(mask: np.ndarray, blob: np.ndarray, origin: tuple[int, int], h: np.ndarray,
             table_z: float) -> DoughPercept:
    """Area, moments, principal axes, frame and contour of the dough: ``blob`` is its
    pixels in the image box at ``origin`` (row, column), ``mask`` the full-frame mask."""
    v, u = np.nonzero(blob)
    uv = np.column_stack([u + origin[1], v + origin[0]]).astype(float)
    q = uv @ h[:, :2].T + h[:, 2]
    xy = q[:, :2] / q[:, 2:3]
    weight = np.abs(np.linalg.det(h)) / np.abs(q[:, 2]) ** 3       # |J| = |det H| / w^3
    area = float(weight.sum())
    centre = weight @ xy / area
    rel = xy - centre
    cov = (rel * weight[:, None]).T @ rel / area                   # area covariance
    evals, evecs = np.linalg.eigh(cov)                             # ascending
    evals = evals[::-1].clip(min=0.0)
    axes = orient_axes(evecs[:, 1])

    contour_px = _trace_boundary(blob) + np.array([origin[1], origin[0]], dtype=float)
    cq = contour_px @ h[:, :2].T + h[:, 2]
    contour = cq[:, :2] / cq[:, 2:3]
    if _signed_area(contour) < 0:                                  # counter-clockwise in xy
        contour, contour_px = contour[::-1].copy(), contour_px[::-1].copy()
    reach = np.array([_chord(contour, centre, axes[:, k]) for k in range(2)])

    return DoughPercept(mask=mask, centroid=np.array([centre[0], centre[1], table_z]),
                        eigenvalues=evals, axes=axes, frame=dough_frame(centre, axes, table_z),
                        area=area,
                        contour=contour, contour_px=contour_px,
                        extent_along_axes=(reach[:, 1] - reach[:, 0]) / 2.0,
                        axis_reach=reach, table_z=table_z)


def orient_axes(first: np.ndarray) -> np.ndarray:
    """(2, 2) columns = 1st, 2nd principal direction from the 1st's eigenvector (any sign).

    The sign is fixed so the 1st axis has a non-negative x component (a positive y
    component when x is 0, to 1e-12); the 2nd is the 1st turned +90 deg about z. So
    ``orient_axes(v) == orient_axes(-v)``. (Any such rule flips where the 1st axis
    crosses the y axis: a dough whose long axis is near world y may flip between images.)
    """
    a1 = np.asarray(first, dtype=float)
    a1 = a1 / np.linalg.norm(a1)
    if a1[0] < -1e-12 or (abs(a1[0]) <= 1e-12 and a1[1] < 0):
        a1 = -a1
    return np.column_stack([a1, [-a1[1], a1[0]]])                  # (x, y) -> (-y, x)


def dough_frame(centre_xy: np.ndarray, axes: np.ndarray, table_z: float) -> np.ndarray:
    """4x4 pose in the base frame: origin ``(centre_xy, table_z)``, x = axes[:, 0],
    y = axes[:, 1], z = up (right-handed when ``axes`` comes from :func:`orient_axes`)."""
    frame = np.eye(4)
    frame[:2, 0], frame[:2, 1] = axes[:, 0], axes[:, 1]
    frame[:3, 3] = (centre_xy[0], centre_xy[1], table_z)
    return frame


def _signed_area(poly: np.ndarray) -> float:
    """Shoelace ``A = 1/2 sum (x_i y_{i+1} - x_{i+1} y_i)`` (> 0 counter-clockwise)."""
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _chord(poly: np.ndarray, c: np.ndarray, a: np.ndarray) -> tuple[float, float]:
    """(t_minus, t_plus): extreme crossings of the line ``c + t a`` with the closed polygon.

    Segment ``p_i + s e_i`` meets the line where ``t = (w x e) / (a x e)`` and
    ``s = (w x a) / (a x e)``, ``w = p_i - c``, ``0 <= s < 1``.
    """
    p = poly
    e = np.roll(p, -1, axis=0) - p
    w = p - c
    den = a[0] * e[:, 1] - a[1] * e[:, 0]
    ok = np.abs(den) > 1e-15
    den = np.where(ok, den, 1.0)
    t = (w[:, 0] * e[:, 1] - w[:, 1] * e[:, 0]) / den
    s = (w[:, 0] * a[1] - w[:, 1] * a[0]) / den
    hit = ok & (s >= 0.0) & (s < 1.0)
    t = t[hit]
    if not (t > 0).any() or not (t < 0).any():
        return 0.0, 0.0                       # the centroid lies outside (a crescent)
    return float(t[t < 0].min()), float(t[t > 0].max())


def _trace_boundary(blob: np.ndarray) -> np.ndarray:
    """The outer boundary of ``blob`` as an ordered loop of pixel-edge midpoints (M, 2) (u, v).

    Every dough pixel contributes its sides that face a non-dough pixel as directed edges
    between pixel corners (clockwise on screen: dough on the right), so the edges link
    into closed loops; at a corner shared by two diagonal pixels the left turn is taken
    (one loop). Corner (i, j) sits at (u, v) = (j - 1/2, i - 1/2).
    """
    b = np.pad(blob, 1)
    core = b[1:-1, 1:-1]
    r, c = np.nonzero(core & ~b[:-2, 1:-1])            # top sides:    (r, c) -> (r, c+1)
    starts = [np.column_stack([r, c])]
    steps = [np.tile([0, 1], (len(r), 1))]
    r, c = np.nonzero(core & ~b[1:-1, 2:])             # right sides:  (r, c+1) -> (r+1, c+1)
    starts.append(np.column_stack([r, c + 1]))
    steps.append(np.tile([1, 0], (len(r), 1)))
    r, c = np.nonzero(core & ~b[2:, 1:-1])             # bottom sides: (r+1, c+1) -> (r+1, c)
    starts.append(np.column_stack([r + 1, c + 1]))
    steps.append(np.tile([0, -1], (len(r), 1)))
    r, c = np.nonzero(core & ~b[1:-1, :-2])            # left sides:   (r+1, c) -> (r, c)
    starts.append(np.column_stack([r + 1, c]))
    steps.append(np.tile([-1, 0], (len(r), 1)))
    start, step = np.vstack(starts), np.vstack(steps)
    end = start + step
    width = blob.shape[1] + 1
    skey, ekey = start[:, 0] * width + start[:, 1], end[:, 0] * width + end[:, 1]
    order = np.argsort(skey, kind="stable")
    sorted_keys = skey[order]
    first = np.searchsorted(sorted_keys, ekey)
    nxt = order[first]
    dup = np.nonzero(np.bincount(np.searchsorted(sorted_keys, skey), minlength=len(skey)) > 1)[0]
    if dup.size:                                       # pinch corners: take the left turn
        for e in np.nonzero(np.isin(first, dup))[0]:
            cands = order[first[e]:first[e] + 2]
            left = np.array([-step[e, 1], step[e, 0]])
            nxt[e] = cands[0] if np.array_equal(step[cands[0]], left) else cands[1]
    loop = [0]
    nxt_list = nxt.tolist()
    e = nxt_list[0]
    while e != 0 and len(loop) <= len(nxt_list):
        loop.append(e)
        e = nxt_list[e]
    idx = np.asarray(loop)
    mid = start[idx] + 0.5 * step[idx]                 # edge midpoints, corner grid (i, j)
    return np.column_stack([mid[:, 1] - 0.5, mid[:, 0] - 0.5])
