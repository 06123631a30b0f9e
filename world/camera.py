"""The top-view webcam of the dough-rolling scene (seed §2.1, Figure 2.2), calibrated to the
robot base.

A pinhole camera with optional one-term radial distortion, the table-plane homography
(pixel -> base-frame xy on a horizontal plane) it implies, the calibration of that
homography from markers on the table (normalised DLT, then a reprojection-error
refinement), and a vectorised ray-casting renderer of the table with a dough height field
on it.

Conventions (one place):

* ``pose`` is the 4x4 transform *camera -> world* (the robot base frame, z up). Its
  rotation's columns are the camera axes in the world: x to the right of the image, y
  down the image, z along the optical axis (the OpenCV convention).
* Pixel ``(u, v)`` = (column, row); the centre of pixel ``image[r, c]`` is at
  ``(u, v) = (c, r)``. The principal point defaults to the image centre
  ``((W - 1) / 2, (H - 1) / 2)``.
* A :func:`top_view_camera` looking straight down shows the table like a map: world +x to
  the right, world +y up the image.
* Radial distortion acts on normalised coordinates, ``x_d = x (1 + k1 r^2)``. The plane
  homography describes the *undistorted* camera; it is exact only for ``k1 = 0``.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import ndimage
from scipy.optimize import least_squares
from scipy.special import ndtri

from knowexec.transforms import as_rigid

HeightFn = Callable[[np.ndarray, np.ndarray], np.ndarray]

DEFAULT_TABLE_XY = (-0.10, 1.20, -0.60, 0.60)    # table top bounds (xmin, xmax, ymin, ymax), m
TABLE_COLOR = (150, 105, 65)                      # a wooden table top (RGB)
DOUGH_COLOR = (238, 222, 190)                     # raw pizza dough (RGB)
FLOOR_COLOR = (55, 55, 60)                        # what is seen beyond the table's edge
LIGHT_DIR = (0.3, 0.2, 1.0)                       # direction *towards* the light, world frame


@dataclass(frozen=True, eq=False)
class PinholeCamera:
    """A pinhole camera: intrinsics in pixels, ``pose`` camera -> world (4x4).

    The defaults are ``top_view_camera()``: 640x480, 50 deg horizontal field of view,
    1.2 m straight above (0.55, 0, 0).
    """

    width: int = 640
    height: int = 480
    fx: float = 320.0 / math.tan(math.radians(25.0))    # 50 deg horizontal field of view
    fy: float = 320.0 / math.tan(math.radians(25.0))
    cx: float = 319.5
    cy: float = 239.5
    pose: np.ndarray = field(default_factory=lambda: _look_at(
        np.array([0.55, 0.0, 1.2]), np.array([0.55, 0.0, 0.0])))
    k1: float = 0.0                 # radial distortion, x_d = x (1 + k1 r^2)

    def __post_init__(self) -> None:
        object.__setattr__(self, "pose", as_rigid(self.pose, "camera pose"))

    # -- intrinsics ---------------------------------------------------------------------
    @property
    def K(self) -> np.ndarray:
        """The 3x3 intrinsic matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def rotation(self) -> np.ndarray:
        """Camera axes in the world (columns), R_wc."""
        return self.pose[:3, :3]

    @property
    def centre(self) -> np.ndarray:
        """The optical centre in the world."""
        return self.pose[:3, 3]

    # -- projection -----------------------------------------------------------------------
    def project(self, points: np.ndarray) -> np.ndarray:
        """World points (N, 3) -> pixels (N, 2); points behind the camera give NaN.

        ``X_c = R^T (X - C)``, ``(x, y) = (X_c/Z_c, Y_c/Z_c)`` distorted by ``1 + k1 r^2``,
        ``u = fx x + cx``, ``v = fy y + cy``.
        """
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        cam = (pts - self.centre) @ self.rotation
        z = cam[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = cam[:, :2] / z[:, None]
        xy[z <= 0] = np.nan
        xy = xy * (1.0 + self.k1 * np.sum(xy * xy, axis=1, keepdims=True))
        return np.column_stack([self.fx * xy[:, 0] + self.cx, self.fy * xy[:, 1] + self.cy])

    def normalised(self, pixels: np.ndarray, iterations: int = 8) -> np.ndarray:
        """Pixels (N, 2) -> undistorted normalised image coordinates (N, 2).

        Undistortion by fixed-point iteration ``x <- x_d / (1 + k1 |x|^2)``.
        """
        px = np.atleast_2d(np.asarray(pixels, dtype=float))
        xd = np.column_stack([(px[:, 0] - self.cx) / self.fx, (px[:, 1] - self.cy) / self.fy])
        if self.k1 == 0.0:
            return xd
        x = xd.copy()
        for _ in range(iterations):
            x = xd / (1.0 + self.k1 * np.sum(x * x, axis=1, keepdims=True))
        return x

    def rays(self, pixels: np.ndarray) -> np.ndarray:
        """World directions (N, 3) of the rays through ``pixels`` (unnormalised, camera z = 1)."""
        xy = self.normalised(pixels)
        return np.column_stack([xy, np.ones(len(xy))]) @ self.rotation.T

    def pixel_to_plane(self, pixels: np.ndarray, plane_z: float) -> np.ndarray:
        """Back-project pixels (N, 2) onto the horizontal plane ``z = plane_z``: (N, 3).

        Ray ``X(s) = C + s d``, ``s = (plane_z - C_z) / d_z``; rays that do not reach the
        plane in front of the camera give NaN.
        """
        d = self.rays(pixels)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (plane_z - self.centre[2]) / d[:, 2]
        s[~(s > 0)] = np.nan
        return self.centre + s[:, None] * d

    def plane_homography(self, plane_z: float) -> np.ndarray:
        """The 3x3 homography pixel -> plane xy for ``z = plane_z`` (exact for k1 = 0).

        With ``M = R K^-1`` (rows m1, m2, m3) and ``p = (u, v, 1)``, the ray hits the plane
        at ``xy = C_xy + (plane_z - C_z) (m1 p, m2 p) / (m3 p)``, i.e.
        ``H = [C_x m3 + (z - C_z) m1; C_y m3 + (z - C_z) m2; m3]``, scaled so that
        ``w > 0`` and ``H[2, 2] = 1`` in magnitude.
        """
        m = self.rotation @ np.linalg.inv(self.K)
        dz = plane_z - self.centre[2]
        h = np.vstack([self.centre[0] * m[2] + dz * m[0],
                       self.centre[1] * m[2] + dz * m[1],
                       m[2]])
        return _normalise_homography(h, np.array([self.cx, self.cy]))

    def pixel_grid(self) -> np.ndarray:
        """The centres (H*W, 2) of all pixels, row-major (``image.reshape(-1, 3)`` order)."""
        v, u = np.mgrid[0:self.height, 0:self.width]
        return np.column_stack([u.ravel(), v.ravel()]).astype(float)


def _look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Camera pose at ``eye`` with its optical axis towards ``target``; the image x axis is
    world +x projected onto the image plane (world +y if the view is along x)."""
    z = np.asarray(target, float) - np.asarray(eye, float)
    z /= np.linalg.norm(z)
    ref = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.99 else np.array([0.0, 1.0, 0.0])
    x = ref - (ref @ z) * z                  # Gram-Schmidt: reference axis in the image plane
    x /= np.linalg.norm(x)
    y = np.cross(z, x)                       # right-handed: x cross y = z
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([x, y, z])
    pose[:3, 3] = eye
    return pose


def top_view_camera(target_xy: tuple[float, float] = (0.55, 0.0), table_z: float = 0.0,
                    height_above: float = 1.2, fov_deg: float = 50.0, *,
                    width: int = 640, height: int = 480, tilt_deg: float = 0.0,
                    tilt_azimuth_deg: float = 0.0, k1: float = 0.0) -> PinholeCamera:
    """A webcam ``height_above`` metres over the table, looking at ``target_xy`` on it.

    ``fov_deg`` is the horizontal field of view, ``fx = fy = (W / 2) / tan(fov / 2)``.
    With ``tilt_deg > 0`` the camera stays at the same height but moves back by
    ``height_above * tan(tilt)`` along the azimuth ``tilt_azimuth_deg`` (from world +x,
    counter-clockwise), so the optical axis still meets the table at ``target_xy`` at
    ``tilt_deg`` from the vertical.
    """
    if not 0.0 <= tilt_deg < 80.0:
        raise ValueError(f"tilt_deg must be in [0, 80), got {tilt_deg}")
    if not 1.0 < fov_deg < 170.0:
        raise ValueError(f"fov_deg must be in (1, 170), got {fov_deg}")
    target = np.array([target_xy[0], target_xy[1], table_z], dtype=float)
    back = height_above * math.tan(math.radians(tilt_deg))
    az = math.radians(tilt_azimuth_deg)
    eye = target + np.array([-back * math.cos(az), -back * math.sin(az), height_above])
    f = (width / 2.0) / math.tan(math.radians(fov_deg) / 2.0)
    return PinholeCamera(width=width, height=height, fx=f, fy=f, cx=(width - 1) / 2.0,
                         cy=(height - 1) / 2.0, pose=_look_at(eye, target), k1=k1)


# -- homographies and calibration -------------------------------------------------------------
def _normalise_homography(h: np.ndarray, pixel: np.ndarray) -> np.ndarray:
    """Scale ``h`` so that ``|H[2, 2]| = 1`` (or unit norm) and ``w > 0`` at ``pixel``."""
    h = np.asarray(h, dtype=float)
    scale = h[2, 2] if abs(h[2, 2]) > 1e-12 * np.abs(h).max() else np.linalg.norm(h)
    h = h / abs(scale)
    if h[2] @ np.array([pixel[0], pixel[1], 1.0]) < 0:
        h = -h
    return h


def apply_homography(h: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``(x, y) = (h1 p, h2 p) / (h3 p)`` for points (N, 2), ``p = (u, v, 1)``."""
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    q = pts @ h[:, :2].T + h[:, 2]
    return q[:, :2] / q[:, 2:3]


def homography_jacobian_det(h: np.ndarray, points: np.ndarray) -> np.ndarray:
    """|det d(x, y)/d(u, v)| of the map ``h`` at points (N, 2): ``|det H| / |h3 p|^3``."""
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    w = pts @ h[2, :2] + h[2, 2]
    return np.abs(np.linalg.det(h)) / np.abs(w) ** 3


def _hartley(points: np.ndarray) -> np.ndarray:
    """Similarity moving ``points`` to zero mean and mean distance sqrt(2) (Hartley 1997)."""
    mean = points.mean(axis=0)
    dist = np.linalg.norm(points - mean, axis=1).mean()
    s = math.sqrt(2.0) / dist if dist > 0 else 1.0
    return np.array([[s, 0.0, -s * mean[0]], [0.0, s, -s * mean[1]], [0.0, 0.0, 1.0]])


def calibrate_plane_homography(pixels: np.ndarray, plane_xy: np.ndarray, *,
                               refine: bool = True) -> np.ndarray:
    """The homography pixel -> plane xy from >= 4 correspondences.

    Normalised DLT (Hartley & Zisserman, Alg. 4.2): normalise both point sets, stack
    ``[0, -w'p^T, y'p^T; w'p^T, 0, -x'p^T]`` rows, take the right singular vector of the
    smallest singular value, undo the normalisation. With ``refine`` the 8 parameters are
    then polished by least squares on the reprojection error in the image (the pixels are
    the noisy measurements), ``sum |p_i - H^-1(x_i)|^2``.
    """
    px = np.asarray(pixels, dtype=float)
    xy = np.asarray(plane_xy, dtype=float)
    if px.shape != xy.shape or px.ndim != 2 or px.shape[1] != 2:
        raise ValueError(f"pixels and plane_xy must both be (N, 2); got {px.shape}, {xy.shape}")
    if len(px) < 4:
        raise ValueError(f"a plane homography needs at least 4 correspondences, got {len(px)}")
    t_px, t_xy = _hartley(px), _hartley(xy)
    p = np.column_stack([px, np.ones(len(px))]) @ t_px.T
    q = np.column_stack([xy, np.ones(len(xy))]) @ t_xy.T
    zeros = np.zeros_like(p)
    rows_a = np.hstack([zeros, -q[:, 2:3] * p, q[:, 1:2] * p])
    rows_b = np.hstack([q[:, 2:3] * p, zeros, -q[:, 0:1] * p])
    a = np.vstack([rows_a, rows_b])
    _, sv, vt = np.linalg.svd(a)
    if len(sv) >= 8 and sv[7] < 1e-12 * sv[0]:
        raise ValueError("degenerate calibration: the points are collinear or repeated")
    hn = vt[-1].reshape(3, 3)
    h = np.linalg.inv(t_xy) @ hn @ t_px
    h = _normalise_homography(h, px.mean(axis=0))
    if refine and len(px) > 4:
        h = _refine_homography(h, px, xy)
    return h


def _refine_homography(h0: np.ndarray, px: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Minimise the image reprojection error of ``H^-1`` over the 8 free entries."""
    g0 = np.linalg.inv(h0)
    g0 = g0 / g0[2, 2]

    def residual(params: np.ndarray) -> np.ndarray:
        g = np.append(params, 1.0).reshape(3, 3)
        return (apply_homography(g, xy) - px).ravel()

    sol = least_squares(residual, g0.ravel()[:8], method="lm")
    g = np.append(sol.x, 1.0).reshape(3, 3)
    return _normalise_homography(np.linalg.inv(g), px.mean(axis=0))


def grid_layout(center_xy: tuple[float, float] = (0.55, 0.0), rows: int = 5, cols: int = 7,
                spacing: float = 0.12) -> np.ndarray:
    """Marker centres (rows*cols, 2) of a calibration board lying on the table, in base xy."""
    gx = (np.arange(cols) - (cols - 1) / 2.0) * spacing + center_xy[0]
    gy = (np.arange(rows) - (rows - 1) / 2.0) * spacing + center_xy[1]
    xx, yy = np.meshgrid(gx, gy)
    return np.column_stack([xx.ravel(), yy.ravel()])


def calibration_markers(camera: PinholeCamera, table_z: float, layout: np.ndarray, *,
                        pixel_noise_std: float = 0.3, seed: int = 0) -> np.ndarray:
    """Detected pixel positions (N, 2) of known markers ``layout`` (N, 2) on the table.

    What a marker detector would report from an image of a calibration board whose
    markers sit at known base-frame positions: the true projections plus white Gaussian
    pixel noise of ``pixel_noise_std`` (seeded). Raises ``ValueError`` if a marker is out
    of view.
    """
    xy = np.atleast_2d(np.asarray(layout, dtype=float))
    pts = np.column_stack([xy, np.full(len(xy), float(table_z))])
    px = camera.project(pts)
    inside = ((px[:, 0] >= 0) & (px[:, 0] <= camera.width - 1)
              & (px[:, 1] >= 0) & (px[:, 1] <= camera.height - 1))
    if not np.all(inside):
        raise ValueError(f"{int((~inside).sum())} calibration marker(s) out of view; "
                         "use a smaller layout or move the board under the camera")
    rng = np.random.default_rng(seed)
    return px + rng.normal(0.0, pixel_noise_std, px.shape)


# -- rendering ----------------------------------------------------------------------------------
def render_top_view(camera: PinholeCamera, table_z: float, height_at: HeightFn | None, *,
                    table_color: tuple[int, int, int] = TABLE_COLOR,
                    dough_color: tuple[int, int, int] = DOUGH_COLOR,
                    floor_color: tuple[int, int, int] = FLOOR_COLOR,
                    light_dir: tuple[float, float, float] = LIGHT_DIR,
                    ambient: float = 0.35, texture: float = 0.05, noise_std: float = 2.0,
                    seed: int = 0, table_xy: tuple[float, float, float, float] = DEFAULT_TABLE_XY,
                    refinements: int = 2, march_steps: int = 8,
                    max_dough_height: float = 0.20) -> np.ndarray:
    """Ray-cast a top-view RGB image (H, W, 3) uint8 of the table with a dough on it.

    * Every pixel's ray meets the table plane ``z = table_z``. ``height_at`` (world x, y
      arrays -> dough heights, 0 off the dough; ``None`` for a bare table) is first
      sampled on every 4th pixel's table point to find the dough; in the dough's image
      box, grown by the parallax of its height, each ray is intersected with the height
      field ``z = table_z + h(x, y)``: samples from the dough's top (``1.1 max h`` seen,
      at most ``max_dough_height``) down to the table, ~1 px apart along the ray (2 to
      ``march_steps`` of them), bracket the first crossing and ``refinements``
      regula-falsi steps refine it (``_march``). So a tilted camera sees the dough's
      side, and its top hides the table behind it.
    * Lambertian shading ``c = albedo (ambient + (1 - ambient) max(0, n . l))`` with the
      height-field normal ``n ~ (-h_x, -h_y, 1)`` (forward differences of ``height_at``);
      the table is flat, so the dough's top is as bright as the table and its edges darker.
      No shadows are cast.
    * The table top (``table_xy`` bounds) has a seeded wood-grain texture of relative
      amplitude ``texture``; beyond its edge is the floor.
    * White Gaussian sensor noise of ``noise_std`` grey levels per channel (seeded; drawn
      by inverse-CDF lookup, so its tails are cut at ~4.3 sigma).
    """
    if not 0.0 <= ambient <= 1.0:
        raise ValueError(f"ambient must be in [0, 1], got {ambient}")
    rng = np.random.default_rng(seed)
    dx, dy, dz = _ray_grid(camera)
    c = camera.centre.astype(np.float32)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (np.float32(table_z) - c[2]) / dz                     # ray meets z = table_z
    hits = s > 0                                                  # (x, y meaningless elsewhere)
    x, y = c[0] + s * dx, c[1] + s * dy

    light = np.asarray(light_dir, dtype=float)
    light = light / np.linalg.norm(light)
    flat = ambient + (1.0 - ambient) * max(0.0, light[2])
    xmin, xmax, ymin, ymax = table_xy
    with np.errstate(invalid="ignore"):
        off_table = ~(hits & (x >= xmin) & (x <= xmax) & (y >= ymin) & (y <= ymax))
    grain = _wood_grain(x, y, texture, rng)
    img = np.empty((camera.height, camera.width, 3), dtype=np.float32)
    for ch in range(3):                                           # channel-wise: no temporaries
        np.multiply(grain, np.float32(table_color[ch] * flat), out=img[..., ch])
    img[off_table] = np.asarray(floor_color, np.float32) * np.float32(flat)

    if height_at is not None:
        _paint_dough(img, camera, table_z, height_at, x, y, hits, (dx, dy, dz),
                     np.asarray(dough_color, np.float32), light, ambient, refinements,
                     max_dough_height, march_steps)
    if noise_std > 0:
        np.add(img, _gaussian_noise(rng, img.shape, noise_std), out=img)
    np.clip(img + np.float32(0.5), 0.0, 255.0, out=img)       # round half up, then truncate
    return img.astype(np.uint8)


def _ray_grid(camera: PinholeCamera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World ray directions of all pixels as three (H, W) float32 arrays (camera z = 1).

    ``d = R (x_n, y_n, 1)`` with ``x_n = (u - cx)/fx``, ``y_n = (v - cy)/fy`` (separable
    for k1 = 0; undistorted per pixel otherwise).
    """
    hgt, wid = camera.height, camera.width
    r = camera.rotation.astype(np.float32)
    if camera.k1 == 0.0:
        xn = ((np.arange(wid, dtype=np.float32) - camera.cx) / camera.fx)[None, :]
        yn = ((np.arange(hgt, dtype=np.float32) - camera.cy) / camera.fy)[:, None]
        d0, d1, d2 = (r[i, 0] * xn + r[i, 1] * yn + r[i, 2] for i in range(3))
    else:
        d = camera.rays(camera.pixel_grid()).astype(np.float32)
        d0, d1, d2 = (d[:, i].reshape(hgt, wid) for i in range(3))
    return d0, d1, d2


