"""Perception of the dough from rendered top views: area, centroid, principal axes, frame."""
from __future__ import annotations

import numpy as np
import pytest
from dough_shapes import (  # tests/world/dough_shapes.py (pytest puts this folder on the path)
    TABLE_Z,
    cap,
)

from knowexec.world.camera import (
    DEFAULT_TABLE_XY,
    calibrate_plane_homography,
    calibration_markers,
    grid_layout,
    render_top_view,
    top_view_camera,
)
from knowexec.world.perception import (
    DoughPercept,
    PerceptionError,
    detect_dough,
    dough_frame,
    orient_axes,
)


def axis_angle_error_deg(axis: np.ndarray, angle: float) -> float:
    """Angle between the line of ``axis`` and the line at ``angle`` (ignores the sign)."""
    cos = abs(axis @ np.array([np.cos(angle), np.sin(angle)]))
    return float(np.degrees(np.arccos(min(cos, 1.0))))


def see(shape, camera=None, *, seed: int = 0, roi_xy=None, **render) -> DoughPercept:
    cam = camera or top_view_camera(table_z=TABLE_Z)
    img = render_top_view(cam, TABLE_Z, shape, seed=seed, **render)
    return detect_dough(img, cam.plane_homography(TABLE_Z), TABLE_Z, roi_xy=roi_xy)


ELLIPSES = [  # centre x, y, semi-axes a > b, angle (rad), height
    (0.60, 0.05, 0.12, 0.08, 0.5, 0.025),
    (0.45, -0.10, 0.10, 0.05, -1.1, 0.03),
    (0.70, 0.15, 0.07, 0.06, 2.4, 0.02),
]


@pytest.mark.parametrize("cx, cy, a, b, angle, height", ELLIPSES)
def test_ellipse_area_centroid_and_principal_axes(cx, cy, a, b, angle, height):
    p = see(cap(cx, cy, a, b, angle, height), seed=1)
    assert p.area == pytest.approx(np.pi * a * b, rel=0.02)
    assert np.linalg.norm(p.centroid[:2] - [cx, cy]) < 2e-3
    assert p.centroid[2] == TABLE_Z
    assert axis_angle_error_deg(p.axes[:, 0], angle) < 2.0
    assert axis_angle_error_deg(p.axes[:, 1], angle + np.pi / 2) < 2.0
    # a uniform ellipse has covariance eigenvalues a^2/4, b^2/4
    assert p.eigenvalues[0] >= p.eigenvalues[1]
    assert p.eigenvalues == pytest.approx([a * a / 4, b * b / 4], rel=0.03)
    assert p.eigenvalues[0] / p.eigenvalues[1] == pytest.approx((a / b) ** 2, rel=0.03)
    assert p.extent_along_axes == pytest.approx([a, b], abs=3e-3)


def test_circle():
    r = 0.09
    p = see(cap(0.5, -0.05, r, r, 0.0, 0.03), seed=2)
    assert p.area == pytest.approx(np.pi * r * r, rel=0.02)
    assert np.linalg.norm(p.centroid[:2] - [0.5, -0.05]) < 2e-3
    assert p.eigenvalues == pytest.approx([r * r / 4] * 2, rel=0.03)
    assert p.anisotropy < 0.03
    assert p.extent_along_axes == pytest.approx([r, r], abs=3e-3)


def test_small_dough_ball():
    r = 0.05                                              # the tasks' initial dough
    p = see(cap(0.55, 0.0, r, r, 0.0, 0.04), seed=3)
    assert p.area == pytest.approx(np.pi * r * r, rel=0.02)
    assert np.linalg.norm(p.centroid[:2] - [0.55, 0.0]) < 2e-3


