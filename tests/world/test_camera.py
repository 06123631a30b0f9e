"""The top-view camera: projection, the table homography and its calibration, rendering."""
from __future__ import annotations

import numpy as np
import pytest
from dough_shapes import (  # tests/world/dough_shapes.py (pytest puts this folder on the path)
    TABLE_Z,
    cap,
)

from knowexec.world.camera import (
    DEFAULT_TABLE_XY,
    DOUGH_COLOR,
    PinholeCamera,
    apply_homography,
    calibrate_plane_homography,
    calibration_markers,
    grid_layout,
    homography_jacobian_det,
    load_png,
    render_top_view,
    save_png,
    top_view_camera,
)


def puck(cx: float, cy: float, radius: float, height: float, edge: float = 0.003):
    """A flat-topped disc with a steep 3 mm rim: h = H sqrt(clip((R - r) / edge, 0, 1))."""
    def heights(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        r = np.hypot(x - cx, y - cy)
        return height * np.sqrt(np.clip((radius - r) / edge, 0.0, 1.0))
    return heights


def table_points(n: int, seed: int, centre=(0.55, 0.0), half=(0.4, 0.3)) -> np.ndarray:
    rng = np.random.default_rng(seed)
    xy = np.asarray(centre) + rng.uniform(-1, 1, (n, 2)) * np.asarray(half)
    return np.column_stack([xy, np.full(n, TABLE_Z)])


CAMERAS = {
    "straight": top_view_camera(table_z=TABLE_Z),
    "tilted": top_view_camera(table_z=TABLE_Z, tilt_deg=30.0, tilt_azimuth_deg=20.0),
    "distorted": top_view_camera(table_z=TABLE_Z, k1=-0.12),
}


def test_top_view_camera_looks_straight_down_like_a_map():
    cam = CAMERAS["straight"]
    assert np.allclose(cam.rotation[:, 2], [0, 0, -1])               # optical axis down
    assert np.allclose(cam.centre, [0.55, 0.0, TABLE_Z + 1.2])
    centre, right, up = cam.project(np.array([[0.55, 0.0, TABLE_Z], [0.65, 0.0, TABLE_Z],
                                              [0.55, 0.1, TABLE_Z]]))
    assert np.allclose(centre, [cam.cx, cam.cy])
    assert right[0] > centre[0] and right[1] == pytest.approx(centre[1])   # +x: right
    assert up[1] < centre[1] and up[0] == pytest.approx(centre[0])         # +y: up
    assert cam.fx == pytest.approx(320.0 / np.tan(np.radians(25.0)))
    default = PinholeCamera()
    assert np.allclose(default.pose, top_view_camera().pose)
    assert default.fx == pytest.approx(top_view_camera().fx)


def test_tilted_camera_still_aims_at_its_target():
    cam = CAMERAS["tilted"]
    tilt = np.degrees(np.arccos(-cam.rotation[2, 2]))
    assert tilt == pytest.approx(30.0)
    assert cam.centre[2] == pytest.approx(TABLE_Z + 1.2)
    assert np.allclose(cam.project(np.array([[0.55, 0.0, TABLE_Z]])), [[cam.cx, cam.cy]])


def test_pose_must_be_a_rotation():
    with pytest.raises(ValueError, match="rotation"):
        PinholeCamera(pose=np.diag([1.0, 1.0, 2.0, 1.0]))


@pytest.mark.parametrize("name", sorted(CAMERAS))
def test_projection_and_back_projection_round_trip(name):
    cam = CAMERAS[name]
    pts = table_points(200, seed=1)
    px = cam.project(pts)
    assert np.all(np.isfinite(px))
    back = cam.pixel_to_plane(px, TABLE_Z)
    assert np.abs(back - pts).max() < (1e-6 if cam.k1 else 1e-9)
    raised = pts + np.array([0.0, 0.0, 0.05])                       # another plane
    assert np.abs(cam.pixel_to_plane(cam.project(raised), TABLE_Z + 0.05) - raised).max() < 1e-6


def test_points_behind_the_camera_do_not_project():
    cam = CAMERAS["straight"]
    assert np.all(np.isnan(cam.project(np.array([[0.55, 0.0, TABLE_Z + 2.0]]))))


@pytest.mark.parametrize("name", ["straight", "tilted"])
def test_plane_homography_is_the_back_projection(name):
    cam = CAMERAS[name]
    h = cam.plane_homography(TABLE_Z)
    px = cam.project(table_points(100, seed=2))
    assert np.abs(apply_homography(h, px) - cam.pixel_to_plane(px, TABLE_Z)[:, :2]).max() < 1e-9
    # the Jacobian determinant is the area one pixel covers on the table
    p = np.array([[300.0, 200.0]])
    d = 1e-3
    quad = apply_homography(h, p + np.array([[0, 0], [d, 0], [d, d], [0, d]]))
    x, y = quad[:, 0], quad[:, 1]
    shoelace = 0.5 * abs(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    assert homography_jacobian_det(h, p)[0] == pytest.approx(shoelace / d**2, rel=1e-4)


@pytest.mark.parametrize("name", ["straight", "tilted"])
def test_homography_calibrated_from_noisy_markers_matches_the_true_one(name):
    cam = CAMERAS[name]
    layout = grid_layout((0.55, 0.0), rows=7, cols=9, spacing=0.09)  # a 0.72 x 0.54 m board
    pixels = calibration_markers(cam, TABLE_Z, layout, pixel_noise_std=0.3, seed=7)
    h = calibrate_plane_homography(pixels, layout)
    truth = cam.plane_homography(TABLE_Z)
    # plane error (pixel -> table) over the part of the table the board covered
    grid = cam.pixel_grid()[::37]
    on_board = np.all(np.abs(apply_homography(truth, grid) - [0.55, 0.0]) <= [0.36, 0.27], axis=1)
    assert on_board.sum() > 1000
    plane_err = np.linalg.norm(apply_homography(h, grid) - apply_homography(truth, grid), axis=1)
    assert plane_err[on_board].max() < 1e-3
    assert plane_err.max() < 1e-2              # extrapolated to the (far, tilted) image corners
    # reprojection error of the markers' true positions (table -> pixel)
    true_px = cam.project(np.column_stack([layout, np.full(len(layout), TABLE_Z)]))
    reproj = np.linalg.norm(apply_homography(np.linalg.inv(h), layout) - true_px, axis=1)
    assert reproj.max() < 1.0
    assert np.sqrt(np.mean(reproj**2)) < 0.3
    # the plain normalised DLT is close too
    h_dlt = calibrate_plane_homography(pixels, layout, refine=False)
    assert np.linalg.norm(apply_homography(h_dlt, grid) - apply_homography(truth, grid),
                          axis=1)[on_board].max() < 1.5e-3


def test_exact_markers_give_the_exact_homography_from_four_points():
    cam = CAMERAS["tilted"]
    layout = np.array([[0.3, -0.2], [0.8, -0.2], [0.8, 0.25], [0.3, 0.25]])
    pixels = calibration_markers(cam, TABLE_Z, layout, pixel_noise_std=0.0)
    h = calibrate_plane_homography(pixels, layout)
    assert np.allclose(apply_homography(h, pixels), layout, atol=1e-9)


def test_calibration_refuses_too_few_or_collinear_points():
    with pytest.raises(ValueError, match="at least 4"):
        calibrate_plane_homography(np.zeros((3, 2)), np.zeros((3, 2)))
    line = np.column_stack([np.arange(6.0), np.arange(6.0)])
    with pytest.raises(ValueError, match="degenerate"):
        calibrate_plane_homography(line * 10, line * 0.01)


def test_calibration_markers_are_seeded_and_must_be_in_view():
    cam = CAMERAS["straight"]
    layout = grid_layout()
    a = calibration_markers(cam, TABLE_Z, layout, seed=3)
    assert np.array_equal(a, calibration_markers(cam, TABLE_Z, layout, seed=3))
    assert not np.array_equal(a, calibration_markers(cam, TABLE_Z, layout, seed=4))
    with pytest.raises(ValueError, match="out of view"):
        calibration_markers(cam, TABLE_Z, np.array([[3.0, 0.0]]))


# -- rendering -----------------------------------------------------------------------------------
def test_render_is_an_rgb_image_and_seeded():
    cam = CAMERAS["straight"]
    dough = cap(0.6, 0.05, 0.12, 0.08, 0.5, 0.025)
    img = render_top_view(cam, TABLE_Z, dough, seed=5)
    assert img.shape == (480, 640, 3) and img.dtype == np.uint8
    assert np.array_equal(img, render_top_view(cam, TABLE_Z, dough, seed=5))
    assert not np.array_equal(img, render_top_view(cam, TABLE_Z, dough, seed=6))
    clean = render_top_view(cam, TABLE_Z, dough, noise_std=0.0, texture=0.0)
    assert np.array_equal(clean, render_top_view(cam, TABLE_Z, dough, noise_std=0.0,
                                                 texture=0.0, seed=99))


def test_render_shades_the_dough_lighter_on_top_darker_at_the_edges():
    cam = CAMERAS["straight"]
    dough = cap(0.55, 0.0, 0.1, 0.1, 0.0, 0.03)
    img = render_top_view(cam, TABLE_Z, dough, noise_std=0.0).astype(float)
    u0, v0 = cam.project(np.array([[0.55, 0.0, TABLE_Z]]))[0].round().astype(int)
    top = img[v0, u0]
    assert np.allclose(top / top.sum(), np.asarray(DOUGH_COLOR) / sum(DOUGH_COLOR), atol=0.01)
    brightness = img.sum(axis=2)
    # averaged around the dough, it darkens towards its rim
    angles = np.linspace(0, 2 * np.pi, 24, endpoint=False)

    def mean_brightness(r: float) -> float:
        pts = np.column_stack([0.55 + r * np.cos(angles), r * np.sin(angles),
                               np.full(len(angles), TABLE_Z)])
        u, v = cam.project(pts).round().astype(int).T
        return float(brightness[v, u].mean())

    b = [mean_brightness(r) for r in (0.0, 0.06, 0.09, 0.097)]
    assert b[0] > b[1] > b[2] > b[3]
    assert b[3] < 0.8 * b[0]
    # off the dough: the table's colour
    u1, v1 = cam.project(np.array([[0.55 + 0.2, 0.0, TABLE_Z]]))[0].round().astype(int)
    table = img[v1, u1]
    assert table[0] > table[1] > table[2]                            # wood: red > green > blue


def test_render_without_dough_and_the_table_edge():
    cam = top_view_camera((1.1, 0.0), table_z=TABLE_Z)              # the table ends at x = 1.2
    img = render_top_view(cam, TABLE_Z, None, noise_std=0.0, texture=0.0).astype(int)
    u_edge = cam.project(np.array([[DEFAULT_TABLE_XY[1], 0.0, TABLE_Z]]))[0, 0]
    left, right = img[240, int(u_edge) - 5], img[240, int(u_edge) + 5]
    assert left.sum() > right.sum() + 100                            # table, then dark floor


def test_tilted_camera_sees_the_doughs_side_and_its_top_hides_the_table():
    cam = top_view_camera((0.55, 0.0), table_z=TABLE_Z, tilt_deg=35.0)  # camera at -x
    dough = puck(0.55, 0.0, 0.08, 0.04)
    img = render_top_view(cam, TABLE_Z, dough, noise_std=0.0, texture=0.0).astype(float)

    def looks_like_dough(point):
        u, v = cam.project(np.array([point]))[0].round().astype(int)
        rgb = img[v, u]
        return rgb[2] / rgb.sum() > 0.25                             # dough is far less blue-poor

    assert looks_like_dough([0.55, 0.0, TABLE_Z + 0.04])             # the top
    assert looks_like_dough([0.55 + 0.09, 0.0, TABLE_Z])             # far side: hidden table
    assert not looks_like_dough([0.55 - 0.09, 0.0, TABLE_Z])         # near side: table seen


def test_png_round_trip(tmp_path):
    img = render_top_view(CAMERAS["straight"], TABLE_Z, cap(0.55, 0.0, 0.1, 0.07, 0.3, 0.02))
    path = save_png(tmp_path / "sub" / "view.png", img)
    assert path.exists()
    assert np.array_equal(load_png(path), img)
    with pytest.raises(ValueError, match="uint8"):
        save_png(tmp_path / "bad.png", img.astype(float))
