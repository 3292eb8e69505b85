"""SE(2)/SE(3) helpers and the camera mounting transform."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from floorline.geometry.transforms import (
    T_base_optical,
    invert_T,
    make_T,
    pose2d_to_T,
    rot_x,
    rot_y,
    rot_z,
    se2_apply,
    se2_inverse_apply,
    transform_points,
    wrap_angle,
)

angles = st.floats(-20.0, 20.0)
poses = st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(-10, 10))


@given(angles)
def test_wrap_angle_range_and_equivalence(a):
    w = wrap_angle(a)
    assert -math.pi <= w < math.pi
    assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-9)
    assert math.isclose(math.sin(w), math.sin(a), abs_tol=1e-9)


def test_wrap_angle_array():
    out = wrap_angle(np.array([math.pi, -math.pi, 3 * math.pi / 2]))
    assert np.allclose(out, [-math.pi, -math.pi, -math.pi / 2])


@given(angles, angles, angles)
def test_rotations_are_proper(a, b, c):
    R = rot_z(a) @ rot_y(b) @ rot_x(c)
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert math.isclose(np.linalg.det(R), 1.0, abs_tol=1e-12)


def test_rotation_directions_right_handed():
    assert np.allclose(rot_z(math.pi / 2) @ [1, 0, 0], [0, 1, 0])  # x turns to y
    assert np.allclose(rot_x(math.pi / 2) @ [0, 1, 0], [0, 0, 1])  # y turns to z
    assert np.allclose(rot_y(math.pi / 2) @ [0, 0, 1], [1, 0, 0])  # z turns to x


@settings(max_examples=50)
@given(angles, angles, angles, st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5)))
def test_invert_T_is_inverse(a, b, c, t):
    T = make_T(rot_z(a) @ rot_y(b) @ rot_x(c), t)
    assert np.allclose(invert_T(T) @ T, np.eye(4), atol=1e-9)
    assert np.allclose(invert_T(T), np.linalg.inv(T), atol=1e-9)


@given(poses, st.lists(st.tuples(st.floats(-10, 10), st.floats(-10, 10)), min_size=1, max_size=20))
def test_se2_apply_matches_T_and_inverts(pose, pts):
    p = np.array(pts)
    out = se2_apply(pose, p)
    via_T = transform_points(pose2d_to_T(pose), np.column_stack([p, np.zeros(len(p))]))
    assert np.allclose(out, via_T[:, :2], atol=1e-9)
    assert np.allclose(se2_inverse_apply(pose, out), p, atol=1e-8)


def test_T_base_optical_axes():
    """Optical z is forward and pitched down by the tilt; optical x points right (−y), y points down."""
    tilt = math.radians(30)
    T = T_base_optical(0.4, tilt, forward_m=0.1, lateral_m=0.02)
    R = T[:3, :3]
    assert np.allclose(R[:, 2], [math.cos(tilt), 0, -math.sin(tilt)])
    assert np.allclose(R[:, 0], [0, -1, 0])
    assert np.allclose(R[:, 1], [-math.sin(tilt), 0, -math.cos(tilt)])
    assert np.allclose(T[:3, 3], [0.1, 0.02, 0.4])
    assert math.isclose(np.linalg.det(R), 1.0)