@pytest.mark.parametrize("tilt, azimuth", [(25.0, 0.0), (30.0, 20.0), (35.0, 200.0)])
def test_a_tilted_camera_still_measures_the_area(tilt, azimuth):
    cam = top_view_camera(table_z=TABLE_Z, tilt_deg=tilt, tilt_azimuth_deg=azimuth)
    a, b, angle = 0.12, 0.08, 0.5
    p = see(cap(0.6, 0.05, a, b, angle, 0.02), cam, seed=4, roi_xy=DEFAULT_TABLE_XY)
    assert p.area == pytest.approx(np.pi * a * b, rel=0.02)
    assert np.linalg.norm(p.centroid[:2] - [0.6, 0.05]) < 2e-3
    assert axis_angle_error_deg(p.axes[:, 0], angle) < 2.0
    # the pixel grid is not square on the table: a plain pixel count would be wrong
    h = cam.plane_homography(TABLE_Z)
    centre_px_area = abs(np.linalg.det(h)) / (h[2] @ [cam.cx, cam.cy, 1.0]) ** 3
    assert abs(p.mask.sum() * centre_px_area / p.area - 1.0) > 0.02


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_image_noise_and_a_grainy_table_do_not_break_it(seed):
    a, b, angle = 0.1, 0.07, -0.4
    p = see(cap(0.55, 0.0, a, b, angle, 0.025), seed=seed, noise_std=8.0, texture=0.12)
    assert p.area == pytest.approx(np.pi * a * b, rel=0.02)
    assert np.linalg.norm(p.centroid[:2] - [0.55, 0.0]) < 2e-3
    assert axis_angle_error_deg(p.axes[:, 0], angle) < 2.0


def test_a_calibrated_homography_measures_as_well_as_the_true_one():
    cam = top_view_camera(table_z=TABLE_Z, tilt_deg=20.0, tilt_azimuth_deg=90.0)
    layout = grid_layout((0.55, 0.0), rows=7, cols=9, spacing=0.09)
    h = calibrate_plane_homography(calibration_markers(cam, TABLE_Z, layout, seed=11), layout)
    a, b, angle = 0.11, 0.07, 1.0
    img = render_top_view(cam, TABLE_Z, cap(0.55, 0.0, a, b, angle, 0.02), seed=5)
    p = detect_dough(img, h, TABLE_Z, roi_xy=DEFAULT_TABLE_XY)
    assert p.area == pytest.approx(np.pi * a * b, rel=0.02)
    assert np.linalg.norm(p.centroid[:2] - [0.55, 0.0]) < 2e-3
    assert axis_angle_error_deg(p.axes[:, 0], angle) < 2.0


def test_no_dough_is_a_perception_error():
    with pytest.raises(PerceptionError, match="no dough visible"):
        see(None, seed=6)
    with pytest.raises(PerceptionError, match="min_area_px"):
        see(cap(0.55, 0.0, 0.008, 0.008, 0.0, 0.01), seed=6)     # a crumb, ~90 px
    assert issubclass(PerceptionError, ValueError)


def test_dough_partly_out_of_view_is_a_perception_error():
    cam = top_view_camera(table_z=TABLE_Z)
    x_edge = cam.pixel_to_plane(np.array([[cam.width - 1.0, cam.cy]]), TABLE_Z)[0, 0]
    with pytest.raises(PerceptionError, match="image border"):
        see(cap(x_edge, 0.0, 0.08, 0.08, 0.0, 0.02), cam, seed=7)


def test_dough_over_the_edge_of_the_region_of_interest_is_a_perception_error():
    cam = top_view_camera((1.05, 0.0), table_z=TABLE_Z)             # the table ends at x = 1.2
    on_edge = cap(1.17, 0.0, 0.08, 0.06, 0.0, 0.02)
    with pytest.raises(PerceptionError, match="region of interest"):
        see(on_edge, cam, seed=8, roi_xy=DEFAULT_TABLE_XY)
    # the floor in view without a region of interest: refused, with the fix in the message
    with pytest.raises(PerceptionError, match="roi_xy"):
        see(cap(0.9, 0.0, 0.08, 0.06, 0.0, 0.02), cam, seed=8)
    p = see(cap(0.9, 0.0, 0.08, 0.06, 0.0, 0.02), cam, seed=8, roi_xy=DEFAULT_TABLE_XY)
    assert p.area == pytest.approx(np.pi * 0.08 * 0.06, rel=0.02)


