"""Column-wise free space from a floor segmentation."""

from __future__ import annotations

import numpy as np
import pytest

from floorline.errors import InputError
from floorline.labeling import boundary_rows, ground_truth_mask


def test_column_free_space_stops_at_first_non_floor_pixel():
    floor = np.zeros((6, 4), dtype=bool)
    floor[3:, 0] = True  # floor rows 3-5
    floor[:, 1] = True  # all floor
    floor[[0, 1, 4, 5], 2] = True  # floor, obstacle at rows 2-3, floor seen beyond it
    # column 3: bottom pixel not floor
    floor[:4, 3] = True
    gt = ground_truth_mask(floor)
    expected = np.array(
        [
            [0, 1, 0, 0],
            [0, 1, 0, 0],
            [0, 1, 0, 0],
            [1, 1, 0, 0],
            [1, 1, 1, 0],
            [1, 1, 1, 0],
        ],
        dtype=np.uint8,
    )
    assert gt.dtype == np.uint8
    assert np.array_equal(gt, expected)
    assert boundary_rows(gt).tolist() == [2.0, -1.0, 3.0, 5.0]


def test_random_masks_match_a_per_column_loop():
    rng = np.random.default_rng(3)
    floor = rng.random((40, 30)) < 0.8
    gt = ground_truth_mask(floor)
    for c in range(30):
        r = 39
        while r >= 0 and floor[r, c]:
            r -= 1
        assert np.all(gt[r + 1 :, c] == 1) and np.all(gt[: r + 1, c] == 0)


def test_shape_checked():
    with pytest.raises(InputError):
        ground_truth_mask(np.zeros((2, 3, 3), dtype=bool))
