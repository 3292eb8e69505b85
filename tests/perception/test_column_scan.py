"""Column scan: hand-made masks, a per-column loop as the reference, and torch-freedom."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from floorline.errors import InputError
from floorline.perception.column_scan import key_obstacle_pixels


def column_mask(h, column_rows):
    """H×len(columns) mask: column c drivable exactly at the rows listed in column_rows[c]."""
    mask = np.zeros((h, len(column_rows)), dtype=np.uint8)
    for c, rows in enumerate(column_rows):
        mask[list(rows), c] = 1
    return mask


def test_hand_made_columns():
    h = 10
    mask = column_mask(
        h,
        [
            range(10),  # all floor: no obstacle, clears to the top
            range(5, 10),  # floor below row 5: obstacle at row 4
            [],  # nothing drivable: obstacle at the bottom row
            [*range(0, 6), 8, 9],  # floor island above a low obstacle at rows 6-7: obstacle at 7
            range(0, 9),  # bottom pixel blocked, floor above: obstacle at the bottom row
        ],
    )
    rows, has = key_obstacle_pixels(mask)
    np.testing.assert_array_equal(has, [False, True, True, True, True])
    np.testing.assert_array_equal(rows, [0, 4, 9, 7, 9])
    assert rows.dtype == np.int64 and has.dtype == bool and rows.shape == has.shape == (5,)


def test_ignore_counts_as_not_drivable():
    mask = np.ones((6, 2), dtype=np.uint8)
    mask[2, 0] = 255
    mask[3, 1] = 0
    rows, has = key_obstacle_pixels(mask)
    np.testing.assert_array_equal(rows, [2, 3])
    assert has.all()


def test_horizon():
    h = 10
    mask = column_mask(h, [range(3, 10), range(6, 10), range(10)])  # first blocked rows: 2, 5, none
    rows, has = key_obstacle_pixels(mask, horizon_row=2.5)
    # row 2 is above the horizon (2 <= 2.5): the run reaches it, no obstacle; row 3 is the first visible
    np.testing.assert_array_equal(has, [False, True, False])
    np.testing.assert_array_equal(rows, [3, 5, 3])
    rows, has = key_obstacle_pixels(mask, horizon_row=1.0)
    np.testing.assert_array_equal(has, [True, True, False])
    np.testing.assert_array_equal(rows, [2, 5, 2])
    # a horizon above the image is the top of the image
    np.testing.assert_array_equal(
        key_obstacle_pixels(mask, horizon_row=-40.0)[0], key_obstacle_pixels(mask)[0]
    )
    # a horizon below the image: no row sees the floor, no obstacle anywhere
    rows, has = key_obstacle_pixels(mask, horizon_row=12.0)
    assert not has.any() and (rows == -1).all()


def reference(mask, horizon):
    """Plain per-column loop, written from DESIGN §5.3."""
    h, w = mask.shape
    top = 0 if horizon is None else max(0, math.floor(horizon) + 1)
    rows, has = [], []
    for c in range(w):
        r = h - 1
        while r >= 0 and mask[r, c] == 1:
            r -= 1
        if r >= top:  # a non-drivable pixel below the horizon
            rows.append(r)
            has.append(True)
        else:
            rows.append(max(r + 1, top) if top < h else -1)
            has.append(False)
    return np.array(rows), np.array(has)


@pytest.mark.parametrize("seed", range(6))
def test_matches_a_per_column_loop(seed):
    rng = np.random.default_rng(seed)
    h, w = rng.integers(1, 40), rng.integers(1, 50)
    # column-wise free space plus speckle, so runs of every length occur
    boundary = rng.integers(-1, h + 1, size=w)
    mask = (np.arange(h)[:, None] > boundary[None, :]).astype(np.uint8)
    flip = rng.random((h, w)) < 0.05
    mask[flip] = rng.choice([0, 1, 255], size=flip.sum())
    horizon = None if seed % 2 == 0 else float(rng.uniform(-3, h + 2))
    rows, has = key_obstacle_pixels(mask, horizon_row=horizon)
    ref_rows, ref_has = reference(mask, horizon)
    np.testing.assert_array_equal(has, ref_has)
    np.testing.assert_array_equal(rows, ref_rows)


def test_bad_input():
    with pytest.raises(InputError, match="HxW"):
        key_obstacle_pixels(np.ones((4, 4, 3), dtype=np.uint8))
    with pytest.raises(InputError, match="horizon"):
        key_obstacle_pixels(np.ones((4, 4), dtype=np.uint8), horizon_row=float("nan"))


def test_import_is_torch_free():
    code = (
        "import sys, floorline.segmentation, floorline.perception.column_scan, "
        "floorline.segmentation.runtime, floorline.segmentation.errors; "
        "assert 'torch' not in sys.modules, 'torch imported'; "
        "assert 'onnxruntime' not in sys.modules, 'onnxruntime imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
