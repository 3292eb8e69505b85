"""Column agreement in metres: misses and false near obstacles, against a closed-form floor geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from floorline.errors import InputError
from floorline.perception.column_agreement import ColumnAgreement
from floorline.rig import RigConfig

RIG = RigConfig()
W, H = 640, 480


def row_of_distance(d: float) -> int:
    """Image row whose lower edge (v = row + 0.5) sees the floor ``d`` m ahead of the camera's floor
    point along the optical axis's column: the ray dips ``atan(h / d)`` below the horizontal, and the
    camera is tilted down by ``tilt``, so ``v = cy + fy · tan(atan(h / d) − tilt)``."""
    cam = RIG.camera
    v = cam.cy + cam.fy * math.tan(math.atan(cam.height_m / d) - cam.tilt_rad)
    return round(v - 0.5)


def label_with_boundary(rows: np.ndarray, key_value: int = 0) -> np.ndarray:
    """A label: drivable (1) below each column's row, ``key_value`` at and above it."""
    r = np.arange(H)[:, None]
    return np.where(r > rows[None, :], 1, key_value).astype(np.uint8)


def test_a_perfect_prediction_misses_nothing_and_blocks_nothing():
    rows = np.full(W, row_of_distance(2.0))
    ref = label_with_boundary(rows)
    acc = ColumnAgreement(RIG, column_step=1)
    acc.update(ref, ref)
    s = acc.stats()
    # the whole front is 2 m straight ahead only on the centre column; every column's junction is
    # the same row, so every column's obstacle is within 2.5 m (off-axis columns are a little farther)
    assert s["columns"] == W and s["near_obstacles"] > W // 2
    assert s["missed"] == 0 and s["false_near"] == 0 and s["miss_rate"] == 0.0


def test_a_prediction_that_sees_floor_everywhere_misses_every_near_obstacle():
    ref = label_with_boundary(np.full(W, row_of_distance(1.5)))
    acc = ColumnAgreement(RIG, column_step=1)
    acc.update(np.ones((H, W), np.uint8), ref)
    s = acc.stats()
    assert s["near_obstacles"] == W and s["missed"] == W and s["miss_rate"] == 1.0
    assert s["false_near"] == 0


def test_the_tolerance_separates_seen_from_missed_on_the_centre_column():
    c = 320  # the centre column: distances follow the closed form exactly
    ref_rows = np.full(W, row_of_distance(2.0))
    ref = label_with_boundary(ref_rows)
    for pred_d, missed in ((2.1, 0), (2.4, 1)):
        pred_rows = ref_rows.copy()
        pred_rows[c] = row_of_distance(pred_d)
        acc = ColumnAgreement(RIG, column_step=1, tol_m=0.2)
        acc.update(label_with_boundary(pred_rows), ref)
        assert acc.missed == missed, pred_d


def test_a_false_obstacle_in_front_of_known_floor_counts_and_a_far_one_does_not():
    ref_rows = np.full(W, row_of_distance(4.0))  # obstacles beyond the near range
    ref = label_with_boundary(ref_rows)
    pred_rows = ref_rows.copy()
    pred_rows[100:110] = row_of_distance(1.0)  # false, near
    pred_rows[500:510] = row_of_distance(3.0)  # false, but beyond near_m
    acc = ColumnAgreement(RIG, column_step=1)
    acc.update(label_with_boundary(pred_rows), ref)
    assert acc.near_obstacles == 0
    assert acc.false_near == 10


def test_unknown_pixels_in_the_reference():
    rows = np.full(W, row_of_distance(2.0))
    ref = label_with_boundary(rows, key_value=255)  # the lidar says nothing above the free run
    ref[-1, :100] = 255  # and nothing at all in the first 100 columns
    acc = ColumnAgreement(RIG, column_step=1)
    acc.update(np.ones((H, W), np.uint8), ref)
    # no real obstacle in the reference: nothing to miss; unlabelled columns are not counted
    assert acc.columns == W - 100 and acc.near_obstacles == 0 and acc.missed == 0
    # a predicted obstacle at 1 m where the reference knows floor to 2 m is a false near obstacle
    acc2 = ColumnAgreement(RIG, column_step=1)
    acc2.update(label_with_boundary(np.full(W, row_of_distance(1.0))), ref)
    assert acc2.false_near == W - 100


def test_bad_input_is_refused():
    with pytest.raises(InputError):
        ColumnAgreement(RIG, near_m=float("nan"))
    with pytest.raises(InputError):
        ColumnAgreement(RIG, column_step=0)
    with pytest.raises(InputError):
        ColumnAgreement(RIG).update(np.ones((H, W), np.uint8), np.ones((H, W - 1), np.uint8))