def _gaussian_noise(rng: np.random.Generator, shape: tuple[int, ...], std: float) -> np.ndarray:
    """N(0, std^2) float32 samples by inverse-CDF lookup ``std Phi^-1((k + 1/2) / 2^16)`` of
    uniform 16-bit integers ``k`` (about 4x faster than ``standard_normal`` here)."""
    quantiles = (std * ndtri((np.arange(65536) + 0.5) / 65536.0)).astype(np.float32)
    return np.take(quantiles, rng.integers(0, 65536, shape, dtype=np.uint16))


def _wood_grain(x: np.ndarray, y: np.ndarray, amplitude: float,
                rng: np.random.Generator) -> np.ndarray:
    """Brightness factor ``1 + a (0.6 sin(2 pi (x/l1 + 0.3 sin(2 pi y/l2) + phi1))
    + 0.4 sin(2 pi (x/l3 + phi2)))``: stripes of grain along y with a slow wobble."""
    if amplitude == 0.0:
        return np.ones(x.shape, dtype=np.float32)
    l1, l2, l3 = rng.uniform(0.008, 0.015), rng.uniform(0.2, 0.5), rng.uniform(0.05, 0.12)
    p1, p2 = rng.uniform(0.0, 1.0, 2)
    two_pi = np.float32(2.0 * np.pi)
    x, y = x.astype(np.float32, copy=False), y.astype(np.float32, copy=False)
    with np.errstate(invalid="ignore"):                    # rays that miss the table: NaN
        g = (np.float32(0.6) * np.sin(two_pi * (x / np.float32(l1) + np.float32(0.3)
                                            * np.sin(two_pi * y / np.float32(l2)) + np.float32(p1)))
             + np.float32(0.4) * np.sin(two_pi * (x / np.float32(l3) + np.float32(p2))))
    return np.float32(1.0) + np.float32(amplitude) * g


