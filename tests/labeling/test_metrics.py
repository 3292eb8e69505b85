"""IoU and boundary metrics against hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest

from floorline.errors import InputError
from floorline.labeling import BoundaryErrorAccumulator, ConfusionCounter, boundary_error, boundary_rows, miou
from floorline.labeling.metrics import boundary_errors, per_class_iou


def _mask(rows: list[float], h: int = 10) -> np.ndarray:
    """A column-wise mask whose obstacle row per column is ``rows`` (NaN: ignore column)."""
    m = np.zeros((h, len(rows)), dtype=np.uint8)
    for c, r in enumerate(rows):
        if np.isnan(r):
            m[:, c] = 255
        else:
            m[int(r) + 1 :, c] = 1
    return m


def test_boundary_rows_cases():
    m = _mask([3, -1, 9, np.nan])
    assert np.array_equal(boundary_rows(m), [3.0, -1.0, 9.0, np.nan], equal_nan=True)
    # a drivable island above an obstacle does not move the boundary
    m[1, 0] = 1
    assert boundary_rows(m)[0] == 3.0


def test_iou_counts_summed_over_frames_not_averaged():
    truth = _mask([4, 4])  # per column: 5 non-drivable, 5 drivable
    pred_a = _mask([4, 4])  # perfect
    pred_b = _mask([6, 6])  # 2 drivable pixels per column called non-drivable
    c = ConfusionCounter()
    c.update(pred_a, truth)
    c.update(pred_b, truth)
    # drivable: I = 10 + 6, U = 20 ; non-drivable: I = 10 + 10, U = 10 + 14
    iou = c.iou()
    assert iou["drivable"] == pytest.approx(16 / 20)
    assert iou["non_drivable"] == pytest.approx(20 / 24)
    assert c.miou() == pytest.approx((16 / 20 + 20 / 24) / 2)
    assert miou([pred_a, pred_b], [truth, truth]) == pytest.approx(c.miou())
    # the mean of per-frame mIoUs would differ
    per_frame = (miou(pred_a, truth) + miou(pred_b, truth)) / 2
    assert per_frame != pytest.approx(c.miou())


def test_ignore_in_either_mask_is_skipped():
    truth = _mask([4, np.nan, 4])
    pred = _mask([4, 2, np.nan])
    c = ConfusionCounter()
    c.update(pred, truth)
    assert c.pixels == 10
    assert per_class_iou(pred, truth) == {"non_drivable": 1.0, "drivable": 1.0}


def test_absent_class_is_nan_and_bad_values_rejected():
    allfree = _mask([-1, -1])
    iou = per_class_iou(allfree, allfree)
    assert np.isnan(iou["non_drivable"]) and iou["drivable"] == 1.0
    assert miou(allfree, allfree) == 1.0
    bad = allfree.copy()
    bad[0, 0] = 7
    with pytest.raises(InputError):
        ConfusionCounter().update(bad, allfree)
    with pytest.raises(InputError):
        ConfusionCounter().update(allfree, allfree[:, :1])


def test_boundary_error_stats():
    truth = _mask([5] * 10, h=40)
    pred = _mask([5, 5, 6, 7, 8, 5, 5, 15, 5, np.nan], h=40)
    e = boundary_errors(pred, truth)
    assert sorted(e.tolist()) == [0, 0, 0, 0, 0, 1, 2, 3, 10]
    st = boundary_error(pred, truth)
    assert st["median"] == 0.0
    assert st["within_2px"] == pytest.approx(7 / 9)
    assert st["within_5px"] == pytest.approx(8 / 9)
    assert st["p95"] == pytest.approx(np.percentile(e, 95))
    acc = BoundaryErrorAccumulator()
    acc.update(pred, truth)
    acc.update(truth, truth)
    assert acc.stats()["columns"] == 19  # 9 + 10
    assert acc.stats()["median"] == 0.0
    assert np.isnan(boundary_error(_mask([np.nan]), _mask([3]))["median"])
