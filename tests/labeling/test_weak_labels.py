"""Weak labels on synthetic scans with closed-form truth (DESIGN §5.1)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from floorline.errors import InputError
from floorline.geometry.transforms import invert_T
from floorline.labeling import LabelConfig, WeakLabeler, boundary_rows, weak_label
from floorline.rig import CameraMount, LidarMount, RigConfig

RIG = RigConfig()


def wall_scan(rig: RigConfig, p0, p1) -> np.ndarray:
    """Ranges of the rig's lidar to a wall segment p0–p1 (base_link x, y); inf where a beam misses it."""
    a = rig.lidar.angles()
    o = rig.lidar.T_base_lidar()[:2, 3]
    d = np.column_stack([np.cos(a), np.sin(a)])
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    e = p1 - p0
    # o + r d = p0 + s e  ->  [d, -e] [r, s]^T = p0 - o
    det = d[:, 0] * (-e[1]) - d[:, 1] * (-e[0])
    rhs = p0 - o
    with np.errstate(divide="ignore", invalid="ignore"):
        r = (rhs[0] * (-e[1]) - rhs[1] * (-e[0])) / det
        s = (d[:, 0] * rhs[1] - d[:, 1] * rhs[0]) / det
    ok = (np.abs(det) > 1e-12) & (r > 0) & (s >= 0) & (s <= 1)
    return np.where(ok, r, np.inf)


def wall_truth_rows(rig: RigConfig, p0, p1, z: float = 0.0) -> np.ndarray:
    """Per image column, the exact row (float) where the line p0–p1 at height z is seen; NaN off the wall.

    Independent of the labeller: each column's rays form a plane through the optical centre,
    normal (1, 0, −x_n) in the optical frame; intersect the wall line with it.
    """
    cam = rig.camera
    T = invert_T(cam.T_base_optical())
    q0 = T[:3, :3] @ np.array([p0[0], p0[1], z]) + T[:3, 3]
    qd = T[:3, :3] @ np.array([p1[0] - p0[0], p1[1] - p0[1], 0.0])
    cols = np.arange(cam.width)
    xn = (cols - cam.cx) / cam.fx
    n = np.column_stack([np.ones_like(xn), np.zeros_like(xn), -xn])
    s = -(n @ q0) / (n @ qd)
    q = q0[None, :] + s[:, None] * qd[None, :]
    v = cam.fy * q[:, 1] / q[:, 2] + cam.cy
    return np.where((s >= 0) & (s <= 1) & (q[:, 2] > 0), v, np.nan)


def _round(v):
    return np.floor(v + 0.5)


@pytest.mark.parametrize("distance", [0.8, 2.0, 5.0])
def test_wall_ahead_gives_pinhole_row_in_every_column(distance):
    """A wall across the whole view at x = D: every column's obstacle row is the pinhole formula's."""
    scan = wall_scan(RIG, (distance, -50.0), (distance, 50.0))
    mask = weak_label(scan, RIG)
    cam = RIG.camera
    dx, th, h = distance - cam.forward_m, cam.tilt_rad, cam.height_m
    v = cam.cy + cam.fy * (h * math.cos(th) - dx * math.sin(th)) / (dx * math.cos(th) + h * math.sin(th))
    rows = boundary_rows(mask)
    assert np.all(rows == _round(v))
    col = mask[:, 100]
    assert np.all(col[: int(_round(v)) + 1] == 0) and np.all(col[int(_round(v)) + 1 :] == 1)