def _paint_dough(img: np.ndarray, camera: PinholeCamera, table_z: float, height_at: HeightFn,
                 x: np.ndarray, y: np.ndarray, hits: np.ndarray,
                 rays: tuple[np.ndarray, np.ndarray, np.ndarray], albedo: np.ndarray,
                 light: np.ndarray, ambient: float, refinements: int,
                 max_dough_height: float, march_steps: int) -> None:
    """Shade the pixels whose rays meet the dough (in place on ``img``, (H, W, 3))."""
    hgt, wid = camera.height, camera.width
    stride = 4
    xs, ys, ok = x[::stride, ::stride], y[::stride, ::stride], hits[::stride, ::stride]
    h_coarse = np.zeros(xs.shape)
    h_coarse[ok] = height_at(xs[ok].astype(float), ys[ok].astype(float))
    seen = h_coarse > 0
    if not seen.any():
        return
    top = min(1.1 * float(h_coarse.max()), max_dough_height)
    # a point ``top`` above the table moves ~ f top tan(phi) / depth pixels from its
    # footprint; tan(phi) (the ray's angle from the vertical) is largest on the border
    dx, dy, dz = (np.concatenate([r[0], r[-1], r[:, 0], r[:, -1]]) for r in rays)
    with np.errstate(divide="ignore", invalid="ignore"):
        tan_max = float(np.nanmax(np.where(dz < 0, np.hypot(dx, dy) / np.abs(dz), np.inf)))
    depth = max(camera.centre[2] - table_z - top, 1e-3)
    grow = math.ceil(max(camera.fx, camera.fy) * top * min(tan_max, 10.0) / depth) + stride + 1
    # candidate pixels: within ``grow`` px of a coarse dough sample
    cells = math.ceil(grow / stride) + 1
    near = ndimage.maximum_filter(seen, size=2 * cells + 1, mode="constant", cval=False)
    rows, cols = np.nonzero(near.any(axis=1))[0], np.nonzero(near.any(axis=0))[0]
    r0, r1 = rows[0] * stride, min((rows[-1] + 1) * stride, hgt)
    c0, c1 = cols[0] * stride, min((cols[-1] + 1) * stride, wid)
    box = (slice(r0, r1), slice(c0, c1))
    fine = np.repeat(np.repeat(near[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1], stride, 0),
                     stride, 1)[:r1 - r0, :c1 - c0]
    inside = hits[box] & fine
    d = np.column_stack([r[box][inside] for r in rays]).astype(float)
    # enough steps that a ray moves at most ~1 px between samples: its segment from the
    # table up to ``top`` is ``top |d_xy| / |d_z|`` long, a pixel there ~ |T - C| / f wide
    seg = top * np.hypot(d[:, 0], d[:, 1]) / np.abs(d[:, 2])
    px_size = (camera.centre[2] - table_z) * np.linalg.norm(d, axis=1) / np.abs(d[:, 2]) \
        / max(camera.fx, camera.fy)
    steps = int(np.clip(np.ceil((seg / px_size).max()), 2, max(march_steps, 2)))
    px, py, hit_h = _march(camera.centre, d, table_z, top, height_at, steps, refinements)
    dough = hit_h > 0
    if not dough.any():
        return
    px, py, hit_h = px[dough], py[dough], hit_h[dough]
    eps = 5e-4                                             # forward differences, 0.5 mm
    n = len(px)
    ahead = height_at(np.concatenate([px + eps, px]), np.concatenate([py, py + eps]))
    hx, hy = (ahead[:n] - hit_h) / eps, (ahead[n:] - hit_h) / eps
    # n = (-h_x, -h_y, 1) / |.|;  Lambert: ambient + (1 - ambient) max(0, n . l)
    cos_t = (-hx * light[0] - hy * light[1] + light[2]) / np.sqrt(hx * hx + hy * hy + 1.0)
    shade = (ambient + (1.0 - ambient) * np.clip(cos_t, 0.0, None)).astype(np.float32)
    mask = np.zeros(inside.shape, dtype=bool)
    mask[inside] = dough
    img[box][mask] = albedo[None, :] * shade[:, None]


