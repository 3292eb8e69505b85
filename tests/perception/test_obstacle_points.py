"""Frame rays from a drivable mask: obstacle junctions on the floor, miss rays to the trusted range."""

from __future__ import annotations

import math

import numpy as np
import pytest

from floorline.errors import InputError
from floorline.geometry.camera import backproject_to_floor
from floorline.geometry.transforms import pose2d_to_T, se2_inverse_apply
from floorline.mapping.occupancy import OccupancyGrid
from floorline.perception.obstacle_points import frame_obstacles
from floorline.rig import RigConfig

RIG = RigConfig()
POSE = np.array([1.0, 2.0, 0.3])


def synthetic_mask(rig: RigConfig, pose, wall_x: float, w: int = 640, h: int = 480) -> np.ndarray:
    """Ground-truth mask: floor is drivable except beyond x_base = wall_x on the right half (y_base < 0)."""
    cam = rig.camera.model().scaled(w, h)
    vv, uu = np.mgrid[0:h, 0:w]
    uv = np.column_stack([uu.ravel(), vv.ravel()]).astype(float)
    T = pose2d_to_T(pose) @ rig.camera.T_base_optical()
    pts, valid = backproject_to_floor(cam, T, uv)
    local = se2_inverse_apply(pose, np.nan_to_num(pts[:, :2]))
    drivable = valid & ~((local[:, 0] >= wall_x) & (local[:, 1] < 0))
    return drivable.reshape(h, w).astype(np.uint8)


def test_obstacle_columns_end_on_the_wall_and_free_columns_at_the_trusted_range():
    mask = synthetic_mask(RIG, POSE, wall_x=3.0)
    fo = frame_obstacles(mask, RIG, POSE, max_range_m=5.0)
    assert fo.end_xy.shape == (640, 2) and fo.columns.tolist() == list(range(640))
    local_end = se2_inverse_apply(POSE, fo.end_xy)
    cam_local = se2_inverse_apply(POSE, fo.camera_xy[None])[0]
    assert np.allclose(cam_local, [RIG.camera.forward_m, 0.0])
    obs = fo.is_obstacle
    # The right half of the image (u > cx) looks at y_base < 0: obstacles there, on the wall line.
    assert obs[400:].all() and not obs[:300].any()
    # Within the metric size of half a pixel at 3 m (h = 0.4 m, fy = 381: ~0.06 m per row) plus a bit.
    assert np.all(np.abs(local_end[obs, 0] - 3.0) < 0.06)
    assert np.allclose(fo.dist[obs], np.hypot(*(fo.end_xy[obs] - fo.camera_xy).T))
    # Free columns see the floor up to the horizon: they end at the trusted range.
    assert np.allclose(fo.dist[:300], 5.0)
    # Near edge of the view: the bottom image row, ~0.6 m ahead of the lens at 20° tilt.
    assert np.all((fo.near_dist > 0.3) & (fo.near_dist < 1.5))


def test_obstacles_beyond_the_trusted_range_become_miss_rays():
    mask = synthetic_mask(RIG, POSE, wall_x=7.0)
    fo = frame_obstacles(mask, RIG, POSE, max_range_m=5.0)
    assert not fo.is_obstacle.any()
    assert np.allclose(fo.dist, 5.0)


def test_column_subsampling_and_a_smaller_mask():
    mask = synthetic_mask(RIG, POSE, wall_x=2.5, w=320, h=240)
    fo = frame_obstacles(mask, RIG, POSE, column_step=4)
    assert fo.columns.tolist() == list(range(0, 320, 4))
    local_end = se2_inverse_apply(POSE, fo.obstacle_xy)
    assert len(local_end) > 20
    assert np.all(np.abs(local_end[:, 0] - 2.5) < 0.1)


def test_a_column_blocked_at_the_bottom_is_an_obstacle_at_the_near_edge():
    mask = np.ones((480, 640), dtype=np.uint8)
    mask[:, 100] = 0
    fo = frame_obstacles(mask, RIG, POSE)
    assert fo.is_obstacle[100] and fo.is_obstacle.sum() == 1
    assert math.isclose(fo.dist[100], fo.near_dist[100], rel_tol=1e-9)


def test_mask_to_map_end_to_end():
    mask = synthetic_mask(RIG, POSE, wall_x=3.0)
    grid = OccupancyGrid.from_bounds((-2.0, -3.0, 8.0, 8.0))
    for _ in range(12):
        grid.update(frame_obstacles(mask, RIG, POSE))
    pts = se2_inverse_apply(POSE, grid.credible_points())
    assert len(pts) > 10
    assert np.all(np.abs(pts[:, 0] - 3.0) < 0.1) and np.all(pts[:, 1] < 0.05)


