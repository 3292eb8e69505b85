"""Key obstacle points of a drivable mask, in the world frame (DESIGN §5.3, paper Sec. IV-C).

One ray per image column: the column scan (``perception.column_scan.key_obstacle_pixels``) gives the
first non-drivable pixel above the bottom run of drivable pixels. Its lower edge, ``v = row + 0.5``
(the junction between the last floor pixel and the obstacle), is intersected with the floor plane
z = 0 through the camera pose ``T_map_optical = pose2d_to_T(pose) @ T_base_optical``.

A column carries an obstacle only when that junction lies on the floor in front of the camera within
the trusted range. Every other column is a *miss* ray that still clears the floor it saw: its end is
the farthest visible floor point of the column (the top edge of the free run), capped at the trusted
range; a free run that reaches the horizon or the top of the image ends at the trusted range. Dropping
such rays leaves stale obstacles in the map (the "ghost obstacles" of nav2 #4297).

Rays start at the camera's floor point (the optical centre projected onto z = 0) and end points lie
along the horizontal component of each pixel's ray, so ``end = camera_xy + dist · u`` exactly (the floor
point of a pixel is ``o + t d``; its offset from ``o`` in the floor plane is ``t d_xy``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from floorline.errors import InputError
from floorline.geometry.camera import PinholeCamera, backproject_to_floor, horizon_row
from floorline.geometry.transforms import pose2d_to_T
from floorline.rig import RigConfig

DEFAULT_MAX_RANGE_M = 5.0


@dataclass(frozen=True)
class FrameObstacles:
    """The rays of one frame in the world (map) frame, metres.

    Attributes:
        camera_xy: (2,) the camera's floor point (optical centre dropped onto z = 0): where rays start.
        end_xy: (W, 2) end of each column's ray: the obstacle junction for obstacle columns, else the
            farthest visible floor point capped at the trusted range.
        is_obstacle: (W,) bool, True where the end point is an obstacle (to be marked occupied).
        dist: (W,) horizontal distance from ``camera_xy`` to ``end_xy`` (m); the ``dis`` of Eqs. 6–7.
        near_dist: (W,) distance of the nearest floor the column sees (the bottom edge of the image):
            the floor between the camera and it is the blind zone and must not be cleared (an obstacle
            the robot drives up to leaves the view at the bottom; it has not gone away).
        columns: (W,) image columns the rays belong to (after subsampling).
        max_range_m: the trusted range the rays were cut at.
        end_band_m: (W,) or None: how much nearer (m) each obstacle ray's junction may truly lie, from
            the segmenter's row error (``frame_obstacles``' ``end_band_rows``); 0 on free rays. The
            occupancy grid does not clear the floor within this band before an obstacle ray's end.
            None: the end is exact (a lidar return), and the grid clears up to the end cell.
    """

    camera_xy: NDArray[np.float64]
    end_xy: NDArray[np.float64]
    is_obstacle: NDArray[np.bool_]
    dist: NDArray[np.float64]
    near_dist: NDArray[np.float64]
    columns: NDArray[np.int64]
    max_range_m: float
    end_band_m: NDArray[np.float64] | None = None

    @property
    def obstacle_xy(self) -> NDArray[np.float64]:
        """(M, 2) world xy of the key obstacle points of this frame."""
        return self.end_xy[self.is_obstacle]


def key_pixel_rows(
    mask: ArrayLike, horizon_row: float | None = None
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Per column, the key obstacle pixel's row (or, without one, the topmost visible floor row, −1 when
    the column sees no floor) and whether the column has an obstacle: ``perception.column_scan``'s scan."""
    from floorline.perception.column_scan import key_obstacle_pixels

    rows, has = key_obstacle_pixels(np.asarray(mask), horizon_row=horizon_row)
    return np.asarray(rows, dtype=float), np.asarray(has, dtype=bool)