def _march(c: np.ndarray, d: np.ndarray, table_z: float, top: float, height_at: HeightFn,
           steps: int, refinements: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """First crossing of rays ``C + s d`` (d: (n, 3)) with the height field: per ray the
    hit's x, y and the dough height there (0: the ray reaches the table).

    A ray's point at height ``zeta`` above the table is ``P(zeta) = T + zeta d_xy / d_z``
    (T: its table hit). With ``g(zeta) = zeta - h(P(zeta))`` (> 0 above the surface),
    sample ``zeta`` from ``top`` down to 0 in ``steps`` steps (a ray leaves the sampling
    once it is on or below the surface), bracket the first sign change and refine it by
    ``refinements`` regula-falsi steps ``zeta* = zeta_a - g_a (zeta_b - zeta_a) / (g_b - g_a)``.
    """
    slope = d[:, :2] / d[:, 2:3]                                      # dP_xy / dzeta
    table = c[:2] + ((table_z - c[2]) / d[:, 2])[:, None] * d[:, :2]  # T
    n = len(d)
    levels = top * (1.0 - np.arange(steps + 1) / steps)              # top ... 0
    zeta, hit_h = np.zeros(n), np.zeros(n)
    g_hit, g_above = np.zeros(n), np.full(n, np.nan)
    active = np.arange(n)
    for level in levels:
        p = table[active] + level * slope[active]
        h = np.asarray(height_at(p[:, 0], p[:, 1]), dtype=float)
        g = level - h
        below = g <= 0.0                         # at the last level (the table) all are
        done = active[below]
        zeta[done], hit_h[done], g_hit[done] = level, h[below], g[below]
        g_above[active[~below]] = g[~below]
        active = active[~below]
        if active.size == 0:
            break
    bracket = np.nonzero((g_hit < 0.0) & ~np.isnan(g_above))[0]       # strictly crossed
    if refinements > 0 and bracket.size:
        za = zeta[bracket] + top / steps
        ga, zb, gb = g_above[bracket], zeta[bracket], g_hit[bracket]
        t, m = table[bracket], slope[bracket]
        for _ in range(refinements):
            zs = za - ga * (zb - za) / (gb - ga)                      # gb < 0 < ga
            hs = np.asarray(height_at(t[:, 0] + zs * m[:, 0], t[:, 1] + zs * m[:, 1]), dtype=float)
            gs = zs - hs
            up = gs > 0
            za, ga = np.where(up, zs, za), np.where(up, gs, ga)
            zb, gb = np.where(up, zb, zs), np.where(up, gb, gs)
        zeta[bracket], hit_h[bracket] = zs, hs
    pts = table + zeta[:, None] * slope
    return pts[:, 0], pts[:, 1], hit_h


# -- files --------------------------------------------------------------------------------------
def save_png(path: str | Path, image: np.ndarray) -> Path:
    """Write an (H, W, 3) or (H, W) uint8 image as PNG; returns the path."""
    from PIL import Image

    arr = np.asarray(image)
    if arr.dtype != np.uint8:
        raise ValueError(f"save_png expects a uint8 image, got {arr.dtype}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(arr).save(path, format="PNG")
    return path


def load_png(path: str | Path) -> np.ndarray:
    """Read a PNG as an (H, W, 3) uint8 RGB array."""
    from PIL import Image

    with Image.open(Path(path)) as im:
        return np.asarray(im.convert("RGB"), dtype=np.uint8).copy()
