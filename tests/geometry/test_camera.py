"""Pinhole camera: projection, floor back-projection (paper Eqs. 1, 3, 4) and OpenCV distortion."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from floorline.errors import InputError
from floorline.geometry.camera import (
    PinholeCamera,
    backproject_to_floor,
    floor_point_tilted_camera,
    horizon_row,
    project_world,
)
from floorline.geometry.transforms import T_base_optical, make_T, pose2d_to_T, rot_x, rot_y, rot_z

CAM = PinholeCamera(640, 480, 381.36, 379.0, 319.5, 241.2)

heights = st.floats(0.1, 2.0)
tilts = st.floats(math.radians(-20), math.radians(80))
poses = st.tuples(st.floats(-10, 10), st.floats(-10, 10), st.floats(-math.pi, math.pi))


def _pixels(rng: np.random.Generator, n: int, cam: PinholeCamera) -> np.ndarray:
    return np.column_stack([rng.uniform(0, cam.width - 1, n), rng.uniform(0, cam.height - 1, n)])


@settings(max_examples=60, deadline=None)
@given(poses, heights, tilts, st.floats(-0.3, 0.3), st.integers(0, 2**31 - 1))
def test_backproject_then_project_round_trip(pose, h, tilt, fwd, seed):
    """Pixel → floor point → pixel for random robot poses and camera heights/tilts, within 1e-6 px."""
    T = pose2d_to_T(pose) @ T_base_optical(h, tilt, fwd)
    uv = _pixels(np.random.default_rng(seed), 200, CAM)
    pts, valid = backproject_to_floor(CAM, T, uv)
    assert np.allclose(pts[valid, 2], 0.0, atol=1e-9)
    uv2, front = project_world(CAM, T, pts[valid])
    assert front.all()
    assert np.max(np.abs(uv2 - uv[valid]), initial=0.0) <= 1e-6
    # Pixels below the horizon are exactly the valid ones.
    hr = horizon_row(CAM, tilt)
    clear = np.abs(uv[:, 1] - hr) > 1e-6
    assert np.array_equal(valid[clear], (uv[:, 1] > hr)[clear])


@settings(max_examples=60, deadline=None)
@given(poses, heights, tilts, st.integers(0, 2**31 - 1))
def test_project_then_backproject_floor_points(pose, h, tilt, seed):
    """World floor point → pixel → floor point recovers the point (the other direction)."""
    T = pose2d_to_T(pose) @ T_base_optical(h, tilt, 0.05)
    rng = np.random.default_rng(seed)
    # Floor points in front of the camera, 0.2-6 m ahead, spread sideways.
    fwd, side = rng.uniform(0.2, 6.0, 100), rng.uniform(-3, 3, 100)
    base_pts = np.column_stack([fwd + 0.05, side, np.zeros(100)])
    world = base_pts @ pose2d_to_T(pose)[:3, :3].T + pose2d_to_T(pose)[:3, 3]
    uv, front = project_world(CAM, T, world)
    pts, valid = backproject_to_floor(CAM, T, uv[front])
    assert valid.all()
    assert np.allclose(pts, world[front], atol=1e-7)


@settings(max_examples=60, deadline=None)
@given(heights, tilts, st.integers(0, 2**31 - 1))
def test_eq3_closed_form_matches_ray_plane_intersection(h, tilt, seed):
    """Eq. 3 (optical-frame floor point of a tilted camera) equals the general ray–floor intersection."""
    uv = _pixels(np.random.default_rng(seed), 300, CAM)
    p_opt, valid3 = floor_point_tilted_camera(CAM, uv, h, tilt)
    T = T_base_optical(h, tilt)
    pts, valid = backproject_to_floor(CAM, T, uv)
    margin = np.abs(uv[:, 1] - horizon_row(CAM, tilt)) > 1e-6
    assert np.array_equal(valid3[margin], valid[margin])
    both = valid3 & valid
    p_base = p_opt[both] @ T[:3, :3].T + T[:3, 3]  # the paper's R⁻¹(·) + C
    assert np.allclose(p_base, pts[both], rtol=1e-9, atol=1e-9)
    assert np.all(np.isnan(p_opt[~valid3]))


def test_eq4_is_eq3_at_zero_tilt():
    """Eq. 4 (level camera): Z_c = f_y h / (v − c_y), and nothing at or above the principal row."""
    h = 0.4
    uv = np.array([[100.0, 300.0], [500.0, 479.0], [320.0, CAM.cy], [10.0, 100.0]])
    p, valid = floor_point_tilted_camera(CAM, uv, h, 0.0)
    assert valid.tolist() == [True, True, False, False]
    zc = CAM.fy * h / (uv[:2, 1] - CAM.cy)
    assert np.allclose(p[:2, 2], zc)
    assert np.allclose(p[:2, 1], h)  # the floor is h below the optical centre, optical y down
    assert np.allclose(p[:2, 0], (uv[:2, 0] - CAM.cx) / CAM.fx * zc)


def test_known_floor_point_pixel():
    """A floor point straight ahead at distance d lands on the row given by the pinhole formula."""
    h, tilt, d = 0.4, math.radians(20), 2.0
    T = T_base_optical(h, tilt)
    uv, ok = project_world(CAM, T, [[d, 0.0, 0.0]])
    expected_v = CAM.cy + CAM.fy * math.tan(math.atan2(h, d) - tilt)
    assert ok[0]
    assert uv[0, 0] == pytest.approx(CAM.cx, abs=1e-9)
    assert uv[0, 1] == pytest.approx(expected_v, abs=1e-9)


def test_backproject_rejects_horizon_and_far_points():
    T = T_base_optical(0.4, 0.0)
    uv = np.array([[320.0, 200.0], [320.0, 400.0], [320.0, CAM.cy + 1.0]])
    pts, valid = backproject_to_floor(CAM, T, uv, max_range_m=5.0)
    # above the horizon, 0.95 m ahead, ~151 m ahead (beyond max range)
    assert valid.tolist() == [False, True, False]
    assert np.isnan(pts[0]).all() and np.isnan(pts[2]).all()


def test_backproject_general_pose_with_roll_against_manual_solution():
    """A rolled, yawed camera: check one ray–plane intersection by hand."""
    R = rot_z(0.3) @ rot_y(0.5) @ rot_x(0.1) @ T_base_optical(1.0, 0.0)[:3, :3]
    T = make_T(R, [1.0, 2.0, 1.2])
    uv = np.array([[250.0, 400.0]])
    pts, valid = backproject_to_floor(CAM, T, uv)
    ray = R @ np.array([(250.0 - CAM.cx) / CAM.fx, (400.0 - CAM.cy) / CAM.fy, 1.0])
    t = -1.2 / ray[2]
    assert valid[0]
    assert np.allclose(pts[0], [1.0, 2.0, 1.2] + t * ray)


# --- distortion ------------------------------------------------------------------------------------
DIST_CASES = [
    (-0.28, 0.07, 0.001, -0.0005, 0.0),  # typical webcam barrel
    (0.12, -0.25, -0.002, 0.001, 0.09),  # pincushion-ish with k3
    (-0.05, 0.01, 0.0, 0.0, 0.0),
]


@pytest.mark.parametrize("dist", DIST_CASES)
def test_undistort_pixels_matches_opencv(dist):
    cam = PinholeCamera(640, 480, 500.0, 505.0, 322.0, 236.0, dist)
    rng = np.random.default_rng(0)
    uv = _pixels(rng, 500, cam)
    ours = cam.undistort_pixels(uv)
    K, D = cam.K, np.array(dist)
    # OpenCV's default undistortPoints stops after 5 iterations; run it to convergence for a fair truth.
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-14)
    ref = cv2.undistortPoints(uv.reshape(-1, 1, 2), K, D, None, None, K, crit).reshape(-1, 2)
    assert np.max(np.abs(ours - ref)) < 1e-6
    # and the plain 5-iteration call agrees to well under a pixel
    ref5 = cv2.undistortPoints(uv.reshape(-1, 1, 2), K, D, P=K).reshape(-1, 2)
    assert np.max(np.abs(ours - ref5)) < 1.0


@pytest.mark.parametrize("dist", DIST_CASES)
def test_distortion_matches_opencv_project_points(dist):
    cam = PinholeCamera(640, 480, 500.0, 505.0, 322.0, 236.0, dist)
    rng = np.random.default_rng(1)
    pts = np.column_stack([rng.uniform(-1, 1, 300), rng.uniform(-0.7, 0.7, 300), rng.uniform(1.5, 4, 300)])
    ours, valid = cam.project(pts, distort=True)
    ref, _ = cv2.projectPoints(pts.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), cam.K, np.array(dist))
    assert valid.all()
    assert np.max(np.abs(ours - ref.reshape(-1, 2))) < 1e-9
    # undistorting the distorted projection gives the ideal pinhole projection
    ideal, _ = cam.project(pts)
    assert np.max(np.abs(cam.undistort_pixels(ours) - ideal)) < 1e-6


def test_raw_pixels_backproject_through_distortion():
    """With ``undistort=True`` a raw (distorted) pixel back-projects to the same floor point as its ideal pixel."""
    cam = PinholeCamera(640, 480, 500.0, 505.0, 322.0, 236.0, DIST_CASES[0])
    T = T_base_optical(0.4, math.radians(25))
    floor = np.array([[1.0, 0.2, 0.0], [2.5, -0.8, 0.0], [0.8, 0.0, 0.0]])
    raw, _ = project_world(cam, T, floor, distort=True)
    pts, valid = backproject_to_floor(cam, T, raw, undistort=True)
    assert valid.all()
    assert np.allclose(pts, floor, atol=1e-7)


# --- intrinsics helpers ----------------------------------------------------------------------------
def test_from_fov_and_fields_of_view_are_inverse():
    cam = PinholeCamera.from_fov(640, 640, math.radians(80))
    assert cam.hfov_rad == pytest.approx(math.radians(80), abs=1e-12)
    assert cam.vfov_rad == pytest.approx(math.radians(80), abs=1e-12)  # square image, square pixels
    assert cam.cx == 319.5


def test_scaled_keeps_rays():
    """Scaling the image keeps each physical ray: pixel edges map to pixel edges."""
    cam = PinholeCamera(640, 480, 381.0, 381.0, 319.5, 239.5)
    half = cam.scaled(320, 240)
    # the top-left image corner (-0.5, -0.5) is the same ray in both
    r_full = cam.pixel_rays([[-0.5, -0.5]], undistort=False)
    r_half = half.pixel_rays([[-0.5, -0.5]], undistort=False)
    assert np.allclose(r_full, r_half)
    assert half.hfov_rad == pytest.approx(cam.hfov_rad)


def test_bad_intrinsics_raise_input_error():
    with pytest.raises(InputError, match="focal"):
        PinholeCamera(640, 480, 0.0, 100.0, 1, 1)
    with pytest.raises(InputError, match="size"):
        PinholeCamera(0, 480, 100.0, 100.0, 1, 1)
    with pytest.raises(InputError, match="5 coefficients"):
        PinholeCamera(640, 480, 100.0, 100.0, 1, 1, (0.0,) * 6)


def test_short_distortion_is_padded_and_projection_behind_is_invalid():
    cam = PinholeCamera(64, 48, 50.0, 50.0, 31.5, 23.5, (0.1, 0.0))
    assert cam.dist == (0.1, 0.0, 0.0, 0.0, 0.0)
    uv, valid = cam.project([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]])
    assert valid.tolist() == [False, True]
    assert np.isnan(uv[0]).all()
    assert cam.in_image(uv).tolist() == [False, True]