def frame_obstacles(
    mask: ArrayLike,
    rig: RigConfig,
    pose: ArrayLike,
    max_range_m: float = DEFAULT_MAX_RANGE_M,
    column_step: int = 1,
    undistort: bool | None = None,
    overhang_height_m: float = 0.0,
    end_band_rows: float = 0.0,
) -> FrameObstacles:
    """Rays of a drivable mask (H×W uint8, 1 = drivable) seen from robot ``pose`` (x, y, yaw).

    Args:
        mask: the predicted mask; if its size differs from the rig camera's, the intrinsics are scaled.
        rig: camera intrinsics and mounting.
        pose: robot pose in the map frame (m, rad).
        max_range_m: trusted range (m, horizontal from the camera): obstacles beyond carry no obstacle
            and miss rays stop there.
        column_step: keep every k-th column (0, k, 2k, ...).
        undistort: treat mask pixels as raw (distorted) pixels; default: when the camera has distortion.
        overhang_height_m: place each obstacle where its junction ray passes this height (m) above
            the floor instead of where it meets the floor. A ball, a rock or a seat overhangs its
            floor contact: the lowest pixel of its outline is a point of its surface at some height
            z, and the floor seen just below that pixel lies *behind* the surface by ``dist · z / h``
            (h: the optical centre's height; similar triangles along the ray). The point at height z
            is at ``dist · (1 − z / h)``: exact for objects whose outline's lowest point is at most
            this high, conservative for the rest (a wall base: ``z = 0``). 0: the floor junction.
        end_band_rows: the segmenter's boundary error (mask rows). Each obstacle ray's ``end_band_m``
            is how much nearer its junction lies if the true boundary is this many rows lower in the
            image: ``d − d(v + e)``, about ``e · d² / (f · h)`` for a level camera (f: focal length,
            px; h: the optical centre's height, m); for 6 rows on the default rig (20° tilt) 4 cm
            at 1 m, 15 cm at 2 m, 53 cm at 4 m. 0: no band (``end_band_m`` is None).
    """
    m = np.asarray(mask)
    if m.ndim != 2:
        raise InputError(f"mask must be H×W, got shape {m.shape}", field="mask")
    if not (max_range_m > 0):
        raise InputError(f"must be positive, got {max_range_m}", field="max_range_m")
    if int(column_step) < 1:
        raise InputError(f"must be >= 1, got {column_step}", field="column_step")
    if not (math.isfinite(end_band_rows) and end_band_rows >= 0):
        raise InputError(f"must be a finite number >= 0, got {end_band_rows}", field="end_band_rows")
    if not (0.0 <= overhang_height_m < rig.camera.height_m):
        raise InputError(
            f"must be in [0, camera height {rig.camera.height_m}), got {overhang_height_m}",
            field="overhang_height_m",
        )
    h, w = m.shape
    camera: PinholeCamera = rig.camera.model()
    if (camera.width, camera.height) != (w, h):
        camera = camera.scaled(w, h)
    if undistort is None:
        undistort = camera.has_distortion

    rows, has = key_pixel_rows(m, horizon_row(camera, rig.camera.tilt_rad))
    cols = np.arange(0, w, int(column_step))
    rows, has = rows[cols], has[cols]
    sees_floor = has | (rows >= 0)
    # Obstacle: the junction below the key pixel. Free: the top edge of the topmost visible floor row
    # (at or above the horizon it back-projects to nothing and the ray runs to the trusted range).
    v = np.where(has, rows + 0.5, np.maximum(rows, 0.0) - 0.5)
    uv = np.column_stack([cols.astype(float), v])

    T_map_optical = pose2d_to_T(pose) @ rig.camera.T_base_optical()
    origin = T_map_optical[:3, 3]
    camera_xy = origin[:2].copy()
    pts, valid = backproject_to_floor(camera, T_map_optical, uv, undistort=undistort)
    # Horizontal direction of each column's ray: the floor point lies exactly along it.
    d = camera.pixel_rays(uv, undistort=undistort) @ T_map_optical[:3, :3].T
    dxy = d[:, :2]
    norm = np.hypot(dxy[:, 0], dxy[:, 1])
    unit = dxy / np.where(norm > 1e-12, norm, 1.0)[:, None]
    dist_floor = np.where(valid, np.hypot(pts[:, 0] - origin[0], pts[:, 1] - origin[1]), np.inf)

    is_obstacle = has & valid & (dist_floor <= max_range_m)
    if overhang_height_m > 0 and origin[2] > overhang_height_m:
        # the junction ray at height z_o (similar triangles from the optical centre's height)
        dist_floor = np.where(is_obstacle, dist_floor * (1.0 - overhang_height_m / origin[2]), dist_floor)
    dist = np.minimum(dist_floor, max_range_m)
    end_xy = camera_xy + dist[:, None] * unit
    # A ray pointing straight up/down has no horizontal direction: it sees nothing of the floor plane.
    degenerate = norm <= 1e-12
    dist = np.where(degenerate, 0.0, dist)
    end_xy[degenerate] = camera_xy
    is_obstacle &= ~degenerate
    band = None
    if end_band_rows > 0:
        # The floor point of the junction row moved ``end_band_rows`` down the image (nearer), at most
        # to the bottom edge; scaled like the junction itself when it is placed at an overhang height.
        uv_low = np.column_stack([uv[:, 0], np.minimum(uv[:, 1] + end_band_rows, h - 0.5)])
        pts_l, valid_l = backproject_to_floor(camera, T_map_optical, uv_low, undistort=undistort)
        d_low = np.hypot(pts_l[:, 0] - origin[0], pts_l[:, 1] - origin[1])
        if overhang_height_m > 0 and origin[2] > overhang_height_m:
            d_low = d_low * (1.0 - overhang_height_m / origin[2])
        band = np.where(is_obstacle & valid_l, np.clip(dist - d_low, 0.0, None), 0.0)

    # Near edge of the view per column: the bottom edge of the image (the floor below it is unseen).
    uv_bottom = np.column_stack([cols.astype(float), np.full(len(cols), h - 0.5)])
    pts_b, valid_b = backproject_to_floor(camera, T_map_optical, uv_bottom, undistort=undistort)
    near = np.where(valid_b, np.hypot(pts_b[:, 0] - origin[0], pts_b[:, 1] - origin[1]), np.inf)
    near = np.minimum(near, dist)
    # A column that sees no floor at all (its view is above the horizon) clears nothing.
    near = np.where(sees_floor, near, np.inf)
    dist = np.where(sees_floor, dist, 0.0)
    end_xy[~sees_floor] = camera_xy
    return FrameObstacles(
        camera_xy=camera_xy,
        end_xy=end_xy,
        is_obstacle=is_obstacle,
        dist=dist,
        near_dist=near,
        columns=cols.astype(np.int64),
        max_range_m=float(max_range_m),
        end_band_m=band,
    )