def test_bad_mask_is_an_input_error():
    with pytest.raises(InputError, match="mask"):
        frame_obstacles(np.ones((4, 4, 3), dtype=np.uint8), RIG, POSE)


@pytest.mark.parametrize("z_o", [0.05, 0.12])
def test_overhang_height_puts_the_obstacle_where_its_junction_ray_is_that_high(z_o: float) -> None:
    """Independent truth: the 3D point (end_xy, z_o) must project back onto the junction pixel row."""
    mask = synthetic_mask(RIG, POSE, wall_x=3.0)
    plain = frame_obstacles(mask, RIG, POSE, max_range_m=5.0)
    fo = frame_obstacles(mask, RIG, POSE, max_range_m=5.0, overhang_height_m=z_o)
    obs = fo.is_obstacle
    assert np.array_equal(obs, plain.is_obstacle) and obs.any()
    h = RIG.camera.T_base_optical()[2, 3]
    np.testing.assert_allclose(fo.dist[obs], plain.dist[obs] * (1 - z_o / h), rtol=1e-9)
    # project (end_xy, z_o) into the camera: same image row as the floor junction (v = key row + 0.5)
    T = pose2d_to_T(POSE) @ RIG.camera.T_base_optical()
    world = np.column_stack([fo.end_xy[obs], np.full(obs.sum(), z_o), np.ones(obs.sum())])
    cam_pts = (np.linalg.inv(T) @ world.T).T[:, :3]
    uv, ok = RIG.camera.model().project(cam_pts)
    world0 = np.column_stack([plain.end_xy[obs], np.zeros(obs.sum()), np.ones(obs.sum())])
    uv0, _ = RIG.camera.model().project((np.linalg.inv(T) @ world0.T).T[:, :3])
    assert ok.all()
    np.testing.assert_allclose(uv[:, 1], uv0[:, 1], atol=1e-6)
    # free rays are untouched
    np.testing.assert_allclose(fo.dist[~obs], plain.dist[~obs])


def test_overhang_height_must_be_below_the_camera() -> None:
    mask = synthetic_mask(RIG, POSE, wall_x=3.0)
    with pytest.raises(InputError, match="overhang_height_m"):
        frame_obstacles(mask, RIG, POSE, overhang_height_m=RIG.camera.height_m)


@pytest.mark.parametrize("rows", [2.0, 6.0])
def test_end_band_is_how_much_nearer_the_junction_lies_rows_lower(rows: float) -> None:
    """Independent truth: the band's near end, projected into the camera, lies ``rows`` rows below the
    junction; and for a level view it is about ``e·d²/(f·h)`` (the row-to-range derivative)."""
    mask = synthetic_mask(RIG, POSE, wall_x=3.0)
    fo = frame_obstacles(mask, RIG, POSE, max_range_m=5.0, end_band_rows=rows)
    obs = fo.is_obstacle
    assert fo.end_band_m is not None and obs.any()
    assert np.all(fo.end_band_m[~obs] == 0.0) and np.all(fo.end_band_m[obs] > 0)
    T = pose2d_to_T(POSE) @ RIG.camera.T_base_optical()
    unit = (fo.end_xy[obs] - fo.camera_xy) / fo.dist[obs, None]
    near_pt = fo.camera_xy + (fo.dist[obs] - fo.end_band_m[obs])[:, None] * unit
    cam = RIG.camera.model()

    def rows_of(xy: np.ndarray) -> np.ndarray:
        world = np.column_stack([xy, np.zeros(len(xy)), np.ones(len(xy))])
        uv, ok = cam.project((np.linalg.inv(T) @ world.T).T[:, :3])
        assert ok.all()
        return uv[:, 1]

    # within 5 %: under a tilted camera one column's floor points do not lie exactly on one horizontal
    # ray, and the band is measured along the junction's ray
    np.testing.assert_allclose(rows_of(near_pt) - rows_of(fo.end_xy[obs]), rows, atol=0.05 * rows)
    # first order for a level camera: e·d²/(f·h); the 20° tilt changes it by tens of percent, not more
    h = RIG.camera.T_base_optical()[2, 3]
    approx = rows * fo.dist[obs] ** 2 / (RIG.camera.fy * h)
    assert np.all(fo.end_band_m[obs] / approx > 0.5) and np.all(fo.end_band_m[obs] / approx < 2.0)


def test_no_band_without_rows_and_bad_rows_are_input_errors() -> None:
    mask = synthetic_mask(RIG, POSE, wall_x=3.0)
    assert frame_obstacles(mask, RIG, POSE).end_band_m is None
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(InputError, match="end_band_rows"):
            frame_obstacles(mask, RIG, POSE, end_band_rows=bad)
