from __future__ import annotations

import numpy as np
import pytest
from seg_synthetic import scene

from floorline.errors import InputError
from floorline.segmentation.classic import (
    ClassicConfig,
    ClassicSegmenter,
    column_free_space,
    reference_area,
)


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float(((a == 1) & (b == 1)).sum() / ((a == 1) | (b == 1)).sum())


def _boundary(mask: np.ndarray) -> np.ndarray:
    """Rows of drivable pixels per column (the run length from the bottom)."""
    return mask.sum(axis=0)


def test_column_free_space_matches_a_loop():
    rng = np.random.default_rng(3)
    floor = rng.random((30, 20)) > 0.2
    got = column_free_space(floor)
    want = np.zeros_like(got)
    for c in range(20):
        r = 29
        while r >= 0 and floor[r, c]:
            want[r, c] = 1
            r -= 1
    np.testing.assert_array_equal(got, want)


def test_reference_area_is_a_bottom_centre_trapezoid():
    cfg = ClassicConfig(ref_bottom_width=0.5, ref_top_width=0.25, ref_height=0.25)
    ref = reference_area(80, 40, cfg)
    rows = np.nonzero(ref.any(axis=1))[0]
    assert rows.min() == 30 and rows.max() == 39
    widths = ref.sum(axis=1)[rows]
    assert widths[-1] == pytest.approx(40, abs=1) and widths[0] == pytest.approx(20, abs=2)
    assert np.all(np.diff(widths) >= 0)  # widens towards the bottom
    cols = np.nonzero(ref[39])[0]
    assert cols.min() + cols.max() == pytest.approx(79, abs=1)  # centred


def test_uniform_floor_is_found():
    rng = np.random.default_rng(0)
    seg = ClassicSegmenter()
    for _ in range(5):
        image, truth = scene(rng, 320, 240, texture=4.0)
        mask = seg.predict(image)
        assert mask.shape == truth.shape and mask.dtype == np.uint8
        assert _iou(mask, truth) > 0.97
        err = np.abs(_boundary(mask).astype(int) - _boundary(truth).astype(int))
        assert np.median(err) <= 2


def test_textured_floor_in_the_reference_histogram_is_floor():
    rng = np.random.default_rng(1)
    image, truth = scene(rng, 320, 240, texture=40.0)
    assert _iou(ClassicSegmenter().predict(image), truth) > 0.95


def test_coloured_block_on_grey_floor_is_rejected_by_hue():
    # a grey floor and a saturated block of the floor's own brightness: only the hue test separates them
    image = np.full((240, 320, 3), 128, np.uint8)
    image[:60] = (60, 60, 60)
    image[100:150, 100:180] = (128, 40, 40)  # V = 128/255 like the floor, S high
    mask = ClassicSegmenter().predict(image)
    assert mask[200:, :].all()
    # above the block's bottom row nothing is drivable (the median filter rounds its corners by a few px)
    assert (mask[:150, 104:176] == 0).all()
    assert mask[149 + 3 :, 110:170].all()
    # the same block in grey at the floor's brightness is indistinguishable (known limitation)
    image[100:150, 100:180] = (128, 128, 128)
    assert ClassicSegmenter().predict(image)[120, 140] == 1


def test_predict_batch_and_bad_input():
    rng = np.random.default_rng(2)
    images = [scene(rng, 160, 120)[0] for _ in range(3)]
    seg = ClassicSegmenter(ClassicConfig(work_size=(160, 120)))
    batch = seg.predict_batch(np.stack(images))
    assert batch.shape == (3, 120, 160)
    np.testing.assert_array_equal(batch[1], seg.predict(images[1]))
    assert seg.name == "classic"
    with pytest.raises(InputError):
        seg.predict(np.zeros((10, 10), np.uint8))
    with pytest.raises(InputError, match="median_px"):
        ClassicSegmenter(ClassicConfig(median_px=4))
