"""SE(2)/SE(3) helpers.

Frames follow ROS REP 103/105 (x forward, y left, z up for ``map`` and ``base_link``). A 4×4 matrix
named ``T_parent_child`` maps child coordinates to parent coordinates: ``p_parent = T_parent_child @ p_child``.
2D poses are ``(x, y, yaw)`` in metres and radians.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def wrap_angle(a: ArrayLike) -> FloatArray | float:
    """Wrap angles (rad) to [-π, π)."""
    out = (np.asarray(a, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi
    return float(out) if out.ndim == 0 else out


def rot_x(a: float) -> FloatArray:
    """Rotation matrix about x by ``a`` rad (right-handed)."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> FloatArray:
    """Rotation matrix about y by ``a`` rad (right-handed)."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> FloatArray:
    """Rotation matrix about z by ``a`` rad (right-handed)."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def make_T(R: ArrayLike, t: ArrayLike) -> FloatArray:
    """4×4 homogeneous transform from a 3×3 rotation and a translation (m)."""
    T = np.eye(4)
    T[:3, :3] = np.asarray(R, dtype=float)
    T[:3, 3] = np.asarray(t, dtype=float)
    return T


def invert_T(T: ArrayLike) -> FloatArray:
    """Inverse of a rigid 4×4 transform (uses Rᵀ, not a general inverse)."""
    T = np.asarray(T, dtype=float)
    R, t = T[:3, :3], T[:3, 3]
    return make_T(R.T, -R.T @ t)


def transform_points(T: ArrayLike, points: ArrayLike) -> FloatArray:
    """Apply a 4×4 transform to (N, 3) points; returns (N, 3)."""
    T = np.asarray(T, dtype=float)
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    return p @ T[:3, :3].T + T[:3, 3]


def pose2d_to_T(pose: ArrayLike) -> FloatArray:
    """``T_map_base`` (4×4) of a planar pose ``(x, y, yaw)``; base_link lies on the floor (z = 0)."""
    x, y, yaw = (float(v) for v in np.asarray(pose, dtype=float).reshape(3))
    return make_T(rot_z(yaw), [x, y, 0.0])


def se2_apply(pose: ArrayLike, points_xy: ArrayLike) -> FloatArray:
    """Map (N, 2) points from the frame of ``pose`` (x, y, yaw) into its parent frame."""
    x, y, yaw = (float(v) for v in np.asarray(pose, dtype=float).reshape(3))
    p = np.asarray(points_xy, dtype=float).reshape(-1, 2)
    c, s = np.cos(yaw), np.sin(yaw)
    return np.column_stack([x + c * p[:, 0] - s * p[:, 1], y + s * p[:, 0] + c * p[:, 1]])


def se2_inverse_apply(pose: ArrayLike, points_xy: ArrayLike) -> FloatArray:
    """Map (N, 2) points from the parent frame into the frame of ``pose`` (x, y, yaw)."""
    x, y, yaw = (float(v) for v in np.asarray(pose, dtype=float).reshape(3))
    p = np.asarray(points_xy, dtype=float).reshape(-1, 2) - [x, y]
    c, s = np.cos(yaw), np.sin(yaw)
    return np.column_stack([c * p[:, 0] + s * p[:, 1], -s * p[:, 0] + c * p[:, 1]])


# Rotation from a camera *optical* frame (z forward, x right, y down) to a body frame with x forward,
# y left, z up when the camera looks straight ahead: columns are the optical axes in body coordinates.
R_BODY_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def T_base_optical(
    height_m: float, tilt_rad: float, forward_m: float = 0.0, lateral_m: float = 0.0
) -> FloatArray:
    """``T_base_camera_optical`` for a camera ``height_m`` above the floor, pitched down by ``tilt_rad``.

    A positive tilt turns the optical axis towards the floor (a rotation about base y by +tilt).
    """
    R = rot_y(tilt_rad) @ R_BODY_OPTICAL
    return make_T(R, [forward_m, lateral_m, height_m])