# -- the dough frame ---------------------------------------------------------------------------
def assert_rigid_right_handed_z_up(frame: np.ndarray) -> None:
    rot = frame[:3, :3]
    assert np.allclose(rot.T @ rot, np.eye(3), atol=1e-12)
    assert np.linalg.det(rot) == pytest.approx(1.0)
    assert np.allclose(rot[:, 2], [0, 0, 1])
    assert np.allclose(frame[3], [0, 0, 0, 1])


@pytest.mark.parametrize("cx, cy, a, b, angle, height", ELLIPSES)
def test_the_dough_frame_is_rigid_right_handed_z_up_at_the_centroid(cx, cy, a, b, angle, height):
    p = see(cap(cx, cy, a, b, angle, height), seed=9)
    assert_rigid_right_handed_z_up(p.frame)
    assert np.allclose(p.frame[:3, 3], p.centroid)
    assert np.allclose(p.frame[:2, :2], p.axes)
    assert p.axes[0, 0] >= 0.0                                       # the sign convention
    # attractors of Figure 2.7: the ends of the 2nd principal component
    ends = p.axis_end_points(1)
    assert ends.shape == (2, 3) and np.allclose(ends[:, 2], TABLE_Z)
    expected = p.centroid[:2] + np.outer([-b, b], p.axes[:, 1])
    assert np.abs(ends[:, :2] - expected).max() < 3e-3
    assert (ends[1, :2] - ends[0, :2]) @ p.axes[:, 1] > 0           # negative end first


def test_the_frame_does_not_depend_on_the_eigenvector_sign():
    for angle in np.linspace(-np.pi, np.pi, 37):
        v = np.array([np.cos(angle), np.sin(angle)])
        axes = orient_axes(v)
        assert np.array_equal(axes, orient_axes(-v))
        assert axes[0, 0] > 0 or (axes[0, 0] == pytest.approx(0.0) and axes[1, 0] > 0)
        assert_rigid_right_handed_z_up(dough_frame(np.array([0.5, 0.1]), axes, TABLE_Z))
    assert np.allclose(orient_axes(np.array([0.0, -1.0])), [[0, -1], [1, 0]])
    # a symmetric dough turned by 180 deg is the same dough: the same frame
    shape_a = cap(0.55, 0.0, 0.1, 0.06, 0.7, 0.02)
    shape_b = cap(0.55, 0.0, 0.1, 0.06, 0.7 + np.pi, 0.02)
    fa, fb = see(shape_a, seed=10).frame, see(shape_b, seed=10).frame
    assert np.allclose(fa, fb)


def test_contour_is_ordered_counter_clockwise_and_bounds_the_area():
    cam = top_view_camera(table_z=TABLE_Z, tilt_deg=20.0, tilt_azimuth_deg=45.0)
    a, b, cx, cy = 0.1, 0.06, 0.55, 0.02
    p = see(cap(cx, cy, a, b, 0.3, 0.02), cam, seed=12, roi_xy=DEFAULT_TABLE_XY)
    x, y = p.contour[:, 0], p.contour[:, 1]
    shoelace = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    assert shoelace > 0                                              # counter-clockwise
    assert shoelace == pytest.approx(p.area, rel=0.01)
    steps = np.linalg.norm(np.diff(np.vstack([p.contour, p.contour[:1]]), axis=0), axis=1)
    assert steps.max() < 0.005                                       # neighbours, closed loop
    # every contour point lies on the ellipse's rim (within ~a pixel)
    c, s = np.cos(0.3), np.sin(0.3)
    u = (c * (x - cx) + s * (y - cy)) / a
    v = (-s * (x - cx) + c * (y - cy)) / b
    assert np.abs(np.sqrt(u * u + v * v) - 1.0).max() < 0.05
    # the pixel contour is the same loop in the image
    back = cam.pixel_to_plane(p.contour_px, TABLE_Z)[:, :2]
    assert np.abs(back - p.contour).max() < 1e-9
    assert p.mask.shape == (cam.height, cam.width) and p.mask.dtype == bool