@pytest.mark.parametrize("project_at", ["contact", "lidar-height"])
@pytest.mark.parametrize(
    ("p0", "p1"), [((1.0, 1.5), (3.0, -1.0)), ((0.7, -0.6), (4.0, -0.2)), ((2.5, 2.0), (1.2, -3.0))]
)
def test_slanted_wall_rows_match_closed_form(project_at, p0, p1):
    """An oblique wall: the beams are joined into the wall's image line, column by column, exactly."""
    cfg = LabelConfig(project_at=project_at)
    scan = wall_scan(RIG, p0, p1)
    rows = WeakLabeler(RIG, cfg).obstacle_rows(scan)
    z = 0.0 if project_at == "contact" else RIG.lidar.height_m
    truth = wall_truth_rows(RIG, p0, p1, z)
    both = ~np.isnan(truth) & ~np.isnan(rows)
    assert both.sum() > 50
    assert np.max(np.abs(rows[both] - truth[both])) < 1e-6
    # coverage: every column the wall spans is labelled, except at most two past the outermost beams
    missing = ~np.isnan(truth) & np.isnan(rows)
    assert missing.sum() <= 4
    # and nothing is labelled beyond the wall's ends
    extra = np.isnan(truth) & ~np.isnan(rows)
    assert extra.sum() <= 2


def test_nearest_obstacle_wins_per_column():
    """A post in front of a wall: its columns take the post's (lower) row; the wall's elsewhere."""
    a = RIG.lidar.angles()
    scan = wall_scan(RIG, (3.0, -50.0), (3.0, 50.0))
    post = np.abs(a - 0.1) < math.radians(3)
    scan[post] = 1.0 / np.cos(a[post])  # a flat-fronted post at x = 1 m
    rows = WeakLabeler(RIG).obstacle_rows(scan)
    wall_row = wall_truth_rows(RIG, (3.0, -50.0), (3.0, 50.0))
    post_row = wall_truth_rows(RIG, (1.0, -50.0), (1.0, 50.0))
    u_post = RIG.camera.cx - RIG.camera.fx * np.tan(0.1) * 1.0 / (
        (1.0 - RIG.camera.forward_m) * math.cos(RIG.camera.tilt_rad)
        + RIG.camera.height_m * math.sin(RIG.camera.tilt_rad)
    )
    c = round(u_post)
    assert rows[c] == pytest.approx(post_row[c])
    assert rows[5] == pytest.approx(wall_row[5])
    assert rows[635] == pytest.approx(wall_row[635])


def test_dropped_beams_are_bridged_by_the_continuity_fill():
    scan = wall_scan(RIG, (2.0, -50.0), (2.0, 50.0))
    full = WeakLabeler(RIG).obstacle_rows(scan)
    holes = scan.copy()
    holes[400:700:3] = np.nan  # every third beam lost across the view
    holes[540] = np.inf
    holes[541] = -1.0
    got = WeakLabeler(RIG).obstacle_rows(holes)
    assert not np.isnan(got).any()
    assert np.allclose(got, full)
    # without joining beams or filling, the same scan leaves holes
    bare = WeakLabeler(RIG, LabelConfig(max_beam_gap=0, max_gap=0, pattern_passes=0)).obstacle_rows(holes)
    assert np.isnan(bare).sum() > 100


def test_gap_fill_respects_max_gap_and_depth():
    lab = WeakLabeler(RIG, LabelConfig(max_gap=4, pattern_passes=0))
    base = WeakLabeler(RIG).obstacle_rows(wall_scan(RIG, (2.0, -50.0), (2.0, 50.0)))
    rows = base.copy()
    rows[100:104] = np.nan  # 4-column hole: filled
    rows[200:205] = np.nan  # 5-column hole: too wide
    got = lab._continuity(rows)
    assert np.allclose(got[100:104], base[100:104])
    assert np.isnan(got[200:205]).all()
    # ends at very different depths (row of a 2 m wall against a 0.6 m obstacle): not joined
    near = WeakLabeler(RIG).obstacle_rows(wall_scan(RIG, (0.6, -50.0), (0.6, 50.0)))
    rows = base.copy()
    rows[300:303] = np.nan
    rows[303:] = near[303:]
    got = lab._continuity(rows)
    assert np.isnan(got[300:303]).all()


def test_sliding_window_patterns_1101_and_1011():
    lab = WeakLabeler(RIG, LabelConfig(max_gap=0))
    rows = np.full(RIG.camera.width, np.nan)
    rows[[10, 11, 13]] = [300.0, 301.0, 305.0]  # 1101 -> column 12 filled
    rows[[20, 22, 23]] = [200.0, 210.0, 211.0]  # 1011 -> column 21 filled
    rows[[30, 32]] = [100.0, 120.0]  # 101 alone: no pair beside the hole, not a pattern
    rows[[40, 41, 43, 44]] = 50.0  # 11011 with max_gap 0: also filled by the window
    got = lab._continuity(rows)
    assert got[12] == pytest.approx(303.0)
    assert got[21] == pytest.approx(205.0)
    assert np.isnan(got[31])
    assert got[42] == pytest.approx(50.0)
    # a chain of single holes is closed by the second pass: 1 0 1 0 1 1
    rows = np.full(RIG.camera.width, np.nan)
    rows[[50, 52, 54, 55]] = 10.0
    one = WeakLabeler(RIG, LabelConfig(max_gap=0, pattern_passes=1))._continuity(rows)
    two = lab._continuity(rows)
    assert np.isnan(one[51]) and not np.isnan(one[53])
    assert not np.isnan(two[51]) and not np.isnan(two[53])


def test_invalid_ranges_and_empty_scans():
    n = RIG.lidar.n_beams
    for bad in (np.full(n, np.nan), np.full(n, np.inf), np.full(n, -1.0), np.full(n, 0.01), np.full(n, 9.0)):
        mask = weak_label(bad, RIG)
        assert mask.shape == (480, 640) and mask.dtype == np.uint8
        assert np.all(mask == 255)
    with pytest.raises(InputError, match="1081 beams"):
        weak_label(np.ones(100), RIG)


def test_range_limits_are_inclusive():
    lid = RIG.lidar
    scan = np.full(lid.n_beams, lid.range_max_m, dtype=np.float32)
    assert (weak_label(scan, RIG) != 255).all()  # 8 m ahead is still inside the view at 20° tilt
    scan[:] = np.nextafter(np.float32(lid.range_max_m), np.float32(np.inf))
    assert (weak_label(scan, RIG) == 255).all()


def test_columns_outside_the_lidar_fov_are_ignored():
    rig = replace(RIG, lidar=LidarMount(fov_rad=math.radians(40)))
    D = 2.0
    mask = weak_label(wall_scan(rig, (D, -50), (D, 50)), rig)
    cam = rig.camera
    half_w = (
        cam.fx
        * D
        * math.tan(math.radians(20))
        / ((D - cam.forward_m) * math.cos(cam.tilt_rad) + cam.height_m * math.sin(cam.tilt_rad))
    )
    cols = np.arange(cam.width)
    inside = np.abs(cols - cam.cx) < half_w - 1
    outside = np.abs(cols - cam.cx) > half_w + 1
    ignored = (mask == 255).all(axis=0)
    assert not ignored[inside].any()
    assert ignored[outside].all()
    assert outside.sum() > 100


def test_obstacle_below_the_image_and_beyond_the_top():
    # a wall right in front of the robot projects below the bottom row: the whole column is non-drivable
    near = weak_label(wall_scan(RIG, (0.15, -50), (0.15, 50)), RIG)
    assert np.all(near[:, 200:440] == 0)
    # a steeply tilted camera whose top row sees the floor 1 m out: a wall at 3 m leaves all drivable
    rig = replace(RIG, camera=CameraMount(tilt_rad=math.radians(50)))
    far = weak_label(wall_scan(rig, (3.0, -50), (3.0, 50)), rig)
    assert np.all(far == 1)


def test_camera_behind_points_do_not_wrap_into_view():
    """Returns behind the camera (the lidar sees 270°) never land in the image."""
    a = RIG.lidar.angles()
    scan = np.where(np.abs(a) > math.radians(100), 1.0, np.inf)
    assert np.all(weak_label(scan, RIG) == 255)


def test_bad_config():
    with pytest.raises(InputError, match="project_at"):
        LabelConfig(project_at="floor")
    with pytest.raises(InputError, match="max_gap"):
        LabelConfig(max_gap=-1)
